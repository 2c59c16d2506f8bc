"""The unseen part behind the silhouette (ALGORITHM.md section 2).

Boundary points ``B`` of the seen cloud come from open3d's tensor ``compute_boundary_points`` (a
point whose neighbours, projected on its tangent plane, leave an angular gap above
``boundary_angle_deg``), in the camera frame. For each ``b`` in ``B`` with viewing direction
``d = b / |b|`` (camera at the origin) the samples ``b + t d``, ``t = dt, 2 dt, ..., L``, are
kept while they stay on the camera's side of the support plane (nothing hides under the table)
and, with ``depth_cap``, while they lie within the seen width behind the object's front
(:func:`depth_cap_mask`), with ``depth_mirror`` also within the mirrored depth
(:func:`mirrored_depth`: the object as deep behind its silhouette as in front of it), and with
``mirror_profile`` within the mirror image of the front at their place across the view
(:func:`mirror_profile_mask`, about :func:`centre_line`). Their union, voxel-down-sampled, is
``U``. open3d is imported by the functions that use it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

from ..errors import PerceptionError
from ..settings import check, setting
from .preprocess import voxel_down_sample

__all__ = ["UnseenConfig", "Unseen", "boundary_points", "depth_cap_mask", "mirrored_depth", "mirror_profile_mask",
           "centre_line", "top_edges",
           "unseen_points", "LIMB_MARGIN_DEG", "MIRROR_BAND"]


@dataclasses.dataclass(frozen=True)
class UnseenConfig:
    """Parameters of :func:`unseen_points` (lengths in metres; 0 means "derive", as stated); the
    ``unseen`` section of a configuration.

    Attributes:
      enabled: compute the unseen part (off: ``U`` is empty).
      boundary_radius: neighbourhood radius of the boundary test [m], in (0, 0.2].
      boundary_max_nn: at most this many neighbours in the boundary test, in [3, 1000].
      boundary_angle_deg: angular gap that makes a point a boundary point [deg], in (0, 360).
      step: sample spacing ``dt`` along each ray [m], in [0, 0.05] (0: the preprocessing voxel
        size).
      depth: unseen depth ``L`` [m], in [0, 1] (0: the largest side of the seen cloud's bounding
        box).
      voxel_size: down-sampling voxel of ``U`` [m], in [0, 0.1] (0: the preprocessing voxel
        size); coarser than the seen cloud's by default: ``U`` only blocks the fingers, it is
        never scored.
      clip_to_plane: stop the rays at the support plane when one was found.
      depth_cap: keep only the samples within the seen width behind the object's front, along the
        viewing direction on the support plane (:func:`depth_cap_mask`: an object about as deep as
        it is wide); needs the support plane (without one the rays keep their depth ``L``).
      depth_mirror: with ``depth_cap``, also no deeper than the mirrored depth plus
        ``mirror_margin`` (:func:`mirrored_depth`: the object's silhouette taken as the middle
        of its depth, as on any outline symmetric about its centre).
      mirror_margin: added to the mirrored depth and to the mirrored profile [m], in [0, 0.05].
      mirror_profile: with ``depth_mirror``, also each unseen point no deeper than the object's
        back at its place across the view, the mirror image of the seen front at the mirrored
        place about the object's vertical centre line (:func:`mirror_profile_mask`,
        :func:`centre_line`), plus ``mirror_margin``: nothing is kept far behind the
        silhouette's left and right extremes.
      top_edges_deg: boundary points whose normal lies within this angle of the support plane's
        normal [deg], in [0, 90) (0: none), and clearly closer to it than their viewing ray is
        steep (:func:`top_edges`), cast no ray: they are the edges of a face looking up (a box's
        or a lid's top), and the surface does not go on behind such a crease (a box's side drops
        straight from it; a curved limb, whose normal is perpendicular to the view ray, keeps
        its ray); needs the support plane.
      min_boundary_points: fewer boundary points than this is an error, >= 1.
    """

    enabled: bool = setting(True, kind=bool, help="compute the unseen part")
    boundary_radius: float = setting(0.01, "m", 0.0, 0.2, lo_open=True, help="boundary detection radius")
    boundary_max_nn: int = setting(30, "", 3, 1000, kind=int, help="at most this many neighbours in the boundary test")
    boundary_angle_deg: float = setting(90.0, "deg", 0.0, 360.0, lo_open=True, hi_open=True,
                                        help="angular gap that makes a point a boundary point")
    step: float = setting(0.0, "m", 0.0, 0.05, help="spacing along a ray (0: the preprocessing voxel size)")
    depth: float = setting(0.0, "m", 0.0, 1.0,
                           help="unseen depth L (0: largest side of the seen bounding box)")
    voxel_size: float = setting(0.004, "m", 0.0, 0.1,
                                help="down-sampling of the unseen points (0: the preprocessing voxel size)")
    clip_to_plane: bool = setting(True, kind=bool, help="stop the unseen rays at the table")
    depth_cap: bool = setting(True, kind=bool,
                              help="keep unseen points only within the seen width behind the object's front")
    depth_mirror: bool = setting(True, kind=bool,
                                 help="with depth_cap: no deeper than the object mirrored about its centre")
    mirror_margin: float = setting(0.015, "m", 0.0, 0.05, help="added to the mirrored depth and profile")
    mirror_profile: bool = setting(True, kind=bool,
                                   help="with depth_mirror: each unseen point no deeper than the mirror of the front "
                                        "at the mirrored position across the view")
    top_edges_deg: float = setting(22.0, "deg", 0.0, 90.0, hi_open=True,
                                   help="boundary points with a normal this close to up cast no unseen ray (0: off)")
    min_boundary_points: int = setting(3, lo=1, kind=int, help="fewer boundary points is an error")

    def __post_init__(self):
        check(self)


@dataclasses.dataclass(frozen=True)
class Unseen:
    """Output of :func:`unseen_points` (camera frame, metres).

    Attributes:
      boundary: ``(B, 3)`` boundary points of the seen cloud.
      points: ``(U, 3)`` unseen points, voxel-down-sampled.
      step: sample spacing ``dt`` used [m].
      depth: unseen depth ``L`` used [m].
      samples: number of ray samples before down-sampling.
    """

    boundary: np.ndarray
    points: np.ndarray
    step: float
    depth: float
    samples: int


def boundary_points(points, normals, radius: float, max_nn: int = 30, angle_deg: float = 90.0) -> np.ndarray:
    """``(n,)`` bool mask of the boundary points of ``(n, 3)`` points with ``(n, 3)`` normals
    (open3d tensor ``compute_boundary_points``)."""
    import open3d as o3d

    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.ascontiguousarray(points, np.float32)))
    pcd.point.normals = o3d.core.Tensor(np.ascontiguousarray(normals, np.float32))
    _, mask = pcd.compute_boundary_points(float(radius), int(max_nn), float(angle_deg))
    return mask.numpy().astype(bool).reshape(-1)


def depth_cap_mask(seen, unseen, origin, up, mirror_margin: float | None = None) -> np.ndarray:
    """``(u,)`` bool: which of ``(u, 3)`` unseen points lie at most ``D`` behind the nearest of the
    ``(n, 3)`` seen points along the horizontal viewing direction ``v`` (from the camera centre
    ``origin`` ``(3,)`` to the seen points' mean, its component along the unit support-plane normal
    ``up`` ``(3,)`` removed). ``D = W``, the seen points' extent across ``v`` on the plane (the
    object taken about as deep as it is wide); with ``mirror_margin`` [m] (None: off),
    ``D = min(W, D_m + mirror_margin)``, ``D_m`` the mirrored depth (:func:`mirrored_depth`:
    an object as deep behind its silhouette as in front of it). Any frame, metres. All True when
    ``v`` vanishes (a camera looking straight down the normal) or a set is empty."""
    seen = np.asarray(seen, float).reshape(-1, 3)
    unseen = np.asarray(unseen, float).reshape(-1, 3)
    keep = np.ones(len(unseen), bool)
    if not len(seen) or not len(unseen):
        return keep
    o = np.asarray(origin, float).reshape(3)
    v, across = _view_axes(seen, o, up)
    if v is None:
        return keep
    front = float(((seen - o) @ v).min())
    depth = float(np.ptp(seen @ across))
    if mirror_margin is not None:
        depth = min(depth, mirrored_depth(seen, o, up) + float(mirror_margin))
    return (unseen - o) @ v <= front + depth


MIRROR_BAND = 0.005
"""[m] the seen points within this distance (across the view, on the plane) of the leftmost and
of the rightmost seen point make the two silhouette bands of :func:`mirrored_depth`: about the
voxel size and the sensor's noise, so that each band holds the silhouette's own points."""


def _view_axes(seen, origin, up):
    """``(v, across)``: the unit horizontal viewing direction to the mean of ``seen`` ``(n, 3)``
    from ``origin`` ``(3,)`` (its component along the unit plane normal ``up`` removed) and
    ``up x v``; ``(None, None)`` when ``v`` vanishes."""
    m = np.asarray(up, float).reshape(3)
    m = m / np.linalg.norm(m)
    v = np.asarray(seen, float).mean(axis=0) - origin
    v = v - (v @ m) * m
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        return None, None
    v = v / n
    return v, np.cross(m, v)


def _bands(depth, a) -> tuple[float, float]:
    """``(d_L, d_R)``: the largest ``depth`` ``(n,)`` among the points within :data:`MIRROR_BAND`
    of the smallest and of the largest ``a`` ``(n,)`` (the silhouette's left and right bands)."""
    return float(depth[a <= a.min() + MIRROR_BAND].max()), float(depth[a >= a.max() - MIRROR_BAND].max())


def _silhouette(seen, origin, up):
    """``(v, across, depth, a, d_left, d_right)`` of the ``(n, 3)`` seen points: the view axes of
    :func:`_view_axes`, each point's ``depth = (p - origin) . v`` and ``a = p . across``, and the
    largest depth in the left and in the right silhouette band (:data:`MIRROR_BAND`); None when
    ``seen`` is empty or ``v`` vanishes."""
    seen = np.asarray(seen, float).reshape(-1, 3)
    if not len(seen):
        return None
    o = np.asarray(origin, float).reshape(3)
    v, across = _view_axes(seen, o, up)
    if v is None:
        return None
    depth = (seen - o) @ v
    a = seen @ across
    return (v, across, depth, a) + _bands(depth, a)


def mirrored_depth(seen, origin, up) -> float:
    """The depth [m] of an object behind its front along the horizontal viewing direction ``v``
    (as in :func:`depth_cap_mask`), taken as point-symmetric about its centre: with ``f`` the
    front (the smallest ``(p - origin) . v`` over the ``(n, 3)`` seen points) and ``d_L``, ``d_R``
    the largest ``(p - origin) . v`` over the seen points within :data:`MIRROR_BAND` of the
    leftmost and of the rightmost seen point across ``v``, the centre lies at ``(d_L + d_R) / 2``
    and the back at ``d_L + d_R - f``: ``D_m = d_L + d_R - 2 f``. Exact for any convex outline
    symmetric about its centre (an ellipse, a rectangle at any yaw: its left and right extremes
    are each other's mirror images through the centre). A silhouette that runs back along the
    view (a box face-on whose top is seen, a rod lying along the ray) puts its far end in the
    band and makes ``D_m`` larger, not smaller. 0 when ``v`` vanishes or ``seen`` is empty."""
    sil = _silhouette(seen, origin, up)
    if sil is None:
        return 0.0
    _, _, depth, _, d_left, d_right = sil
    return d_left + d_right - 2.0 * float(depth.min())


CENTRE_SLICE = 0.01
"""[m] height of the horizontal slices whose silhouettes locate the object's vertical centre line
(:func:`centre_line`)."""


def centre_line(seen, origin, up):
    """``(v, across, a_c, d_c)``: the view axes of :func:`_view_axes` and the object's vertical
    centre line, at ``a_c`` across the view and depth ``d_c`` along it (``a = p . across``,
    ``d = (p - origin) . v``), taken as point-symmetric about it. The ``(n, 3)`` seen points are cut
    into slices of :data:`CENTRE_SLICE` along the unit plane normal ``up``; in each slice of at
    least 10 points the silhouette's left and right extremes give ``a_c = (min a + max a) / 2``
    and ``d_c = (d_L + d_R) / 2`` (``d_L``, ``d_R`` the deepest points within
    :data:`MIRROR_BAND` of each extreme, as in :func:`mirrored_depth`), and the line is their
    median over the slices: a seen top face runs back along the view from the silhouette's
    corners and puts deeper points in the band of its own slice only (a box 10 cm tall at 30 deg
    yaw had ``d_c`` 5.6 mm too deep over the whole cloud). Without such a slice, the whole cloud
    is one. None when ``v`` vanishes or ``seen`` is empty."""
    sil = _silhouette(seen, origin, up)
    return None if sil is None else _centre_line(seen, up, sil)


def _centre_line(seen, up, sil):
    """:func:`centre_line` from the seen points' :func:`_silhouette` ``sil``."""
    v, across, depth, a, d_left, d_right = sil
    seen = np.asarray(seen, float).reshape(-1, 3)
    m = np.asarray(up, float).reshape(3)
    h = seen @ (m / np.linalg.norm(m))
    k = np.floor((h - h.min()) / CENTRE_SLICE).astype(np.int64)
    ac, dc = [], []
    for j in np.unique(k):
        sel = k == j
        if sel.sum() < 10:
            continue
        aj = a[sel]
        ac.append(0.5 * (aj.min() + aj.max()))
        dc.append(0.5 * sum(_bands(depth[sel], aj)))
    if not ac:
        return v, across, 0.5 * (float(a.min()) + float(a.max())), 0.5 * (d_left + d_right)
    return v, across, float(np.median(ac)), float(np.median(dc))


def mirror_profile_mask(seen, unseen, origin, up, margin: float) -> np.ndarray:
    """``(u,)`` bool: which of the ``(u, 3)`` unseen points lie no deeper than the object's back at
    their place across the view, the object taken as point-symmetric about its vertical centre
    line (``a_c``, ``d_c`` of :func:`centre_line`; ALGORITHM.md 2). With ``depth = (p - origin)
    . v`` and ``a = p . across`` of the ``(n, 3)`` seen points, the seen front at ``a'`` is
    ``f(a') = min depth`` over the seen points in the :data:`MIRROR_BAND` bin (from ``min a``) of
    ``a'`` and its two neighbours; its mirror image is the back at ``2 a_c - a'``, at depth
    ``2 d_c - f(a')``. A point ``q`` is kept when ``(q - origin) . v <= 2 d_c - f(a'') + margin``
    with ``a'' = clip(2 a_c - q . across, min a, max a)``, or when those bins hold no seen point
    (a gap across the outline: the rule does not apply there). On a convex outline symmetric
    about its centre nothing is hidden behind its left and right extremes, and the rays past
    them are dropped within ``margin`` [m] (and a bin's slope) of them: the mirrored depth of
    :func:`depth_cap_mask` kept every ray past a box's side corner at 30 deg yaw to the far
    corner's depth. Any frame, metres; all True when ``v`` vanishes or ``seen`` is empty."""
    unseen = np.asarray(unseen, float).reshape(-1, 3)
    sil = _silhouette(seen, origin, up)
    if sil is None or not len(unseen):
        return np.ones(len(unseen), bool)
    v, across, depth, a, _, _ = sil
    lo, hi = float(a.min()), float(a.max())
    _, _, a_c, d_c = _centre_line(seen, up, sil)
    nb = int(math.floor((hi - lo) / MIRROR_BAND)) + 1
    front = np.full(nb + 2, np.inf)  # padded by one empty bin at each end
    np.minimum.at(front, np.clip(np.floor((a - lo) / MIRROR_BAND).astype(np.int64), 0, nb - 1) + 1, depth)
    near = np.minimum(np.minimum(front[:-2], front[1:-1]), front[2:])  # (nb,): bin and its neighbours
    am = np.clip(2.0 * a_c - unseen @ across, lo, hi)
    f = near[np.clip(np.floor((am - lo) / MIRROR_BAND).astype(np.int64), 0, nb - 1)]
    dq = (unseen - np.asarray(origin, float).reshape(3)) @ v
    return ~np.isfinite(f) | (dq <= 2.0 * d_c - f + float(margin))


LIMB_MARGIN_DEG = 10.0
"""[deg] a boundary point is a top edge only if its normal is this much closer to the vertical
than its viewing ray is steep (:func:`top_edges`): a curved surface's limb, whose normal is
perpendicular to the ray, lies exactly at the ray's depression angle from the vertical."""


def top_edges(boundary, normals, plane, max_deg: float) -> np.ndarray:
    """``(B,)`` bool: which boundary points ``(B, 3)`` (camera frame [m], camera at the origin)
    with unit normals ``(B, 3)`` are edges of a face that looks up, and cast no unseen ray
    (ALGORITHM.md 2): the normal's angle ``a`` from the support plane's normal ``plane[:3]``
    (towards the camera) is below ``max_deg`` [deg] and below ``e - LIMB_MARGIN_DEG``, ``e`` the
    depression of the viewing ray through the point below the plane's horizontal. A limb of a
    curved surface has ``a = e`` (its normal is perpendicular to the ray) and keeps its ray at
    any view."""
    b = np.asarray(boundary, np.float64).reshape(-1, 3)
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    up = np.asarray(plane[:3], np.float64) / np.linalg.norm(plane[:3])
    a = np.degrees(np.arccos(np.clip(n @ up / np.maximum(np.linalg.norm(n, axis=1), 1e-12), -1.0, 1.0)))
    ray = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-12)
    e = np.degrees(np.arcsin(np.clip(-(ray @ up), -1.0, 1.0)))  # the ray descends towards the table
    return (a < float(max_deg)) & (a < e - LIMB_MARGIN_DEG)


def unseen_points(points, normals, plane: Optional[np.ndarray], config: UnseenConfig = UnseenConfig(),
                  voxel_size: float = 0.002, source: str = "cloud") -> Unseen:
    """Unseen points behind the silhouette of a seen cloud.

    Args:
      points: ``(n, 3)`` seen object points [m], camera frame (camera at the origin).
      normals: ``(n, 3)`` their unit normals.
      plane: ``(4,)`` support plane with its normal towards the camera (``d > 0``), or None.
      config: parameters.
      voxel_size: the preprocessing voxel size [m] (default of ``step`` and ``voxel_size``).
      source: name used in error messages.
    """
    c = config
    pts = np.asarray(points, np.float64)
    dt = c.step or voxel_size
    L = c.depth or float(np.max(pts.max(0) - pts.min(0)))
    vox = c.voxel_size or voxel_size
    if not c.enabled:
        return Unseen(np.zeros((0, 3)), np.zeros((0, 3)), dt, L, 0)
    mask = boundary_points(pts, normals, c.boundary_radius, c.boundary_max_nn, c.boundary_angle_deg)
    b = pts[mask]
    if len(b) < c.min_boundary_points:
        raise PerceptionError(
            f"{source}: step 'boundary' found {len(b)} boundary point(s), fewer than "
            f"min_boundary_points={c.min_boundary_points}; change boundary_radius={c.boundary_radius:g} m "
            f"or boundary_angle_deg={c.boundary_angle_deg:g} (parameter boundary_radius/boundary_angle_deg)"
        )
    rays = b
    if plane is not None and c.top_edges_deg > 0:  # the edges of faces looking up cast no ray
        rays = b[~top_edges(b, np.asarray(normals, np.float64)[mask], plane, c.top_edges_deg)]
    d = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    t = dt * np.arange(1, max(1, int(math.floor(L / dt + 1e-9))) + 1)
    samples = rays[:, None, :] + t[None, :, None] * d[:, None, :]  # (R, T, 3)
    keep = np.ones(samples.shape[:2], bool)
    if plane is not None and c.clip_to_plane:
        keep = samples @ plane[:3] + plane[3] > 0
    s = samples[keep]
    if plane is not None and c.depth_cap:
        s = s[depth_cap_mask(pts, s, np.zeros(3), plane[:3], c.mirror_margin if c.depth_mirror else None)]
        if c.depth_mirror and c.mirror_profile:
            s = s[mirror_profile_mask(pts, s, np.zeros(3), plane[:3], c.mirror_margin)]
    u = voxel_down_sample(s, vox) if len(s) else np.zeros((0, 3))
    return Unseen(b, u, float(dt), float(L), int(len(s)))
