"""Pictures of an episode: MuJoCo offscreen rendering where OpenGL is available, else matplotlib.

:func:`snapshot` re-runs one episode on the CPU and returns the state at the end of a phase;
:func:`save_png` writes it as a PNG (``mujoco.Renderer``; on a machine without an OpenGL context
the fallback draws every geom's centre and the pads' axes with matplotlib, labelled as such).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .episode import EpisodeConfig, controls, disturbance, plan_episodes
from .scene import SimScene

__all__ = ["snapshot", "save_png"]


def snapshot(scene: SimScene, T_world: np.ndarray, episode: EpisodeConfig = EpisodeConfig(),
             phase: str = "hold", sink: float = 0.0):
    """``mujoco.MjData`` of the episode of grasp ``T_world`` ``(4, 4)`` (world frame) at the end
    of ``phase`` (one of settle, approach, close, close_hold, lift, hold, tugs); None when the
    grasp is unreachable. The tugs on the object are applied as in the episode; ``sink`` [m]:
    the hand's sink while it closes (:func:`jaxgrasp.sim.episode.planned_sink`)."""
    import mujoco

    ph = episode.phases(scene.config.timestep)
    bounds = ph.bounds
    if phase not in bounds:
        from ..errors import InputError

        raise InputError(f"phase: must be one of {sorted(bounds)}, got {phase!r}")
    plan = plan_episodes(np.asarray(T_world, float)[None], scene, episode, sink=[float(sink)])
    if not plan.ok[0]:
        return None
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[scene.arm_qadr] = plan.q0[0]
    u = controls(plan, ph, scene.hand.close_command)[0]
    body = m.body("object").id
    f = disturbance(ph, episode, float(m.body_mass[body]), float(-m.opt.gravity[2]))
    for k in range(bounds[phase]):
        d.ctrl[:] = u[k]
        d.xfrc_applied[body, :3] = f[k]
        mujoco.mj_step(m, d)
    d.xfrc_applied[:] = 0.0
    mujoco.mj_forward(m, d)
    return d


def _render_gl(scene: SimScene, d, path: Path, width: int, height: int) -> None:
    import warnings

    import mujoco

    m = scene.model
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = mujoco.Renderer(m, height=height, width=width)
    with r:
        cam = mujoco.MjvCamera()
        cam.lookat[:] = scene.object_pose[:3, 3] + [0.0, 0.0, 0.12]
        cam.distance = 1.1
        base = scene.base_pose[:2, 3] - scene.object_pose[:2, 3]
        cam.azimuth = float(np.degrees(np.arctan2(base[1], base[0]))) + 120.0
        cam.elevation = -22.0
        r.update_scene(d, camera=cam)
        img = r.render()
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.image

    matplotlib.image.imsave(str(path), img)


def _render_mpl(scene: SimScene, d, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    m = scene.model
    fig = Figure(figsize=(6.4, 4.8), dpi=100)
    ax = fig.add_subplot(projection="3d")
    colours = {"table": "0.6", "object": "tab:orange", "arm": "tab:blue", "palm": "0.2",
               "left": "tab:green", "right": "tab:red"}
    for role, c in colours.items():
        if role == "table":
            continue
        ids = scene.groups[role]
        if not len(ids):
            continue
        p = d.geom_xpos[ids]
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=c, s=18, label=role, depthshade=False)
        for g in ids:  # capsule axes as segments
            if m.geom_type[g] == 3:
                R = d.geom_xmat[g].reshape(3, 3)
                h = m.geom_size[g, 1]
                a, b = d.geom_xpos[g] - h * R[:, 2], d.geom_xpos[g] + h * R[:, 2]
                ax.plot(*np.stack([a, b]).T, c=c, lw=2)
    # the object's surface: its parts meshed, placed at the object body's final pose
    try:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        from ..objects.mesh import object_mesh

        v, f = object_mesh(scene.obj, resolution=16)
        b = m.body("object").id
        vw = v @ d.xmat[b].reshape(3, 3).T + d.xpos[b]
        ax.add_collection3d(Poly3DCollection(vw[f], facecolor="tab:orange", alpha=0.35, linewidths=0))
    except Exception:  # noqa: BLE001 - the centres drawn above still show the object
        pass
    pts = np.concatenate([d.geom_xpos[1:], scene.base_pose[None, :3, 3]])
    lo, hi = pts.min(0), pts.max(0)
    c, s = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.15) * 1.05
    xx, yy = np.meshgrid([c[0] - s, c[0] + s], [c[1] - s, c[1] + s])
    ax.plot_surface(xx, yy, np.full_like(xx, scene.table_z), color="0.85", alpha=0.4)
    ax.set_xlim(c[0] - s, c[0] + s)
    ax.set_ylim(c[1] - s, c[1] + s)
    ax.set_zlim(scene.table_z, scene.table_z + 2 * s)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(title + "\n(matplotlib fallback: geom centres and capsule axes)", fontsize=9)
    fig.savefig(str(path))


def save_png(scene: SimScene, d, path, title: str = "", width: int = 640, height: int = 480) -> str:
    """Write state ``d`` of ``scene`` as a PNG; returns ``"mujoco"`` or ``"matplotlib"`` (which
    renderer drew it)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        _render_gl(scene, d, path, width, height)
        return "mujoco"
    except Exception:  # noqa: BLE001 - no OpenGL context on this machine: draw with matplotlib
        _render_mpl(scene, d, path, title)
        return "matplotlib"
