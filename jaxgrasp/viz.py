"""Figures: the cloud with candidates coloured by reason, the chosen grasp as its two-layer cylinder,
sweep heat maps, rejection-reason bars (matplotlib), and an interactive 3D view (plotly).

Figures are built on ``matplotlib.figure.Figure`` objects directly (never ``pyplot``): no global
state, no GUI backend; in a notebook a returned Figure displays inline. :func:`save_png` writes
through the Agg canvas to a temporary name and renames it (atomic). Coordinates are the cloud's
camera frame [m]; angles on axes are degrees.

The gripper is drawn as the region the kernel tests (ALGORITHM.md section 5): in the grasp's local
YOZ plane, the annulus ``r1 < rho <= r2`` about the centre minus the shadow
``{|y| < r1, z < 0}``, a "C" open along the approach, extruded over ``|x| <= w/2``.

Reasons, their names, order and colours come from the rule table (:mod:`jaxgrasp.rules`), so a
registered rule shows up in every figure.
"""

from __future__ import annotations

import math
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from . import rules
from .rules import Reason
from .types import Candidates, Grasp, ObjectCloud

__all__ = [
    "REASON_COLOURS", "point_reasons", "gripper_outline", "gripper_wall_quads", "cloud_figure",
    "draw_cloud", "draw_grasp", "reason_bar_figure", "sweep_heatmap", "sweep_heatmaps",
    "plotly_figure", "save_png",
]

class _Colours(Mapping):
    """``{reason code: colour}`` of the rule table, read when looked up (registered rules too)."""

    def __getitem__(self, code) -> str:
        return rules.colours()[int(code)]

    def __iter__(self) -> Iterator[int]:
        return iter(sorted(rules.colours()))

    def __len__(self) -> int:
        return len(rules.colours())


#: Colour of each reason code (matplotlib colour strings; also used by plotly), from the table.
REASON_COLOURS: Mapping[int, str] = _Colours()


def _real_reasons() -> list:
    """The table's rows except padding, by code (legend and bar order)."""
    return [r for r in rules.by_code() if r.code != Reason.PADDING]


def _np(x) -> np.ndarray:
    return np.asarray(x)


def point_reasons(cands: Candidates, g: int = 0) -> np.ndarray:
    """``(M,)`` int32 one reason code per grasp point of gripper ``g``: OK if any of its K axes
    is OK, else the furthest test any axis reached (the latest in the table's precedence: e.g.
    TOO_FEW_SLICES means some axis passed every collision rule). Padding rows stay PADDING."""
    r = _np(cands.reason)[g]  # (M, K)
    order = [row.code for row in rules.table() if row.code != Reason.PADDING]  # precedence, OK last
    rank = np.full(max(rules.colours()) + 1, -1)
    rank[order] = np.arange(len(order))
    furthest = rank[r].max(axis=1)
    codes = np.asarray(order + [int(Reason.PADDING)])
    return codes[np.where(furthest < 0, len(order), furthest)].astype(np.int32)


def _stride(n: int, cap: int | None) -> np.ndarray:
    if cap is None or n <= cap:
        return np.arange(n)
    return np.floor(np.arange(cap) * (n / cap)).astype(np.int64)


# --------------------------------------------------------------------------- gripper geometry


def gripper_outline(r1: float, r2: float, n_arc: int = 24) -> np.ndarray:
    """``(P, 2)`` closed outline ``(y, z)`` [m] of the gripper's cross-section about its centre:
    the annulus ``r1 < rho <= r2`` minus the shadow ``|y| < r1, z < 0`` (counter-clockwise)."""
    a = math.acos(min(r1 / r2, 1.0))
    outer = np.linspace(-a, math.pi + a, 2 * n_arc)
    inner = np.linspace(math.pi, 0.0, n_arc)
    h = math.sqrt(max(r2 * r2 - r1 * r1, 0.0))
    pts = [np.stack([r2 * np.cos(outer), r2 * np.sin(outer)], 1)]
    pts.append(np.array([[-r1, -h], [-r1, 0.0]]))
    pts.append(np.stack([r1 * np.cos(inner), r1 * np.sin(inner)], 1))
    pts.append(np.array([[r1, 0.0], [r1, -h]]))
    return np.concatenate(pts, 0)


def _gripper_frame(pose: np.ndarray, r1, r2, w, n_arc=24):
    """Outline at both ends in the camera frame: ``(2, P, 3)`` [m]."""
    pose = _np(pose)
    c, x, y, z = pose[:3, 3], pose[:3, 0], pose[:3, 1], pose[:3, 2]
    yz = gripper_outline(r1, r2, n_arc)
    ring = c + yz[:, :1] * y + yz[:, 1:] * z
    return np.stack([ring - 0.5 * w * x, ring + 0.5 * w * x])


def gripper_wall_quads(pose, r1: float, r2: float, w: float, n_arc: int = 24) -> np.ndarray:
    """``(Q, 4, 3)`` quads [m] of the gripper's side walls (camera frame) for a grasp ``pose``
    ``(4, 4)``: the outline of :func:`gripper_outline` extruded along the axis over ``w``."""
    ends = _gripper_frame(pose, r1, r2, w, n_arc)
    a, b = ends[0], ends[1]
    a2, b2 = np.roll(a, -1, 0), np.roll(b, -1, 0)
    return np.stack([a, a2, b2, b], 1)


def _grasp_parts(grasp: Grasp):
    r1, r2, w = (float(v) for v in grasp.gripper)
    return _np(grasp.pose), r1, r2, w


# --------------------------------------------------------------------------- matplotlib 3D


def _new_figure(figsize=(6.4, 4.8)):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def _equal_3d(ax, pts: np.ndarray):
    lo, hi = pts.min(0), pts.max(0)
    mid, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-3)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))


def draw_cloud(ax, cloud: ObjectCloud, cands: Candidates | None = None, g: int = 0,
               max_points: int | None = 4000, show_unseen: bool = True, legend: bool = True):
    """Scatter the cloud on a 3D ``ax``: object points grey, unseen points light blue, grasp points
    coloured by :func:`point_reasons` (legend with counts). Returns the plotted points ``(n, 3)``."""
    pts = cloud.valid_points()
    sel = _stride(len(pts), max_points)
    ax.scatter(*pts[sel].T, s=1.0, c="0.55", alpha=0.35, depthshade=False, label="cloud")
    shown = [pts[sel]]
    if show_unseen and cloud.num_unseen:
        u = cloud.valid_unseen()
        su = _stride(len(u), max_points)
        ax.scatter(*u[su].T, s=0.6, c="#9ecae1", alpha=0.25, depthshade=False, label="unseen")
        shown.append(u[su])
    if cands is not None:
        reasons = point_reasons(cands, g)
        gp = _np(cloud.points)[_np(cands.point_index)]
        for r in _real_reasons():
            idx = np.flatnonzero(reasons == r.code)
            if idx.size == 0:
                continue
            idx = idx[_stride(idx.size, max_points)]
            ax.scatter(*gp[idx].T, s=6.0, c=r.colour, depthshade=False,
                       label=f"{r.name} ({int(np.sum(reasons == r.code))})")
    if legend:
        ax.legend(loc="upper left", fontsize=7, markerscale=2, frameon=False)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    return np.concatenate(shown, 0)


def draw_grasp(ax, grasp: Grasp, colour: str = "#1f77b4", alpha: float = 0.35,
               approach_length: float | None = None):
    """Draw ``grasp`` on a 3D ``ax`` as its two-layer cylinder (annulus minus shadow, extruded
    over w), the inner circle of radius r1 dashed, the axis, and an arrow along the approach
    (``-z``). Returns the drawn vertices ``(n, 3)`` [m]."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    pose, r1, r2, w = _grasp_parts(grasp)
    quads = gripper_wall_quads(pose, r1, r2, w)
    ends = _gripper_frame(pose, r1, r2, w)
    ax.add_collection3d(Poly3DCollection(quads, facecolor=colour, edgecolor="none", alpha=alpha))
    ax.add_collection3d(Poly3DCollection(list(ends), facecolor=colour, edgecolor=colour,
                                         linewidth=0.6, alpha=min(1.0, alpha + 0.2)))
    c, x, y, z = pose[:3, 3], pose[:3, 0], pose[:3, 1], pose[:3, 2]
    t = np.linspace(0, 2 * np.pi, 60)
    circ = c + r1 * (np.cos(t)[:, None] * y + np.sin(t)[:, None] * z)
    ax.plot(*circ.T, ls="--", lw=0.8, c=colour)
    ax.plot(*np.stack([c - 0.6 * w * x, c + 0.6 * w * x]).T, c="k", lw=1.0)
    L = approach_length if approach_length is not None else 1.5 * r2
    start = c + (r2 + L) * z
    ax.quiver(*start, *(-L * z), color="k", lw=1.0, arrow_length_ratio=0.25)
    return np.concatenate([ends.reshape(-1, 3), start[None]], 0)


def cloud_figure(cloud: ObjectCloud, cands: Candidates | None = None, grasp: Grasp | None = None,
                 g: int | None = None, max_points: int | None = 4000, view=(25.0, -60.0),
                 title: str | None = None, figsize=(6.4, 5.4)):
    """A Figure of the cloud, its grasp points coloured by reason for gripper ``g`` (default: the
    chosen grasp's gripper, else 0) and the chosen ``grasp`` drawn as its cylinder.

    ``view`` is (elevation, azimuth) [deg] of the 3D view."""
    fig = _new_figure(figsize)
    ax = fig.add_subplot(projection="3d")
    if g is None:
        g = int(grasp.index[0]) if grasp is not None else 0
    pts = [draw_cloud(ax, cloud, cands, g, max_points)]
    if grasp is not None:
        pts.append(draw_grasp(ax, grasp))
    _equal_3d(ax, np.concatenate(pts, 0))
    ax.view_init(elev=view[0], azim=view[1])
    if title is None and grasp is not None:
        r1, r2, w = grasp.gripper
        title = (f"best grasp: sigma_s = {math.degrees(grasp.sigma):.2f} deg "
                 f"(r1 {r1 * 1e3:.0f}, r2 {r2 * 1e3:.0f}, w {w * 1e3:.0f} mm)")
    if title:
        ax.set_title(title, fontsize=9)
    return fig


# --------------------------------------------------------------------------- 2D charts


def _counts_from(source, g: int | None) -> dict[str, int]:
    if isinstance(source, Candidates):
        return (source[g] if g is not None else source).counts()
    if isinstance(source, Mapping):
        out = {}
        for r in _real_reasons():
            name = r.name
            for key in (name, f"n_{name}"):
                if key in source:
                    v = np.asarray(source[key])
                    out[name] = int(v.sum()) if v.ndim else int(v)
        if not out:
            raise ValueError(f"reason counts: expected keys like {_real_reasons()[0].name!r} or 'n_ok'")
        return out
    raise TypeError(f"reason counts: expected Candidates or a mapping, got {type(source).__name__}")


def reason_bar_figure(source, g: int | None = None, title: str | None = None, ax=None, log: bool = False):
    """Bar chart of candidates per reason.

    Args:
      source: :class:`Candidates` (all grippers, or gripper ``g``), a counts dict
        (``Candidates.counts()``), or a sweep table / row (``n_<reason>`` columns; summed).
      ax: draw into this Axes instead of a new Figure.
    Returns the Figure."""
    counts = _counts_from(source, g)
    if ax is None:
        fig = _new_figure((6.0, 3.0))
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    rows = [r for r in _real_reasons() if r.name in counts]
    names = [r.name for r in rows]
    vals = [counts[n] for n in names]
    colours = [r.colour for r in rows]
    bars = ax.barh(names, vals, color=colours, log=log)
    total = max(sum(vals), 1)
    for b, v in zip(bars, vals):
        ax.text(b.get_width(), b.get_y() + b.get_height() / 2, f" {v} ({100 * v / total:.1f} %)",
                va="center", fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("candidates")
    ax.margins(x=0.25)
    ax.set_title(title or f"candidates by reason ({total} in all)", fontsize=9)
    return fig


_LABELS = {
    "r1": "r1 [mm]", "r2": "r2 [mm]", "w": "w [mm]", "r2_minus_r1": "r2 - r1 [mm]",
    "angle_step_deg": "angle increment [deg]", "n_ok": "feasible candidates",
    "best_sigma_deg": "best sigma_s [deg]", "best_sigma": "best sigma_s [rad]",
    "success": "verified success", "feasible_fraction": "feasible fraction",
}
_MM = {"r1", "r2", "w", "r2_minus_r1"}


def _column(table, name):
    if name == "r2_minus_r1" and name not in table:
        return np.asarray(table["r2"], float) - np.asarray(table["r1"], float)
    if name not in table:
        raise KeyError(f"sweep table has no column {name!r}; columns: {', '.join(table)}")
    return np.asarray(table[name])


def sweep_heatmap(table: Mapping[str, Any], value: str = "n_ok", x: str = "w", y: str = "r1",
                  where: Mapping[str, Any] | None = None, agg: str = "max", ax=None,
                  cmap: str | None = None, annotate: bool = True, title: str | None = None):
    """Heat map of ``value`` over the unique values of columns ``x`` and ``y`` of a sweep table.

    Args:
      table: dict of equal-length columns (:attr:`jaxgrasp.sweep.SweepResult.table`).
      value: column to show: ``n_ok`` (feasible count), ``best_sigma_deg``, ``success``, ...
      x, y: columns on the axes (e.g. ``w`` x ``r1``, or ``r1`` x ``angle_step_deg``); lengths
        shown in mm.
      where: keep only rows whose columns equal these values (e.g. ``{"angle_step_deg": 10}``).
      agg: how rows sharing a cell combine: ``max``, ``min``, ``mean`` (NaNs ignored; an empty
        cell is blank). For best sigma prefer ``min``.
    Returns the Figure.
    """
    keep = np.ones(len(_column(table, x)), bool)
    for k, v in (where or {}).items():
        keep &= np.isclose(_column(table, k).astype(float), float(v))
    xs, ys = _column(table, x)[keep].astype(float), _column(table, y)[keep].astype(float)
    vals = _column(table, value)[keep].astype(float)
    ux, uy = np.unique(xs), np.unique(ys)
    grid = np.full((uy.size, ux.size), np.nan)
    fn = {"max": np.nanmax, "min": np.nanmin, "mean": np.nanmean}[agg]
    for i, yv in enumerate(uy):
        for j, xv in enumerate(ux):
            cell = vals[(ys == yv) & (xs == xv)]
            cell = cell[np.isfinite(cell)]
            if cell.size:
                grid[i, j] = fn(cell)
    if ax is None:
        fig = _new_figure((1.2 + 0.9 * max(ux.size, 3), 1.0 + 0.6 * max(uy.size, 3)))
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    cmap = cmap or ("viridis_r" if "sigma" in value else "viridis")
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap,
                   vmin=0.0 if value == "success" else None, vmax=1.0 if value == "success" else None)
    fmt = (lambda v: f"{v * 1e3:g}") if x in _MM else (lambda v: f"{v:g}")
    fmty = (lambda v: f"{v * 1e3:g}") if y in _MM else (lambda v: f"{v:g}")
    ax.set_xticks(range(ux.size), [fmt(v) for v in ux])
    ax.set_yticks(range(uy.size), [fmty(v) for v in uy])
    ax.set_xlabel(_LABELS.get(x, x))
    ax.set_ylabel(_LABELS.get(y, y))
    fig.colorbar(im, ax=ax, label=_LABELS.get(value, value))
    if annotate and grid.size <= 400:
        finite = grid[np.isfinite(grid)]
        mid = (finite.min() + finite.max()) / 2 if finite.size else 0.0
        for i in range(uy.size):
            for j in range(ux.size):
                v = grid[i, j]
                if np.isfinite(v):
                    txt = f"{v:.0f}" if value.startswith("n_") else f"{v:.2f}"
                    dark = (v < mid) != ("sigma" in value)
                    ax.text(j, i, txt, ha="center", va="center", fontsize=7,
                            color="w" if dark else "k")
    if title is None:
        extra = ", ".join(f"{k}={v:g}" for k, v in (where or {}).items())
        title = f"{_LABELS.get(value, value)} ({agg})" + (f" at {extra}" if extra else "")
    ax.set_title(title, fontsize=9)
    return fig


def sweep_heatmaps(table: Mapping[str, Any], values: Sequence[str] = ("n_ok", "best_sigma_deg", "success"),
                   x: str = "w", y: str = "r1", where: Mapping[str, Any] | None = None):
    """One Figure with a heat map per value (columns missing or all-NaN, like ``success`` before
    verification, are left out). Best sigma aggregates by ``min``, the others by ``max``."""
    present = [v for v in values if v in table and np.isfinite(np.asarray(table[v], float)).any()]
    if not present:
        raise ValueError(f"sweep_heatmaps: none of {list(values)} has finite values in the table")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * len(present), 3.4), layout="constrained")
    axes = fig.subplots(1, len(present), squeeze=False)[0]
    for ax, v in zip(axes, present):
        sweep_heatmap(table, v, x, y, where=where, agg="min" if "sigma" in v else "max", ax=ax)
    return fig


# --------------------------------------------------------------------------- plotly


def plotly_figure(cloud: ObjectCloud, cands: Candidates | None = None, grasp: Grasp | None = None,
                  g: int | None = None, max_points: int | None = 8000, title: str | None = None):
    """Interactive 3D view (plotly ``go.Figure``): cloud, unseen points, grasp points coloured by
    reason (one legend entry each) and the grasp as a mesh of its cylinder's walls."""
    import plotly.graph_objects as go

    if g is None:
        g = int(grasp.index[0]) if grasp is not None else 0
    data = []
    pts = cloud.valid_points()
    p = pts[_stride(len(pts), max_points)]
    data.append(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers", name="cloud",
                             marker=dict(size=1.5, color="#8c8c8c", opacity=0.5)))
    if cloud.num_unseen:
        u = cloud.valid_unseen()
        u = u[_stride(len(u), max_points)]
        data.append(go.Scatter3d(x=u[:, 0], y=u[:, 1], z=u[:, 2], mode="markers", name="unseen",
                                 marker=dict(size=1.0, color="#9ecae1", opacity=0.3), visible="legendonly"))
    if cands is not None:
        reasons = point_reasons(cands, g)
        gp = _np(cloud.points)[_np(cands.point_index)]
        for r in _real_reasons():
            idx = np.flatnonzero(reasons == r.code)
            if idx.size:
                q = gp[idx[_stride(idx.size, max_points)]]
                data.append(go.Scatter3d(x=q[:, 0], y=q[:, 1], z=q[:, 2], mode="markers",
                                         name=f"{r.name} ({idx.size})",
                                         marker=dict(size=2.5, color=r.colour)))
    if grasp is not None:
        pose, r1, r2, w = _grasp_parts(grasp)
        quads = gripper_wall_quads(pose, r1, r2, w)
        verts = quads.reshape(-1, 3)
        base = np.arange(len(quads)) * 4
        i = np.concatenate([base, base])
        j = np.concatenate([base + 1, base + 2])
        k = np.concatenate([base + 2, base + 3])
        data.append(go.Mesh3d(x=verts[:, 0], y=verts[:, 1], z=verts[:, 2], i=i, j=j, k=k,
                              color="#1f77b4", opacity=0.45, name="gripper", showlegend=True))
        c, z = pose[:3, 3], pose[:3, 2]
        a = np.stack([c + 2.5 * r2 * z, c + r2 * z])
        data.append(go.Scatter3d(x=a[:, 0], y=a[:, 1], z=a[:, 2], mode="lines", name="approach",
                                 line=dict(color="black", width=5)))
        if title is None:
            title = f"best grasp: sigma_s = {math.degrees(grasp.sigma):.2f} deg"
    fig = go.Figure(data=data)
    fig.update_layout(scene=dict(aspectmode="data", xaxis_title="x [m]", yaxis_title="y [m]",
                                 zaxis_title="z [m]"),
                      margin=dict(l=0, r=0, t=30, b=0), title=title, legend=dict(itemsizing="constant"))
    return fig


# --------------------------------------------------------------------------- files


def save_png(fig, path, dpi: int = 120):
    """Write a matplotlib Figure to ``path`` as PNG through the Agg canvas, atomically (temporary
    name in the same folder, then rename). Returns the path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from .files import atomic_write

    FigureCanvasAgg(fig)

    def write(tmp):
        fig.savefig(tmp, format="png", dpi=dpi)

    return atomic_write(path, write, suffix=".png")
