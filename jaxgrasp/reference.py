"""Slow, obviously-correct NumPy/SciPy reference of the cylinder-searching grasp planner.

One candidate at a time, following ``ALGORITHM.md`` sections 3 to 7 literally, vectorised over the
points of that candidate only (no Python loop over points). It is the tests' oracle for
:mod:`jaxgrasp.kernel` and the baseline of ``jaxgrasp bench``. Everything is computed in float64.

Conventions fixed here (the kernel follows them):

* First axis ``u0``: seen points within ``r1`` of the grasp point (the point itself included);
  with >= 3 of them, the eigenvector of the largest eigenvalue of their population covariance
  (``numpy.linalg.eigh``), projected on the plane normal to ``n_i`` and normalised; otherwise, or
  when the projection is shorter than 1e-6, the world axis ``e_j`` least aligned with ``n_i``
  (``j = argmin |n_i . e_j|``, ties to the lowest ``j``) projected and normalised. Sign: flipped
  so that ``u0 . SIGN_REFERENCE >= 0`` (:data:`SIGN_REFERENCE`, a fixed unit vector with
  irrational ratios).
* Slices: ``S = ceil(w / ds - 1e-9)``; slice of a point ``clip(floor((q_x + w/2) / ds), 0, S-1)``;
  each slice is represented by its centre ``x`` (clipped to the slab), not by its points' ``x``.
* Rejection: the rules of :mod:`jaxgrasp.rules` in their precedence order (the kernel reads the
  same table). The built-in point rules are evaluated here by their own formulas
  (ALGORITHM.md 5, with ``rho`` rather than ``rho^2``); a registered point rule by its mask on
  the float64 local coordinates of every point of P and U (no pruning).
* ``sigma``, ``n_grasped`` and ``width`` (the force-balance pass over the grasped set) are
  reported for candidates with band points that no active point rule rejects (fingers, the
  corridor when ``Search.corridor``, registered rules), and for every candidate with band
  points when ``Search.score_all``; otherwise nan, -1 and nan. ``z_c``, centre, axis and the
  flags are reported for every candidate with band points.
* The support plane (ALGORITHM.md 6b, a cloud's ``plane``): the floor of
  :func:`jaxgrasp.geometry.support_floor` (the same closed form, in numpy); with
  ``Search.support == "lift"`` the centre is ``max(first contact, floor)`` and every later step
  uses it; ``approach_below`` and ``hits_support`` reject in the table's order.
* The centre is the maximum over all band points (:func:`centre_all_points`), the exact first
  contact of the cloud; :func:`centre_hull` is the paper's convex-hull evaluation: over the hull
  of the band points it is equal to it exactly; over the hull of the whole slab (vertices and
  edge crossings of the band's edges) wherever the maximiser is a hull vertex (tested).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from . import geometry, rules
from .errors import InputError
from .rules import Reason
from .types import Candidates, Gripper, ObjectCloud, Search

__all__ = [
    "first_axis",
    "candidate_frame",
    "centre_all_points",
    "centre_hull",
    "HullCentre",
    "num_slices",
    "slice_fit",
    "evaluate_candidate",
    "neighbour_hit",
    "evaluate",
]

_FALLBACK_TOL = 1e-6  # projected first-axis norm below which the world-axis fallback is used


# --------------------------------------------------------------------------------------------
# validation helpers


def _points_array(name: str, value, allow_empty: bool = False) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: cannot be read as a float array ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name}: expected shape (n, 3), got {arr.shape}")
    if not allow_empty and arr.shape[0] == 0:
        raise InputError(f"{name}: needs at least 1 point, got 0")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: all values must be finite (found NaN or inf)")
    return arr


def _gripper_floats(r1, r2, w) -> tuple[float, float, float]:
    vals = []
    for name, v in (("r1", r1), ("r2", r2), ("w", w)):
        try:
            f = float(np.asarray(v))
        except (TypeError, ValueError):
            raise InputError(f"Gripper.{name}: must be a finite number [m], got {v!r}") from None
        if not math.isfinite(f):
            raise InputError(f"Gripper.{name}: must be finite [m], got {f!r}")
        vals.append(f)
    r1, r2, w = vals
    if r1 <= 0:
        raise InputError(f"Gripper.r1: must be > 0 m, got {r1:.6g}")
    if r2 <= r1:
        raise InputError(f"Gripper.r2: must be > r1 (valid: r1 < r2), got r1={r1:.6g} m, r2={r2:.6g} m")
    if w <= 0:
        raise InputError(f"Gripper.w: must be > 0 m, got {w:.6g}")
    return r1, r2, w


def _check_index(name: str, value, n: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name}: must be an integer in [0, {n - 1}], got {value!r}")
    if not 0 <= int(value) < n:
        raise InputError(f"{name}: must lie in [0, {n - 1}], got {int(value)}")
    return int(value)


# --------------------------------------------------------------------------------------------
# section 3: candidate frames


SIGN_REFERENCE = np.array([1.0, 2.0**0.5, 3.0**0.5]) / 6.0**0.5
"""Unit vector that fixes the sign of the first axis: ``u_0 . SIGN_REFERENCE >= 0``. Its
irrational ratios keep the tie (``u_0`` orthogonal to it) off the symmetric directions that
real and synthetic geometry produce."""


def _sign_fixed(u: np.ndarray) -> np.ndarray:
    """``u`` or ``-u``: the one with ``u . SIGN_REFERENCE >= 0``."""
    return -u if float(np.dot(u, SIGN_REFERENCE)) < 0 else u


def _fallback_axis(n: np.ndarray) -> np.ndarray:
    j = int(np.argmin(np.abs(n)))
    e = np.zeros(3)
    e[j] = 1.0
    v = e - np.dot(e, n) * n
    return _sign_fixed(v / np.linalg.norm(v))


def first_axis(points, normal, i: int, r1: float) -> np.ndarray:
    """First cylinder axis ``u0`` at grasp point ``i`` (ALGORITHM.md section 3).

    Args:
      points: ``(N, 3)`` seen object points [m], camera frame (no padding, no unseen points).
      normal: ``(3,)`` unit normal ``n_i`` of point ``i``, camera frame.
      i: index of the grasp point into ``points``.
      r1: neighbourhood radius [m] (the gripper's inner radius).

    Returns:
      ``(3,)`` unit vector normal to ``n_i``, camera frame, sign fixed (module docstring).
    """
    pts = np.asarray(points, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    d = np.linalg.norm(pts - pts[i], axis=1)
    nb = pts[d <= r1]
    if nb.shape[0] >= 3:
        c = nb - nb.mean(axis=0)
        cov = c.T @ c / nb.shape[0]
        _, vecs = np.linalg.eigh(cov)
        v = vecs[:, -1]
        v = v - np.dot(v, n) * n
        norm = np.linalg.norm(v)
        if norm >= _FALLBACK_TOL:
            return _sign_fixed(v / norm)
    return _fallback_axis(n)


def candidate_frame(u0, normal, k: int, angle_step: float) -> np.ndarray:
    """Rotation ``R = [x y z]`` (columns, camera frame) of angle index ``k``.

    ``x = u_k = cos(k da) u0 + sin(k da) (n x u0)``, ``z = n``, ``y = z x x``.

    Args:
      u0: ``(3,)`` first axis (unit, normal to ``normal``).
      normal: ``(3,)`` unit normal ``n_i``.
      k: angle index, ``0 <= k < K``.
      angle_step: ``da`` [rad].

    Returns:
      ``(3, 3)`` rotation matrix; local coordinates of ``p`` are ``R.T @ (p - p_i)``.
    """
    u0 = np.asarray(u0, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    a = k * angle_step
    x = math.cos(a) * u0 + math.sin(a) * np.cross(n, u0)
    y = np.cross(n, x)
    return np.stack([x, y, n], axis=1)


# --------------------------------------------------------------------------------------------
# section 4: centre


def centre_all_points(qy, qz, r1: float) -> float:
    """First contact ``z_c`` as the maximum over all band points (ALGORITHM.md section 4).

    Args:
      qy, qz: ``(n,)`` local y and z [m] of the slab points of the centre set.
      r1: inner radius [m].

    Returns:
      ``max (q_z - sqrt(r1^2 - q_y^2))`` over points with ``|q_y| <= r1`` [m]; nan if none.
    """
    qy = np.asarray(qy, dtype=np.float64)
    qz = np.asarray(qz, dtype=np.float64)
    band = np.abs(qy) <= r1
    if not np.any(band):
        return math.nan
    vals = qz[band] - np.sqrt(np.maximum(r1 * r1 - qy[band] ** 2, 0.0))
    return float(np.max(vals))


class HullCentre(NamedTuple):
    """Result of :func:`centre_hull` (lengths in metres, local frame).

    Attributes:
      z_c: maximum of ``q_z - sqrt(r1^2 - q_y^2)`` over the extreme points of hull ∩ band (hull
        vertices inside the band and, for a hull that reaches outside the band, crossings of hull
        edges with ``q_y = +-r1``); nan if the hull does not meet the band. With ``degenerate``
        the all-points value.
      z_c_vertices: the same maximum over hull vertices inside the band only (the paper's
        evaluation); nan if no vertex lies in the band.
      from_vertex: whether ``z_c`` is attained at a hull vertex (then it equals the all-points
        value exactly).
      degenerate: fewer than 3 points or a flat hull (Qhull fails): the all-points value is used.
    """

    z_c: float
    z_c_vertices: float
    from_vertex: bool
    degenerate: bool


def centre_hull(qy, qz, r1: float, band_only: bool = True) -> HullCentre:
    """The centre evaluated on a convex hull of the projected points (the paper's method).

    ``f(y, z) = z - sqrt(r1^2 - y^2)`` is convex on the band ``|y| <= r1``, so its maximum over a
    convex polygon inside the band is reached at a vertex, and its maximum over hull ∩ band at an
    extreme point of that set: a hull vertex inside the band or a point where a hull edge crosses
    ``y = +-r1`` (there ``f = z``).

    * ``band_only=True`` (default): the hull of the band points only. It lies inside the band, so
      the maximum over its vertices equals the maximum over all band points
      (:func:`centre_all_points`) exactly.
    * ``band_only=False``: the hull of every projected slab point. The value over vertices and
      edge crossings is an upper bound of the all-points value, equal to it when the maximiser is
      a vertex (``from_vertex``); ``z_c_vertices`` (vertices only) is a lower bound.

    Degenerate hulls (fewer than 3 points, all collinear: ``QhullError``) fall back to
    :func:`centre_all_points`.

    Args:
      qy, qz: ``(n,)`` local y and z [m] of the slab points of the centre set.
      r1: inner radius [m].
      band_only: hull of the band points only (see above).

    Returns:
      :class:`HullCentre`.
    """
    qy = np.asarray(qy, dtype=np.float64)
    qz = np.asarray(qz, dtype=np.float64)
    if band_only:
        keep = np.abs(qy) <= r1
        qy, qz = qy[keep], qz[keep]
    if qy.shape[0] < 3:
        v = centre_all_points(qy, qz, r1)
        return HullCentre(v, v, not math.isnan(v), True)
    try:
        hull = ConvexHull(np.stack([qy, qz], axis=1))
    except QhullError:
        v = centre_all_points(qy, qz, r1)
        return HullCentre(v, v, not math.isnan(v), True)
    vy, vz = qy[hull.vertices], qz[hull.vertices]
    inb = np.abs(vy) <= r1
    vert = (
        float(np.max(vz[inb] - np.sqrt(np.maximum(r1 * r1 - vy[inb] ** 2, 0.0))))
        if np.any(inb)
        else -math.inf
    )
    a, b = hull.simplices[:, 0], hull.simplices[:, 1]
    ya, za, yb, zb = qy[a], qz[a], qy[b], qz[b]
    cross = -math.inf
    for c in (-r1, r1):
        hit = (ya - c) * (yb - c) < 0
        if np.any(hit):
            t = (c - ya[hit]) / (yb[hit] - ya[hit])
            cross = max(cross, float(np.max(za[hit] + t * (zb[hit] - za[hit]))))
    best = max(vert, cross)
    if best == -math.inf:
        return HullCentre(math.nan, math.nan, False, False)
    return HullCentre(best, vert if vert > -math.inf else math.nan, vert >= cross, False)


# --------------------------------------------------------------------------------------------
# section 6: slices and force balance


def num_slices(w: float, ds: float) -> int:
    """Number of slices ``S = ceil(w / ds - 1e-9)`` across a slab of width ``w`` [m]."""
    return max(1, int(math.ceil(w / ds - 1e-9)))


def _lsq_slope(x: np.ndarray, y: np.ndarray) -> float:
    n = x.size
    sx, sy, sxx, sxy = x.sum(), y.sum(), (x * x).sum(), (x * y).sum()
    return float((n * sxy - sx * sy) / (n * sxx - sx * sx))


def slice_fit(gx, gy, w: float, ds: float) -> tuple[float, int]:
    """Force-balance angle of a grasped set (ALGORITHM.md section 6).

    Args:
      gx, gy: ``(n,)`` local x (along the axis) and y (closing direction) [m] of the grasped
        points.
      w: slab width [m]; ds: slice step [m].

    Returns:
      ``(sigma, occupied)``: ``sigma = |atan(k_L) - atan(k_R)|`` [rad] of the least-squares lines
      through the slices' (centre x, min y) and (centre x, max y); nan when fewer than 2 slices
      are occupied. ``occupied`` is the number of occupied slices.
    """
    gx = np.asarray(gx, dtype=np.float64)
    gy = np.asarray(gy, dtype=np.float64)
    S = num_slices(w, ds)
    s = np.clip(np.floor((gx + w / 2) / ds), 0, S - 1).astype(np.int64)
    occ = np.unique(s)
    if occ.size < 2:
        return math.nan, int(occ.size)
    left = np.full(S, np.inf)
    right = np.full(S, -np.inf)
    np.minimum.at(left, s, gy)
    np.maximum.at(right, s, gy)
    lo = -w / 2 + occ * ds
    hi = np.minimum(lo + ds, w / 2)
    xs = (lo + hi) / 2
    kl = _lsq_slope(xs, left[occ])
    kr = _lsq_slope(xs, right[occ])
    return abs(math.atan(kl) - math.atan(kr)), int(occ.size)


# --------------------------------------------------------------------------------------------
# one candidate


def _empty_result(reason: int, z_c: float, centre, axis) -> dict:
    return dict(
        reason=int(reason), flags=0, collide_fingers=False, collide_corridor=False, z_c=z_c, lift=math.nan,
        centre=centre, axis=axis, n_grasped=-1, width=math.nan, sigma=math.nan,
    )


def support_floor(p, R, plane, r1, r2, w, search) -> float:
    """The support floor [m] of one candidate (grasp point ``p (3,)``, frame ``R`` (columns
    axis, closing direction, normal), camera frame): :func:`jaxgrasp.geometry.support_floor`
    in float64; ``-inf`` without a plane (``plane`` None) or with ``Search.support == "off"``,
    ``+inf`` where the approach is below the allowed elevation."""
    if plane is None or search.support == "off":
        return -math.inf
    m = np.asarray(plane[:3], np.float64)
    mu, my, mn = (float(R[:, j] @ m) for j in range(3))
    floor, _ = geometry.support_floor(float(p @ m + plane[3]), mu, my, mn, r1, r2, w, search.support_clearance,
                                      math.sin(math.radians(search.min_elevation_deg)), search.finger_thickness,
                                      search.hand_behind, search.wrist_radius, xp=np)
    return float(floor)


def _plane_array(plane):
    """A validated ``(4,)`` float64 plane ``(m, d)`` (unit ``m``) or None."""
    if plane is None:
        return None
    p = np.asarray(plane, np.float64).ravel()
    if p.shape == (4,) and not np.any(p != 0):
        return None
    if p.shape != (4,) or not np.all(np.isfinite(p)) or not np.linalg.norm(p[:3]) > 1e-12:
        raise InputError(f"plane: expected (m_x, m_y, m_z, d) with a non-zero normal, got {np.asarray(plane).tolist()}")
    return p / np.linalg.norm(p[:3])


def evaluate_candidate(points, normals, unseen, i, k, r1, r2, w, search=None, *, u0=None,
                       centre: str = "points", plane=None) -> dict:
    """Evaluate one candidate (grasp point ``i``, axis angle ``k``, gripper ``(r1, r2, w)``).

    Args:
      points: ``(N, 3)`` seen object points ``P`` [m], camera frame, real points only.
      normals: ``(N, 3)`` unit normals, oriented towards the camera.
      unseen: ``(U, 3)`` unseen points [m] (``U`` may be 0; None means none).
      i: grasp point index in ``[0, N)``.
      k: axis angle index in ``[0, K)``, ``K = search.num_angles``.
      r1, r2, w: gripper inner radius, outer radius, width [m] (``0 < r1 < r2``, ``w > 0``).
      search: :class:`jaxgrasp.types.Search` (default ``Search()``).
      u0: optional precomputed :func:`first_axis` for ``(i, r1)`` (a cache; same result).
      centre: ``"points"`` (default): ``z_c`` by :func:`centre_all_points`; ``"hull"``: by
        :func:`centre_hull` over the band points' hull (the same value; slower).
      plane: ``(4,)`` support plane ``(m, d)`` (unit ``m`` towards the camera, ``m . p + d`` the
        height above it, as ``ObjectCloud.plane``) or None.

    Returns:
      dict with ``reason`` (int reason code: :class:`Reason` or a registered rule's),
      ``flags`` (int: bit ``i`` for point rule ``i`` of :func:`jaxgrasp.rules.point_rules`),
      ``collide_fingers``, ``collide_corridor`` (bool: the first two bits), ``z_c`` [m] (nan
      without band points; raised by ``lift`` [m]), ``centre`` ``(3,)`` [m] and ``axis`` ``(3,)`` (camera frame),
      ``n_grasped`` (int), ``width`` [m] (0 if empty) and ``sigma`` [rad] (-1, nan and nan where
      not scored; see the module's conventions).
    """
    search = Search.or_default(search)
    P = _points_array("points", points)
    Nrm = _points_array("normals", normals)
    if Nrm.shape != P.shape:
        raise InputError(f"normals: shape {Nrm.shape} must equal points' {P.shape}")
    U = np.zeros((0, 3)) if unseen is None else _points_array("unseen", unseen, allow_empty=True)
    i = _check_index("i", i, P.shape[0])
    k = _check_index("k", k, search.num_angles)
    r1, r2, w = _gripper_floats(r1, r2, w)
    _check_centre(centre)
    return _candidate(P, Nrm, U, i, k, r1, r2, w, search, u0, centre, _plane_array(plane))


def _check_centre(centre) -> None:
    if centre not in ("points", "hull"):
        raise InputError(f"centre: must be 'points' or 'hull', got {centre!r}")


def _candidate(P, Nrm, U, i, k, r1, r2, w, search, u0, centre="points", plane=None) -> dict:
    """:func:`evaluate_candidate` on validated float64 inputs."""
    eps = search.eps

    p, n = P[i], Nrm[i]
    if u0 is None:
        u0 = first_axis(P, n, i, r1)
    R = candidate_frame(u0, n, k, search.angle_step)
    axis = R[:, 0].copy()
    qp = (P - p) @ R  # (N, 3) local coordinates
    qu = (U - p) @ R
    slab_p = np.abs(qp[:, 0]) <= w / 2
    slab_u = np.abs(qu[:, 0]) <= w / 2
    sp, su = qp[slab_p], qu[slab_u]

    # section 4: centre (first contact) over the centre set
    cset = np.concatenate([sp, su]) if search.unseen_in_centre else sp
    if centre == "hull":
        z_c = centre_hull(cset[:, 1], cset[:, 2], r1).z_c
    else:
        z_c = centre_all_points(cset[:, 1], cset[:, 2], r1)
    floor = support_floor(p, R, plane, r1, r2, w, search)
    below = floor == math.inf
    if math.isnan(z_c):
        return _empty_result(Reason.APPROACH_BELOW if below else Reason.NO_BAND_POINTS, math.nan,
                             np.full(3, math.nan), axis)
    contact = z_c
    if search.support == "lift" and math.isfinite(floor) and floor - contact <= search.max_lift:
        z_c = max(z_c, floor)
    if not math.isfinite(floor):
        hits = False
    elif search.support == "reject":
        hits = floor > contact
    else:
        hits = search.support == "lift" and floor - contact > search.max_lift
    centre = p + z_c * n

    # section 5: collision (P and U always)
    allq = np.concatenate([sp, su])
    y, z = allq[:, 1], allq[:, 2]
    rho = np.sqrt(y * y + (z - z_c) ** 2)
    shadow = (np.abs(y) < r1) & (z < z_c)
    fingers = bool(np.any((rho > r1 + eps) & (rho <= r2) & ~shadow))
    ay = np.abs(y)
    corridor = bool(np.any((ay > r1) & (ay <= r2) & (z >= z_c)))
    palm = bool(np.any((ay <= r1) & (z > z_c) & (rho > r2)))
    hit = {"fingers_collide": fingers, "corridor_collides": corridor, "palm_collides": palm}
    every = np.concatenate([qp, qu])
    for rule in rules.point_rules():
        if rule.name not in hit:  # a registered rule: its mask on every point, unpruned
            mask = rule.mask(every[:, 0], every[:, 1], every[:, 2], np.ones(len(every), bool), z_c, r1, r2, w, eps)
            hit[rule.name] = bool(np.any(mask))

    # section 6: grasped set (P only) and force balance
    rho_p = np.sqrt(sp[:, 1] ** 2 + (sp[:, 2] - z_c) ** 2)
    keep = rho_p <= r1 + eps
    if search.reach_contacts:  # the fingers' reach (ALGORITHM.md 6c)
        keep &= geometry.in_reach(sp[:, 1], sp[:, 2] - z_c, r1, r2, search.finger_thickness, xp=np)
    g = sp[keep]
    n_grasped = int(g.shape[0])
    width = float(g[:, 1].max() - g[:, 1].min()) if n_grasped else 0.0
    sigma, occupied = slice_fit(g[:, 0], g[:, 1], w, search.slice_step)

    # the rules in precedence order (padding and band points are settled above)
    reason, rejected = Reason.OK, False
    stages = {Reason.APPROACH_BELOW: below, Reason.HITS_SUPPORT: hits}
    for rule in rules.table():
        if rule.is_point_rule and hit[rule.name] and rule.active(search):
            reason, rejected = rule.code, True
            break
        if stages.get(rule.code, False):
            reason, rejected = rule.code, True
            break
        if rule.code == Reason.TOO_FEW_SLICES and occupied < 2:
            reason = rule.code
            break
        if rule.code == Reason.UNBALANCED and sigma > math.radians(search.max_sigma_deg):
            reason = rule.code
            break
    if rejected and not search.score_all:
        sigma, n_grasped, width = math.nan, -1, math.nan
    flags = sum(1 << i for i, rule in enumerate(rules.point_rules()) if hit[rule.name])
    return dict(
        reason=int(reason), flags=flags, collide_fingers=fingers, collide_corridor=corridor, z_c=float(z_c),
        lift=float(z_c - contact), centre=centre, axis=axis, n_grasped=n_grasped, width=width, sigma=float(sigma),
    )


# --------------------------------------------------------------------------------------------
# all candidates


def _cloud_arrays(cloud):
    if isinstance(cloud, ObjectCloud):
        return cloud.valid_points(), cloud.valid_normals(), cloud.valid_unseen()

    if isinstance(cloud, (tuple, list)) and len(cloud) in (2, 3):
        pts = _points_array("points", cloud[0])
        nrm = _points_array("normals", cloud[1])
        if nrm.shape != pts.shape:
            raise InputError(f"normals: shape {nrm.shape} must equal points' {pts.shape}")
        uns = cloud[2] if len(cloud) == 3 and cloud[2] is not None else np.zeros((0, 3))
        return pts, nrm, _points_array("unseen", uns, allow_empty=True)
    raise InputError(
        "cloud: must be an ObjectCloud or a tuple (points (N, 3), normals (N, 3)[, unseen (U, 3)]), "
        f"got {type(cloud).__name__}"
    )


def _grippers(gripper) -> list[tuple[float, float, float]]:
    if isinstance(gripper, Gripper):
        g = gripper.batched()
        r1, r2, w = (np.asarray(getattr(g, a), dtype=np.float64) for a in ("r1", "r2", "w"))
        return [_gripper_floats(a, b, c) for a, b, c in zip(r1, r2, w)]
    try:
        r1, r2, w = gripper
    except (TypeError, ValueError):
        raise InputError(
            f"gripper: must be a Gripper or a tuple (r1, r2, w) [m], got {type(gripper).__name__}"
        ) from None
    return [_gripper_floats(r1, r2, w)]


def neighbour_hit(centre, axis, normal, r2: float, w: float, obstacles, search=None) -> bool:
    """Whether an obstacle point ``obstacles (n, 3)`` [m] lies in the hand's path of one
    candidate (centre ``(3,)`` [m], unit axis and normal ``(3,)``, camera frame; ALGORITHM.md
    6d, :func:`jaxgrasp.geometry.in_hand_path`), float64."""
    search = Search.or_default(search)
    O = np.asarray(obstacles, np.float64).reshape(-1, 3)
    if not len(O):
        return False
    c, x, z = (np.asarray(v, np.float64).reshape(3) for v in (centre, axis, normal))
    y = np.cross(z, x)
    d = O - c
    return bool(np.any(geometry.in_hand_path(d @ x, d @ y, d @ z, float(r2), float(w), float(search.wrist_radius),
                                             float(search.neighbour_clearance), xp=np)))


def evaluate(cloud, gripper, search=None, indices=None, *, centre: str = "points", plane="cloud",
             obstacles=None) -> Candidates:
    """Evaluate every candidate with the reference, one at a time.

    Args:
      cloud: an :class:`ObjectCloud` (its real points, normals and unseen points are used) or a
        tuple ``(points (N, 3), normals (N, 3)[, unseen (U, 3)])`` [m], camera frame.
      gripper: a :class:`Gripper` of any batch shape (flattened to ``(G,)``) or ``(r1, r2, w)``.
      search: :class:`Search` (default ``Search()``); ``K = search.num_angles``.
      indices: ``(M,)`` grasp point indices into the real points (default: all).
      centre: ``"points"`` or ``"hull"`` as in :func:`evaluate_candidate`.
      plane: the support plane ``(4,)`` or None; ``"cloud"`` (default): an
        :class:`ObjectCloud`'s own ``plane`` (none for a tuple).
      obstacles: the other objects' points ``(n, 3)`` [m] (or a
        :class:`jaxgrasp.neighbours.Obstacles`), or None: a candidate that passes every other
        rule is ``hits_neighbour`` where :func:`neighbour_hit` (ALGORITHM.md 6d).

    Returns:
      :class:`Candidates` whose leaves are numpy arrays (float64): ``reason`` etc. ``(G, M, K)``,
      ``centre``/``axis`` ``(G, M, K, 3)``, ``normal`` ``(M, 3)``, ``point_index`` ``(M,)``,
      ``angles`` ``(K,)``; ``gripper`` is the :class:`Gripper` of shape ``(G,)``.
    """
    search = Search.or_default(search)
    _check_centre(centre)
    P, Nrm, U = _cloud_arrays(cloud)
    if isinstance(plane, str) and plane == "cloud":
        plane = np.asarray(cloud.plane, np.float64) if isinstance(cloud, ObjectCloud) and cloud.has_plane else None
    plane = _plane_array(plane)
    grippers = _grippers(gripper)
    if obstacles is None:
        O = np.zeros((0, 3))
    else:  # the kernel's obstacle set (thinned as jaxgrasp.neighbours.Obstacles.create thins it)
        from .neighbours import Obstacles

        O = (obstacles if isinstance(obstacles, Obstacles)
             else Obstacles.create(_points_array("obstacles", obstacles, True))).valid_points()
    n = P.shape[0]
    if indices is None:
        idx = np.arange(n)
    else:
        idx = np.asarray(indices)
        if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
            raise InputError(f"indices: must be a 1-D integer array, got shape {idx.shape} dtype {idx.dtype}")
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise InputError(f"indices: must lie in [0, {n - 1}], got range [{idx.min()}, {idx.max()}]")
    G, M, K = len(grippers), idx.size, search.num_angles
    out = dict(
        reason=np.zeros((G, M, K), np.int32),
        flags=np.zeros((G, M, K), np.int32),
        z_c=np.zeros((G, M, K)),
        lift=np.zeros((G, M, K)),
        centre=np.zeros((G, M, K, 3)),
        axis=np.zeros((G, M, K, 3)),
        n_grasped=np.zeros((G, M, K), np.int32),
        width=np.zeros((G, M, K)),
        sigma=np.zeros((G, M, K)),
    )
    for g, (r1, r2, w) in enumerate(grippers):
        for m, i in enumerate(idx):
            u0 = first_axis(P, Nrm[i], int(i), r1)
            for k in range(K):
                res = _candidate(P, Nrm, U, int(i), k, r1, r2, w, search, u0, centre, plane)
                if len(O) and res["reason"] == Reason.OK and neighbour_hit(
                        res["centre"], res["axis"], Nrm[i], r2, w, O, search):
                    res = {**res, "reason": int(Reason.HITS_NEIGHBOUR)}
                for key, arr in out.items():
                    arr[g, m, k] = res[key]
    gr = np.asarray(grippers, dtype=np.float64).reshape(G, 3)
    return Candidates(
        **out,
        normal=Nrm[idx].copy(),
        point_index=idx.astype(np.int32),
        angles=search.angles,
        object_centre=geometry.object_centre(P, np.ones(len(P), bool), np.zeros(4) if plane is None else plane, xp=np),
        gripper=Gripper(gr[:, 0], gr[:, 1], gr[:, 2]),
    )
