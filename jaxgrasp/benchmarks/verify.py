"""``jaxgrasp bench --verify``: physics verification throughput (episodes/s, env-steps/s).

Run as ``python -m jaxgrasp.benchmarks.verify --backend mjx --episodes 1024`` (GPU) or through
``jaxgrasp bench --verify --verify-backend cpu``. Imports numpy, jax, mujoco (and mujoco.mjx for
the mjx backend) only: no perception stack.

Workload: one scene (a standing object, default a 16.6 cm capsule "bottle" of radius 3.3 cm, or any library object
with ``--object``) and ``episodes`` side grasps around it from the robot's side (azimuth within
+-40 deg, height and centre jittered: a realistic mix of successes and failures). The full
default episode (:class:`jaxgrasp.sim.EpisodeConfig`) runs for every grasp. ``--wall BEYOND``
puts a wall behind the object (:func:`jaxgrasp.objects.scene.with_wall`, 30 cm tall, its front
face ``BEYOND`` minus 1 cm behind the object's origin, seen from the scene's camera, the robot's
side): a fixed body the fingertips and the arm may meet (``hit_table``), so that the backends'
verdicts can be compared on a scene with the background.

Reported: device, sizes (episodes, steps per episode, nq/nv/ngeom, contacts), plan time (IK),
compile time (MJX: first call), steady-state simulation time (median of ``repeats`` calls), and
episodes/s and env-steps/s over the steady state; the success rate and reasons as a sanity check.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import numpy as np

__all__ = ["add_arguments", "run", "measure", "make_grasps", "main"]


def add_arguments(p, prefix: str = "verify-") -> None:
    """Options of the verification benchmark (``prefix`` '' for the module's own command line)."""
    p.add_argument(f"--{prefix}backend", dest="verify_backend", default="cpu", choices=("cpu", "mjx"),
                   help="physics backend (default cpu)")
    p.add_argument(f"--{prefix}episodes", dest="verify_episodes", type=int, default=None, metavar="E",
                   help="episodes per call (default 1024 for mjx, 64 for cpu)")
    p.add_argument(f"--{prefix}batch", dest="verify_batch", type=int, default=None, metavar="B",
                   help="episodes per compiled MJX call / CPU rollout chunk (default: all episodes)")
    p.add_argument(f"--{prefix}repeats", dest="verify_repeats", type=int, default=2, metavar="R",
                   help="steady-state repeats, median reported (default 2)")
    p.add_argument(f"--{prefix}object", dest="verify_object", default="capsule", metavar="NAME",
                   help="'capsule' (primitive bottle) or a library object name (default capsule)")
    p.add_argument(f"--{prefix}threads", dest="verify_threads", type=int, default=0, metavar="N",
                   help="CPU threads (0: all cores)")
    p.add_argument(f"--{prefix}pads", dest="verify_pads", type=int, default=3, metavar="P",
                   help="capsule pads per finger side (default 3)")
    from ..sim.scene import CONES

    p.add_argument(f"--{prefix}cone", dest="verify_cone", default=CONES[0], choices=CONES,
                   help=f"friction cone (sim.cone; default {CONES[0]})")
    p.add_argument(f"--{prefix}wall", dest="verify_wall", type=float, default=None, metavar="BEYOND",
                   help="a wall behind the object, BEYOND [m] in (0, 5] from its origin to the wall's middle "
                        "(seen from the camera; default none)")
    p.set_defaults(verify_wall_flag=f"--{prefix}wall")
    p.add_argument(f"--{prefix}json", dest="verify_json", metavar="PATH", help="also write the results as JSON")


WALL_TOP = 0.3  #: [m] height of ``--wall`` above the table


def _scene(name: str, gripper, pads: int, cone: str | None = None, wall: float | None = None):
    from ..objects.base import ObjectModel, Primitive
    from ..objects.scene import make_scene, object_bounds, with_wall
    from ..sim import SimConfig, build_scene

    cfg = SimConfig(pads=pads) if cone is None else SimConfig(pads=pads, cone=cone)
    if name == "capsule":
        obj = ObjectModel("capsule", (Primitive("capsule", (0.033, 0.05), pos=(0, 0, 0.083)),), mass=0.3)
        if wall is None:
            return build_scene(obj=obj, object_pose=np.eye(4), gripper=gripper, config=cfg), obj.name, (0.0, 0.166)
    else:
        from ..objects.library import get_object

        obj = get_object(name)
    lo, hi = object_bounds(obj)
    table = make_scene(obj)
    if wall is not None:
        table = with_wall(table, wall, WALL_TOP)
    return build_scene(table, gripper, cfg), obj.name, (float(lo[2]), float(hi[2]))


def make_grasps(scene, z_range, n: int, seed: int = 0) -> np.ndarray:
    """``(n, 4, 4)`` world side grasps of the object in ``scene`` (a SimScene): vertical axis,
    horizontal approach from the robot's side within +-40 deg, centre at 35-65 % of the object's
    height ``z_range`` [m] with +-1.5 cm horizontal jitter."""
    rng = np.random.default_rng(seed)
    c0 = scene.object_pose[:3, 3]
    to_base = scene.base_pose[:2, 3] - c0[:2]
    az0 = math.atan2(to_base[1], to_base[0])
    out = np.zeros((n, 4, 4))
    for i in range(n):
        az = az0 + math.radians(rng.uniform(-40, 40))
        z = np.array([math.cos(az), math.sin(az), 0.0])
        x = np.array([0.0, 0.0, 1.0])
        h = z_range[0] + (z_range[1] - z_range[0]) * rng.uniform(0.35, 0.65)
        centre = c0 + np.array([*rng.uniform(-0.015, 0.015, 2), h])
        T = np.eye(4)
        T[:3, 0], T[:3, 2], T[:3, 1], T[:3, 3] = x, z, np.cross(z, x), centre
        out[i] = T
    return out


def measure(backend: str = "mjx", episodes: int = 1024, batch: int | None = None, repeats: int = 2,
            object_name: str = "capsule", threads: int = 0, pads: int = 3,
            gripper=(0.04, 0.05, 0.04), cone: str | None = None, wall: float | None = None) -> dict:
    """Run the benchmark and return the results as a dict (see the module docstring); ``wall``
    [m]: ``--wall`` (None: no wall). ``outcomes``: every episode's reason, in grasp order."""
    import jax

    from ..sim import EpisodeConfig, Verifier
    from ..sim.episode import plan_episodes

    scene, name, zr = _scene(object_name, gripper, pads, cone, wall)
    cone = scene.config.cone
    ep = EpisodeConfig()
    T = make_grasps(scene, zr, episodes)
    v = Verifier(scene, ep, backend, batch=batch or episodes, nthread=threads or None)
    t0 = time.perf_counter()
    plan = plan_episodes(T, scene, ep)
    plan_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    plan = plan_episodes(T, scene, ep)
    plan_s = time.perf_counter() - t0
    first = v.run(T, plan)
    compile_s = v.timings["compile_s"]
    first_sim = v.timings["sim_s"]
    sims, totals = [], []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = v.run(T, plan)
        totals.append(time.perf_counter() - t0)
        sims.append(v.timings["sim_s"])
    sim = statistics.median(sims)
    total = statistics.median(totals)
    n_sim = v.timings["episodes"]
    nstep = v.phases.nstep
    reasons: dict = {}
    for o in out:
        reasons[o.reason_name] = reasons.get(o.reason_name, 0) + 1
    m = scene.model
    dev = jax.devices()[0]
    return {
        "backend": backend,
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}" if backend == "mjx" else f"cpu ({v.nthread} threads, C MuJoCo)",
        "object": name,
        "wall_m": wall,
        "cone": cone,
        "episodes": episodes,
        "simulated_episodes": n_sim,
        "batch": v.batch,
        "steps_per_episode": nstep,
        "simulated_seconds_per_episode": nstep * m.opt.timestep,
        "timestep_s": m.opt.timestep,
        "model": {"nq": int(m.nq), "nv": int(m.nv), "ngeom": int(m.ngeom), "nu": int(m.nu)},
        "plan_first_s": plan_first,
        "plan_s": plan_s,
        "compile_s": compile_s,
        "first_call_sim_s": first_sim,
        "steady_sim_s": sim,
        "steady_total_s": total,
        "episodes_per_s": n_sim / sim if sim > 0 else float("nan"),
        "env_steps_per_s": n_sim * nstep / sim if sim > 0 else float("nan"),
        "episodes_per_s_end_to_end": n_sim / (total + plan_s) if total > 0 else float("nan"),
        "success_rate": sum(o.success for o in out) / max(1, len(out)),
        "reasons": reasons,
        "outcomes": [o.reason_name for o in out],
        "agree_first_vs_steady": sum(a.success == b.success for a, b in zip(first, out)) / max(1, len(out)),
    }


def _print(r: dict) -> None:
    print(f"verify benchmark: backend {r['backend']} on {r['device']}")
    print(f"  scene: {r['object']} + UR5 + hand (nq {r['model']['nq']}, nv {r['model']['nv']}, "
          f"ngeom {r['model']['ngeom']}), dt {r['timestep_s'] * 1e3:.1f} ms, {r['cone']} friction cone"
          + ("" if r.get("wall_m") is None else f", a wall {r['wall_m']:g} m behind it"))
    print(f"  sizes: {r['episodes']} episodes ({r['simulated_episodes']} reachable), batch {r['batch']}, "
          f"{r['steps_per_episode']} steps = {r['simulated_seconds_per_episode']:.2f} s simulated each")
    print(f"  plan (IK, jax): first {r['plan_first_s']:.2f} s, then {r['plan_s']:.3f} s")
    if r["backend"] == "mjx":
        print(f"  compile: {r['compile_s']:.1f} s (first call's simulation {r['first_call_sim_s']:.2f} s)")
    print(f"  steady state: {r['steady_sim_s']:.3f} s simulation, {r['steady_total_s']:.3f} s per call with records and verdicts")
    print(f"  throughput: {r['episodes_per_s']:.1f} episodes/s, {r['env_steps_per_s'] / 1e3:.1f} k env-steps/s "
          f"({r['episodes_per_s_end_to_end']:.1f} episodes/s end to end with planning)")
    print(f"  outcomes: success {r['success_rate']:.0%}, reasons {r['reasons']}")


def run(args) -> int:
    """``jaxgrasp bench --verify`` entry point."""
    backend = getattr(args, "verify_backend", "cpu")
    wall = getattr(args, "verify_wall", None)
    if wall is not None and not (math.isfinite(wall) and 0.0 < wall <= 5.0):
        from ..errors import InputError

        raise InputError(f"{getattr(args, 'verify_wall_flag', '--verify-wall')}: the wall's distance behind the object must be in (0, 5] m, got {wall!r}")
    episodes = getattr(args, "verify_episodes", None) or (1024 if backend == "mjx" else 64)
    r = measure(
        backend=backend, episodes=episodes, batch=getattr(args, "verify_batch", None),
        repeats=getattr(args, "verify_repeats", 2), object_name=getattr(args, "verify_object", "capsule"),
        threads=getattr(args, "verify_threads", 0), pads=getattr(args, "verify_pads", 3),
        cone=getattr(args, "verify_cone", None), wall=getattr(args, "verify_wall", None),
    )
    _print(r)
    path = getattr(args, "verify_json", None)
    if path:
        from ..files import save_json_atomic

        print(f"  wrote {save_json_atomic(path, r)}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m jaxgrasp.benchmarks.verify", description=__doc__.split("\n")[0])
    add_arguments(p, prefix="")
    from ..errors import JaxgraspError

    try:
        return run(p.parse_args(argv))
    except JaxgraspError as exc:  # a clear message, no traceback (as the jaxgrasp command)
        print(f"{p.prog}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
