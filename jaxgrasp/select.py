"""Choosing grasps from :class:`~jaxgrasp.types.Candidates` (numpy, on the host).

The ranking (ALGORITHM.md 6c, ``Search.rank``) orders the feasible (reason OK) candidates:

* ``"paper"``: ascending ``sigma_s``, ties to the lowest flattened ``(g, m, k)`` index
  (ALGORITHM.md 6);
* ``"centred"`` (default): the candidates whose ``sigma_s`` lies within
  ``Search.rank_sigma_tol_deg`` of the smallest, that grasp at least
  ``Search.rank_min_grasped`` of the largest grasped count, and whose grasped width lies within
  ``Search.rank_width_tol`` of the narrowest feasible one at their grasp point come first; within each of the
  two tiers, approaches that are neither near-horizontal nor near-vertical (elevation above
  the table strictly inside ``Search.rank_oblique_deg``, when the cloud has a plane) go last;
  then the grasp centre nearest the object's estimated centre of mass (:func:`object_centre`,
  ``Search.rank_centre``) first,
  then ascending ``sigma_s``, then the lowest index.

With an arm (:class:`jaxgrasp.reach.Arm`) :func:`best` and :func:`top_k` return the best
*reachable* ones (:func:`reachable_ranking`). Everything is deterministic. Poses are built in
float64 from the candidates' axis, normal and centre (camera frame, metres).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import InputError
from .rules import Reason
from .types import Candidates, Grasp, Search

__all__ = ["best", "top_k", "choose", "best_per_gripper", "to_grasp", "ranking", "reachable_ranking", "object_centre",
           "reference", "Reference", "object_volume", "NEAR_UNSEEN", "COLUMN_CELL", "CARVE_MARGIN"]

NEAR_UNSEEN = 0.05
"""[m] unseen points within this distance of a seen point count towards :func:`object_centre`
(measured on the 42 development objects, one view each: median horizontal error 4.0 mm, 90th
percentile 16 mm; seen points alone 18 / 25 mm, every unseen point 17 / 44 mm)."""

COLUMN_CELL = 0.005
"""[m] the side of the square columns (and the height of their voxels) of the ``"columns"``
centre (:func:`object_centre`): about the unseen points' spacing (4 mm), so that a column holds
a point where the object stands."""

CARVE_MARGIN = 0.01
"""[m] a voxel of the ``"columns"`` centre is carved away where the camera saw through it: where
it lies nearer the camera than the nearest seen point in its direction by more than this (two
voxels: the seen surface's own voxels, and the sensor's noise, stay)."""


def object_centre(cloud, method: str = "columns") -> np.ndarray:
    """``(3,)`` an estimate of the object's centre of mass [m], camera frame, for the ranking
    (ALGORITHM.md 6c), from the seen points and the unseen points within :data:`NEAR_UNSEEN` of
    a seen point (the hidden back of the object, not the far end of the shadow rays).

    ``method`` (``Search.rank_centre``): ``"columns"`` (default), with a support plane, the
    centroid of the solid that fills every :data:`COLUMN_CELL` square column of the plane from
    the table up to the highest of those points in it, less the voxels the camera saw through
    (nearer it than the seen surface in their direction: the space under an overhang that the
    view looks into): an object of uniform density standing on the table, so a thick part
    outweighs a thin one of the same footprint, as its mass does; ``"mean"``: the mean of those
    points, moved along the plane's normal to half the highest seen point's height above it.
    Without a plane (or with every point on it) both are the points' mean.
    ``cloud``: an :class:`jaxgrasp.ObjectCloud`."""
    if method not in ("columns", "mean"):
        raise InputError(f"method: must be 'columns' or 'mean', got {method!r}")
    P = np.asarray(cloud.valid_points(), np.float64)
    X = _solid_points(cloud)
    mean = X.mean(0)
    plane = np.asarray(cloud.plane, np.float64)
    if not np.any(plane != 0):
        return mean
    m, d0 = plane[:3], plane[3]
    if method == "columns":
        centre = _column_centroid(X, m, d0, P, np.asarray(cloud.camera, np.float64))
        if centre is not None:
            return centre
    top = float(np.max(P @ m + d0))
    return mean + (0.5 * top - (mean @ m + d0)) * m


def _solid_points(cloud) -> np.ndarray:
    """``(n, 3)`` the seen points and the unseen points within :data:`NEAR_UNSEEN` of a seen one
    [m], camera frame (the points :func:`object_centre` and :func:`object_volume` use)."""
    from scipy.spatial import cKDTree

    P = np.asarray(cloud.valid_points(), np.float64)
    U = np.asarray(cloud.valid_unseen(), np.float64)
    if len(U):
        d, _ = cKDTree(P).query(U, distance_upper_bound=NEAR_UNSEEN)
        U = U[np.isfinite(d)]
    return np.concatenate([P, U])


def object_volume(cloud) -> float:
    """An estimate of the object's volume [m^3]: the volume of the carved column solid whose
    centroid is :func:`object_centre`'s ``"columns"`` estimate (its voxels, each
    :data:`COLUMN_CELL` cubed). The solid is the object's envelope as seen from above, filled
    down to the table: a hollow object (a mug, a bowl) counts as full. 0.0 without a support
    plane (or with every point on it): there is no table to fill down to.
    ``cloud``: an :class:`jaxgrasp.ObjectCloud`."""
    voxels = _carved_solid(cloud)
    return 0.0 if voxels is None else float(len(voxels) * COLUMN_CELL ** 3)


def _carved_solid(cloud) -> np.ndarray | None:
    """The voxel centres ``(v, 3)`` [m] of a cloud's carved column solid (:func:`_column_solid`
    of :func:`_solid_points` over its support plane, carved by its seen points' rays); None
    without a plane or when every height is 0."""
    plane = np.asarray(cloud.plane, np.float64)
    if not np.any(plane != 0):
        return None
    P = np.asarray(cloud.valid_points(), np.float64)
    return _column_solid(_solid_points(cloud), plane[:3], plane[3], P, np.asarray(cloud.camera, np.float64))


def _column_centroid(X: np.ndarray, m: np.ndarray, d0: float, seen: np.ndarray | None = None,
                     camera: np.ndarray | None = None) -> np.ndarray | None:
    """The centroid ``(3,)`` [m] of :func:`_column_solid`'s voxels (same arguments); None when
    every height is 0."""
    voxels = _column_solid(X, m, d0, seen, camera)
    return None if voxels is None else voxels.mean(0)


def _column_solid(X: np.ndarray, m: np.ndarray, d0: float, seen: np.ndarray | None = None,
                  camera: np.ndarray | None = None) -> np.ndarray | None:
    """The voxel centres ``(v, 3)`` [m] of the column solid of ``(n, 3)`` points over the plane
    ``m . p + d0 = 0`` (unit ``m`` towards the points), carved by the rays of the ``(k, 3)``
    ``seen`` points from ``camera`` ``(3,)`` (both or neither; ALGORITHM.md 6c): on a grid of
    :data:`COLUMN_CELL` squares of the plane, each cell's column reaches from the plane to the
    greatest height ``h`` of the points in it (heights below the plane count 0) and is cut into
    ``max(1, round(h / s))`` voxels of height ``s = COLUMN_CELL`` (centres at ``(k + 1/2) s``, at
    most ``h``); a voxel nearer the camera than the nearest seen point in its direction (an
    angular bin of ``s`` at the seen points' mean distance) by more than :data:`CARVE_MARGIN`
    lies where the camera saw through, and is removed (all of them kept if that would remove
    every one). None when every height is 0."""
    s = COLUMN_CELL
    a = np.cross(m, (1.0, 0.0, 0.0) if abs(m[0]) < 0.9 else (0.0, 1.0, 0.0))
    a /= np.linalg.norm(a)
    b = np.cross(m, a)
    h = np.maximum(X @ m + d0, 0.0)
    cell = np.floor(np.stack([X @ a, X @ b], axis=1) / s).astype(np.int64)
    keys, inverse = np.unique(cell, axis=0, return_inverse=True)
    height = np.zeros(len(keys))
    np.maximum.at(height, inverse.reshape(-1), h)
    if not np.any(height > 0.0):
        return None
    layers = np.maximum(np.round(height / s).astype(np.int64), 1)
    column = np.repeat(np.arange(len(keys)), layers)
    level = np.arange(column.size) - np.repeat(np.cumsum(layers) - layers, layers)
    uv = (keys[column] + 0.5) * s
    up = np.minimum((level + 0.5) * s, height[column])
    voxels = uv[:, :1] * a + uv[:, 1:] * b + (up - d0)[:, None] * m
    if seen is None or not len(seen):
        return voxels
    o = np.asarray(camera, np.float64)
    view = (seen - o).mean(0)
    view /= np.linalg.norm(view)
    e1 = np.cross(view, m if abs(view @ m) < 0.99 else a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(view, e1)
    step = s / float(np.linalg.norm(seen - o, axis=1).mean())  # [rad] s at the object's distance

    def bins(q):
        r = q - o
        depth = r @ view
        ok = depth > 1e-9
        t = np.stack([r @ e1, r @ e2], axis=1) / np.where(ok, depth, 1.0)[:, None]
        return np.floor(t / step).astype(np.int64), np.linalg.norm(r, axis=1), ok

    kp, dp, okp = bins(seen)
    kv, dv, okv = bins(voxels)
    both = np.concatenate([kp[okp], kv])
    uniq, idx = np.unique(both, axis=0, return_inverse=True)
    idx = idx.reshape(-1)
    nearest = np.full(len(uniq), np.inf)
    np.minimum.at(nearest, idx[:int(okp.sum())], dp[okp])
    through = okv & (dv < nearest[idx[int(okp.sum()):]] - CARVE_MARGIN)
    kept = voxels[~through]
    return kept if len(kept) else voxels


def _rule(search) -> tuple[str, float]:
    search = Search.or_default(search)
    return (search.rank, float(np.radians(search.rank_sigma_tol_deg)), float(search.rank_min_grasped),
            tuple(float(v) for v in search.rank_oblique_deg), float(search.rank_centre_step),
            float(search.rank_width_tol))


class Reference(NamedTuple):
    """What the centred ranking measures a candidate against (camera frame): the object's
    centre ``(3,)`` [m] and the table's up direction ``(3,)`` (unit; None without a plane); and
    the object's estimated volume [m^3] (:func:`object_volume`; 0.0: not estimated), which the
    chosen grasps carry (:attr:`jaxgrasp.Grasp.volume`) for the grip force."""

    centre: np.ndarray
    up: np.ndarray | None = None
    volume: float = 0.0


def reference(cloud, search: Search | None = None) -> Reference:
    """The :class:`Reference` of an :class:`jaxgrasp.ObjectCloud`: :func:`object_centre` (by
    ``search.rank_centre``, default ``Search()``'s), the support plane's normal (None when
    the cloud has none) and :func:`object_volume`."""
    search = Search.or_default(search)
    plane = np.asarray(cloud.plane, np.float64)
    if search.rank_centre == "columns":  # centre and volume of one solid
        voxels = _carved_solid(cloud)
        if voxels is not None:
            return Reference(voxels.mean(0), plane[:3].copy(), float(len(voxels) * COLUMN_CELL ** 3))
    return Reference(object_centre(cloud, search.rank_centre), plane[:3].copy() if np.any(plane != 0) else None,
                     object_volume(cloud))


def ranking(c: Candidates, search: Search | None = None, centre=None) -> np.ndarray:
    """Flattened ``(g, m, k)`` indices of every feasible candidate, best first, by the rule
    ``search.rank`` (module docstring; default ``Search()``'s). Shape ``(F,)`` for ``F``
    feasible candidates. ``centre``: what ``"centred"`` measures against: a
    :class:`Reference` (:func:`reference` of the cloud: centre and the table's up direction),
    or the object's centre ``(3,)`` [m] alone (camera frame), or None: ``c.object_centre``
    (the kernel's estimate from the seen points) and no up direction."""
    rank, tol, frac, (lo, hi), step, wtol = _rule(search)
    reason = np.asarray(c.reason).ravel()
    sigma = np.asarray(c.sigma, dtype=np.float64).ravel()
    feasible = np.nonzero((reason == Reason.OK) & np.isfinite(sigma))[0]
    s = sigma[feasible]
    if rank == "paper" or not feasible.size:
        return feasible[np.lexsort((feasible, s))]
    G, M, K = c.shape
    ref = centre if isinstance(centre, Reference) else Reference(c.object_centre if centre is None else centre)
    centre_c = np.asarray(c.centre, np.float64).reshape(-1, 3)[feasible]
    dist = np.linalg.norm(centre_c - np.asarray(ref.centre, np.float64).reshape(1, 3), axis=1)
    if step > 0:
        dist = np.floor(dist / step)
    n = np.asarray(c.n_grasped).ravel()[feasible]
    tier = (s > s.min() + tol) | (n < frac * n.max())
    if wtol < 1.0:  # not the narrowest chord at its grasp point (same gripper, any axis angle)
        width = np.asarray(c.width, np.float64).ravel()[feasible]
        point = feasible // K  # the (g, m) of each candidate
        narrowest = np.full(G * M, np.inf)
        np.minimum.at(narrowest, point, width)
        tier |= width > narrowest[point] + wtol
    if ref.up is None:
        oblique = np.zeros(feasible.size, bool)
    else:  # the approach's elevation above the table: asin(n . up) (approach along -n)
        m_of = (feasible % (M * K)) // K
        elev = np.degrees(np.arcsin(np.clip(np.asarray(c.normal, np.float64)[m_of] @ np.asarray(ref.up, np.float64),
                                            -1.0, 1.0)))
        oblique = (elev > lo) & (elev < hi)
    return feasible[np.lexsort((feasible, s, dist, oblique, tier))]


FIRST_CHUNK = 16
"""Candidates in the first IK batch of :func:`reachable_ranking` (later ones: ``chunk``): the
best-ranked few are usually reachable, and a batch of 16 solves in a quarter of the time of 64
(2-core CPU: about 15 ms against 60 ms). The result does not depend on it."""


def reachable_ranking(c: Candidates, arm, k: int | None = None, chunk: int = 64, order=None,
                      search: Search | None = None, centre=None):
    """``(order, candidates)``: the first ``k`` (default: every) feasible candidates of
    ``order`` (default :func:`ranking` by ``search``) that ``arm`` (a :class:`jaxgrasp.reach.Arm`) can reach,
    best first, and ``c`` with the reason ``unreachable`` on those found unreachable on the
    way (ALGORITHM.md 6b). The ranking is walked in batches (one IK batch each: the first of
    :data:`FIRST_CHUNK` or ``k``, then of ``chunk``) until ``k`` reachable ones are found;
    candidates after that keep their reason."""
    from .reach import mark_unreachable

    if k is not None and (isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1):
        raise InputError(f"k: must be an integer >= 1 or None, got {k!r}")
    order = ranking(c, search, centre) if order is None else np.asarray(order, np.int64)
    found: list[np.ndarray] = []
    n = start = 0
    size = min(chunk, max(FIRST_CHUNK, k or 0))  # the first batch small: the best few are usually reachable
    while start < order.size:
        part = order[start:start + size]
        c, ok = mark_unreachable(c, part, arm)
        found.append(part[ok])
        n += int(ok.sum())
        start += size
        size = chunk
        if k is not None and n >= k:
            break
    out = np.concatenate(found) if found else np.zeros(0, np.int64)
    return (out if k is None else out[:k]), c


def to_grasp(c: Candidates, flat_index: int, volume: float = 0.0) -> Grasp:
    """The :class:`Grasp` of candidate ``flat_index`` (into the flattened ``(G, M, K)`` axes);
    ``volume``: the object's estimated volume it carries [m^3] (:attr:`Grasp.volume`)."""
    G, M, K = c.shape
    if not 0 <= int(flat_index) < G * M * K:
        raise InputError(f"flat_index: must lie in [0, {G * M * K}), got {flat_index}")
    g, m, k = (int(v) for v in np.unravel_index(int(flat_index), (G, M, K)))
    # read on the host: indexing a jax array runs (and, in a fresh process, compiles) an XLA
    # gather per field; np.asarray keeps one host copy per array (jax caches it)
    at = lambda a, *i: np.asarray(a)[i]  # noqa: E731
    axis = np.asarray(at(c.axis, g, m, k), np.float64)
    z = np.asarray(at(c.normal, m), np.float64)
    y = np.cross(z, axis)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = axis, y, z
    pose[:3, 3] = np.asarray(at(c.centre, g, m, k), np.float64)
    gr = c.gripper
    return Grasp(
        pose=pose,
        sigma=float(at(c.sigma, g, m, k)),
        z_c=float(at(c.z_c, g, m, k)),
        width=float(at(c.width, g, m, k)),
        n_grasped=int(at(c.n_grasped, g, m, k)),
        gripper=(float(at(gr.r1, g)), float(at(gr.r2, g)), float(at(gr.w, g))),
        index=(g, m, k),
        point_index=int(at(c.point_index, m)),
        angle=float(at(c.angles, k)),
        lift=float(at(c.lift, g, m, k)),
        volume=float(volume),
    )


def best(c: Candidates, arm=None, search: Search | None = None, centre=None) -> Grasp | None:
    """The best feasible grasp over every gripper, grasp point and angle by the ranking of
    ``search`` (:func:`ranking`); None if none is. With ``arm`` (a :class:`jaxgrasp.reach.Arm`):
    the best one the arm can reach. ``centre``: see :func:`ranking`."""
    grasps, _ = choose(c, 1, arm, search, centre)
    return grasps[0] if grasps else None


def top_k(c: Candidates, k: int, arm=None, search: Search | None = None, centre=None) -> list[Grasp]:
    """The ``k`` best feasible grasps (fewer if fewer are feasible), best first by the ranking
    of ``search``; with ``arm``, the ``k`` best reachable ones (:func:`choose`)."""
    return choose(c, k, arm, search, centre)[0]


def choose(c: Candidates, k: int = 1, arm=None, search: Search | None = None, centre=None):
    """``(grasps, candidates)``: the :func:`top_k` grasps and ``c`` with the reason
    ``unreachable`` on the candidates found unreachable on the way (``c`` itself without an
    arm), so that ``counts()`` reports them. The grasps carry the object volume of ``centre``
    where it is a :class:`Reference` (:attr:`jaxgrasp.Grasp.volume`)."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InputError(f"k: must be an integer >= 1, got {k!r}")
    vol = _volume(centre)
    if arm is None:
        return [to_grasp(c, int(i), vol) for i in ranking(c, search, centre)[:k]], c
    order, marked = reachable_ranking(c, arm, k, search=search, centre=centre)
    return [to_grasp(marked, int(i), vol) for i in order], marked


def _volume(centre) -> float:
    """The object volume [m^3] a :class:`Reference` carries (0.0 for a bare centre or None)."""
    return float(centre.volume) if isinstance(centre, Reference) else 0.0


def best_per_gripper(c: Candidates, search: Search | None = None, centre=None) -> list[Grasp | None]:
    """For each gripper ``g`` of a sweep (``G`` of them), its best feasible grasp (None where it
    has none): the rule of :func:`best` within each gripper, ``index`` into the whole ``c``."""
    G = c.shape[0]
    per = c.size // max(G, 1)
    out: list[Grasp | None] = [None] * G
    for g in range(G):  # each gripper ranked on its own (the tiers are relative to its candidates)
        order = ranking(c[g], search, centre)
        if order.size:
            out[g] = to_grasp(c, g * per + int(order[0]), _volume(centre))
    return out
