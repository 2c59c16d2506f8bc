"""The batched cylinder-grasp evaluator (ALGORITHM.md sections 3 to 7). jax and numpy only.

Every candidate is a (gripper ``g``, grasp point ``i``, axis angle ``k``) triple. The maths is
written for **one candidate** (:func:`_first_axis`, :func:`_centre_part`,
:func:`_collision_part`, :func:`_slices_part`, :func:`_force_balance`) and batched with
``jax.vmap`` in one place (:func:`_group`); the whole evaluation is one ``jax.jit``.

Doing exactly the same work with less:

* **Pruning, exact.** Every point that can influence a candidate of grasp point ``i`` lies in the
  slab ``|q_x| <= w/2`` and within ``|q_y| <= r2 + eps``, so within the tangential distance
  ``R = sqrt((w/2)^2 + (r2 + eps)^2)`` of the normal line through ``p_i``, whatever the axis
  angle; and since the grasp point bounds the centre from below (``z_c >= -r1``), no point lower
  than ``r1 + r2 + eps`` below it along the normal matters (:func:`_reach`). The cloud is sorted
  along a Morton curve into blocks of :data:`BLOCK` points with bounding spheres
  (:func:`_blocks`); each group of nearby grasp points gathers the blocks whose sphere can reach
  them (a static capacity, the largest count with headroom: nothing is ever dropped, and the
  kernel reports its need so that a plan reused for a new cloud is checked).
* **Inner points.** First contact, the first axis and the grasped set only involve points
  within ``sqrt((w/2)^2 + (r1 + eps)^2)`` of the normal line and at most ``2 r1 + eps`` below:
  those blocks come first, and only the collision pass reads the rest.
* **Tiles.** The passes walk a group's gathered points a tile at a time: on a CPU as many tiles
  as the group's own count needs (no work on padding), on a GPU a static loop.
* **One change of frame per grasp point.** The K axes of a grasp point share its tangent basis
  ``(u_0, n x u_0)``: each axis is a 2D rotation of the tangential coordinates ``(a, b)``.
* **Few reductions.** First contact is one masked max; the fingers and corridor tests are one
  int32 sum with both counts packed; no (candidate x point) array outlives a tile.
* **Scoring only what can win.** The grasped set and the slice pass run only on candidates
  that passed the collision tests (or all with band points when ``Search.score_all``),
  compacted into fixed-size batches by a ``while_loop``.
* **Bounded memory.** Grasp points are processed in chunks (``lax.map``) sized from
  ``Search.memory_budget_mb``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InputError
from .types import Candidates, Gripper, ObjectCloud, Reason, Search, bucket_size

__all__ = ["evaluate", "Plan", "plan_sizes", "evaluate_planned", "evaluate_sharded", "device_mesh", "neighbour_counts"]


# ----------------------------------------------------------------------------- static sizes


class Plan(NamedTuple):
    """Static sizes of one compiled kernel (all Python ints and bools).

    Attributes:
      num_angles: K, axes per grasp point.
      num_slices: S, slice capacity per candidate (>= ceil(w / ds) for every gripper).
      capacity: P, gathered points per group of grasp points (>= the largest union count; a
        multiple of ``tile``).
      group: grasp points that share one neighbour list (spatially sorted, so they overlap).
      groups_per_chunk: groups evaluated together per ``lax.map`` step (vmapped).
      score_batch: candidates per step of the scoring loop (per group).
      num_grasp_points: M after internal padding (a multiple of ``group * groups_per_chunk``).
      tile: points per step of the passes over a group's gathered points.
      inner_capacity: how many of those (from the start, a multiple of ``tile``) the centre,
        first-axis and force-balance passes read: at least the largest inner count (see
        :func:`_reach`).
      moment_tile: points per step of the first-axis pass (its float sums depend on the order:
        a size independent of the gripper batch keeps sweeps equal to single calls; 0: ``tile``).
        ``capacity`` and ``inner_capacity`` are multiples of it too.
      dynamic_tiles: loop over ``ceil(count / tile)`` tiles, the group's own count (no work on
        padding: good on a CPU), instead of over all ``capacity / tile`` (a static loop: good on
        a GPU, where a data-dependent trip count costs a host round trip per step).
      scatter_slices: per-slice contact extremes by segment min/max (O(P) per candidate) instead
        of a dense (slices x points) masked reduction. Same results.
    """

    num_angles: int
    num_slices: int
    capacity: int
    group: int
    groups_per_chunk: int
    score_batch: int
    num_grasp_points: int
    tile: int
    inner_capacity: int = 0
    moment_tile: int = 0
    dynamic_tiles: bool = False
    scatter_slices: bool = False

    @property
    def chunk(self) -> int:
        """Grasp points per ``lax.map`` step."""
        return self.group * self.groups_per_chunk


def _round_up(x: int, m: int) -> int:
    return int(-(-int(x) // m) * m)


def _slices_needed(w: np.ndarray, ds: float) -> int:
    return int(np.max(np.ceil(np.asarray(w, np.float64) / ds - 1e-9)))


def _reach(g: Gripper, eps) -> jax.Array:
    """``(4,)`` pruning bounds covering every gripper of the batch, with a margin for rounding
    (pruning must never drop a point that matters):

    * the squared tangential radius ``(w/2)^2 + (r2 + eps)^2`` [m^2]: a point farther from the
      normal line lies outside every candidate's slab or beyond ``|q_y| <= r2 + eps``;
    * the depth ``r1 + r2 + eps`` [m]: a point lower than that below the grasp point along its
      normal (``q_z < -(r1 + r2 + eps)``) matters to none of its candidates, since the grasp
      point itself bounds the centre (``z_c >= -r1``), the fingers reach ``r2`` below the
      centre, and first contact, corridor and grasped set all lie higher;
    * the inner squared radius ``(w/2)^2 + (r1 + eps)^2`` and depth ``2 r1 + eps``: the only
      points that can be band points (``|q_y| <= r1``, and ``q_z >= z_c >= -r1`` to reach the
      maximum), grasped points (``rho <= r1 + eps`` about the centre) or neighbours of the first
      axis (within ``r1`` of the grasp point). The centre, first-axis and force-balance passes
      look at these "inner" points only; the collision pass at all.
    """
    m = 1 + 1e-3
    r2 = jnp.max((0.5 * g.w) ** 2 + (g.r2 + eps) ** 2) * m + 1e-8
    depth = jnp.max(g.r1 + g.r2 + eps) * m + 1e-5
    r2_in = jnp.max((0.5 * g.w) ** 2 + (g.r1 + eps) ** 2) * m + 1e-8
    depth_in = jnp.max(2 * g.r1 + eps) * m + 1e-5
    return jnp.stack([r2, depth, r2_in, depth_in])


@jax.jit
def _counts(points, normals, idx, xyz, xvalid, xseen, reach):
    """``(M / m, 2)`` size of the union neighbourhood of each group of grasp points ``idx (M/m,
    m)`` in points of whole blocks (:func:`_blocks`): all, and the inner ones (see
    :func:`_reach`)."""
    blk = _blocks(xyz, xvalid, xseen)

    def one(rows):
        near, inner = _relevant_blocks(blk, points[rows], normals[rows], reach)
        keep = jnp.any(near, axis=0)
        return jnp.stack([jnp.sum(keep), jnp.sum(keep & jnp.any(inner, axis=0))]) * BLOCK

    return jax.lax.map(one, idx, batch_size=64)  # vmapped 64 groups at a time (few launches on a GPU)


def _extended(cloud: ObjectCloud):
    """All points the kernel looks at: object points then unseen points then one dummy row.

    Returns ``xyz (N + U + 1, 3)``, ``valid``, ``seen`` (object point) masks ``(N + U + 1,)``.
    """
    xyz = jnp.concatenate([cloud.points, cloud.unseen, jnp.zeros((1, 3), cloud.points.dtype)])
    valid = jnp.concatenate([cloud.mask, cloud.unseen_mask, jnp.zeros((1,), bool)])
    seen = jnp.concatenate(
        [jnp.ones(cloud.mask.shape, bool), jnp.zeros(cloud.unseen_mask.shape, bool), jnp.zeros((1,), bool)]
    )
    return xyz, valid, seen


def neighbour_counts(cloud: ObjectCloud, gripper: Gripper, search: Search, idx, group: int) -> np.ndarray:
    """Number of points (object and unseen, in whole blocks of :data:`BLOCK` spatially sorted
    points) that can lie within the pruning bounds of the normal lines of each group of
    ``group`` consecutive grasp points in ``idx (M,)``: shape ``(M / group,)``. This is the
    work per candidate after pruning."""
    return _both_counts(cloud, gripper, search, idx, group)[:, 0]


def _both_counts(cloud, gripper, search, idx, group) -> np.ndarray:
    """``(M / group, 2)``: :func:`neighbour_counts` and the inner counts (see :func:`_reach`)."""
    xyz, valid, seen = _extended(cloud)
    reach = _reach(gripper.batched(), search.eps).astype(cloud.points.dtype)
    rows = jnp.asarray(np.asarray(idx).reshape(-1, group))
    return np.asarray(_counts(cloud.points, cloud.normals, rows, xyz, valid, seen, reach))


GROUP = 16
"""Grasp points per shared neighbour list: 16 was fastest on this 2-core CPU (against 8 and 32)
and on an H100 (against 8 and 32), measured with ``python -m jaxgrasp.benchmarks.tune``."""


def plan_sizes(
    cloud: ObjectCloud,
    gripper: Gripper,
    search: Search,
    num_grasp_points: int,
    max_count: int,
    group: int,
    backend: str | None = None,
    max_inner: int | None = None,
) -> Plan:
    """Choose the static sizes for ``num_grasp_points`` grasp points (a multiple of ``group``)
    whose largest group neighbour count is ``max_count`` (see :func:`neighbour_counts`) and
    largest inner count ``max_inner`` (None: all points are taken as inner)."""
    backend = backend or jax.default_backend()
    g = gripper.batched()
    G = g.shape[0]
    K = search.num_angles
    need = _slices_needed(g.w, search.slice_step)
    S = _fixed_or(search, "max_slices", need, "slices the widest gripper needs (ceil(w / slice_step))")
    S = _round_up(max(need, 1), 8) if S is None else S
    total = int((-(-(cloud.points.shape[0] + cloud.unseen.shape[0] + 1) // BLOCK) + 1) * BLOCK)
    P = _fixed_or(search, "neighbour_capacity", max_count, "points of the largest neighbourhood")
    P = capacity_bucket(max_count) if P is None else P
    P = int(min(P, total))
    budget = search.memory_budget_mb * 2**20
    itemsize = np.dtype(cloud.points.dtype).itemsize
    cpu = backend == "cpu"
    # Tile: on a CPU, about _TILE_ELEMENTS (gripper x grasp point x angle x point) elements per
    # pass step, so that a step's temporaries stay in cache; on a GPU the whole capacity at once
    # (one static step; a tile of at most 2**14 keeps the packed collision counts exact).
    if cpu:
        T = _TILE_ELEMENTS // max(G * group * K, 1)
        T = 1 << int(math.floor(math.log2(max(T, 32))))
        T = int(min(T, 4096, 1 << int(math.ceil(math.log2(P)))))
        # The first axis sums floats: a tile that does not depend on the gripper batch keeps a
        # sweep's results bit-identical to one gripper at a time.
        Tm = int(min(_MOMENT_TILE, 1 << int(math.ceil(math.log2(P)))))
    else:
        # Measured on an H100 (jaxgrasp.benchmarks.tune, 64 groups per step): tiles of 2048
        # points beat one tile of the whole capacity (17 ms against 21 ms).
        T = Tm = int(min(_round_up(P, 32), _GPU_TILE))
    step = max(T, Tm)
    P = _round_up(P, step)
    P_in = P if max_inner is None else int(min(_round_up(capacity_bucket(max_inner), step), P))
    # Bytes per group: gathered indices, and the widest temporaries of one pass step (on a GPU
    # the passes' reductions are fused with their producers: one temporary, not four).
    per_group = P * 8 + (4 if cpu else 1) * G * group * K * T * itemsize
    groups = num_grasp_points // group
    # Measured on an H100 (jaxgrasp.benchmarks.tune): 64 groups of 16 per step beat 4 and 16.
    gpc = int(max(1, min(groups, budget // max(per_group, 1), 1 if cpu else 64)))
    gpc = 1 << int(math.floor(math.log2(gpc)))
    M = _round_up(num_grasp_points, group * gpc)
    Tc = G * group * K
    # Survivors per group are few: a small scoring batch wastes little (measured best on CPU and GPU).
    B = 16
    return Plan(K, int(S), P, group, gpc, int(min(B, Tc)), M, T, P_in, Tm, dynamic_tiles=cpu, scatter_slices=cpu)


import os
_TILE_ELEMENTS = 1 << 19
_MOMENT_TILE = 1024

_GPU_TILE = 2048
_PACK = 1 << 15  # collision counts per tile are packed as fingers + _PACK * corridor (tile < _PACK)


def _fixed_or(search: Search, field: str, need: int, what: str) -> int | None:
    """The user's static cap ``Search.<field>`` if set (checked to cover ``need``), else None."""
    value = getattr(search, field)
    if value is not None and value < need:
        raise InputError(f"Search.{field}: {value} is fewer than the {need} {what}; valid: >= {need} or None")
    return value


def capacity_bucket(n: int) -> int:
    """Round a neighbour count up to one of 8 steps per octave (>= 32)."""
    n = max(int(n), 32)
    step = max(1 << (n.bit_length() - 4), 4)
    return _round_up(n, step)


# --------------------------------------------------------------------- one-candidate maths


def _first_axis(moments, n):
    """First cylinder axis ``u_0`` of one grasp point for one gripper (ALGORITHM.md 3).

    Args:
      moments: ``(13,)`` sums over the neighbourhood ``L_i`` (object points within r1 of the grasp
        point) of ``[x x^T (9, row-major), x (3), 1]``, ``x`` in any translated frame [m].
      n: ``(3,)`` unit normal.
    Returns:
      ``(3,)`` unit vector normal to ``n`` (sign fixed: ``u_0 . (1, sqrt 2, sqrt 3) >= 0``, as in
      :data:`jaxgrasp.reference.SIGN_REFERENCE`).
    """
    cnt = moments[12]
    safe = jnp.maximum(cnt, 1.0)
    mean = moments[9:12] / safe
    cov = moments[:9].reshape(3, 3) / safe - mean[:, None] * mean[None, :]  # population covariance
    _, vecs = jnp.linalg.eigh(cov)
    v = vecs[:, -1]
    proj = v - (v @ n) * n
    norm = jnp.linalg.norm(proj)
    e = jax.nn.one_hot(jnp.argmin(jnp.abs(n)), 3, dtype=n.dtype)
    fb = e - (e @ n) * n
    fb = fb / jnp.linalg.norm(fb)
    use_pca = (cnt >= 3) & (norm >= 1e-6)
    u0 = jnp.where(use_pca, proj / jnp.where(use_pca, norm, 1.0), fb)
    sign_ref = jnp.asarray([1.0, 2.0**0.5, 3.0**0.5], n.dtype) / 6.0**0.5
    return jnp.where(u0 @ sign_ref < 0, -u0, u0)


def _local(a, b, cos_k, sin_k):
    """Local (q_x, q_y) of points with tangential coordinates (a, b) for one axis angle."""
    return a * cos_k + b * sin_k, b * cos_k - a * sin_k


def _centre_part(a, b, c, incentre, cos_k, sin_k, r1, w):
    """First-contact height of one candidate over some of its points (ALGORITHM.md 4): the
    maximum of ``q_z - sqrt(r1^2 - q_y^2)`` over the band points among them, ``-inf`` if none.

    Args:
      a, b, c: ``(T,)`` points in the grasp point's tangent basis ``(u_0, n x u_0, n)`` [m].
      incentre: ``(T,)`` bool, real points that take part in first contact.
      cos_k, sin_k: the axis angle; r1, w: gripper [m].
    """
    qx, qy = _local(a, b, cos_k, sin_k)
    band = incentre & (jnp.abs(qx) <= 0.5 * w) & (jnp.abs(qy) <= r1)
    lower = c - jnp.sqrt(jnp.maximum(r1 * r1 - qy * qy, 0.0))
    return jnp.max(jnp.where(band, lower, -jnp.inf))


def _collision_part(a, b, c, valid, cos_k, sin_k, z_c, r1, r2, w, eps):
    """Collision counts of one candidate over some of its points (ALGORITHM.md 5), packed in one
    int32 as ``fingers + _PACK * corridor`` (one reduction instead of two; exact while fewer
    than ``_PACK`` points are passed).

    Args:
      a, b, c: ``(T,)`` tangent-basis coordinates [m]; valid: ``(T,)`` real points (object and
        unseen); cos_k, sin_k: the axis angle; z_c: the candidate's centre height [m];
      r1, r2, w, eps: gripper and tolerance [m].
    """
    qx, qy = _local(a, b, cos_k, sin_k)
    slab = valid & (jnp.abs(qx) <= 0.5 * w)
    dz = c - z_c
    rho2 = qy * qy + dz * dz
    aqy = jnp.abs(qy)
    inner2 = (r1 + eps) ** 2
    shadow = (aqy < r1) & (c < z_c)
    fingers = slab & (rho2 > inner2) & (rho2 <= r2 * r2) & ~shadow
    corridor = slab & (aqy > r1) & (aqy <= r2) & (c >= z_c)
    return jnp.sum(fingers.astype(jnp.int32) + corridor.astype(jnp.int32) * _PACK)


def _slope(x, y, occ):
    """Least-squares slope k of y = k x + b over the occupied slices."""
    f = occ.astype(x.dtype)
    n = jnp.sum(f)
    sx, sy = jnp.sum(f * x), jnp.sum(f * y)
    sxx, sxy = jnp.sum(f * x * x), jnp.sum(f * x * y)
    den = n * sxx - sx * sx
    return (n * sxy - sx * sy) / jnp.where(den == 0, 1.0, den)


class _Slices(NamedTuple):
    """Running per-slice contact extremes of one candidate: ``(S,)`` each, and the count."""

    y_lo: jax.Array
    y_hi: jax.Array
    count: jax.Array


def _slices_part(acc, a, b, c, valid, cos_k, sin_k, z_c, r1, w, eps, ds, scatter=False):
    """Fold some points of one candidate into its per-slice extremes (ALGORITHM.md 6).

    Args:
      acc: the :class:`_Slices` so far; a, b, c: ``(T,)`` tangent-basis coordinates [m];
      valid: ``(T,)`` real object points (the grasped set is seen points only);
      cos_k, sin_k, z_c, r1, w, eps, ds: angle, centre height, gripper, tolerance, slice step.
      scatter: segment min/max (O(T), good on CPUs) or a dense (S, T) masked reduction
        (good on GPUs). Same result.
    """
    S = acc.y_lo.shape[0]
    qx, qy = _local(a, b, cos_k, sin_k)
    dz = c - z_c
    grasped = valid & (jnp.abs(qx) <= 0.5 * w) & (qy * qy + dz * dz <= (r1 + eps) ** 2)
    s_g = jnp.ceil(w / ds - 1e-9).astype(jnp.int32)
    s = jnp.clip(jnp.floor((qx + 0.5 * w) / ds).astype(jnp.int32), 0, s_g - 1)
    inf = jnp.asarray(jnp.inf, qy.dtype)
    if scatter:
        seg = jnp.where(grasped, s, S)  # non-grasped points go to a dropped segment
        y_lo = acc.y_lo.at[seg].min(qy, mode="drop")
        y_hi = acc.y_hi.at[seg].max(qy, mode="drop")
    else:
        j = jnp.arange(S, dtype=jnp.int32)
        member = grasped[None, :] & (s[None, :] == j[:, None])  # (S, T), fused into the reduction
        lo, hi = jax.lax.reduce(
            (jnp.where(member, qy[None, :], inf), jnp.where(member, qy[None, :], -inf)),
            (inf, -inf),
            lambda x, y: (jnp.minimum(x[0], y[0]), jnp.maximum(x[1], y[1])),
            (1,),
        )
        y_lo, y_hi = jnp.minimum(acc.y_lo, lo), jnp.maximum(acc.y_hi, hi)
    return _Slices(y_lo, y_hi, acc.count + jnp.sum(grasped, dtype=jnp.int32))


def _force_balance(acc: _Slices, w, ds):
    """``(sigma_s [rad], scored, n_grasped, width [m])`` of one candidate from its per-slice
    extremes: slice contacts at the slice centre's x, least-squares lines, the angle between
    them; scored with >= 2 occupied slices (ALGORITHM.md 6, 7)."""
    S = acc.y_lo.shape[0]
    occ = acc.y_lo <= acc.y_hi
    j = jnp.arange(S, dtype=jnp.int32)
    lo = -0.5 * w + j * ds
    x = 0.5 * (lo + jnp.minimum(lo + ds, 0.5 * w))
    y_lo = jnp.where(occ, acc.y_lo, 0.0)
    y_hi = jnp.where(occ, acc.y_hi, 0.0)
    scored = jnp.sum(occ) >= 2
    sigma = jnp.abs(jnp.arctan(_slope(x, y_lo, occ)) - jnp.arctan(_slope(x, y_hi, occ)))
    width = jnp.where(acc.count > 0, jnp.max(acc.y_hi) - jnp.min(acc.y_lo), 0.0)
    return jnp.where(scored, sigma, jnp.nan), scored, acc.count, width


# ------------------------------------------------------------------------------- batching


BLOCK = 16
"""Points per block: the unit of pruning and gathering (see :func:`_blocks`). On the 8192-point
bench cloud, blocks of 16 read 29 % more points than exact per-point pruning and made the
CPU kernel 1.3x faster (8: 18 % more, 32: 43 % more, both slower)."""


class _Blocks(NamedTuple):
    """All points of the cloud sorted along a Morton (Z-order) curve and cut into ``NB`` blocks
    of :data:`BLOCK`: ``xyz (NB, BLOCK, 3)`` [m], ``valid``, ``seen`` ``(NB, BLOCK)``, and each
    block's bounding sphere, ``centre (NB, 3)`` [m] and ``radius (NB,)`` [m] (``-inf`` for a
    block without points; the last block is always one)."""

    xyz: jax.Array
    valid: jax.Array
    seen: jax.Array
    centre: jax.Array
    radius: jax.Array


def _blocks(xyz, valid, seen) -> _Blocks:
    """Sort the points ``xyz (N, 3)`` (masks ``valid``, ``seen`` ``(N,)``) into blocks."""
    n = xyz.shape[0]
    big = jnp.asarray(jnp.inf, xyz.dtype)
    lo = jnp.min(jnp.where(valid[:, None], xyz, big), axis=0)
    hi = jnp.max(jnp.where(valid[:, None], xyz, -big), axis=0)
    span = jnp.maximum(jnp.max(hi - lo), 1e-9)
    cell = jnp.clip(jnp.floor((jnp.where(valid[:, None], xyz, lo) - lo) / span * 1023), 0, 1023).astype(jnp.int32)
    code = jnp.zeros((n,), jnp.int32)
    for bit in range(10):
        for ax in range(3):
            code = code | (((cell[:, ax] >> bit) & 1) << (3 * bit + ax))
    order = jnp.argsort(jnp.where(valid, code, jnp.int32(2**30)))  # padding last
    nb = -(-n // BLOCK) + 1
    pad = nb * BLOCK - n

    def take(v, fill):
        return jnp.concatenate([v[order], jnp.full((pad,) + v.shape[1:], fill, v.dtype)]).reshape((nb, BLOCK) + v.shape[1:])

    bx, bv, bs = take(xyz, 0), take(valid, False), take(seen, False)
    cnt = jnp.sum(bv, axis=1)
    ctr = jnp.sum(jnp.where(bv[..., None], bx, 0), axis=1) / jnp.maximum(cnt, 1)[:, None].astype(xyz.dtype)
    dist = jnp.sqrt(jnp.sum((bx - ctr[:, None]) ** 2, -1))
    rad = jnp.max(jnp.where(bv, dist, -big), axis=1)
    return _Blocks(bx, bv, bs, ctr, rad)


def _relevant_blocks(blk: _Blocks, p, n, reach):
    """``(near, inner)``, ``(m, NB)`` bool each: blocks that may hold a point within the pruning
    bounds of :func:`_reach` of grasp points ``p, n (m, 3)``, and blocks that may hold an inner
    point. Conservative by the bounding spheres (the tangential distance and the height are
    1-Lipschitz), with 10 um to spare for rounding."""
    o = p[0]
    x = blk.centre - o
    q = p - o
    c = n @ x.T - jnp.sum(q * n, -1)[:, None]  # (m, NB)
    t2 = jnp.sum(x * x, -1)[None, :] - 2 * (q @ x.T) + jnp.sum(q * q, -1)[:, None] - c * c
    t = jnp.sqrt(jnp.maximum(t2, 0.0))
    r = blk.radius[None, :] + 1e-5
    near = (t - r <= jnp.sqrt(reach[0])) & (c + r >= -reach[1])
    inner = (t - r <= jnp.sqrt(reach[2])) & (c + r >= -reach[3])
    return near, inner


def _gather(blk: _Blocks, p, n, reach, capacity):
    """Block indices ``(capacity / BLOCK,)`` that can matter to any grasp point of one group
    (``p, n``: ``(m, 3)``), blocks that may hold inner points first (:func:`_reach`); padding:
    the empty last block. Also the counts of all and of inner blocks, in points (either may
    exceed what the plan holds: then it is too small). Nearby grasp points share most of their
    neighbours, so one compaction serves the group."""
    near, inner = _relevant_blocks(blk, p, n, reach)
    keep = jnp.any(near, axis=0)
    kin = keep & jnp.any(inner, axis=0)
    n_in = jnp.sum(kin, dtype=jnp.int32)
    cap = capacity // BLOCK
    pos = jnp.where(kin, jnp.cumsum(kin, dtype=jnp.int32) - 1,
                    jnp.where(keep, n_in + jnp.cumsum(keep & ~kin, dtype=jnp.int32) - 1, cap))
    nb = blk.radius.shape[0]
    idx = jnp.full((cap,), nb - 1, jnp.int32).at[pos].set(jnp.arange(nb, dtype=jnp.int32), mode="drop")
    return idx, jnp.sum(keep, dtype=jnp.int32) * BLOCK, n_in * BLOCK


class _Frames(NamedTuple):
    """Per-grasp-point frames of one group: origin ``o (3,)`` (the first grasp point), grasp
    points ``q (m, 3)`` relative to it, normals ``n (m, 3)``, tangent basis ``u0, v0 (G, m, 3)``
    per gripper."""

    o: jax.Array
    q: jax.Array
    n: jax.Array
    u0: jax.Array
    v0: jax.Array

    def coords(self, x):
        """Tangent-basis coordinates of points ``x (T, 3)`` (relative to ``o``): ``a, b``
        ``(G, m, T)`` and the height ``c (m, T)`` along each normal [m]."""
        xt = x.T  # (3, T)

        def dot3(e):  # e (..., 3) -> (..., T): three multiply-adds, fused with their consumer
            e = e[..., None]
            return e[..., 0, :] * xt[0] + e[..., 1, :] * xt[1] + e[..., 2, :] * xt[2]

        c = dot3(self.n) - jnp.sum(self.q * self.n, -1)[:, None]
        a = dot3(self.u0) - jnp.sum(self.q[None] * self.u0, -1)[..., None]
        b = dot3(self.v0) - jnp.sum(self.q[None] * self.v0, -1)[..., None]
        return a, b, c


def _tiles(nb, count, count_in, blk, o, plan, T):
    """``(trip count, inner trip count, tile(t))``: the passes over a group's gathered blocks
    ``nb (P / BLOCK,)`` (all, or the inner ones that come first), ``T`` points at a time;
    ``tile(t)`` gives the points ``x (T, 3)`` relative to ``o`` and their ``valid``, ``seen``
    masks ``(T,)``."""
    TB = T // BLOCK
    if plan.dynamic_tiles:
        n = (jnp.minimum(count, plan.capacity) + T - 1) // T
        n_in = (jnp.minimum(count_in, plan.inner_capacity) + T - 1) // T
    else:
        n, n_in = plan.capacity // T, plan.inner_capacity // T

    def tile(t):
        ids = jax.lax.dynamic_slice(nb, (t * TB,), (TB,))
        return blk.xyz[ids].reshape(T, 3) - o, blk.valid[ids].reshape(T), blk.seen[ids].reshape(T)

    return n, n_in, tile


def _group(rows, row_mask, *, cloud, blk, g, cos, sin, reach, search, plan):
    """Evaluate one group of ``m`` nearby grasp points for every gripper and angle: outputs
    ``(G, m, K)`` and the group's neighbour count."""
    p = cloud.points[rows]  # (m, 3)
    n = cloud.normals[rows]
    nb, count, count_in = _gather(blk, p, n, reach, plan.capacity)  # blocks shared by the group
    o = p[0]
    q = p - o
    ntiles, ntiles_in, tile = _tiles(nb, count, count_in, blk, o, plan, plan.tile)
    _, mtiles, mtile = _tiles(nb, count, count_in, blk, o, plan, plan.moment_tile or plan.tile)
    G, m, K = g.shape[0], rows.shape[0], cos.shape[0]
    dtype = p.dtype

    # First axis per (gripper, grasp point): neighbourhood moments, a matrix product per tile.
    r1sq = (g.r1 * g.r1)[:, None, None]

    def moments_step(t, acc):
        x, valid, seen = mtile(t)
        dist2 = jnp.sum(x * x, -1)[None, :] - 2.0 * (x @ q.T).T + jnp.sum(q * q, -1)[:, None]  # (m, T)
        near = (valid & seen)[None, None, :] & row_mask[None, :, None] & (dist2[None] <= r1sq)  # (G, m, T)
        feats = jnp.concatenate([(x[:, :, None] * x[:, None, :]).reshape(-1, 9), x, jnp.ones_like(x[:, :1])], 1)
        return acc + (near.reshape(G * m, -1).astype(dtype) @ feats).reshape(G, m, 13)

    moments = jax.lax.fori_loop(0, mtiles, moments_step, jnp.zeros((G, m, 13), dtype))
    u0 = jax.vmap(jax.vmap(_first_axis, (0, 0)), (0, None))(moments, n)  # (G, m, 3)
    fr = _Frames(o, q, n, u0, jnp.cross(n[None], u0))
    eps = jnp.asarray(search.eps, dtype)

    # One candidate, vmapped over K (angle), m (grasp point), G (gripper): (G, m, K).
    centre = jax.vmap(_centre_part, (None, None, None, None, 0, 0, None, None))
    centre = jax.vmap(centre, (0, 0, 0, 0, None, None, None, None))
    centre = jax.vmap(centre, (0, 0, None, None, None, None, 0, 0))

    def centre_step(t, zc):
        x, valid, seen = tile(t)
        a, b, c = fr.coords(x)
        incentre = (valid & (seen | search.unseen_in_centre))[None, :] & row_mask[:, None]  # (m, T)
        return jnp.maximum(zc, centre(a, b, c, incentre, cos, sin, g.r1, g.w))

    zc = jax.lax.fori_loop(0, ntiles_in, centre_step, jnp.full((G, m, K), -jnp.inf, dtype))
    has_band = zc > -jnp.inf
    z_c = jnp.where(has_band, zc, 0.0)

    coll = jax.vmap(_collision_part, (None, None, None, None, 0, 0, 0, None, None, None, None))
    coll = jax.vmap(coll, (0, 0, 0, 0, None, None, 0, None, None, None, None))
    coll = jax.vmap(coll, (0, 0, None, None, None, None, 0, 0, 0, 0, None))

    def collision_step(t, acc):
        x, valid, _ = tile(t)
        a, b, c = fr.coords(x)
        v = valid[None, :] & row_mask[:, None]
        packed = coll(a, b, c, v, cos, sin, z_c, g.r1, g.r2, g.w, eps)
        return acc[0] | (packed % _PACK > 0), acc[1] | (packed >= _PACK)

    false = jnp.zeros((G, m, K), bool)
    fingers, corridor = jax.lax.fori_loop(0, ntiles, collision_step, (false, false))

    rejected = fingers | (corridor & search.corridor)
    to_score = has_band & (search.score_all | ~rejected) & row_mask[None, :, None]
    sigma, scored, n_grasped, width = _score_compacted(to_score, z_c, fr, ntiles_in, tile, row_mask, cos, sin, g, eps, search, plan)
    reason = jnp.select(
        [~row_mask[None, :, None], ~has_band, fingers, corridor & search.corridor, ~scored],
        [Reason.PADDING, Reason.NO_BAND_POINTS, Reason.FINGERS_COLLIDE, Reason.CORRIDOR_COLLIDES,
         Reason.TOO_FEW_SLICES],
        Reason.OK,
    ).astype(jnp.int32)
    out = _Contact(jnp.where(has_band, z_c, jnp.nan), has_band, fingers, corridor, n_grasped, width)
    return reason, out, sigma, u0, fr.v0, jnp.stack([count, count_in])


class _Contact(NamedTuple):
    z_c: jax.Array
    has_band: jax.Array
    fingers: jax.Array
    corridor: jax.Array
    n_grasped: jax.Array
    width: jax.Array


def _score_compacted(to_score, z_c, fr, ntiles, tile, row_mask, cos, sin, g, eps, search, plan):
    """Force balance, grasped count and width for the candidates flagged in ``to_score (G, m,
    K)`` only, in batches of ``plan.score_batch`` compacted candidates (a ``while_loop`` whose
    trip count is the number of flagged candidates over the batch size; each batch passes over
    the group's tiles once). Others: sigma nan, scored False, n_grasped -1, width nan."""
    G, m, K = to_score.shape
    Tc = G * m * K
    B = plan.score_batch
    S = plan.num_slices
    flat = to_score.reshape(-1)
    count = jnp.sum(flat, dtype=jnp.int32)
    order = jnp.nonzero(flat, size=_round_up(Tc, B), fill_value=Tc)[0]
    dtype = z_c.dtype
    ds = jnp.asarray(search.slice_step, dtype)
    z_flat = z_c.reshape(-1)
    part = jax.vmap(
        functools.partial(_slices_part, scatter=plan.scatter_slices),
        (0, 0, 0, 0, 0, 0, 0, 0, 0, 0, None, None),
    )
    finish = jax.vmap(_force_balance, (0, 0, None))

    def body(state):
        step, sig, scr, ng, wd = state
        sel = jax.lax.dynamic_slice(order, (step * B,), (B,))
        safe = jnp.minimum(sel, Tc - 1)
        gi, rem = jnp.divmod(safe, m * K)
        mi, ki = jnp.divmod(rem, K)
        sub = _Frames(fr.o, fr.q[mi], fr.n[mi], fr.u0[gi, mi][None], fr.v0[gi, mi][None])
        r1, w, zb, cb, sb = g.r1[gi], g.w[gi], z_flat[safe], cos[ki], sin[ki]
        inf = jnp.asarray(jnp.inf, dtype)

        def tile_step(t, acc):
            x, valid, seen = tile(t)
            a, b, c = sub.coords(x)  # (1, B, T), (B, T)
            v = (valid & seen)[None, :] & row_mask[mi][:, None]
            return part(acc, a[0], b[0], c, v, cb, sb, zb, r1, w, eps, ds)

        acc0 = _Slices(jnp.full((B, S), inf), jnp.full((B, S), -inf), jnp.zeros((B,), jnp.int32))
        acc = jax.lax.fori_loop(0, ntiles, tile_step, acc0)
        s, ok, n_g, width = finish(acc, w, ds)
        sig = sig.at[sel].set(s, mode="drop")
        scr = scr.at[sel].set(ok, mode="drop")
        ng = ng.at[sel].set(n_g, mode="drop")
        wd = wd.at[sel].set(width, mode="drop")
        return step + 1, sig, scr, ng, wd

    def cond(state):
        return state[0] * B < count

    nan = jnp.full((Tc,), jnp.nan, dtype)
    init = (jnp.int32(0), nan, jnp.zeros((Tc,), bool), jnp.full((Tc,), -1, jnp.int32), nan)
    _, sig, scr, ng, wd = jax.lax.while_loop(cond, body, init)
    return tuple(x.reshape(G, m, K) for x in (sig, scr, ng, wd))


def _evaluate_body(cloud: ObjectCloud, gripper: Gripper, idx, idx_mask, search: Search, plan: Plan):
    """The kernel with explicit static sizes (see :func:`plan_sizes`), not yet jitted.

    Args:
      cloud: padded :class:`ObjectCloud` (N object points, U unseen points).
      gripper: :class:`Gripper` of shape ``(G,)``.
      idx: ``(M,)`` int32 grasp-point indices into ``cloud.points``, ``M = plan.num_grasp_points``.
      idx_mask: ``(M,)`` bool, False for padding of the grasp-point axis.
    Returns:
      ``(candidates, need)``: :class:`Candidates` with leading axes ``(G, M, K)``, and ``(2,)``
      int32, the largest neighbour count and inner count of a group: the results are exact
      when they are at most ``plan.capacity`` and ``plan.inner_capacity``.
    """
    xyz, xvalid, xseen = _extended(cloud)
    dtype = cloud.points.dtype
    g = Gripper.__new__(Gripper)
    for k in ("r1", "r2", "w"):
        object.__setattr__(g, k, jnp.asarray(getattr(gripper, k), dtype))
    angles = jnp.asarray(np.arange(plan.num_angles) * search.angle_step, dtype)  # float64, then cast
    cos, sin = jnp.cos(angles), jnp.sin(angles)
    reach = _reach(g, search.eps).astype(dtype)
    shape = (-1, plan.groups_per_chunk, plan.group)
    rows = idx.reshape(shape)
    rmask = idx_mask.reshape(shape) & cloud.mask[rows]
    one_group = functools.partial(
        _group, cloud=cloud, blk=_blocks(xyz, xvalid, xseen), g=g, cos=cos, sin=sin,
        reach=reach, search=search, plan=plan,
    )
    reason, con, sigma, u0, v0, counts = jax.lax.map(lambda a: jax.vmap(one_group)(*a), (rows, rmask))

    def merge(x):  # (chunks, groups, G, m, ...) -> (G, M, ...)
        x = jnp.moveaxis(x, 2, 0)
        return x.reshape((x.shape[0], -1) + x.shape[4:])

    reason, sigma, u0, v0 = merge(reason), merge(sigma), merge(u0), merge(v0)
    con = _Contact(*(merge(f) for f in con))
    normal = cloud.normals[idx]
    axis = cos[None, None, :, None] * u0[:, :, None, :] + sin[None, None, :, None] * v0[:, :, None, :]
    centre = cloud.points[idx][None, :, None, :] + con.z_c[..., None] * normal[None, :, None, :]
    cands = Candidates(
        reason=reason,
        collide_fingers=con.fingers & con.has_band,
        collide_corridor=con.corridor & con.has_band,
        z_c=con.z_c,
        centre=centre,
        axis=axis,
        normal=normal,
        n_grasped=con.n_grasped,
        width=con.width,
        sigma=sigma,
        point_index=idx.astype(jnp.int32),
        angles=angles,
        gripper=g,
    )
    return cands, jnp.max(counts.reshape(-1, 2), axis=0)


@functools.partial(jax.jit, static_argnames=("search", "plan"))
def evaluate_planned(cloud: ObjectCloud, gripper: Gripper, idx, idx_mask, search: Search, plan: Plan):
    """The pure, jitted kernel on one device, with explicit static sizes (:func:`plan_sizes`).

    Args:
      cloud: padded :class:`ObjectCloud`; gripper: :class:`Gripper` of shape ``(G,)``.
      idx: ``(M,)`` int32 grasp-point indices, ``M = plan.num_grasp_points``.
      idx_mask: ``(M,)`` bool, False for padding of the grasp-point axis.
      search, plan: static settings and sizes.
    Returns:
      ``(candidates, need)``: :class:`Candidates` with leading axes ``(G, M, K)``, and ``(2,)``
      int32: the largest neighbour count and inner count of a group of grasp points. The
      candidates are exact when ``need <= (plan.capacity, plan.inner_capacity)``; otherwise some
      points were left out and the call must be repeated with a larger plan (:func:`evaluate`
      does this).
    """
    return _evaluate_body(cloud, gripper, idx, idx_mask, search, plan)


def _candidate_specs(axis: str):
    from jax.sharding import PartitionSpec as P

    gmk = P(None, axis)
    return Candidates(
        reason=gmk, collide_fingers=gmk, collide_corridor=gmk, z_c=gmk, centre=gmk, axis=gmk,
        normal=P(axis), n_grasped=gmk, width=gmk, sigma=gmk, point_index=P(axis), angles=P(),
        gripper=_spec_gripper(P()),
    )


def _spec_gripper(spec):
    g = object.__new__(Gripper)
    for k in ("r1", "r2", "w"):
        object.__setattr__(g, k, spec)
    return g


@functools.partial(jax.jit, static_argnames=("search", "plan", "mesh"))
def evaluate_sharded(cloud: ObjectCloud, gripper: Gripper, idx, idx_mask, search: Search, plan: Plan, mesh):
    """The kernel with the grasp-point axis split over the devices of a 1-D ``mesh`` (axis name
    ``"d"``): each device evaluates ``M / D`` grasp points against the replicated cloud.

    ``plan.num_grasp_points`` is the per-device count; ``idx (M,)`` has ``M = D *`` that. Results
    are identical to :func:`evaluate_planned` (the candidates are independent); ``need`` is the
    largest neighbour count over all devices.
    """
    from jax.sharding import PartitionSpec as P

    def body(cloud, gripper, idx, idx_mask):
        cands, need = _evaluate_body(cloud, gripper, idx, idx_mask, search, plan)
        return cands, need[None]  # (1, 2) per device

    cands, need = jax.shard_map(
        body,
        mesh=mesh,
        in_specs=(P(), P(), P("d"), P("d")),
        out_specs=(_candidate_specs("d"), P("d")),
        check_vma=False,
    )(cloud, gripper, idx, idx_mask)
    return cands, jnp.max(need, axis=0)


def device_mesh(devices=None):
    """A 1-D :class:`jax.sharding.Mesh` (axis ``"d"``) over ``devices``: ``None`` or ``"all"``
    for every local device of the default backend, an int for the first that many, or a list."""
    from jax.sharding import Mesh

    local = jax.local_devices()
    if devices is None or devices == "all":
        devs = local
    elif isinstance(devices, (int, np.integer)) and not isinstance(devices, bool):
        if not 1 <= int(devices) <= len(local):
            raise InputError(f"devices: must lie in [1, {len(local)}] (local devices), got {devices}")
        devs = local[: int(devices)]
    else:
        devs = list(devices)
        if not devs:
            raise InputError("devices: at least one device is needed")
    return Mesh(np.asarray(devs), ("d",))


# ------------------------------------------------------------------------------ front door


def _grasp_indices(cloud: ObjectCloud, indices):
    mask = np.asarray(cloud.mask)
    if indices is None:
        idx = np.arange(mask.shape[0], dtype=np.int32)
        return idx, mask.copy(), None
    arr = np.asarray(indices)
    if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
        raise InputError(f"indices: expected a 1-D integer array of grasp-point indices, got {arr.dtype} {arr.shape}")
    if arr.size == 0:
        raise InputError("indices: at least one grasp point is needed")
    n = mask.shape[0]
    if arr.min() < 0 or arr.max() >= n or not mask[arr].all():
        raise InputError(
            f"indices: each must index a real point of the cloud, in [0, {cloud.num_points}) "
            f"for a cloud built by ObjectCloud.create; got range [{arr.min()}, {arr.max()}]"
        )
    M = bucket_size(arr.size, minimum=8)
    idx = np.zeros(M, np.int32)
    idx[: arr.size] = arr
    m = np.arange(M) < arr.size
    return idx, m, arr.size


def evaluate(
    cloud: ObjectCloud, gripper: Gripper, search: Search = Search(), indices=None, *, devices=None
) -> Candidates:
    """Evaluate every candidate grasp of ``cloud`` at once.

    Args:
      cloud: the object's :class:`ObjectCloud` (camera frame, metres).
      gripper: a :class:`Gripper` of shape ``()`` or ``(G,)`` (a sweep is the G axis: other
        values of the same shape reuse the compiled kernel).
      search: :class:`Search` settings (static).
      indices: ``(M,)`` indices of the grasp points into ``cloud.points``, or None for every
        point (then ``M`` is the padded cloud size and padding rows have reason ``PADDING``).
      devices: where to run: None or ``"all"`` (every local device; with several, the grasp-point
        axis is sharded over them, see :func:`evaluate_sharded`), an int (the first that many
        local devices), or a list of devices. Results do not depend on it.

    Returns:
      :class:`Candidates` with leading axes ``(G, M, K)``, ``K = search.num_angles``.

    This front door makes one small pass to size the neighbour capacity (a host sync), then calls
    the jitted :func:`evaluate_planned`. Sizes are rounded up to buckets so that similar clouds and
    grippers share a compiled kernel.
    """
    if not isinstance(cloud, ObjectCloud):
        raise InputError(f"cloud: expected an ObjectCloud, got {type(cloud).__name__}")
    if not isinstance(gripper, Gripper):
        raise InputError(f"gripper: expected a Gripper, got {type(gripper).__name__}")
    if not isinstance(search, Search):
        raise InputError(f"search: expected a Search, got {type(search).__name__}")
    if cloud.num_points < 3:
        raise InputError(f"ObjectCloud.mask: {cloud.num_points} valid point(s); at least 3 are needed")
    g = gripper.batched()
    idx, idx_mask, real_m = _grasp_indices(cloud, indices)
    group = GROUP
    order = _spatial_order(np.asarray(cloud.points)[idx], idx_mask)
    idx_s, mask_s = _pad_to(idx[order], idx_mask[order], group)
    plan = _known_plan(cloud, g, search, idx_s.shape[0])
    if plan is None:  # first call for these shapes: size the capacity from the counts
        counts = _both_counts(cloud, g, search, idx_s, group).max(axis=0)
        plan = _reuse_or_plan(cloud, g, search, idx_s.shape[0], int(counts[0]), group, int(counts[1]))
    mesh = device_mesh(devices)
    D = mesh.devices.size
    while True:
        # The kernel reports the largest neighbour count it met: a known plan is reused
        # optimistically (no separate counting pass) and the call repeated if it was too small.
        ii, mm = _pad_to(idx_s, mask_s, plan.chunk * D)
        if D == 1:
            with jax.default_device(mesh.devices.ravel()[0]):
                out, need = evaluate_planned(cloud, g, jnp.asarray(ii), jnp.asarray(mm), search, plan)
        else:
            local = plan._replace(num_grasp_points=ii.shape[0] // D)
            out, need = evaluate_sharded(cloud, g, jnp.asarray(ii), jnp.asarray(mm), search, local, mesh)
        need, need_in = (int(x) for x in np.asarray(need))
        if need <= plan.capacity and need_in <= plan.inner_capacity:
            break
        plan = _reuse_or_plan(cloud, g, search, idx_s.shape[0], need, group, need_in)
    # Back to the caller's grasp-point order (and length).
    inverse = np.empty(order.shape[0], np.int64)
    inverse[order] = np.arange(order.shape[0])
    keep = inverse[: real_m] if real_m is not None else inverse
    return _take_grasp_points(out, jnp.asarray(keep))


_PLANS: dict = {}
_HEADROOM = 1.25  # first capacity chosen for a cloud shape: 25 % above the need


def _plan_key(cloud, g, search, num_grasp_points):
    return (cloud.points.shape, cloud.unseen.shape, str(cloud.points.dtype), g.shape, search, num_grasp_points,
            jax.default_backend())


def _known_plan(cloud, g, search, num_grasp_points) -> Plan | None:
    """The plan used before for these shapes, if its slices cover the gripper batch ``g``."""
    old = _PLANS.get(_plan_key(cloud, g, search, num_grasp_points))
    if old is not None and old.num_slices >= _slices_needed(g.w, search.slice_step):
        return old
    return None


def _reuse_or_plan(cloud, g, search, num_grasp_points, max_count, group, max_inner) -> Plan:
    """The plan compiled before for this cloud shape, gripper batch shape and search when its
    sizes still cover the need (so evaluating another gripper does not recompile), else a new
    one with headroom, remembered for next time. Larger sizes give identical results."""
    backend = jax.default_backend()
    key = _plan_key(cloud, g, search, num_grasp_points)
    need_s = _slices_needed(g.w, search.slice_step)
    old = _PLANS.get(key)
    if old is not None and old.capacity >= max_count and old.inner_capacity >= max_inner and old.num_slices >= need_s:
        return old
    want = max_count if search.neighbour_capacity is not None else int(math.ceil(max_count * _HEADROOM))
    want_in = int(math.ceil(max_inner * _HEADROOM))
    if old is not None:
        want, want_in = max(want, old.capacity), max(want_in, old.inner_capacity)
    plan = plan_sizes(cloud, g, search, num_grasp_points, want, group, backend, max_inner=want_in)
    if old is not None and search.max_slices is None:
        plan = plan._replace(num_slices=max(plan.num_slices, old.num_slices))
    _PLANS[key] = plan
    return plan


def _pad_to(idx: np.ndarray, mask: np.ndarray, multiple: int):
    extra = _round_up(idx.shape[0], multiple) - idx.shape[0]
    if extra:
        idx = np.concatenate([idx, np.zeros(extra, idx.dtype)])
        mask = np.concatenate([mask, np.zeros(extra, bool)])
    return idx, mask


def _spatial_order(p: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Permutation of grasp points ``p (M, 3)`` along a Morton (Z-order) curve, real points
    first, so that consecutive groups are compact and share neighbours."""
    p = np.asarray(p, np.float64)
    lo = p[mask].min(0) if mask.any() else np.zeros(3)
    span = max(float(np.ptp(p[mask], 0).max()) if mask.any() else 1.0, 1e-9)
    q = np.clip(((p - lo) / span * 1023).astype(np.int64), 0, 1023)
    code = np.zeros(p.shape[0], np.int64)
    for bit in range(10):
        for ax in range(3):
            code |= ((q[:, ax] >> bit) & 1) << (3 * bit + ax)
    code = np.where(mask, code, np.iinfo(np.int64).max)
    return np.argsort(code, kind="stable")


@jax.jit
def _take_grasp_points(c: Candidates, rows) -> Candidates:
    """Candidates of the grasp points ``rows`` (an index array into the M axis), one jitted
    gather."""
    fields = {f.name: getattr(c, f.name) for f in dataclasses.fields(c)}
    for k in _GMK:
        fields[k] = fields[k][:, rows]
    fields["normal"] = fields["normal"][rows]
    fields["point_index"] = fields["point_index"][rows]
    return Candidates(**fields)


_GMK = ("reason", "collide_fingers", "collide_corridor", "z_c", "centre", "axis", "n_grasped", "width", "sigma")
