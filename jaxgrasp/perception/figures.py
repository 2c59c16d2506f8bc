"""Figure of the unseen part: seen, boundary and unseen points from two viewpoints (matplotlib)."""

from __future__ import annotations

import numpy as np

__all__ = ["unseen_figure"]


def _sub(a: np.ndarray, cap: int) -> np.ndarray:
    a = np.asarray(a)
    return a if len(a) <= cap else a[np.linspace(0, len(a) - 1, cap).astype(int)]


def unseen_figure(result, path=None, max_points: int = 6000, title: str | None = None):
    """Plot a :class:`~jaxgrasp.perception.pipeline.PerceptionResult`: seen points (grey),
    boundary points (red), unseen points (blue), seen from the camera and from the side (a
    matplotlib ``Figure``, no pyplot state).

    Points are drawn in the world frame when the camera pose is known (z up), else in the camera
    frame. Writes a PNG to ``path`` (atomically) when given; returns the figure.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    T = result.camera_pose
    tf = (lambda p: p @ T[:3, :3].T + T[:3, 3]) if T is not None else (lambda p: p)
    seen, bnd, uns = (tf(_sub(a, max_points)) if len(a) else np.zeros((0, 3))
                      for a in (result.points, result.boundary, result.unseen))
    cam = tf(np.zeros((1, 3)))[0]
    fig = Figure(figsize=(11, 5))
    FigureCanvasAgg(fig)
    allp = np.concatenate([seen, uns, bnd])
    lo, hi = allp.min(0), allp.max(0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 + 1e-3
    # viewpoint 1: along the camera's line of sight; viewpoint 2: from the side (90 deg away)
    view_dir = centre - cam
    az = np.degrees(np.arctan2(view_dir[1], view_dir[0])) + 180.0
    el = np.degrees(np.arcsin(-view_dir[2] / np.linalg.norm(view_dir))) if T is not None else 0.0
    for i, (a, e, name) in enumerate([(az, el, "from the camera"), (az + 90.0, 10.0, "from the side")]):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        ax.scatter(*seen.T, s=0.5, c="0.55", label=f"seen ({len(result.points)})")
        ax.scatter(*uns.T, s=0.5, c="tab:blue", alpha=0.25, label=f"unseen ({len(result.unseen)})")
        ax.scatter(*bnd.T, s=2.0, c="tab:red", label=f"boundary ({len(result.boundary)})")
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=e, azim=a)
        ax.set_xlabel("x [m]"); ax.set_ylabel("y [m]"); ax.set_zlabel("z [m]")
        ax.set_title(name)
        if i == 0:
            ax.legend(loc="upper left", markerscale=6, fontsize=8)
    fig.suptitle(title or f"{result.source}: seen, boundary and unseen points "
                 f"({'world' if T is not None else 'camera'} frame)")
    fig.tight_layout()
    if path is not None:
        from ..files import atomic_write

        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    return fig
