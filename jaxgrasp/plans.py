"""Static sizes of the compiled kernel (:class:`Plan`) and the tuning constants that choose them.

A :class:`Plan` fixes every size the jitted kernel (:mod:`jaxgrasp.kernel`) needs: capacities
(points per group of grasp points, per axis angle, survivors to score), tiles, group and chunk
sizes, whether the fused Pallas kernels run (:mod:`jaxgrasp.fused`), and the rule table
(:mod:`jaxgrasp.rules`) it evaluates. It is part of the kernel's static key: two plans compile
two kernels; larger capacities give identical results.

:func:`plan_sizes` chooses a plan from the counts of one call; :func:`override` changes its
step sizes (tiles, groups per chunk, scoring batch, fused tile and warps) for tuning
(``python -m jaxgrasp.benchmarks.tune``). Each tuning constant below says what measured it.

numpy and jax only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import numpy as np

from .errors import InputError
from .rules import BUILTIN, Rule
from .rules import table as rule_table
from .types import Gripper, ObjectCloud, Search

__all__ = [
    "Plan", "plan_sizes", "override", "group_size", "capacity_bucket", "round_up", "slices_needed",
    "BLOCK", "GROUP", "FUSED", "FUSED_WARPS", "TILE_ELEMENTS", "MOMENT_TILE", "GPU_TILE", "GPU_SCORE_BATCH",
    "CPU_SCORE_BATCH", "HEADROOM", "CPU_SHARD_MAX_G", "CPU_WHOLE_CLOUD", "whole_cloud_capacity", "points_capacity",
]


# ----------------------------------------------------------------------------- tuning constants


BLOCK = 16
"""Points per block: the unit of pruning and gathering (``jaxgrasp.kernel``'s blocks of
Morton-sorted points). On the 8192-point bench cloud, blocks of 16 read 29 % more points than
exact per-point pruning and made the CPU kernel 1.3x faster (8: 18 % more, 32: 43 % more, both
slower)."""

GROUP = {"cpu": 32, "gpu": 32}
"""Grasp points per shared neighbour list, by backend. Measured on the 8192-point bench cloud
with per-angle lists (2-core CPU, ``jaxgrasp bench``: 32 against 8, 16 and 64; H200,
``python -m jaxgrasp.benchmarks.tune``: 32 against 16)."""

FUSED = {"cpu": 0, "gpu": 32}
"""Points per step of the fused first-contact and collision kernel (:mod:`jaxgrasp.fused`) by
backend, 0: XLA passes (:attr:`Plan.fused_tile`). GPU, measured with ``python -m
jaxgrasp.benchmarks.tune --fused 0,16,32,64 --warps 1,2,4,8`` on the 8192-point bench cloud
(the planned call alone): tiles of 32 points with 2 warps took 6.36 ms on an H100 against 6.59
and 7.53 ms (32 points, 4 and 8 warps) and 13.3, 7.25 and 8.52 ms (64 points, 2, 4 and 8
warps); on an H200 5.92 ms against 6.40, 6.15 and 14.7 ms (16/1, 16/2, 32/1). The XLA passes
took 10.26 ms in an H100 run where the fused default took 6.08 ms. On a CPU the fused kernel
would run in Pallas' interpreter, which the tests use to check it."""

FUSED_WARPS = 2
"""Warps per program of the fused kernels (:attr:`Plan.fused_warps`); measured with the tile
of :data:`FUSED` (see there: 32 points and 2 warps won on an H100 and an H200)."""

TILE_ELEMENTS = 1 << 18
"""CPU pass tiles: about this many (gripper x grasp point x angle x point) elements per step of
the first-contact and collision passes, so that a step's temporaries stay in cache: a tile of
256 points for one gripper, groups of 32 and 18 angles. Measured on the 2-core CPU, one XLA
device (``python -m jaxgrasp.benchmarks.tune --cloud bottle8192.npz --groups 32 --gpcs 1
--batches 16 --scatter 1 --tiles 128,256,512,1024``, medians of 5, a shared and noisy machine):
tiles of 128, 256, 512, 1024 points took 2.45, 1.68, 1.70, 1.83-2.18 s."""

MOMENT_TILE = 1024
"""CPU tile of the first-axis (moment) pass and of the scoring pass [points]. Its float sums
depend on the order of the points, so it must not depend on the gripper batch (a sweep's
results then equal single-gripper calls bit for bit, ``tests/test_sweep.py``). Measured as
:data:`TILE_ELEMENTS` (``--moment-tiles 512,2048``): 512, 1024, 2048 points took 1.72, 1.68,
1.77 s, within the machine's noise (same reason codes)."""

GPU_TILE = 2048
"""GPU pass tile [points] (XLA passes; the fused kernels use :data:`FUSED`). Measured on an
H100 (``python -m jaxgrasp.benchmarks.tune``, 64 groups per step): tiles of 2048 points beat one
tile of the whole capacity (17 ms against 21 ms)."""

GPU_SCORE_BATCH = 2048
"""GPU scoring: candidates per static batch, at most; the survivor capacity is a multiple of
the batch. Not measured against other sizes in isolation (the GPU figures of jaxgrasp/BENCHMARKS.md
ran with it): with the fused kernels (the GPU default) the slice pass is one
call over the whole survivor capacity, and the batch only rounds that capacity up (at most
2047 padding candidates, programs that read no point); with XLA passes each static batch is one
``lax.map`` step. Results do not depend on it."""

CPU_SCORE_BATCH = 16
"""CPU scoring: candidates per step of the loop over the survivors (no work on padding beyond
one batch). Measured as :data:`TILE_ELEMENTS` (``--batches 8,16,64``): batches of 8, 16, 64
took 1.65, 1.68, 2.04 s (8 and 16 within the machine's noise)."""

HEADROOM = 1.25
"""Capacities chosen for a cloud shape are this much above the need of the call that chose
them, so that the next cloud of the same shapes usually fits the compiled plan. Not measured:
it trades padding work against recompiles only; every call checks the need it reports and is
repeated with a larger plan where it did not fit, so results never depend on it."""

CPU_WHOLE_CLOUD = True
"""On a CPU, size the neighbour capacities (``capacity``, ``inner_capacity``) as the whole
cloud instead of counting each group's neighbourhood first: with dynamic tiles the passes loop
over the points a group needs whatever the capacity, so a larger capacity costs memory only,
and the plan then depends on the cloud's shape alone (no counting pass; one compiled program per
cloud shape, which the persistent program cache of :mod:`jaxgrasp.programs` can keep). Measured
on the 2-core development CPU, one XLA device, medians of 5 calls (capacities counted -> whole
cloud): the 8192-point bench bottle with 2048 grasp points 0.543 -> 0.516 s; a cracker box of
8841 points (1000 grasp points) 0.363 -> 0.271 s; a bleach bottle of 5727 points 0.289 ->
0.247 s; the bench bottle with all 8192 grasp points on two host devices (``jaxgrasp bench``'s
set-up), alternating in one process: 1.46, 1.56, 1.34 s counted against 1.47, 1.41, 1.39 s
whole. On the 126 views of the development set most groups' neighbourhoods are the whole
cloud already (median 99 %, 10th percentile 63 % of it). A ``Search.neighbour_capacity`` set by
the user still counts."""

CPU_SHARD_MAX_G = 16
"""Largest gripper batch sharded over XLA-CPU host devices. With 64 grippers, a call sharded
over 2 host devices of the 2-core development machine deadlocked in an all-reduce rendezvous
(8 and 16 grippers ran); larger batches run on one device (identical results, and one device
already uses every core)."""


# ----------------------------------------------------------------------------------- the plan


class Plan(NamedTuple):
    """Static sizes of one compiled kernel (all Python ints and bools, and the rule table).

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
        ``jaxgrasp.kernel``'s pruning bounds).
      moment_tile: points per step of the first-axis pass (its float sums depend on the order:
        a size independent of the gripper batch keeps sweeps equal to single calls; 0: ``tile``)
        and of the scoring pass. ``capacity``, ``inner_capacity`` and the angle capacities are
        multiples of it too.
      dynamic_tiles: loop over ``ceil(count / tile)`` tiles, the group's own count (no work on
        padding; vmapped over the groups of a chunk, the loop runs to the largest of them),
        instead of over all ``capacity / tile`` (a static, unrolled loop). Dynamic won on both:
        a 2-core CPU, and an H200 (11.2 ms against 13.6 ms, though each step of a data-dependent
        loop costs a host round trip there).
      scatter_slices: per-slice contact extremes by segment min/max (O(P) per candidate) instead
        of a dense (slices x points) masked reduction. Same results.
      angle_capacity: points per axis angle of a group (the blocks whose sphere meets some
        candidate's slab ``|q_x| <= w/2``, ``|q_y| <= r2 + eps`` at that angle; at most
        ``capacity``; 0: ``capacity``).
      angle_inner_capacity: how many of those (from the start) can hold inner points (0:
        ``inner_capacity``).
      score_capacity: candidates scored per call, a multiple of ``score_batch`` (static batches,
        good on a GPU); 0: a loop over as many batches as there are survivors (good on a CPU).
      fused_tile: points per step of the fused first-contact and collision kernel
        (:mod:`jaxgrasp.fused`, a power of 2 dividing the angle capacities; needs a power-of-2
        ``group``); 0: XLA passes. Same results. On a CPU the fused kernel runs in Pallas'
        interpreter (slow: for tests).
      fused_warps: warps per program of the fused kernel (GPU).
      rules: the rule table evaluated (:func:`jaxgrasp.rules.table` when the plan was made):
        its point rules give the flag bits, its order the reason codes.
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
    angle_capacity: int = 0
    angle_inner_capacity: int = 0
    score_capacity: int = 0
    fused_tile: int = 0
    fused_warps: int = FUSED_WARPS
    rules: tuple[Rule, ...] = tuple(sorted(BUILTIN, key=lambda r: r.precedence))

    def angle_caps(self) -> tuple[int, int]:
        """``(all, inner)`` capacities of the per-angle point lists (0: the group's)."""
        return (self.angle_capacity or self.capacity, self.angle_inner_capacity or self.inner_capacity)

    @property
    def chunk(self) -> int:
        """Grasp points per ``lax.map`` step."""
        return self.group * self.groups_per_chunk


def round_up(x: int, m: int) -> int:
    """The smallest multiple of ``m`` that is ``>= x`` (Python ints)."""
    return int(-(-int(x) // m) * m)


def slices_needed(w, ds: float) -> int:
    """Slices the widest gripper of ``w`` [m] needs: ``max ceil(w / ds)`` (``ds`` [m])."""
    return int(np.max(np.ceil(np.asarray(w, np.float64) / ds - 1e-9)))


def group_size(backend: str | None = None) -> int:
    """:data:`GROUP` of ``backend`` (default: jax's default backend)."""
    return GROUP.get(backend or jax.default_backend(), GROUP["gpu"])


def whole_cloud_capacity(backend: str | None = None) -> bool:
    """Whether plans on ``backend`` (default: jax's) take the whole cloud as their neighbour
    capacity (:data:`CPU_WHOLE_CLOUD`)."""
    return CPU_WHOLE_CLOUD and (backend or jax.default_backend()) == "cpu"


def points_capacity(cloud: ObjectCloud) -> int:
    """Every point the kernel may gather for a group: the padded object and unseen points and
    the dummy row, in whole blocks of :data:`BLOCK` (the most any capacity can be)."""
    return int((-(-(cloud.points.shape[0] + cloud.unseen.shape[0] + 1) // BLOCK) + 1) * BLOCK)


def capacity_bucket(n: int) -> int:
    """Round a neighbour count up to one of 8 steps per octave (>= 32)."""
    n = max(int(n), 32)
    step = max(1 << (n.bit_length() - 4), 4)
    return round_up(n, step)


def _fixed_or(search: Search, field: str, need: int, what: str) -> int | None:
    """The user's static cap ``Search.<field>`` if set (checked to cover ``need``), else None."""
    value = getattr(search, field)
    if value is not None and value < need:
        raise InputError(f"Search.{field}: {value} is fewer than the {need} {what}; valid: >= {need} or None")
    return value


def plan_sizes(
    cloud: ObjectCloud,
    gripper: Gripper,
    search: Search,
    num_grasp_points: int,
    max_count: int,
    group: int,
    backend: str | None = None,
    max_inner: int | None = None,
    max_angle: tuple[int, int] | None = None,
    max_survivors: int | None = None,
) -> Plan:
    """Choose the static sizes for ``num_grasp_points`` grasp points (a multiple of ``group``)
    whose largest group neighbour count is ``max_count`` (see
    :func:`jaxgrasp.kernel.neighbour_counts`) and largest inner count ``max_inner`` (None: all
    points are taken as inner); ``max_angle``: the largest per-angle counts ``(all, inner)``
    (None: the group's); ``max_survivors``: candidates to score (None: all; used on a GPU only,
    where scoring runs in static batches). The plan evaluates the current rule table."""
    backend = backend or jax.default_backend()
    g = gripper.batched()
    G = g.shape[0]
    K = search.num_angles
    need = slices_needed(g.w, search.slice_step)
    S = _fixed_or(search, "max_slices", need, "slices the widest gripper needs (ceil(w / slice_step))")
    S = round_up(max(need, 1), 8) if S is None else S
    total = points_capacity(cloud)
    P = _fixed_or(search, "neighbour_capacity", max_count, "points of the largest neighbourhood")
    P = capacity_bucket(max_count) if P is None else P
    P = int(min(P, total))
    budget = search.memory_budget_mb * 2**20
    itemsize = np.dtype(cloud.points.dtype).itemsize
    cpu = backend == "cpu"
    # Tile: on a CPU about TILE_ELEMENTS (gripper x grasp point x angle x point) elements per
    # pass step; on a GPU at most GPU_TILE points.
    if cpu:
        T = TILE_ELEMENTS // max(G * group * K, 1)
        T = 1 << int(math.floor(math.log2(max(T, 32))))
        T = int(min(T, 4096, 1 << int(math.ceil(math.log2(P)))))
        # The first axis sums floats: a tile that does not depend on the gripper batch keeps a
        # sweep's results bit-identical to one gripper at a time.
        Tm = int(min(MOMENT_TILE, 1 << int(math.ceil(math.log2(P)))))
    else:
        T = Tm = int(min(round_up(P, 32), GPU_TILE))
    fused = 0 if group & (group - 1) else FUSED.get(backend, FUSED["gpu"])  # needs a power-of-2 group
    step = max(T, Tm, fused)
    P = round_up(P, step)
    P_in = P if max_inner is None else int(min(round_up(capacity_bucket(max_inner), step), P))
    if max_angle is None:
        Pk, Pk_in = P, P_in
    else:
        Pk = int(min(round_up(capacity_bucket(max_angle[0]), step), P))
        Pk_in = int(min(round_up(capacity_bucket(max_angle[1]), step), Pk, P_in))
    # Bytes per group: gathered indices and per-angle lists, and the widest temporaries of one
    # pass step: on a CPU four (G, m, K, T) arrays; on a GPU the passes' elementwise work is
    # fused into their reductions, and what a step materialises is its (K, T) tile of points
    # and at most one (G, m, K, T) mask.
    # (fused passes: no (G, m, K, T) temporaries; the first axes' (G, m, T) mask and matrix
    # product are the widest, with the candidates' frames, 16 numbers each)
    per_group = P * 8 + K * P // BLOCK * 4 + (
        4 * G * group * K * T * itemsize if cpu
        else G * group * (Tm * 8 + K * 16 * itemsize) if fused else G * group * K * T + K * T * 16)
    groups = num_grasp_points // group
    # Groups per chunk: one on a CPU (a vmapped chunk of groups multiplies each pass step's
    # elements, which TILE_ELEMENTS sizes for one group); on a GPU with XLA passes, measured on an H200 (jaxgrasp.benchmarks.tune): 128 groups of 32 per
    # step beat 64 (and groups of 16, 64 or 128 per step); the fused passes use 256, the count
    # they were introduced and measured with (H100, tiles of 64: 6.9-7.1 ms against 10.7 ms for
    # the XLA passes at 128), not compared with other counts. Both within the memory budget.
    gpc = int(max(1, min(groups, budget // max(per_group, 1), 1 if cpu else 256 if fused else 128)))
    gpc = 1 << int(math.floor(math.log2(gpc)))
    M = round_up(num_grasp_points, group * gpc)
    # Scoring: on a CPU a loop over batches of CPU_SCORE_BATCH survivors (no work on padding);
    # on a GPU static batches of GPU_SCORE_BATCH up to the survivor capacity (no host round
    # trips).
    n_cand = G * M * K
    if cpu:
        B, C = CPU_SCORE_BATCH, 0
    else:
        want = min(n_cand if max_survivors is None else capacity_bucket(max(int(max_survivors), 1)), n_cand)
        B = int(min(GPU_SCORE_BATCH, 1 << int(math.ceil(math.log2(want)))))
        C = round_up(want, B)
    return Plan(K, int(S), P, group, gpc, int(B), M, T, P_in, Tm, dynamic_tiles=True, scatter_slices=cpu,
                angle_capacity=Pk, angle_inner_capacity=Pk_in, score_capacity=int(C), fused_tile=fused,
                rules=rule_table())


def override(
    plan: Plan,
    *,
    num_grasp_points: int | None = None,
    groups_per_chunk: int | None = None,
    score_batch: int | None = None,
    tile: int | None = None,
    moment_tile: int | None = None,
    dynamic_tiles: bool | None = None,
    scatter_slices: bool | None = None,
    fused_tile: int | None = None,
    fused_warps: int | None = None,
) -> Plan:
    """``plan`` with other step sizes (None keeps the plan's own), for tuning: capacities are
    rounded up to multiples of the new tiles, the survivor capacity (where the plan has one) to
    a multiple of the batch, ``num_grasp_points`` (the real count, default the plan's) up to a
    multiple of the new chunk. Results equal the plan's (up to float rounding of the first-axis
    sums where ``moment_tile`` changes). The group size is not changed here: capacities are
    counted per group (:func:`jaxgrasp.kernel.plan_for` makes a plan for another group)."""
    tile = tile or plan.tile
    mt = plan.moment_tile if moment_tile is None else moment_tile
    ft = plan.fused_tile if fused_tile is None else fused_tile
    fw = plan.fused_warps if fused_warps is None else fused_warps
    gpc = groups_per_chunk or plan.groups_per_chunk
    B = score_batch or plan.score_batch
    step = max(tile, mt, ft)
    cap = round_up(plan.capacity, step)
    cap_in = min(round_up(plan.inner_capacity, step), cap)
    Pk, Pk_in = plan.angle_caps()
    Pk = min(round_up(Pk, step), cap)
    Pk_in = min(round_up(Pk_in, step), Pk, cap_in)
    C = round_up(plan.score_capacity, B) if plan.score_capacity else 0
    M = round_up(plan.num_grasp_points if num_grasp_points is None else num_grasp_points, plan.group * gpc)
    return plan._replace(
        groups_per_chunk=gpc, score_batch=B, tile=tile, moment_tile=mt, capacity=cap, inner_capacity=cap_in,
        dynamic_tiles=plan.dynamic_tiles if dynamic_tiles is None else bool(dynamic_tiles),
        scatter_slices=plan.scatter_slices if scatter_slices is None else bool(scatter_slices),
        angle_capacity=Pk, angle_inner_capacity=Pk_in, score_capacity=C, fused_tile=ft, fused_warps=fw,
        num_grasp_points=M,
    )
