"""Figures: the cloud with candidates coloured by reason, the chosen grasp as its two-layer cylinder,
sweep heat maps, rejection-reason bars (matplotlib), and an interactive 3D view (plotly).

Figures are built on ``matplotlib.figure.Figure`` objects directly (never ``pyplot``): no global
state, no GUI backend; in a notebook a returned Figure displays inline. :func:`save_png` writes
through the Agg canvas to a temporary name and renames it (atomic); :func:`save_html` writes a
plotly figure as one self-contained HTML file (plotly.js embedded: it opens offline), atomically.
Lengths are metres; angles on axes are degrees.

Frames. The 3D figures (:func:`cloud_figure`, :func:`plotly_figure`) take an optional
``world_pose``, the ``(4, 4)`` world-from-camera transform of the cloud
(:attr:`jaxgrasp.sources.LoadedCloud.world_pose`, :attr:`PerceptionResult.world_pose`, a
library scene's ``camera_pose``). With it everything is drawn in the world frame: z up, the table
a translucent horizontal patch under the object (at the height of the cloud's support plane, else
at ``table_z``, default 0: the world convention), axes labelled ``(world)``. Without it the cloud's
camera frame (OpenCV: x right, y down, z depth) is drawn upright, the image's up (``-y``) vertical
and the view from behind the camera; matplotlib plots the rotated coordinates ``(x, z, -y)``
(axes labelled so), plotly keeps the camera coordinates and turns its view instead.

The gripper is drawn twice over. The region the kernel tests (ALGORITHM.md section 5): in the
grasp's local YOZ plane, the annulus ``r1 < rho <= r2`` about the centre minus the shadow
``{|y| < r1, z < 0}``, a "C" open along the approach, extruded over ``|x| <= w/2`` (translucent).
And the hand as the physics builds it (:meth:`jaxgrasp.sim.gripper.HandGeometry.shapes`, the one
definition the MJCF and the tests against the kernel's hand volume share): the open fingers'
phalanges inside the annulus, the palm behind them at ``r1 <= z <= r1 + t``, the flange adapter and
the UR5's wrist-3 link further back along the approach (:func:`hand_meshes`).

Reasons, their names, order and colours come from the rule table (:mod:`jaxgrasp.rules`), so a
registered rule shows up in every figure.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from pathlib import Path
from typing import Any, Iterator, Mapping, NamedTuple, Sequence

import numpy as np

from . import rules
from .rules import Reason
from .errors import InputError
from .types import Candidates, Grasp, ObjectCloud

__all__ = [
    "REASON_COLOURS", "point_reasons", "gripper_outline", "gripper_wall_quads", "hand_meshes",
    "HandMesh", "table_patch", "cloud_figure", "draw_cloud", "draw_grasp", "draw_table", "reason_bar_figure",
    "sweep_heatmap", "sweep_heatmaps", "plotly_figure", "save_png", "save_html",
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


def _grasp_parts(grasp: Grasp, transform=None):
    """``(pose, r1, r2, w)``: the grasp's pose, in the frame of ``transform`` ``(4, 4)`` when given."""
    r1, r2, w = (float(v) for v in grasp.gripper)
    pose = _np(grasp.pose).astype(float)
    if transform is not None:
        pose = np.asarray(transform, float) @ pose
    return pose, r1, r2, w


# --------------------------------------------------------------------------- frames and the table


class _Frame(NamedTuple):
    """Where a 3D figure draws: ``T`` ``(4, 4)`` display-from-camera, the axis labels, the name."""

    T: np.ndarray
    labels: tuple[str, str, str]
    name: str


_WORLD_LABELS = ("x [m] (world)", "y [m] (world)", "z [m] (world)")
#: the camera frame drawn upright (matplotlib): the display axes are the camera's (x, z, -y), a
#: rotation about x by +90 deg, so the image's up (-y) is vertical and depth runs away from the viewer
_CAMERA_UPRIGHT = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0],
                            [0.0, 0.0, 0.0, 1.0]])
_CAMERA_UPRIGHT_LABELS = ("x [m] (camera)", "z [m] (camera, depth)", "-y [m] (camera, up)")
_CAMERA_LABELS = ("x [m] (camera)", "y [m] (camera, down)", "z [m] (camera, depth)")


def _world_pose(world_pose) -> np.ndarray | None:
    """``world_pose`` checked: None, or a finite ``(4, 4)`` rigid transform (float)."""
    if world_pose is None:
        return None
    T = np.asarray(world_pose, float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"world_pose: expected a finite (4, 4) world-from-camera transform, got shape {T.shape}")
    R = T[:3, :3]
    if (not np.allclose(R.T @ R, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0
            or not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0])):
        raise InputError("world_pose: not a rigid transform (its rotation part is not a rotation, or "
                         "its last row is not 0 0 0 1)")
    return T


def _frame(world_pose, upright: bool = True) -> _Frame:
    """The world frame of ``world_pose``; without it the camera frame, rotated upright when
    ``upright`` (matplotlib, whose vertical axis is always the third) or as it is (plotly turns
    its view instead)."""
    T = _world_pose(world_pose)
    if T is not None:
        return _Frame(T, _WORLD_LABELS, "world")
    if upright:
        return _Frame(_CAMERA_UPRIGHT, _CAMERA_UPRIGHT_LABELS, "camera")
    return _Frame(np.eye(4), _CAMERA_LABELS, "camera")


def _apply(T: np.ndarray, pts) -> np.ndarray:
    """Points ``(..., 3)`` mapped by the rigid transform ``T`` ``(4, 4)``."""
    pts = np.asarray(pts, float)
    return pts @ T[:3, :3].T + T[:3, 3]


def _table_height(cloud: ObjectCloud, T: np.ndarray) -> float:
    """World height of the cloud's support plane under its centroid; 0 without a plane."""
    if not cloud.has_plane:
        return 0.0
    plane = np.asarray(cloud.plane, float)
    m, d = plane[:3], plane[3]
    c = cloud.valid_points().astype(float).mean(0)
    foot = c - (m @ c + d) * m
    return float(_apply(T, foot)[2])


def table_patch(cloud: ObjectCloud, world_pose, table_z: float | None = None,
                margin: float | None = None) -> np.ndarray:
    """``(4, 3)`` corners [m] of a horizontal patch of the table under the object, world frame
    (counter-clockwise seen from above): the x-y box of the object's points in the world, grown
    by ``margin`` (default: half its larger side + 3 cm), at height ``table_z``; None: the height
    of the cloud's support plane under the object's centroid, else 0 (the world convention: table
    top at z = 0).

    Args:
      world_pose: ``(4, 4)`` world-from-camera transform (z up)."""
    T = _world_pose(world_pose)
    if T is None:
        raise InputError("table_patch: needs the world_pose (the table is horizontal only in the world frame)")
    pw = _apply(T, cloud.valid_points())
    z = _table_height(cloud, T) if table_z is None else float(table_z)
    lo, hi = pw[:, :2].min(0), pw[:, :2].max(0)
    pad = 0.5 * float((hi - lo).max()) + 0.03 if margin is None else float(margin)
    (x0, y0), (x1, y1) = lo - pad, hi + pad
    return np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])


def _default_view(cloud: ObjectCloud, frame: _Frame) -> tuple[float, float]:
    """(elevation, azimuth) [deg] of the display frame: in the world from the camera's side,
    turned 30 deg, 25 deg above the table; in the upright camera frame from behind the camera,
    turned 30 deg."""
    if frame.name != "world":
        return 25.0, -60.0
    obj = _apply(frame.T, cloud.valid_points()).mean(0)
    d = frame.T[:3, 3] - obj
    return 25.0, math.degrees(math.atan2(d[1], d[0])) + 30.0


# --------------------------------------------------------------------------- the simulated hand


class HandMesh(NamedTuple):
    """One solid of the simulated hand as a triangle mesh.

    Attributes:
      name: the :class:`~jaxgrasp.sim.gripper.HandShape`'s: ``palm``, ``mount`` (flange
        adapter), ``wrist`` (the UR5's wrist-3 link), ``L1``, ``L2``, ``R1``, ``R2`` (phalanges).
      vertices: ``(V, 3)`` [m] in the figure's frame.
      faces: ``(F, 3)`` vertex indices of the triangles.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray


#: hand colours by solid (the phalanges take ``_FINGER_COLOUR``) and their opacity.
_HAND_COLOURS = {"palm": "#303030", "mount": "#505050", "wrist": "#7f9cc4"}
_FINGER_COLOUR = "#5a5a5a"
_HAND_ALPHA = {"wrist": 0.3}


def _hand_colour(name: str) -> str:
    return _HAND_COLOURS.get(name, _FINGER_COLOUR)


def _box_mesh(half) -> tuple[np.ndarray, np.ndarray]:
    """Box of half-sizes ``half`` about the origin: 8 corners, 12 triangles."""
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
    faces = []
    for k in range(3):
        i, j = (a for a in range(3) if a != k)
        for side in (0, 1):
            quad = []
            for bi, bj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                bits = [0, 0, 0]
                bits[k], bits[i], bits[j] = side, bi, bj
                quad.append(4 * bits[0] + 2 * bits[1] + bits[2])
            faces += [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]]
    return signs * np.asarray(half, float), np.array(faces)


def _capsule_mesh(radius: float, half: float, n_around: int = 16, n_cap: int = 4):
    """Capsule about the z axis (segment ``|z| <= half``, ``radius``): rings of two hemispheres and
    the cylinder between them; triangles of zero area (at the poles) left out."""
    phi = np.concatenate([np.linspace(-np.pi / 2, 0.0, n_cap + 1), np.linspace(0.0, np.pi / 2, n_cap + 1)])
    z = np.concatenate([np.full(n_cap + 1, -half), np.full(n_cap + 1, half)]) + radius * np.sin(phi)
    r = radius * np.cos(phi)
    t = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    v = np.stack([r[:, None] * np.cos(t), r[:, None] * np.sin(t), np.repeat(z[:, None], n_around, 1)], -1)
    v = v.reshape(-1, 3)
    ring = np.arange(len(z) - 1)[:, None] * n_around
    j, j2 = np.arange(n_around)[None], (np.arange(n_around)[None] + 1) % n_around
    a, b, c, d = ring + j, ring + j2, ring + n_around + j2, ring + n_around + j
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    area = np.linalg.norm(np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]]), axis=1)
    return v, faces[area > 1e-12 * max(radius, 1e-9) ** 2]


def _hand_geometry(gripper, hand):
    """The :class:`~jaxgrasp.sim.gripper.HandGeometry` of ``gripper`` ``(r1, r2, w)`` with the
    hand options of ``hand`` (a HandConfig or SimConfig; None: the defaults), cached."""
    from .sim.gripper import HandConfig

    opts = HandConfig() if hand is None else hand
    opts = HandConfig(**{f.name: getattr(opts, f.name) for f in dataclasses.fields(HandConfig)})
    return _cached_hand(tuple(float(v) for v in gripper), opts)


@functools.lru_cache(maxsize=32)
def _cached_hand(sizes, options):
    from .sim.gripper import HandGeometry

    return HandGeometry.from_gripper(sizes, options)


def hand_meshes(grasp: Grasp, transform=None, hand=None, pose: str = "open",
                wrist: bool = True) -> list[HandMesh]:
    """The hand that the physics simulates for ``grasp``, placed where the grasp's pose puts it,
    as triangle meshes: :meth:`HandGeometry.shapes <jaxgrasp.sim.gripper.HandGeometry.shapes>`
    (the definition the MJCF is generated from), boxes as boxes and capsules as capsules, in the
    grasp's camera frame or, with ``transform`` ``(4, 4)`` (e.g. the world-from-camera pose), in
    that frame.

    Args:
      hand: the hand's options, a :class:`~jaxgrasp.sim.gripper.HandConfig` (a configuration's
        ``sim`` section is one); None: the defaults.
      pose: ``"open"`` (as the grasp approaches: the fingers in the two-layer cylinder's annulus)
        or ``"closed"`` (closed on nothing).
      wrist: include the UR5's wrist-3 link behind the flange.
    Raises:
      InputError: a gripper the simulated hand cannot be built for (its fingers cannot close).
    """
    geo = _hand_geometry(grasp.gripper, hand)
    P, *_ = _grasp_parts(grasp, transform)
    out = []
    for s in geo.shapes(pose, wrist):
        v, f = _box_mesh(s.size) if s.kind == "box" else _capsule_mesh(float(s.size[0]), float(s.size[1]))
        local = v @ np.asarray(s.rotation, float).T + np.asarray(s.centre, float)
        out.append(HandMesh(s.name, _apply(P, local), f))
    return out


def _hand_or_nothing(grasp: Grasp, transform, hand) -> list[HandMesh]:
    try:
        return hand_meshes(grasp, transform, hand)
    except InputError as exc:
        warnings.warn(f"figure: the hand is not drawn, only the two-layer cylinder ({exc})", stacklevel=3)
        return []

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
               max_points: int | None = 4000, show_unseen: bool = True, legend: bool = True,
               transform=None):
    """Scatter the cloud on a 3D ``ax``: object points grey, unseen points light blue, grasp points
    coloured by :func:`point_reasons` (legend with counts). ``transform`` ``(4, 4)``: draw the
    points mapped by it (e.g. the world-from-camera pose); None: the camera frame as it is.
    Returns the plotted points ``(n, 3)`` (in the drawn frame)."""
    T = np.eye(4) if transform is None else np.asarray(transform, float)
    pts = _apply(T, cloud.valid_points())
    sel = _stride(len(pts), max_points)
    ax.scatter(*pts[sel].T, s=1.0, c="0.55", alpha=0.35, depthshade=False, label="cloud")
    shown = [pts[sel]]
    if show_unseen and cloud.num_unseen:
        u = _apply(T, cloud.valid_unseen())
        su = _stride(len(u), max_points)
        ax.scatter(*u[su].T, s=0.6, c="#9ecae1", alpha=0.25, depthshade=False, label="unseen")
        shown.append(u[su])
    if cands is not None:
        reasons = point_reasons(cands, g)
        gp = _apply(T, _np(cloud.points)[_np(cands.point_index)])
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


def draw_table(ax, corners, colour: str = "0.7", alpha: float = 0.3):
    """Draw the table patch ``corners`` ``(4, 3)`` (:func:`table_patch`) on a 3D ``ax`` as a
    translucent quadrilateral labelled ``table``. Returns the corners."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    corners = np.asarray(corners, float)
    ax.add_collection3d(Poly3DCollection([corners], facecolor=colour, edgecolor="0.5", linewidth=0.5,
                                         alpha=alpha, label="table"))
    return corners


def draw_grasp(ax, grasp: Grasp, colour: str = "#1f77b4", alpha: float = 0.12,
               approach_length: float | None = None, transform=None, hand=None, show_hand: bool = True):
    """Draw ``grasp`` on a 3D ``ax``: the simulated hand (:func:`hand_meshes`: open fingers, palm,
    flange adapter, UR5 wrist; with ``show_hand``), its two-layer cylinder (annulus minus shadow,
    extruded over w: translucent walls, outlined ends), the inner circle of radius r1 dashed, the axis, and an arrow
    along the approach (``-z``).

    Args:
      transform: ``(4, 4)``: draw in the frame it maps the camera frame to (e.g. world-from-camera).
      hand: the hand's options (:func:`hand_meshes`).
    Returns the drawn vertices ``(n, 3)`` [m] (in the drawn frame)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    pose, r1, r2, w = _grasp_parts(grasp, transform)
    quads = gripper_wall_quads(pose, r1, r2, w)
    ends = _gripper_frame(pose, r1, r2, w)
    ax.add_collection3d(Poly3DCollection(quads, facecolor=colour, edgecolor="none", alpha=alpha,
                                         label="two-layer cylinder"))
    ax.add_collection3d(Poly3DCollection(list(ends), facecolor="none", edgecolor=colour, linewidth=0.8,
                                         alpha=min(1.0, alpha + 0.5)))
    drawn = [ends.reshape(-1, 3)]
    if show_hand:
        for k, m in enumerate(_hand_or_nothing(grasp, transform, hand)):
            ax.add_collection3d(Poly3DCollection(m.vertices[m.faces], facecolors=_hand_colour(m.name),
                                                 edgecolor="none", alpha=_HAND_ALPHA.get(m.name, 0.9),
                                                 shade=True, label="hand (simulated)" if k == 0 else ""))
            drawn.append(m.vertices)
    c, x, y, z = pose[:3, 3], pose[:3, 0], pose[:3, 1], pose[:3, 2]
    t = np.linspace(0, 2 * np.pi, 60)
    circ = c + r1 * (np.cos(t)[:, None] * y + np.sin(t)[:, None] * z)
    ax.plot(*circ.T, ls="--", lw=0.8, c=colour)
    ax.plot(*np.stack([c - 0.6 * w * x, c + 0.6 * w * x]).T, c="k", lw=1.0)
    L = approach_length if approach_length is not None else 1.5 * r2
    start = c + (r2 + L) * z
    ax.quiver(*start, *(-L * z), color="k", lw=1.0, arrow_length_ratio=0.25)
    drawn.append(start[None])
    return np.concatenate(drawn, 0)


def cloud_figure(cloud: ObjectCloud, cands: Candidates | None = None, grasp: Grasp | None = None,
                 g: int | None = None, max_points: int | None = 4000, view=None,
                 title: str | None = None, figsize=(6.4, 5.4), world_pose=None, hand=None,
                 table_z: float | None = None):
    """A Figure of the cloud, its grasp points coloured by reason for gripper ``g`` (default: the
    chosen grasp's gripper, else 0) and the chosen ``grasp`` drawn as the simulated hand over its
    two-layer cylinder.

    Args:
      world_pose: ``(4, 4)`` world-from-camera: draw in the world frame (z up), with the table as
        a translucent horizontal patch (:func:`table_patch`, at ``table_z`` when given); None: the
        camera frame, upright (module docstring).
      hand: the hand's options (:func:`hand_meshes`; a configuration's ``sim`` section), None:
        the defaults.
      view: (elevation, azimuth) [deg] of the 3D view; None: from the camera's side, turned 30 deg.
    """
    frame = _frame(world_pose)
    fig = _new_figure(figsize)
    ax = fig.add_subplot(projection="3d")
    if g is None:
        g = int(grasp.index[0]) if grasp is not None else 0
    pts = [draw_cloud(ax, cloud, cands, g, max_points, legend=False, transform=frame.T)]
    if frame.name == "world":
        pts.append(draw_table(ax, table_patch(cloud, frame.T, table_z)))
    if grasp is not None:
        pts.append(draw_grasp(ax, grasp, transform=frame.T, hand=hand))
    _equal_3d(ax, np.concatenate(pts, 0))
    view = _default_view(cloud, frame) if view is None else view
    ax.view_init(elev=view[0], azim=view[1])
    ax.set_xlabel(frame.labels[0])
    ax.set_ylabel(frame.labels[1])
    ax.set_zlabel(frame.labels[2])
    ax.legend(loc="upper left", fontsize=7, markerscale=2, frameon=False)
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


def _mesh3d(go, verts, faces, **kw):
    v, f = np.asarray(verts, float), np.asarray(faces)
    return go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2], **kw)


def _eye(view, frame: _Frame, distance: float = 1.8) -> dict:
    """Plotly's eye for (elevation, azimuth) [deg] of matplotlib's display frame: in the world as
    it is; in the camera frame (plotly keeps the camera coordinates) mapped back from the upright
    display axes."""
    e, a = (math.radians(v) for v in view)
    d = distance * np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    if frame.name != "world":
        d = _CAMERA_UPRIGHT[:3, :3].T @ d
    return dict(x=float(d[0]), y=float(d[1]), z=float(d[2]))


def plotly_figure(cloud: ObjectCloud, cands: Candidates | None = None, grasp: Grasp | None = None,
                  g: int | None = None, max_points: int | None = 8000, title: str | None = None,
                  world_pose=None, hand=None, table_z: float | None = None):
    """Interactive 3D view (plotly ``go.Figure``): cloud, unseen points, grasp points coloured by
    reason (one legend entry each), and the grasp as the simulated hand (one mesh per solid,
    named as :func:`hand_meshes` names them, in the legend group ``hand``) over a translucent
    mesh of its two-layer cylinder's walls, and its approach.

    Args:
      world_pose: ``(4, 4)`` world-from-camera: draw in the world frame (z up) with the table as
        a translucent horizontal patch (trace ``table``; :func:`table_patch`, at ``table_z`` when
        given); None: the camera frame's coordinates, viewed upright (image up, ``-y``, on top).
      hand: the hand's options (:func:`hand_meshes`), None: the defaults.
    Save it with :func:`save_html` (self-contained) or show it in a notebook."""
    import plotly.graph_objects as go

    frame = _frame(world_pose, upright=False)
    T = frame.T
    if g is None:
        g = int(grasp.index[0]) if grasp is not None else 0
    data = []
    p = _apply(T, cloud.valid_points())
    p = p[_stride(len(p), max_points)]
    data.append(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers", name="cloud",
                             marker=dict(size=1.5, color="#8c8c8c", opacity=0.5)))
    if cloud.num_unseen:
        u = _apply(T, cloud.valid_unseen())
        u = u[_stride(len(u), max_points)]
        data.append(go.Scatter3d(x=u[:, 0], y=u[:, 1], z=u[:, 2], mode="markers", name="unseen",
                                 marker=dict(size=1.0, color="#9ecae1", opacity=0.3), visible="legendonly"))
    if cands is not None:
        reasons = point_reasons(cands, g)
        gp = _apply(T, _np(cloud.points)[_np(cands.point_index)])
        for r in _real_reasons():
            idx = np.flatnonzero(reasons == r.code)
            if idx.size:
                q = gp[idx[_stride(idx.size, max_points)]]
                data.append(go.Scatter3d(x=q[:, 0], y=q[:, 1], z=q[:, 2], mode="markers",
                                         name=f"{r.name} ({idx.size})",
                                         marker=dict(size=2.5, color=r.colour)))
    if frame.name == "world":
        data.append(_mesh3d(go, table_patch(cloud, T, table_z), [[0, 1, 2], [0, 2, 3]], name="table",
                            color="#b0b0b0", opacity=0.35, showlegend=True, hoverinfo="name"))
    if grasp is not None:
        pose, r1, r2, w = _grasp_parts(grasp, T)
        quads = gripper_wall_quads(pose, r1, r2, w)
        base = np.arange(len(quads)) * 4
        faces = np.concatenate([np.stack([base, base + 1, base + 2], 1), np.stack([base, base + 2, base + 3], 1)])
        data.append(_mesh3d(go, quads.reshape(-1, 3), faces, color="#1f77b4", opacity=0.3,
                            name="two-layer cylinder", showlegend=True, hoverinfo="name"))
        for m in _hand_or_nothing(grasp, T, hand):
            data.append(_mesh3d(go, m.vertices, m.faces, name=m.name, color=_hand_colour(m.name),
                                opacity=_HAND_ALPHA.get(m.name, 0.9), flatshading=True, showlegend=True,
                                legendgroup="hand", legendgrouptitle_text="hand (simulated)",
                                hoverinfo="name"))
        c, z = pose[:3, 3], pose[:3, 2]
        a = np.stack([c + 2.5 * r2 * z, c + r2 * z])
        data.append(go.Scatter3d(x=a[:, 0], y=a[:, 1], z=a[:, 2], mode="lines", name="approach",
                                 line=dict(color="black", width=5)))
        if title is None:
            title = f"best grasp: sigma_s = {math.degrees(grasp.sigma):.2f} deg"
    fig = go.Figure(data=data)
    up = dict(x=0, y=0, z=1) if frame.name == "world" else dict(x=0, y=-1, z=0)
    fig.update_layout(scene=dict(aspectmode="data", xaxis_title=frame.labels[0], yaxis_title=frame.labels[1],
                                 zaxis_title=frame.labels[2],
                                 camera=dict(up=up, eye=_eye(_default_view(cloud, _frame(world_pose)), frame))),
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


def save_html(fig, path) -> Path:
    """Write a plotly figure (:func:`plotly_figure`) to ``path`` as one self-contained HTML file:
    plotly.js is embedded (``include_plotlyjs=True``: no script is fetched, the file opens
    offline; about 5 MB), written atomically (temporary name in the same folder, then rename).
    Returns the path."""
    if not hasattr(fig, "write_html"):
        raise TypeError(f"save_html: expected a plotly Figure (viz.plotly_figure), got {type(fig).__name__}; "
                        "a matplotlib Figure goes to viz.save_png")
    from .files import atomic_write

    def write(tmp):
        fig.write_html(tmp, include_plotlyjs=True, full_html=True, auto_open=False)

    return atomic_write(path, write, suffix=".html")
