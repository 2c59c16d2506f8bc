"""The batched cylinder-grasp evaluator (ALGORITHM.md sections 3 to 7). jax and numpy only.

Every candidate is a (gripper ``g``, grasp point ``i``, axis angle ``k``) triple. The maths of
one candidate lives in :mod:`jaxgrasp.geometry` (first axis, first contact, the point rules of
:mod:`jaxgrasp.rules`, grasped set, force balance); this module batches it with ``jax.vmap``
(:func:`_group`, :func:`_score`) or hands it to the fused Pallas kernels of
:mod:`jaxgrasp.fused`, under the static sizes of a :class:`jaxgrasp.plans.Plan`; the whole
evaluation is one ``jax.jit`` (:func:`evaluate_planned`, :func:`evaluate_sharded`), and
:func:`evaluate` is the front door that chooses and caches plans.

Doing exactly the same work with less:

* **Pruning by groups, exact.** Every point that can influence a candidate of grasp point ``i``
  lies in the slab ``|q_x| <= w/2`` and within ``|q_y| <= r2 + eps``, so within the tangential
  distance ``R = sqrt((w/2)^2 + (r2 + eps)^2)`` of the normal line through ``p_i``, whatever the
  axis angle; and since the grasp point bounds the centre from below (``z_c >= -r1``), no point
  lower than ``r1 + r2 + eps`` below it along the normal matters (:func:`_reach`). The cloud is
  sorted along a Morton curve into blocks of :data:`~jaxgrasp.plans.BLOCK` points with bounding
  spheres (:func:`_blocks`); the grasp points are sorted the same way (inside the jit) and each
  group of nearby grasp points gathers the blocks whose sphere can reach them.
* **Pruning by angle, exact.** Once the first axes are known, each angle keeps only the group's
  blocks whose sphere can meet some candidate's slab at that angle (:func:`_angle_lists`):
  first contact, collisions and force balance read those.
* **Inner points.** First contact, the first axis and the grasped set only involve points
  within ``sqrt((w/2)^2 + (r1 + eps)^2)`` of the normal line and at most ``2 r1 + eps`` below:
  those blocks come first in every list, and only the collision pass reads the rest.
* **Tiles.** The passes walk a list a tile at a time, as many tiles as the list's own count
  needs (no work on padding).
* **Few reductions.** First contact is one masked max; all point rules are one int32 OR of
  their flag bits; no (candidate x point) array outlives a tile.
* **Scoring only what can win.** The grasped set and the slice pass run only on candidates
  that no active point rule rejects (or all with band points when ``Search.score_all``),
  compacted over the whole call into batches (:func:`_score`).
* **Fused kernels on a GPU.** There, first contact and collisions run as one Pallas (Triton)
  kernel with a program per (group, angle, gripper): each tile of the angle's list is loaded
  once and tested against all the group's grasp points in registers, for the list's own count
  (:mod:`jaxgrasp.fused`); the slice pass is a second one, a program per survivor. Same maths
  as the XLA passes (:attr:`~jaxgrasp.plans.Plan.fused_tile`); the tests run both against the
  reference.
* **Static sizes, checked.** Capacities (points per group, per angle, survivors) are static; the
  kernel reports what it needed, and :func:`evaluate` repeats a call whose plan was too small
  (nothing is ever dropped silently).
* **Bounded memory.** Groups are processed in chunks (``lax.map``) sized from
  ``Search.memory_budget_mb`` (the fused kernels too: one call per chunk).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import fused
from . import geometry as geo
from . import plans
from . import programs
from .errors import InputError
from .plans import BLOCK, FUSED, GROUP, Plan, capacity_bucket, group_size, plan_sizes, round_up, slices_needed
from .rules import BUILTIN, Reason, active_bits, point_rules
from .rules import table as rule_table
from .types import Candidates, Gripper, ObjectCloud, Search, bucket_size
from .workload import WorkloadWarning, check_workload

__all__ = [
    "evaluate", "evaluate_objects", "PROGRESS_CHUNK", "evaluate_planned", "evaluate_sharded", "plan_for", "device_mesh", "neighbour_counts",
    "Plan", "plan_sizes", "group_size", "capacity_bucket", "BLOCK", "GROUP", "FUSED",
]


# ---------------------------------------------------------------------------- pruning bounds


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


@functools.partial(jax.jit, static_argnames=("group",))
def _counts(points, normals, mask, idx, idx_mask, xyz, xvalid, xseen, reach, group):
    """``(M / group, 2)`` size of the union neighbourhood of each group of ``group`` grasp points
    ``idx (M,)`` (grouped as the kernel groups them: along a Morton curve) in points of whole
    blocks (:func:`_blocks`): all, and the inner ones (see :func:`_reach`)."""
    blk = _blocks(xyz, xvalid, xseen)
    live = idx_mask & mask[idx]
    order = _morton_order(points[idx], live)
    rows, rmask = idx[order].reshape(-1, group), live[order].reshape(-1, group)

    def one(a):
        near, inner = _relevant_blocks(blk, points[a[0]], normals[a[0]], reach, a[1])
        keep = jnp.any(near, axis=0)
        return jnp.stack([jnp.sum(keep), jnp.sum(keep & jnp.any(inner, axis=0))]) * BLOCK

    return jax.lax.map(one, (rows, rmask), batch_size=64)  # vmapped 64 groups at a time (few launches on a GPU)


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


def neighbour_counts(cloud: ObjectCloud, gripper: Gripper, search: Search, idx, group: int = 0) -> np.ndarray:
    """Number of points (object and unseen, in whole blocks of :data:`BLOCK` spatially sorted
    points) that can lie within the pruning bounds of the normal lines of each group of
    ``group`` (default :func:`group_size`) grasp points of ``idx (M,)``, grouped as the kernel groups
    them (along a Morton curve): shape ``(ceil(M / group),)``. This is the work per candidate
    after pruning by groups (the kernel then prunes per axis angle)."""
    idx = np.asarray(idx, np.int32)
    return _both_counts(cloud, gripper, search, idx, np.ones(idx.shape, bool), group or group_size())[:, 0]


def _both_counts(cloud, gripper, search, idx, idx_mask, group) -> np.ndarray:
    """``(M / group, 2)``: :func:`neighbour_counts` and the inner counts (see :func:`_reach`)."""
    idx, idx_mask = _pad_to(np.asarray(idx, np.int32), np.asarray(idx_mask, bool), group)
    args = (cloud, gripper.batched(), idx, idx_mask)
    return np.asarray(programs.call("kernel._cloud_counts", _cloud_counts, {"eps": float(search.eps), "group": group},
                                    args))


@functools.partial(jax.jit, static_argnames=("eps", "group"))
def _cloud_counts(cloud, gripper, idx, idx_mask, eps, group):
    """:func:`_counts` of ``cloud`` for ``gripper (G,)`` with the pruning reach of ``eps``: one
    program (a fresh process then loads one cached program, not a dozen eager steps)."""
    xyz, valid, seen = _extended(cloud)
    reach = _reach(gripper, eps).astype(cloud.points.dtype)
    return _counts(cloud.points, cloud.normals, cloud.mask, idx, idx_mask, xyz, valid, seen, reach, group)


# ------------------------------------------------------------------------------- batching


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
    order = _morton_order(xyz, valid)  # padding last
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


def _relevant_blocks(blk: _Blocks, p, n, reach, live):
    """``(near, inner)``, ``(m, NB)`` bool each: blocks that may hold a point within the pruning
    bounds of :func:`_reach` of grasp points ``p, n (m, 3)`` (only those with ``live (m,)``),
    and blocks that may hold an inner point. Conservative by the bounding spheres (the
    tangential distance and the height are 1-Lipschitz), with 10 um to spare for rounding."""
    return _sphere_bounds(blk.centre, blk.radius, p, n, reach, live)[:2]


def _sphere_bounds(centre, radius, p, n, reach, live):
    """:func:`_relevant_blocks` for spheres ``centre (B, 3)``, ``radius (B,)`` (same frame as
    ``p``), and the offsets ``d = centre - p``, ``(m, B, 3)``."""
    d = centre[None] - p[:, None]  # (m, B, 3)
    c = geo.dot3(d, n[:, None])
    t = jnp.sqrt(jnp.maximum(geo.dot3(d, d) - c * c, 0.0))
    r = radius[None, :] + 1e-5
    near = (t - r <= jnp.sqrt(reach[0])) & (c + r >= -reach[1]) & live[:, None]
    inner = (t - r <= jnp.sqrt(reach[2])) & (c + r >= -reach[3]) & live[:, None]
    return near, inner, d


def _gather(blk: _Blocks, p, n, reach, capacity, live):
    """Block indices ``(capacity / BLOCK,)`` that can matter to any grasp point of one group
    (``p, n``: ``(m, 3)``), blocks that may hold inner points first (:func:`_reach`); padding:
    the empty last block. Also the counts of all and of inner blocks, in points (either may
    exceed what the plan holds: then it is too small). Nearby grasp points share most of their
    neighbours, so one compaction serves the group."""
    near, inner = _relevant_blocks(blk, p, n, reach, live)
    keep = jnp.any(near, axis=0)
    kin = keep & jnp.any(inner, axis=0)
    n_in = jnp.sum(kin, dtype=jnp.int32)
    cap = capacity // BLOCK
    pos = jnp.where(kin, jnp.cumsum(kin, dtype=jnp.int32) - 1,
                    jnp.where(keep, n_in + jnp.cumsum(keep & ~kin, dtype=jnp.int32) - 1, cap))
    nb = blk.radius.shape[0]
    idx = jnp.full((cap,), nb - 1, jnp.int32).at[pos].set(jnp.arange(nb, dtype=jnp.int32), mode="drop")
    return idx, jnp.sum(keep, dtype=jnp.int32) * BLOCK, n_in * BLOCK


def _angle_lists(blk: _Blocks, nb, o, q, n, u0, v0, cos, sin, g, reach, eps, plan, live):
    """Per-angle point lists of one group of grasp points.

    Of the group's gathered blocks ``nb (P / BLOCK,)``, keep for each axis angle those whose
    bounding sphere can hold a point in the slab ``|q_x| <= w/2``, ``|q_y| <= r2 + eps`` of some
    candidate of the group at that angle (and within the pruning bounds of its grasp point,
    :func:`_reach`): every point that can matter to a candidate lies there (ALGORITHM.md 4-6 all
    look inside the slab only). Blocks that can hold inner points of some candidate
    (``|q_y| <= r1 + eps`` and the inner bounds) come first.

    Args:
      o: ``(3,)`` the group's origin [m]; q, n: ``(m, 3)`` grasp points (relative to ``o``) and
        normals; u0, v0: ``(G, m, 3)`` tangent bases; cos, sin: ``(K,)`` the axis angles;
        live: ``(m,)`` real grasp points (padding needs nothing).
    Returns:
      ``kb (K, angle_capacity / BLOCK)`` block indices (padding: the empty last block), and the
      counts ``(K,)`` of all and of inner blocks in points (either may exceed the plan).
    """
    K = cos.shape[0]
    cap = plan.angle_caps()[0] // BLOCK
    rad = blk.radius[nb] + 1e-5  # (B,); -inf for an empty block: never kept
    near, inner, d = _sphere_bounds(blk.centre[nb] - o, blk.radius[nb], q, n, reach, live)  # (m, B)
    a = geo.dot3(d[None], u0[:, :, None])  # (G, m, B) tangent coordinates of the block centres
    b = geo.dot3(d[None], v0[:, :, None])
    col = lambda v: v[:, None, None]  # (G,) -> (G, 1, 1)
    half, r2e, r1e = col(0.5 * g.w) + rad, col(g.r2 + eps) + rad, col(g.r1 + eps) + rad
    ck, sk = cos[:, None], sin[:, None]
    keep = kin = jnp.zeros((g.shape[0], K, nb.shape[0]), bool)
    # The union over the group's grasp points, unrolled: elementwise work on (G, K, B) (a
    # reduction over a major axis is several times slower on XLA-CPU).
    for i in range(q.shape[0]):
        ai, bi = a[:, i, None], b[:, i, None]  # (G, 1, B)
        qx, qy = jnp.abs(ai * ck + bi * sk), jnp.abs(bi * ck - ai * sk)  # (G, K, B)
        slab = qx <= half
        keep = keep | (slab & (qy <= r2e) & near[i])
        kin = kin | (slab & (qy <= r1e) & inner[i])
    keep, kin = jnp.any(keep, axis=0), jnp.any(kin, axis=0)  # (K, B); inner bounds imply outer
    # One running count for both (inner in the low 16 bits: fewer than 2^16 blocks).
    run = jnp.cumsum(kin.astype(jnp.int32) + (keep & ~kin).astype(jnp.int32) * 65536, axis=1, dtype=jnp.int32)
    n_in = run[:, -1] % 65536
    pos = jnp.where(kin, run % 65536 - 1, jnp.where(keep, n_in[:, None] + run // 65536 - 1, cap))
    kk = jnp.broadcast_to(jnp.arange(K, dtype=jnp.int32)[:, None], pos.shape)
    empty = blk.radius.shape[0] - 1
    kb = jnp.full((K, cap), empty, jnp.int32).at[kk, pos].set(jnp.broadcast_to(nb, pos.shape), mode="drop")
    return kb, (n_in + run[:, -1] // 65536) * BLOCK, n_in * BLOCK


def _loop(n, body, init, dynamic):
    """``fori_loop`` over ``n`` steps: a dynamic trip count, or a static one fully unrolled (on a
    GPU a loop costs a host round trip per step)."""
    if dynamic:
        return jax.lax.fori_loop(0, n, body, init)
    for t in range(int(n)):
        init = body(t, init)
    return init


class _Prep(NamedTuple):
    """What the first half of one group of ``m`` grasp points gives (:func:`_prepare`)."""

    u0: jax.Array  # (G, m, 3) tangent bases (first axes)
    v0: jax.Array  # (G, m, 3) n x u0
    kb: jax.Array  # (K, angle_capacity / BLOCK) per-angle block lists, inner blocks first
    kcount: jax.Array  # (K,) points of each list (may exceed the plan)
    kcount_in: jax.Array  # (K,) inner points of each list
    o: jax.Array  # (3,) the group's origin [m]
    q: jax.Array  # (m, 3) grasp points relative to o [m]
    n: jax.Array  # (m, 3) normals
    need: jax.Array  # (4,) group count, inner count, largest angle count, largest angle inner count


class _GroupOut(NamedTuple):
    """What one group of ``m`` grasp points gives: ``(G, m, K)`` band mask, heights [m] and
    int32 flag bits of the point rules (:func:`jaxgrasp.rules.point_rules`), ``(G, m, 3)``
    tangent bases, the per-angle inner lists for scoring, the origin, and the need."""

    has_band: jax.Array
    z_c: jax.Array  # the centre height [m]: first contact, raised to the support floor ("lift")
    flags: jax.Array
    floor: jax.Array  # (G, m, K) support floor [m] (-inf: no plane or support off; +inf: below)
    contact: jax.Array  # (G, m, K) first-contact height [m] (0 without band points)
    u0: jax.Array
    v0: jax.Array
    lists: jax.Array  # (K, angle_inner_capacity / BLOCK)
    counts: jax.Array  # (K,) inner points per angle list
    o: jax.Array  # (3,)
    need: jax.Array  # (4,) group count, inner count, largest angle count, largest angle inner count


def _prepare(rows, row_mask, *, cloud, blk, g, cos, sin, reach, search, plan) -> _Prep:
    """Gather the blocks one group of ``m`` nearby grasp points ``rows (m,)`` can reach, find
    their first axes (every gripper) and the per-angle block lists (:class:`_Prep`)."""
    p = cloud.points[rows]  # (m, 3)
    n = cloud.normals[rows]
    nb, count, count_in = _gather(blk, p, n, reach, plan.capacity, row_mask)  # blocks shared by the group
    o = p[0]
    q = p - o
    G, m = g.shape[0], rows.shape[0]
    dtype = p.dtype
    dyn = plan.dynamic_tiles

    # First axis per (gripper, grasp point): neighbourhood moments over the group's inner
    # blocks, a matrix product per tile.
    Tm = plan.moment_tile or plan.tile
    TBm = Tm // BLOCK
    mtiles = (jnp.minimum(count_in, plan.inner_capacity) + Tm - 1) // Tm if dyn else plan.inner_capacity // Tm
    r1sq = (g.r1 * g.r1)[:, None, None]

    def moments_step(t, acc):
        ids = jax.lax.dynamic_slice(nb, (t * TBm,), (TBm,))
        x = blk.xyz[ids].reshape(Tm, 3) - o
        ok = (blk.valid[ids] & blk.seen[ids]).reshape(Tm)
        d = x[None] - q[:, None]
        near = ok[None, None, :] & (geo.dot3(d, d)[None] <= r1sq)  # (G, m, T)
        feats = jnp.concatenate([(x[:, :, None] * x[:, None, :]).reshape(-1, 9), x, jnp.ones_like(x[:, :1])], 1)
        prod = jnp.matmul(near.reshape(G * m, -1).astype(dtype), feats, precision=jax.lax.Precision.HIGHEST)
        return acc + prod.reshape(G, m, 13)

    moments = _loop(mtiles, moments_step, jnp.zeros((G, m, 13), dtype), dyn)
    u0 = jax.vmap(jax.vmap(geo.first_axis, (0, 0)), (0, None))(moments, n)  # (G, m, 3)
    v0 = jnp.cross(n[None], u0)
    eps = jnp.asarray(search.eps, dtype)
    kb, kcount, kcount_in = _angle_lists(blk, nb, o, q, n, u0, v0, cos, sin, g, reach, eps, plan, row_mask)
    need = jnp.stack([count, count_in, jnp.max(kcount), jnp.max(kcount_in)])
    return _Prep(u0, v0, kb, kcount, kcount_in, o, q, n, need)


def _never(qx, qy, c, valid, z_c, r1, r2, w, eps):
    """A point rule's mask that flags nothing (constant: the compilers fold it away)."""
    return jnp.zeros(jnp.broadcast_shapes(jnp.shape(qx), jnp.shape(valid)), bool)


def _masks(rows, search: Search) -> tuple:
    """The point rules' masks in bit order, with ``palm_collides`` as :func:`_never` when every
    point takes part in first contact (``Search.unseen_in_centre``): then no point can lie
    behind the annulus over the palm (a band point above the centre is within ``r1`` of it,
    ALGORITHM.md 6b), so its flag is 0 by construction and the test is skipped (the reference
    evaluates it; the tests compare the flags)."""
    return tuple(_never if (r.name == "palm_collides" and search.unseen_in_centre) else r.mask
                 for r in point_rules(rows))


def _support(plane, q, o, n, U, Y, g, search):
    """Support floor of candidates (ALGORITHM.md 6b, :func:`jaxgrasp.geometry.support_floor`):
    ``(..., G, m, K)`` [m] for grasp points ``q (..., m, 3)`` relative to the origin ``o (..., 3)``,
    normals ``n (..., m, 3)``, axes and closing directions ``U, Y (..., G, m, K, 3)``, grippers
    ``g`` ``(G,)``; ``plane (4,)`` (zeros: none). ``-inf`` without a plane or with
    ``Search.support == "off"``, ``+inf`` where the approach is below the allowed elevation."""
    dtype = q.dtype
    if search.support == "off":
        return jnp.full(U.shape[:-1], -jnp.inf, dtype)
    m = plane[:3].astype(dtype)
    has = jnp.any(plane != 0)
    height = (geo.dot3(q, m) + geo.dot3(o, m)[..., None] + plane[3].astype(dtype))[..., None, :, None]
    m_n = geo.dot3(n, m)[..., None, :, None]
    shape = U.shape[:-1]
    r1, r2, w = (x.reshape(x.shape + (1, 1)) for x in (g.r1, g.r2, g.w))
    floor, _ = geo.support_floor(height, geo.dot3(U, m), geo.dot3(Y, m), m_n, r1, r2, w,
                                 search.support_clearance, math.sin(math.radians(search.min_elevation_deg)),
                                 search.finger_thickness, search.hand_behind, search.wrist_radius)
    return jnp.where(has, jnp.broadcast_to(floor, shape), -jnp.inf).astype(dtype)


def _lift(search, floor):
    """The height the centre is raised to (``-inf``: none): the floor with ``Search.support
    == "lift"`` where the approach is allowed (a finite floor)."""
    if search.support != "lift":
        return jnp.full(floor.shape, -jnp.inf, floor.dtype)
    return jnp.where(jnp.isfinite(floor), floor, -jnp.inf)


def _group(rows, row_mask, *, cloud, blk, g, cos, sin, reach, search, plan):
    """Evaluate first contact and collisions of one group of ``m`` nearby grasp points for every
    gripper and angle with XLA passes (:class:`_GroupOut`)."""
    pr = _prepare(rows, row_mask, cloud=cloud, blk=blk, g=g, cos=cos, sin=sin, reach=reach, search=search, plan=plan)
    q, n, o, kb = pr.q, pr.n, pr.o, pr.kb
    G, m, K = g.shape[0], rows.shape[0], cos.shape[0]
    dtype = q.dtype
    dyn = plan.dynamic_tiles
    U, Y = geo.axes(pr.u0[:, :, None], pr.v0[:, :, None], cos[:, None], sin[:, None])  # (G, m, K, 3)
    eps = jnp.asarray(search.eps, dtype)
    Pk, Pk_in = plan.angle_caps()
    T = plan.tile
    TB = T // BLOCK
    if dyn:  # as many tiles as the largest angle list needs
        ntiles = (jnp.minimum(jnp.max(pr.kcount), Pk) + T - 1) // T
        ntiles_in = (jnp.minimum(jnp.max(pr.kcount_in), Pk_in) + T - 1) // T
    else:
        ntiles, ntiles_in = Pk // T, Pk_in // T

    def tile(t):  # (K, T, 3) points of each angle's list, relative to o, and their masks
        ids = jax.lax.dynamic_slice(kb, (0 * t, t * TB), (K, TB))  # 0 * t: the index dtype of t
        return blk.xyz[ids].reshape(K, T, 3) - o, blk.valid[ids].reshape(K, T), blk.seen[ids].reshape(K, T)

    # One candidate, vmapped over K (angle), m (grasp point), G (gripper): (G, m, K).
    centre = jax.vmap(geo.centre_part, (0, 0, None, None, 0, 0, None, None))
    centre = jax.vmap(centre, (None, None, 0, 0, 0, 0, None, None))
    centre = jax.vmap(centre, (None, None, None, None, 0, 0, 0, 0))

    def centre_step(t, zc):
        x, valid, seen = tile(t)
        incentre = valid & (seen | search.unseen_in_centre)
        return jnp.maximum(zc, centre(x, incentre, q, n, U, Y, g.r1, g.w))

    zc = _loop(ntiles_in, centre_step, jnp.full((G, m, K), -jnp.inf, dtype), dyn)
    has_band = (zc > -jnp.inf) & row_mask[None, :, None]
    floor = _support(cloud.plane, q, o, n, U, Y, g, search)
    z_c = jnp.where(has_band, geo.raised(zc, _lift(search, floor), search.max_lift), 0.0)
    contact = jnp.where(has_band, zc, 0.0)

    masks = _masks(plan.rules, search)
    coll = jax.vmap(functools.partial(geo.collision_part, masks), (0, 0, None, None, 0, 0, 0, None, None, None, None))
    coll = jax.vmap(coll, (None, None, 0, 0, 0, 0, 0, None, None, None, None))
    coll = jax.vmap(coll, (None, None, None, None, 0, 0, 0, 0, 0, 0, None))

    def collision_step(t, acc):
        x, valid, _ = tile(t)
        return acc | coll(x, valid, q, n, U, Y, z_c, g.r1, g.r2, g.w, eps)

    flags = _loop(ntiles, collision_step, jnp.zeros((G, m, K), jnp.int32), dyn)
    live = row_mask[None, :, None]
    return _GroupOut(has_band, z_c, jnp.where(live, flags, 0), floor, contact, pr.u0, pr.v0, kb[:, : Pk_in // BLOCK],
                     pr.kcount_in, o, pr.need)


def _fused_groups(rows, rmask, *, cloud, blk, g, cos, sin, reach, search, plan) -> _GroupOut:
    """:func:`_group` for all groups (``rows, rmask (NC, groups_per_chunk, m)``), a chunk of
    groups at a time: their first halves (vmapped), then first contact and collisions of all
    the chunk's candidates in one fused Pallas kernel (:mod:`jaxgrasp.fused`). Leading axis of
    the result: NG = NC * groups_per_chunk."""
    one = functools.partial(_prepare, cloud=cloud, blk=blk, g=g, cos=cos, sin=sin, reach=reach, search=search,
                            plan=plan)
    dtype = cloud.points.dtype
    Pk, Pk_in = plan.angle_caps()
    px, py, pz, flags = _flat_points(blk)
    eps = jnp.asarray(search.eps, dtype)
    grip = jnp.stack([g.r1, g.r2, g.w, jnp.broadcast_to(eps, g.r1.shape)], -1).astype(dtype)
    masks = _masks(plan.rules, search)

    def chunk(a):
        pr = jax.vmap(one)(*a)  # (groups_per_chunk, ...)
        U, Y = geo.axes(pr.u0[:, :, :, None], pr.v0[:, :, :, None], cos[:, None], sin[:, None])  # (gpc, G, m, K, 3)
        counts = jnp.stack([jnp.minimum(pr.kcount, Pk), jnp.minimum(pr.kcount_in, Pk_in)], -1).astype(jnp.int32)
        floor = _support(cloud.plane, pr.q, pr.o, pr.n, U, Y, g, search)  # (gpc, G, m, K)
        zc, hit = fused.passes(pr.kb, counts, px, py, pz, flags, fused.frames(pr.q, pr.n, U, Y), grip, pr.o,
                               jnp.swapaxes(_lift(search, floor), 2, 3),
                               tile=plan.fused_tile, block=BLOCK, unseen_in_centre=bool(search.unseen_in_centre),
                               masks=masks, max_lift=float(search.max_lift), num_warps=plan.fused_warps,
                               interpret=fused.interpret())
        return pr, jnp.swapaxes(zc, 2, 3), jnp.swapaxes(hit, 2, 3), floor  # (gpc, G, m, K)

    pr, zc, hit, floor = jax.lax.map(chunk, (rows, rmask))
    flat = lambda x: x.reshape((-1,) + x.shape[2:])  # (NC, gpc, ...) -> (NG, ...)
    pr, zc, hit, floor = _Prep(*(flat(x) for x in pr)), flat(zc), flat(hit), flat(floor)
    live = rmask.reshape(-1, 1, plan.group, 1)  # (NG, 1, m, 1)
    has_band = (zc > -jnp.inf) & live
    z_c = jnp.where(has_band, geo.raised(zc, _lift(search, floor), search.max_lift), 0.0)  # as the fused kernel did
    return _GroupOut(has_band, z_c, jnp.where(live, hit, 0), floor, jnp.where(has_band, zc, 0.0), pr.u0, pr.v0,
                     pr.kb[:, :, : Pk_in // BLOCK], pr.kcount_in, pr.o, pr.need)


def _score(to_score, z_c, u0, v0, cos, sin, o, q, nrm, lists, counts, blk, g, eps, search, plan):
    """Force balance, grasped count and width of the candidates flagged in ``to_score (NG, G,
    m, K)`` only (NG groups of m grasp points), compacted into batches of ``plan.score_batch``:
    a loop over as many batches as there are flagged candidates (``plan.score_capacity == 0``),
    or ``score_capacity / score_batch`` static batches. Each candidate reads the inner part of
    its group's list for its angle: ``lists (NG, K, Pk_in / BLOCK)``, ``counts (NG, K)``.

    Args: z_c ``(NG, G, m, K)``; u0, v0 ``(NG, G, m, 3)``; o ``(NG, 3)``; q, nrm ``(NG, m, 3)``.
    Returns: sigma, scored, n_grasped, width ``(NG, G, m, K)`` (unscored: nan, False, -1, nan)
    and the number of flagged candidates.
    """
    NG, G, m, K = to_score.shape
    Tc = NG * G * m * K
    B = plan.score_batch
    S = plan.num_slices
    T = plan.moment_tile or plan.tile  # B candidates per step: larger tiles than the (G, m, K) passes
    TB = T // BLOCK
    Pk_in = plan.angle_caps()[1]
    dtype = z_c.dtype
    ds = jnp.asarray(search.slice_step, dtype)
    flat = to_score.reshape(-1)
    count = jnp.sum(flat, dtype=jnp.int32)
    static = plan.score_capacity > 0
    order = jnp.nonzero(flat, size=plan.score_capacity if static else round_up(Tc, B), fill_value=Tc)[0]
    z_flat = z_c.reshape(-1)
    part = jax.vmap(functools.partial(geo.slices_part, scatter=plan.scatter_slices, finger_thickness=_reach_ft(search)),
                    (0, 0, 0, 0, 0, 0, 0, 0, 0, 0, None, None, 0))
    finish = jax.vmap(geo.force_balance, (0, 0, None))
    inf = jnp.asarray(jnp.inf, dtype)

    def batch(sel):  # (B,) flat candidate indices (Tc: none) -> their scores
        safe = jnp.minimum(sel, Tc - 1)
        gr, rem = jnp.divmod(safe, G * m * K)
        gi, rem = jnp.divmod(rem, m * K)
        mi, ki = jnp.divmod(rem, K)
        a, b = u0[gr, gi, mi], v0[gr, gi, mi]
        u, y = geo.axes(a, b, cos[ki][:, None], sin[ki][:, None])
        qq, nn, oo = q[gr, mi], nrm[gr, mi], o[gr]
        own = lists[gr, ki]  # (B, Pk_in / BLOCK)
        r1, r2, w = g.r1[gi], g.r2[gi], g.w[gi]
        if plan.dynamic_tiles:
            cnt = jnp.max(jnp.where(sel < Tc, counts[gr, ki], 0))
            nt = (jnp.minimum(cnt, Pk_in) + T - 1) // T
        else:
            nt = Pk_in // T

        def step(t, acc):
            ids = jax.lax.dynamic_slice(own, (0 * t, t * TB), (B, TB))
            x = blk.xyz[ids].reshape(B, T, 3) - oo[:, None]
            v = (blk.valid[ids] & blk.seen[ids]).reshape(B, T)
            return part(acc, x, v, qq, nn, u, y, z_flat[safe], r1, w, eps, ds, r2)

        acc0 = geo.Slices(jnp.full((B, S), inf), jnp.full((B, S), -inf), jnp.zeros((B,), jnp.int32))
        return finish(_loop(nt, step, acc0, plan.dynamic_tiles), w, ds)

    nan = jnp.full((Tc,), jnp.nan, dtype)
    out = [nan, jnp.zeros((Tc,), bool), jnp.full((Tc,), -1, jnp.int32), nan]
    if plan.fused_tile:
        res = _fused_score(order, Tc, z_flat, u0, v0, cos, sin, o, q, nrm, lists, counts, blk, g, eps, search, plan)
        out = [o_.at[order].set(r, mode="drop") for o_, r in zip(out, res)]
    elif static:
        sel = order.reshape(-1, B)
        res = jax.lax.map(batch, sel)
        out = [o_.at[sel.reshape(-1)].set(r.reshape(-1), mode="drop") for o_, r in zip(out, res)]
    else:
        def body(state):
            step, outs = state
            sel = jax.lax.dynamic_slice(order, (step * B,), (B,))
            res = batch(sel)
            return step + 1, [o_.at[sel].set(r, mode="drop") for o_, r in zip(outs, res)]

        _, out = jax.lax.while_loop(lambda s: s[0] * B < count, body, (jnp.int32(0), out))
    return tuple(x.reshape(NG, G, m, K) for x in out) + (count,)


def _reach_ft(search: Search):
    """The finger thickness of the fingers' reach in the grasped set (None: the paper's grasped
    set, ``Search.reach_contacts`` off)."""
    return float(search.finger_thickness) if search.reach_contacts else None


def _fused_score(sel, Tc, z_flat, u0, v0, cos, sin, o, q, nrm, lists, counts, blk, g, eps, search, plan):
    """:func:`_score`'s batches as one fused Pallas kernel, a program per candidate
    (:func:`jaxgrasp.fused.slices`), then the force balance. ``sel (C,)``: flat candidate
    indices (``Tc``: none). Returns sigma, scored, n_grasped, width ``(C,)``."""
    G, m = u0.shape[1], u0.shape[2]
    K = cos.shape[0]
    dtype = z_flat.dtype
    safe = jnp.minimum(sel, Tc - 1)
    gr, rem = jnp.divmod(safe, G * m * K)
    gi, rem = jnp.divmod(rem, m * K)
    mi, ki = jnp.divmod(rem, K)
    u, y = geo.axes(u0[gr, gi, mi], v0[gr, gi, mi], cos[ki][:, None], sin[ki][:, None])
    qq, nn, oo = q[gr, mi], nrm[gr, mi], o[gr]
    r1, w = g.r1[gi], g.w[gi]
    rest = jnp.stack([z_flat[safe], r1, w, jnp.broadcast_to(eps, r1.shape)], -1)
    row = jnp.concatenate([fused.frame_rows(qq, nn, u, y), rest, oo, g.r2[gi][:, None]], -1)  # (C, 20)
    row = jnp.pad(row, [(0, 0), (0, fused.SCORE_ROWS - row.shape[-1])])
    Pk_in = plan.angle_caps()[1]
    npts = jnp.where(sel < Tc, jnp.minimum(counts[gr, ki], Pk_in), 0)
    meta = jnp.stack([gr, ki, npts, jnp.zeros_like(gr)], -1).astype(jnp.int32)
    px, py, pz, flags = _flat_points(blk)
    ds = float(search.slice_step)
    lo, hi, cnt = fused.slices(meta, lists, px, py, pz, flags, row.astype(dtype),
                               num_slices=plan.num_slices, tile=plan.fused_tile, block=BLOCK, ds=ds,
                               finger_thickness=_reach_ft(search), num_warps=plan.fused_warps,
                               interpret=fused.interpret())
    return jax.vmap(geo.force_balance, (0, 0, None))(geo.Slices(lo, hi, cnt), w, jnp.asarray(ds, dtype))


def _flat_points(blk: _Blocks):
    """The blocks' points as flat ``(NB * BLOCK,)`` coordinate arrays and int32 flags
    (:data:`jaxgrasp.fused.FLAG_VALID`, :data:`jaxgrasp.fused.FLAG_SEEN`), for the fused kernels."""
    flat = blk.xyz.reshape(-1, 3)
    flags = blk.valid.astype(jnp.int32) * fused.FLAG_VALID + blk.seen.astype(jnp.int32) * fused.FLAG_SEEN
    return flat[:, 0], flat[:, 1], flat[:, 2], flags.reshape(-1)


def _morton_order(p, mask):
    """Permutation ``(M,)`` of points ``p (M, 3)`` along a Morton (Z-order) curve, masked-out
    points last (stable: ties keep their order)."""
    return jnp.argsort(jnp.where(mask, _morton_codes(p, mask), jnp.int32(2**30)), stable=True)


def _morton_codes(xyz, valid):
    """``(N,)`` int32 30-bit Morton codes of points ``xyz (N, 3)`` on a 1024^3 grid over the
    bounding cube of the valid ones."""
    big = jnp.asarray(jnp.inf, xyz.dtype)
    lo = jnp.min(jnp.where(valid[:, None], xyz, big), axis=0)
    hi = jnp.max(jnp.where(valid[:, None], xyz, -big), axis=0)
    lo = jnp.where(jnp.isfinite(lo), lo, 0.0)
    span = jnp.maximum(jnp.max(jnp.where(jnp.isfinite(hi), hi, 0.0) - lo), 1e-9)
    cell = jnp.clip(jnp.floor((jnp.where(valid[:, None], xyz, lo) - lo) / span * 1023), 0, 1023).astype(jnp.int32)
    code = jnp.zeros(xyz.shape[:1], jnp.int32)
    for bit in range(10):
        for ax in range(3):
            code = code | (((cell[:, ax] >> bit) & 1) << (3 * bit + ax))
    return code


def _evaluate_body(cloud: ObjectCloud, gripper: Gripper, idx, idx_mask, search: Search, plan: Plan):
    """The kernel with explicit static sizes (see :func:`plan_sizes`), not yet jitted.

    Args:
      cloud: padded :class:`ObjectCloud` (N object points, U unseen points).
      gripper: :class:`Gripper` of shape ``(G,)``.
      idx: ``(M,)`` int32 grasp-point indices into ``cloud.points``, ``M = plan.num_grasp_points``,
        in the order of the groups (consecutive ``plan.group``; see :func:`_in_groups`).
      idx_mask: ``(M,)`` bool, False for padding of the grasp-point axis.
    Returns:
      ``(candidates, need)``: :class:`Candidates` with leading axes ``(G, M, K)``, and ``(5,)``
      int32: the largest neighbour count, inner count, per-angle count and per-angle inner count
      of a group, and the number of candidates scored. The results are exact when these are at
      most ``plan.capacity``, ``plan.inner_capacity``, ``plan.angle_caps()`` and (if it is not
      0) ``plan.score_capacity``.
    """
    xyz, xvalid, xseen = _extended(cloud)
    dtype = cloud.points.dtype
    g = Gripper.__new__(Gripper)
    for k in ("r1", "r2", "w"):
        object.__setattr__(g, k, jnp.asarray(getattr(gripper, k), dtype))
    angles = jnp.asarray(np.arange(plan.num_angles) * search.angle_step, dtype)  # float64, then cast
    cos, sin = jnp.cos(angles), jnp.sin(angles)
    reach = _reach(g, search.eps).astype(dtype)
    eps = jnp.asarray(search.eps, dtype)
    shape = (-1, plan.groups_per_chunk, plan.group)
    rows = idx.reshape(shape)
    rmask = (idx_mask & cloud.mask[idx]).reshape(shape)
    blk = _blocks(xyz, xvalid, xseen)
    one_group = functools.partial(
        _group, cloud=cloud, blk=blk, g=g, cos=cos, sin=sin, reach=reach, search=search, plan=plan,
    )
    if plan.fused_tile:
        out = _fused_groups(rows, rmask, cloud=cloud, blk=blk, g=g, cos=cos, sin=sin, reach=reach, search=search,
                            plan=plan)
    else:
        out = jax.lax.map(lambda a: jax.vmap(one_group)(*a), (rows, rmask))
        out = _GroupOut(*(x.reshape((-1,) + x.shape[2:]) for x in out))  # (NG, ...)
    rows = rows.reshape(-1, plan.group)
    # Point rules reject where active (Search.corridor for the corridor); their flags are kept.
    rejected = (out.flags & active_bits(plan.rules, search)) != 0
    below, hits = _support_stages(search, out.floor, out.contact)
    to_score = out.has_band & (search.score_all | ~(rejected | below | hits))
    q = cloud.points[rows] - out.o[:, None]
    sigma, scored, n_grasped, width, survivors = _score(
        to_score, out.z_c, out.u0, out.v0, cos, sin, out.o, q, cloud.normals[rows], out.lists, out.counts,
        blk, g, eps, search, plan)
    reason = _reasons(plan.rules, search, live=rmask.reshape(-1, 1, plan.group, 1), has_band=out.has_band,
                      flags=out.flags, scored=scored, below=below, hits=hits, sigma=sigma)

    def merge(x):  # (NG, G, m, ...) -> (G, M, ...)
        x = jnp.moveaxis(x, 1, 0)
        return x.reshape((x.shape[0], -1) + x.shape[3:])

    reason, sigma, u0, v0, n_grasped, width = (merge(x) for x in (reason, sigma, out.u0, out.v0, n_grasped, width))
    has_band, z_c, flags, contact = (merge(x) for x in (out.has_band, out.z_c, out.flags, out.contact))
    normal = cloud.normals[idx]
    axis = geo.axes(u0[:, :, None], v0[:, :, None], cos[:, None], sin[:, None])[0]
    z_c = jnp.where(has_band, z_c, jnp.nan)
    centre = cloud.points[idx][None, :, None, :] + z_c[..., None] * normal[None, :, None, :]
    cands = Candidates(
        reason=reason,
        flags=jnp.where(has_band, flags, 0),
        z_c=z_c,
        lift=z_c - contact,
        centre=centre,
        axis=axis,
        normal=normal,
        n_grasped=n_grasped,
        width=width,
        sigma=sigma,
        point_index=idx.astype(jnp.int32),
        angles=angles,
        object_centre=geo.object_centre(cloud.points, cloud.mask, cloud.plane.astype(dtype)),
        gripper=g,
    )
    need = jnp.concatenate([jnp.max(out.need, axis=0), survivors[None]])
    return cands, need


def _support_stages(search: Search, floor, contact):
    """``(below, hits)`` bool, shaped as ``floor``: the approach comes from below the allowed
    elevation (``floor`` is ``+inf``), and the hand cannot clear the plane (ALGORITHM.md 6b):
    with ``Search.support == "reject"``, the floor lies above first contact ``contact``; with
    ``"lift"``, more than ``Search.max_lift`` above it."""
    below = floor == jnp.inf
    finite = jnp.isfinite(floor)
    if search.support == "reject":
        hits = finite & (floor > contact)
    elif search.support == "lift":
        hits = finite & (floor - contact > search.max_lift)
    else:
        hits = jnp.zeros(floor.shape, bool)
    return below, hits


def _reasons(rows, search: Search, *, live, has_band, flags, scored, below=False, hits=False, sigma=None):
    """``Candidates.reason`` (int32): the code of the first rule of ``rows`` (a rule table, in
    precedence order) that each candidate fails, OK where none. Stages: ``live`` (False:
    padding), ``below`` (``approach_below``), ``has_band``, ``hits`` (``hits_support``),
    ``scored``, ``sigma`` (``unbalanced`` above ``search.max_sigma_deg``; None: never); point
    rules: their bit of ``flags``, where active under ``search``.
    ``unreachable`` and ``hits_neighbour`` are never set here (:func:`jaxgrasp.select.reachable_ranking`,
    :mod:`jaxgrasp.neighbours`). Broadcastable arrays."""
    bits = {r.name: 1 << i for i, r in enumerate(point_rules(rows))}
    false = jnp.zeros((), bool)
    stage = {Reason.PADDING: lambda: ~live, Reason.NO_BAND_POINTS: lambda: ~has_band,
             Reason.TOO_FEW_SLICES: lambda: ~scored, Reason.APPROACH_BELOW: lambda: jnp.asarray(below),
             Reason.HITS_SUPPORT: lambda: jnp.asarray(hits), Reason.UNREACHABLE: lambda: false,
             Reason.HITS_NEIGHBOUR: lambda: false,
             Reason.UNBALANCED: lambda: false if sigma is None else sigma > math.radians(search.max_sigma_deg)}
    conds, codes = [], []
    for r in rows:
        if r.code == Reason.OK:
            continue
        if r.is_point_rule:
            if not r.active(search):
                continue
            conds.append((flags & bits[r.name]) != 0)
        else:
            conds.append(stage[r.code]())
        codes.append(int(r.code))
    return jnp.select(conds, codes, int(Reason.OK)).astype(jnp.int32)


@functools.partial(jax.jit, static_argnames=("search", "plan"))
def evaluate_planned(cloud: ObjectCloud, gripper: Gripper, idx, idx_mask, search: Search, plan: Plan):
    """The pure, jitted kernel on one device, with explicit static sizes (:func:`plan_sizes`).

    Args:
      cloud: padded :class:`ObjectCloud`; gripper: :class:`Gripper` of shape ``(G,)``.
      idx: ``(M,)`` int32 grasp-point indices, ``M = plan.num_grasp_points``, in any order (the
        kernel sorts them into spatial groups and returns the caller's order).
      idx_mask: ``(M,)`` bool, False for padding of the grasp-point axis.
      search, plan: static settings and sizes.
    Returns:
      ``(candidates, need)``: :class:`Candidates` with leading axes ``(G, M, K)``, and ``(5,)``
      int32: the largest neighbour count, inner count, per-angle count and per-angle inner count
      of a group of grasp points, and the number of candidates scored. The candidates are exact
      when these fit the plan (``_fits``: capacity, inner_capacity, angle_caps(), and
      score_capacity unless it is 0); otherwise some points or candidates were left out and the
      call must be repeated with a larger plan (:func:`evaluate` does this).
    """
    return _in_groups(cloud, idx, idx_mask, lambda i, m: _evaluate_body(cloud, gripper, i, m, search, plan))


def _in_groups(cloud: ObjectCloud, idx, idx_mask, body):
    """Call ``body(idx, idx_mask) -> (candidates, need)`` on the grasp points sorted along a
    Morton curve (real ones first: consecutive grasp points are near each other and share a
    group) and return the candidates in the order of ``idx``."""
    live = idx_mask & cloud.mask[idx]
    order = _morton_order(cloud.points[idx], live)
    cands, need = body(idx[order], idx_mask[order])
    inverse = jnp.zeros_like(order).at[order].set(jnp.arange(order.shape[0], dtype=order.dtype))
    return cands.take("m", inverse), need


def _candidate_specs(axis: str):
    """Partition specs of :class:`Candidates` with the grasp-point axis split over ``axis``."""
    from jax.sharding import PartitionSpec as P

    return Candidates.from_axes(lambda axes: P(*(axis if a == "m" else None for a in axes)), _spec_gripper)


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

    sharded = jax.shard_map(
        body,
        mesh=mesh,
        in_specs=(P(), P(), P("d"), P("d")),
        out_specs=(_candidate_specs("d"), P("d")),
        check_vma=False,
    )
    # One global spatial order, then consecutive shards: the groups (and so the results) are
    # those of one device.
    cands, need = _in_groups(cloud, idx, idx_mask, lambda i, m: sharded(cloud, gripper, i, m))
    return cands, jnp.max(need, axis=0)


def device_mesh(devices=None):
    """A 1-D :class:`jax.sharding.Mesh` (axis ``"d"``) over ``devices``: ``None`` or ``"all"``
    for every local device of the default backend, an int for the first that many, or a list."""
    local = jax.local_devices()
    if devices is None or devices == "all":
        return _mesh_of(tuple(local))
    if isinstance(devices, (int, np.integer)) and not isinstance(devices, bool):
        if not 1 <= int(devices) <= len(local):
            raise InputError(f"devices: must lie in [1, {len(local)}] (local devices), got {devices}")
        devs = local[: int(devices)]
    else:
        devs = list(devices)
        if not devs:
            raise InputError("devices: at least one device is needed")
    return _mesh_of(tuple(devs))


@functools.lru_cache(maxsize=64)
def _mesh_of(devs: tuple):
    from jax.sharding import Mesh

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


def _check_arguments(clouds: dict, gripper, search) -> None:
    """``InputError`` naming the argument unless every value of ``clouds`` (name -> value) is an
    :class:`ObjectCloud`, ``gripper`` a :class:`Gripper` and ``search`` a :class:`Search`."""
    for name, c in clouds.items():
        if not isinstance(c, ObjectCloud):
            raise InputError(f"{name}: expected an ObjectCloud, got {type(c).__name__}")
    if not isinstance(gripper, Gripper):
        raise InputError(f"gripper: expected a Gripper, got {type(gripper).__name__}")
    if not isinstance(search, Search):
        raise InputError(f"search: expected a Search, got {type(search).__name__}")


def evaluate(
    cloud: ObjectCloud, gripper: Gripper, search: Search = Search(), indices=None, *, devices=None,
    progress=None, obstacles=None,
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
      progress: None, or ``progress(done, total, message)`` (e.g.
        :func:`jaxgrasp.commands.progress_bar`): with explicit ``indices`` and more than
        :data:`PROGRESS_CHUNK` candidates, the grasp points are evaluated in chunks of equal
        size (one compiled program) and ``progress`` is called after each (``done`` and
        ``total`` in candidates); otherwise once at the end. Reasons do not depend on it, and
        the floats only to rounding (a chunk groups its grasp points differently, and the
        first-axis sums run over each group's shared neighbours).
      obstacles: the other objects of the scene (:class:`jaxgrasp.neighbours.Obstacles`, or
        ``(n, 3)`` points [m], camera frame; perception's ``PerceptionResult.obstacles``), or
        None: feasible candidates whose hand path holds one are ``hits_neighbour``
        (:mod:`jaxgrasp.neighbours`, one more jitted call on the feasible candidates).

    Returns:
      :class:`Candidates` with leading axes ``(G, M, K)``, ``K = search.num_angles``.

    The first call for given shapes makes one small pass to size the neighbour capacities (on a
    GPU, also a second call to size the survivor capacity); later calls reuse that plan and
    check the need the kernel reports (one small host sync), repeating the call with a larger
    plan if it did not fit. Sizes are rounded up to buckets with headroom so that similar clouds
    and grippers share a compiled kernel.
    """
    _check_arguments({"cloud": cloud}, gripper, search)
    if obstacles is not None:
        from . import neighbours

        obs = neighbours._as_obstacles(obstacles)
        out = evaluate(cloud, gripper, search, indices, devices=devices, progress=progress)
        return neighbours.apply(out, obs, search)
    if cloud.num_points < 3:
        raise InputError(f"ObjectCloud.mask: {cloud.num_points} valid point(s); at least 3 are needed")
    g = gripper.batched()
    idx, idx_mask, real_m = _grasp_indices(cloud, indices)
    check_workload(cloud.num_points if real_m is None else real_m, search.num_angles, g.shape[0],
                   angle_step_deg=search.angle_step_deg, warn=progress is None)  # before a call of hours
    if progress is not None:
        per_point = search.num_angles * g.shape[0]
        step = max(group_size(), PROGRESS_CHUNK // max(per_point, 1) // group_size() * group_size())
        if real_m is not None and real_m > step:
            return _in_chunks(cloud, gripper, search, np.asarray(indices), devices, progress, step)
        out = evaluate(cloud, gripper, search, indices, devices=devices)
        progress(out.size, out.size, "candidates")
        return out
    mesh = device_mesh(devices)
    if mesh.devices.size > 1 and jax.default_backend() == "cpu" and g.shape[0] > plans.CPU_SHARD_MAX_G:
        mesh = device_mesh(1)  # see plans.CPU_SHARD_MAX_G
    D = mesh.devices.size
    M0 = idx.shape[0]
    group = group_size()
    key_m = round_up(M0, group)
    plan = _known_plan(cloud, g, search, key_m)
    fresh = plan is None
    if fresh and plans.whole_cloud_capacity() and search.neighbour_capacity is None:
        # CPU: capacities of the whole cloud (plans.CPU_WHOLE_CLOUD): no counting pass, and one
        # compiled program per cloud shape
        total = plans.points_capacity(cloud)
        plan = _reuse_or_plan(cloud, g, search, key_m, (total, total))
    elif fresh:  # first call for these shapes: size the capacities from the counts
        counts = _both_counts(cloud, g, search, idx, idx_mask, group).max(axis=0)
        plan = _reuse_or_plan(cloud, g, search, key_m, (int(counts[0]), int(counts[1])))

    def run(plan):
        ii, mm = _pad_to(idx, idx_mask, plan.chunk * D)
        if D == 1:
            # numpy arguments straight to the jitted call, and a device context only for another
            # device than the default: an eager jnp.asarray, or the context, cost about 0.4 ms
            # each per call on a GPU
            dev = mesh.devices.ravel()[0]
            with contextlib.nullcontext() if dev == jax.devices()[0] else jax.default_device(dev):
                out, need = _call("kernel.evaluate_planned", evaluate_planned,
                                  {"search": search, "plan": plan}, (cloud, g, ii, mm))
        else:
            local = plan._replace(num_grasp_points=ii.shape[0] // D)
            out, need = _call("kernel.evaluate_sharded", evaluate_sharded,
                              {"search": search, "plan": local, "mesh": mesh}, (cloud, g, ii, mm), mesh=mesh)
        return out, tuple(int(x) for x in np.asarray(need))

    out = _run_planned(run, cloud, g, search, key_m, plan, fresh)
    n = real_m if real_m is not None else M0
    return out if n == out.reason.shape[1] else _head(out, n)


@functools.partial(jax.jit, static_argnames=("search", "plan"))
def _evaluate_objects(clouds: ObjectCloud, gripper: Gripper, idx, idx_mask, search: Search, plan: Plan):
    """:func:`evaluate_planned` vmapped over a leading object axis of ``clouds`` (stacked, same
    padded shapes), ``idx``, ``idx_mask`` ``(O, M)``; the gripper is shared."""
    return jax.vmap(lambda c, i, m: evaluate_planned(c, gripper, i, m, search, plan))(clouds, idx, idx_mask)


OBJECT_BATCH = {"cpu": False, "gpu": True}
"""Per backend: whether :func:`evaluate_objects` vmaps the objects of one size into one call
and tests every object's obstacles in one call (:func:`jaxgrasp.neighbours.apply_many`). On a
GPU it does (each call's fixed cost, not its arithmetic, dominates at these sizes). On a CPU
the kernel's loops run for data-dependent counts (no work on padding), and vmapped over objects
every object runs for the longest one, and the batched obstacle test pads every object to the
most feasible candidates and obstacle points: there each object is one :func:`evaluate` call
(measured on 7 objects of a table, 2-core CPU, one XLA device: 9.7 s vmapped with the batched
obstacle test against 4.7 s one by one)."""


def evaluate_objects(clouds, gripper: Gripper, search: Search = Search(), indices=None, *,
                     obstacles=None) -> list[Candidates]:
    """Every candidate of several objects in one call: on a GPU the object is one more batch axis
    (one jitted call per object size); on a CPU one :func:`evaluate` per object
    (:data:`OBJECT_BATCH`).

    Args:
      clouds: a sequence of ``O`` :class:`ObjectCloud` (camera frame, metres; e.g.
        :meth:`jaxgrasp.perception.PerceptionResult.object_clouds` of a scene), padded here to one
        shape (powers of two, :func:`jaxgrasp.types.coarse_padding`).
      gripper, search: as :func:`evaluate` (one gripper batch for every object).
      indices: None (every point of each object), an int (an evenly strided subsample of that
        many grasp points per object, :func:`jaxgrasp.sources.grasp_indices`), or a sequence of
        ``O`` index arrays into each cloud's points.
      obstacles: None, or a sequence of ``O`` obstacle sets (``(n, 3)`` points [m] or
        :class:`jaxgrasp.neighbours.Obstacles`, e.g. the other objects' points) tested after the
        kernel as :func:`evaluate` does (``hits_neighbour``; on a GPU every object's test in
        one call, :func:`jaxgrasp.neighbours.apply_many`).

    Returns ``O`` :class:`Candidates`, each ``(G, M_o, K)`` over that object's grasp points: the
    same reasons as one :func:`evaluate` call per object (tested). Where :data:`OBJECT_BATCH`
    says so (a GPU; not a CPU, where each object is one :func:`evaluate` call), the objects are grouped by
    their padded number of points (:func:`jaxgrasp.types.coarse_padding`, a power of two; the
    unseen points padded to the group's largest) and each group is one vmapped, jitted call whose
    capacities cover its objects (repeated with a larger plan if one did not fit, as
    :func:`evaluate` does): one compiled program per size, not every object padded to the
    largest one.
    """
    from . import neighbours
    from .sources import grasp_indices
    from .types import coarse_padding

    clouds = list(clouds)
    if not clouds:
        raise InputError("clouds: at least one ObjectCloud is needed")
    _check_arguments({f"clouds[{i}]": c for i, c in enumerate(clouds)}, gripper, search)
    O = len(clouds)
    if obstacles is not None and len(obstacles) != O:
        raise InputError(f"obstacles: expected one obstacle set per cloud ({O}), got {len(obstacles)}")
    if indices is None or isinstance(indices, (int, np.integer)):
        indices = [grasp_indices(c, None if indices is None else int(indices)) for c in clouds]
    elif len(indices) != O:
        raise InputError(f"indices: expected one index array per cloud ({O}), got {len(indices)}")
    g = gripper.batched()
    # one vmapped call per size of the padded points (a power of two), the unseen points padded
    # to the group's largest: a small object is not padded to the largest one's size
    first = [coarse_padding(c) for c in clouds]
    count = [int(c.points.shape[0]) if i is None else int(np.asarray(i).shape[0]) for c, i in zip(first, indices)]
    check_workload(sum(count), search.num_angles, g.shape[0], angle_step_deg=search.angle_step_deg)
    if not OBJECT_BATCH.get(jax.default_backend(), True):  # a CPU: one call per object
        return [evaluate(c, gripper, search, i, obstacles=o)
                for c, i, o in zip(first, indices, obstacles or [None] * O)]
    buckets: dict = {}
    for o, c in enumerate(first):
        buckets.setdefault(int(c.points.shape[0]), []).append(o)
    result: list = [None] * O
    for N, members in buckets.items():
        U = max(int(first[o].unseen.shape[0]) for o in members)
        group = [coarse_padding(first[o], N, U) for o in members]
        for o, c in zip(members, _evaluate_group(group, g, search, [indices[o] for o in members])):
            result[o] = c
    # every object's obstacle test in one call
    return result if obstacles is None else neighbours.apply_many(result, obstacles, search)


def _evaluate_group(padded: list, g: Gripper, search: Search, indices: list) -> list[Candidates]:
    """:func:`evaluate_objects` of objects padded to one shape: one vmapped, jitted call (its
    capacities cover every object; repeated with a larger plan if one did not fit), planned as
    :func:`evaluate` plans one object: a known plan is reused without a counting pass, and a
    fresh one with static scoring batches (GPU) is tightened once to what the call needed."""
    group = group_size()
    rows = [_grasp_indices(c, i) for c, i in zip(padded, indices)]
    M = round_up(max(r[0].shape[0] for r in rows), group)
    idx, msk = (np.stack(a) for a in zip(*(_pad_to(r[0], r[1], M) for r in rows)))
    real = tuple(r[2] if r[2] is not None else int(r[0].shape[0]) for r in rows)
    stack = jax.tree.map(lambda *x: np.stack(x) if all(isinstance(a, np.ndarray) for a in x) else jnp.stack(x),
                         *padded)  # numpy clouds are stacked on the host: one transfer per field
    ref = padded[int(np.argmax([c.num_points for c in padded]))]
    plan = _known_plan(ref, g, search, M)
    fresh = plan is None
    if fresh and plans.whole_cloud_capacity() and search.neighbour_capacity is None:
        total = plans.points_capacity(ref)
        plan = _reuse_or_plan(ref, g, search, M, (total, total))
    elif fresh:
        counts = np.max([_both_counts(c, g, search, i, m, group).max(axis=0) for c, i, m in zip(padded, idx, msk)],
                        axis=0)
        plan = _reuse_or_plan(ref, g, search, M, (int(counts[0]), int(counts[1])))

    def run(plan):
        ii, mm = zip(*(_pad_to(i, m, plan.chunk) for i, m in zip(idx, msk)))
        out, need = _evaluate_objects(stack, g, np.stack(ii), np.stack(mm), search=search, plan=plan)
        return out, tuple(int(x) for x in np.asarray(need).max(axis=0))  # what the neediest object needed

    out = _run_planned(run, ref, g, search, M, plan, fresh)
    parts = [c if n == c.reason.shape[1] else _head(c, n) for c, n in zip(_unstack(out), real)]
    return [dataclasses.replace(c, gripper=g) for c in parts]


@jax.jit
def _unstack(out: Candidates) -> tuple:
    """The objects' :class:`Candidates` of a vmapped call (leading object axis): one dispatch,
    not one per field and object, compiled per shape only (each object's padding rows are then
    dropped by :func:`_head`, compiled per size as for :func:`evaluate`)."""
    return tuple(jax.tree.map(lambda x: x[o], out) for o in range(out.reason.shape[0]))


def _call(name: str, fn, static: dict, args: tuple, mesh=None):
    """``fn(*args, **static)`` through :func:`jaxgrasp.programs.call` (the exported-program
    cache, when it is on) unless the plan's rule table holds a registered rule: a user's mask
    function is not part of a cache key, so those kernels are always traced."""
    if all(r in BUILTIN for r in static["plan"].rules):
        return programs.call(name, fn, static, args, mesh=mesh)
    return fn(*args, **static)


PROGRESS_CHUNK = 1_000_000
"""Candidates per chunk of :func:`evaluate` with ``progress``: about 10 s on the 2-core CPU
(100 k candidates/s), under a tenth of a second on a GPU."""


def _in_chunks(cloud, gripper, search, indices: np.ndarray, devices, progress, step: int) -> Candidates:
    """:func:`evaluate` of ``indices (M,)`` in chunks of ``step`` grasp points (the last one
    padded with its last index, so that every chunk runs the same compiled program; the padding
    rows are dropped), calling ``progress`` after each."""
    M = indices.size
    per_point = search.num_angles * gripper.batched().shape[0]
    parts = []
    for start in range(0, M, step):
        part = indices[start:start + step]
        n = part.size
        if n < step:
            part = np.concatenate([part, np.full(step - n, part[-1], part.dtype)])
        with warnings.catch_warnings():  # the caller shows progress: no "no progress" warning per chunk
            warnings.simplefilter("ignore", WorkloadWarning)
            c = evaluate(cloud, gripper, search, part, devices=devices)
        parts.append(c if n == step else _head(c, n))
        jax.block_until_ready(parts[-1].reason)
        progress(min(start + step, M) * per_point, M * per_point, "candidates")
    return Candidates.concatenate(parts, "m")


def _run_planned(run, cloud, g, search, num_grasp_points, plan: Plan, fresh: bool):
    """``run(plan) -> (out, need)`` until ``plan`` fits what the call needed: the kernel reports
    its need, so a known plan is reused optimistically (no counting pass) and the call repeated
    with a larger one if it was too small. Where the plan is ``fresh`` (sized from counts) and
    scores in static batches (GPU), whose work is in proportion to the survivor capacity (the first
    plan covers every candidate, and per-angle lists as long as a group's), it is tightened once
    to what the call needed. Returns the last call's ``out``; the plans are remembered under
    ``cloud``'s shapes (:func:`_reuse_or_plan`)."""
    while True:
        out, need = run(plan)
        if not _fits(plan, need):
            plan = _reuse_or_plan(cloud, g, search, num_grasp_points, need)
            continue
        if fresh and plan.score_capacity:
            fresh = False
            tight = _reuse_or_plan(cloud, g, search, num_grasp_points, need, tighten=True)
            if tight != plan:
                plan = tight
                continue
        return out


def _fits(plan: Plan, need) -> bool:
    """Whether a call's ``need`` (see :func:`evaluate_planned`) fitted ``plan``: exact results."""
    Pk, Pk_in = plan.angle_caps()
    return (need[0] <= plan.capacity and need[1] <= plan.inner_capacity and need[2] <= Pk and need[3] <= Pk_in
            and (plan.score_capacity == 0 or need[4] <= plan.score_capacity))


_PLANS: dict = {}
"""Plans chosen by :func:`evaluate`, by :func:`_plan_key` (shapes, search, rule table, backend)."""


def _plan_key(cloud, g, search, num_grasp_points):
    return (cloud.points.shape, cloud.unseen.shape, str(cloud.points.dtype), g.shape, search, num_grasp_points,
            jax.default_backend(), rule_table())


def _known_plan(cloud, g, search, num_grasp_points) -> Plan | None:
    """The plan used before for these shapes, if its slices cover the gripper batch ``g``."""
    old = _PLANS.get(_plan_key(cloud, g, search, num_grasp_points))
    if old is not None and old.num_slices >= slices_needed(g.w, search.slice_step):
        return old
    return None


def _reuse_or_plan(cloud, g, search, num_grasp_points, need, tighten=False) -> Plan:
    """A plan for this cloud shape, gripper batch shape and search that covers ``need`` (the
    counts of :func:`evaluate_planned`; the first two only: per-angle lists as large as the
    group's, every candidate scored). The plan compiled before is kept while it covers the need
    (so evaluating another gripper does not recompile); else a new one with headroom,
    remembered for next time. ``tighten``: size the per-angle lists and the survivors from the
    need even where the old plan covers them. Larger sizes give identical results."""
    key = _plan_key(cloud, g, search, num_grasp_points)
    need_s = slices_needed(g.w, search.slice_step)
    old = _PLANS.get(key)
    full = len(need) == 5
    if old is not None and not tighten and old.num_slices >= need_s and (
            _fits(old, need) if full else (old.capacity >= need[0] and old.inner_capacity >= need[1])):
        return old
    head = lambda x: int(math.ceil(x * plans.HEADROOM))
    want = need[0] if search.neighbour_capacity is not None else head(need[0])
    want_in = head(need[1])
    angle = (head(need[2]), head(need[3])) if full else None
    surv = head(need[4]) if full else None
    if old is not None:
        # (a user's neighbour_capacity is the capacity itself: the old one may be rounded above it)
        want = want if search.neighbour_capacity is not None else max(want, old.capacity)
        want_in = max(want_in, old.inner_capacity)
        if angle is not None and not tighten:
            Pk, Pk_in = old.angle_caps()
            angle = (max(angle[0], Pk), max(angle[1], Pk_in))
            surv = max(surv, old.score_capacity)
    plan = plan_sizes(cloud, g, search, num_grasp_points, want, group_size(), jax.default_backend(), max_inner=want_in,
                      max_angle=angle, max_survivors=surv)
    if old is not None and search.max_slices is None:
        plan = plan._replace(num_slices=max(plan.num_slices, old.num_slices))
    _PLANS[key] = plan
    return plan


def _pad_to(idx: np.ndarray, mask: np.ndarray, multiple: int):
    extra = round_up(idx.shape[0], multiple) - idx.shape[0]
    if extra:
        idx = np.concatenate([idx, np.zeros(extra, idx.dtype)])
        mask = np.concatenate([mask, np.zeros(extra, bool)])
    return idx, mask


@functools.partial(jax.jit, static_argnames=("n",))
def _head(c: Candidates, n: int) -> Candidates:
    """Candidates of the first ``n`` grasp points (drops the padding of the M axis)."""
    return c.take("m", slice(0, n))


def plan_for(cloud: ObjectCloud, gripper: Gripper, search: Search = Search(), indices=None, *,
             group: int | None = None) -> Plan:
    """The plan :func:`evaluate` settles on for these grasp points, with groups of ``group``
    (default :func:`~jaxgrasp.plans.group_size`): sized from the neighbour counts, then (per-angle
    lists, survivors) from what a first call needed, with :data:`~jaxgrasp.plans.HEADROOM`.

    Args: as :func:`evaluate` (``indices (M,)`` into ``cloud.points``, None: every point).
    Returns: a :class:`~jaxgrasp.plans.Plan` for ``M`` grasp points (``num_grasp_points`` rounded
    up to its chunk); change its steps with :func:`jaxgrasp.plans.override` and run it with
    :func:`evaluate_planned` (``benchmarks/tune.py`` does).
    """
    g = gripper.batched()
    group = group or group_size()
    idx, mask, real = _grasp_indices(cloud, indices)
    n = idx.shape[0] if real is None else real
    idx, mask = idx[:n], mask[:n]
    cnt = _both_counts(cloud, g, search, idx, mask, group).max(axis=0)
    first = plan_sizes(cloud, g, search, round_up(n, group), int(cnt[0]), group, max_inner=int(cnt[1]))
    ii, mm = _pad_to(idx, mask, first.chunk)
    need = [int(x) for x in np.asarray(evaluate_planned(cloud, g, ii, mm, search, first)[1])]
    head = lambda x: int(math.ceil(x * plans.HEADROOM))
    return plan_sizes(cloud, g, search, round_up(n, group), head(need[0]), group, max_inner=head(need[1]),
                      max_angle=(head(need[2]), head(need[3])), max_survivors=head(need[4]))
