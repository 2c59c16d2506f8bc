"""The other objects of a scene: ``hits_neighbour`` (ALGORITHM.md 6d).

On a table with several objects the kernel evaluates the grasps of one **target** cloud; the
other objects (their seen points and their unseen parts: a neighbour's hidden back is as solid
as the target's) are **obstacles**. A candidate that passes every rule of the kernel is
``hits_neighbour`` when an obstacle point lies in the space the hand occupies at the grasp or
sweeps on its way there (:func:`jaxgrasp.geometry.in_hand_path`, grown by
``Search.neighbour_clearance``). Obstacles never take part in first contact, the grasped set or
the score: they only reject.

The test runs right after the kernel on the candidates it found feasible (typically a few per
cent of all), as jitted programs over padded sizes (feasible candidates to a power of two,
obstacle points to :func:`jaxgrasp.types.bucket_size`). It is pruned: the obstacle points are
put in Morton order in blocks of :data:`GROUP`, each with its bounding sphere; a block can hold a
point of a candidate's path only if its centre lies within the sphere's radius of the box that
bounds the path in the candidate's frame (``|q_x| <= max(w/2 + c, R_w + c)``,
``|q_y| <= max(r2 + c, R_w + c)``, ``q_z - z_c >= -(r2 + c)``). The feasible candidates, in
Morton order of their centres, share that list in groups of :data:`CANDIDATE_GROUP`: only the
(group, block) pairs that some candidate of the group keeps, compacted, are tested point by point
(the same reasons as the exact dense test, :func:`_hits_dense`: tested). Where :data:`PRUNED`
says so (the CPU; a GPU runs the dense test). On the 7 objects of the
6-object speed table (:func:`jaxgrasp.benchmarks.clutter.speed`) that is 4.5-22 % of the dense
test's point tests, and the largest object's test takes 25-36 ms instead of 500 ms (2-core CPU,
one XLA device; 0.49 s instead of 0.74 s for its whole ``evaluate`` with obstacles, and 1.64 s
instead of 2.25 s for every object of the table). :func:`jaxgrasp.evaluate` (``obstacles=``) and
:func:`jaxgrasp.reference.evaluate` (``obstacles=``) both apply it; the reference tests every
candidate and point in float64 with the same geometry.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from . import geometry as geo
from .errors import InputError
from .rules import Reason
from .types import Candidates, Search, bucket_size

__all__ = ["Obstacles", "apply", "apply_many", "hits", "BLOCK", "GROUP", "PRUNED", "CANDIDATE_GROUP", "PAIR_CHUNK", "MIN_FEASIBLE_PAD", "VOXEL"]

VOXEL = 0.004
"""[m] :meth:`Obstacles.create` keeps one point (the first) per cube of this side: every dropped
point lies within ``sqrt(3) VOXEL`` (6.9 mm) of a kept one of its object, so a surface that
enters the hand's path still has kept points there (the path keeps ``neighbour_clearance``,
5 mm, besides). Measured on a standing can with two shifted copies as neighbours (11.5 k
obstacle points, 5.4 k kept; 1514 feasible candidates, padded to 2048; 2-core CPU): 110 ms ->
45 ms per test, the same 1486 candidates rejected."""

BLOCK = 1024
"""Obstacle points per step of the exact dense test :func:`_hits_dense` (memory ``O(feasible x BLOCK)``)."""

GROUP = 32
"""Obstacle points per block of the pruned test (Morton order; one bounding sphere each)."""

CANDIDATE_GROUP = 32
"""Consecutive feasible candidates (sorted along a Morton curve of their centres) that share the
pruned test's list of blocks."""

PAIR_CHUNK = 256
"""(candidate group, block) pairs per step of the pruned test's exact pass (memory
``O(PAIR_CHUNK x CANDIDATE_GROUP x GROUP)``)."""

NEAR_CHUNK = 1024
"""Feasible candidates per step of the pruned test's coarse pass (a power of two, a multiple of
:data:`CANDIDATE_GROUP`)."""

PRUNED = {"cpu": True}
"""Per jax backend: whether :func:`hits` and :func:`apply_many` run the pruned test (True) or the
dense one (False; the default for a backend not named). Measured on the 7 objects of the 6-object
speed table: on the 2-core CPU the pruned test takes 25-36 ms for the largest object against
500 ms; on one H100 16.7 ms against 7.1 ms (there the arithmetic of the dense test is cheap and
the pruned one's count, compaction and serial chunks cost more than they save)."""

_MARGIN = 1e-5
"""[m] added to every block radius of the pruned test's coarse pass (float rounding)."""

MIN_FEASIBLE_PAD = 256
"""Feasible candidates are padded to a power of two of at least this (one compiled program per
size class)."""


@dataclasses.dataclass(frozen=True)
class Obstacles:
    """Points of the other objects of a scene (camera frame, metres), padded.

    Attributes:
      points: ``(No, 3)`` obstacle points [m]; rows where ``mask`` is False are padding.
      mask: ``(No,)`` bool, True for real points.
      ids: ``(No,)`` int32 object id of each point (perception's object ids; -1 for padding).

    Build with :meth:`create`.
    """

    points: np.ndarray
    mask: np.ndarray
    ids: np.ndarray

    @staticmethod
    def create(points, ids=None, *, pad: bool = True, voxel: float = VOXEL) -> "Obstacles":
        """Validate, thin and pad ``points (n, 3)`` [m] (camera frame, finite; ``n`` may be 0)
        with their object ids ``(n,)`` (default: all 0). ``voxel`` [m]: keep the first point of
        each object in each cube of this side (:data:`VOXEL`; 0: keep every point). ``pad``: pad
        to :func:`jaxgrasp.types.bucket_size` (similar scenes share a compiled program)."""
        try:
            pts = np.asarray(points, np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"Obstacles.points: expected an (n, 3) array of numbers: {exc}") from None
        if pts.size == 0:
            pts = pts.reshape(0, 3)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"Obstacles.points: expected shape (n, 3), got {pts.shape}")
        if not np.isfinite(pts).all():
            raise InputError(f"Obstacles.points: {int((~np.isfinite(pts)).any(1).sum())} row(s) with a non-finite value")
        n = pts.shape[0]
        if ids is None:
            ids_arr = np.zeros(n, np.int32)
        else:
            ids_arr = np.asarray(ids)
            if ids_arr.shape != (n,) or not np.issubdtype(ids_arr.dtype, np.integer):
                raise InputError(f"Obstacles.ids: expected ({n},) integers, got shape {ids_arr.shape} "
                                 f"dtype {ids_arr.dtype}")
            if n and ids_arr.min() < 0:
                raise InputError(f"Obstacles.ids: object ids must be >= 0, got {int(ids_arr.min())}")
        if not (isinstance(voxel, (int, float)) and 0.0 <= voxel <= 0.05):
            raise InputError(f"Obstacles voxel: must lie in [0, 0.05] m, got {voxel!r}")
        if n and voxel > 0:
            cell = np.floor(pts / voxel).astype(np.int64)
            cell -= cell.min(axis=0)
            span = cell.max(axis=0) + 1  # one integer per (cell, object): a 1-D unique
            key = ((ids_arr.astype(np.int64) * span[0] + cell[:, 0]) * span[1] + cell[:, 1]) * span[2] + cell[:, 2]
            _, first = np.unique(key, return_index=True)
            first.sort()
            pts, ids_arr, n = pts[first], ids_arr[first], len(first)
        size = bucket_size(n, minimum=64) if pad else max(n, 1)
        out = np.zeros((size, 3))
        out[:n] = pts
        mask = np.arange(size) < n
        full_ids = np.full(size, -1, np.int32)
        full_ids[:n] = ids_arr
        return Obstacles(out, mask, full_ids)

    @property
    def num_points(self) -> int:
        """Number of real (unpadded) obstacle points."""
        return int(np.count_nonzero(self.mask))

    def valid_points(self) -> np.ndarray:
        """``(n, 3)`` the real points [m]."""
        return self.points[self.mask]


def _as_obstacles(obstacles) -> Obstacles:
    if isinstance(obstacles, Obstacles):
        return obstacles
    return Obstacles.create(obstacles)


def _frames(c: Candidates, flat: np.ndarray):
    """Centre ``(F, 3)``, axis, closing direction, normal of the flat candidates ``flat``, and
    the gripper's ``r2, w`` ``(F,)`` (numpy float64)."""
    G, M, K = c.shape
    g_of, rest = np.divmod(flat, M * K)
    m_of = rest // K
    centre = np.asarray(c.centre, np.float64).reshape(-1, 3)[flat]
    axis = np.asarray(c.axis, np.float64).reshape(-1, 3)[flat]
    normal = np.asarray(c.normal, np.float64)[m_of]
    y = np.cross(normal, axis)
    r2 = np.asarray(c.gripper.r2, np.float64).reshape(-1)[g_of]
    w = np.asarray(c.gripper.w, np.float64).reshape(-1)[g_of]
    return centre, axis, y, normal, r2, w


def _hits_dense(centre, axis, y, normal, r2, w, points, mask, *, wrist_radius, clearance):
    """``(F,)`` bool: some real obstacle point of ``points (No, 3)`` lies in the hand's path of
    candidate ``f``, every candidate against every point (all arrays padded; ``No`` a multiple of
    :data:`BLOCK` or smaller). The exact test that :func:`_hits_pruned` prunes."""
    No = points.shape[0]
    block = min(BLOCK, No)
    nb = No // block
    pts = points.reshape(nb, block, 3)
    msk = mask.reshape(nb, block)

    def step(acc, blk):
        p, m = blk
        d = p[None, :, :] - centre[:, None, :]  # (F, B, 3), fused into the reduction
        qx = geo.dot3(d, axis[:, None, :])
        qy = geo.dot3(d, y[:, None, :])
        dz = geo.dot3(d, normal[:, None, :])
        inside = geo.in_hand_path(qx, qy, dz, r2[:, None], w[:, None], wrist_radius, clearance) & m[None, :]
        return acc | jnp.any(inside, axis=1), None

    acc, _ = jax.lax.scan(step, jnp.zeros(centre.shape[0], bool), (pts, msk))
    return acc


_hits_dense_jit = jax.jit(_hits_dense, static_argnames=("wrist_radius", "clearance"))
""":func:`_hits_dense`, jitted (one object)."""


def _near(centre, axis, y, normal, r2, w, bcentre, bradius, wrist_radius, clearance):
    """``(F, nb)`` bool: block ``b`` (centre ``bcentre (nb, 3)``, radius ``bradius (nb,)``, negative
    for an empty block) may hold a point of candidate ``f``'s path: its centre lies within the
    radius (plus :data:`_MARGIN`) of the box ``|q_x| <= max(w/2 + c, R_w + c)``,
    ``|q_y| <= max(r2 + c, R_w + c)``, ``q_z - z_c >= -(r2 + c)``, which holds both regions of
    :func:`jaxgrasp.geometry.in_hand_path`."""
    d = bcentre[None, :, :] - centre[:, None, :]
    qx = geo.dot3(d, axis[:, None, :])
    qy = geo.dot3(d, y[:, None, :])
    dz = geo.dot3(d, normal[:, None, :])
    rr = r2 + clearance
    wr = wrist_radius + clearance
    hx = jnp.maximum(0.5 * w + clearance, wr)[:, None]
    hy = jnp.maximum(rr, wr)[:, None]
    tol = bradius[None, :] + _MARGIN
    return ((jnp.abs(qx) <= hx + tol) & (jnp.abs(qy) <= hy + tol) & (dz >= -rr[:, None] - tol)
            & (bradius >= 0.0)[None, :])


def _groups_near(centre, axis, y, normal, r2, w, bcentre, bradius, wrist_radius, clearance):
    """``(F / CANDIDATE_GROUP, nb)`` bool: :func:`_near` of any candidate of each run of
    :data:`CANDIDATE_GROUP` consecutive ones, :data:`NEAR_CHUNK` candidates a step (memory
    ``O(NEAR_CHUNK x nb)``)."""
    F, nb = centre.shape[0], bcentre.shape[0]
    chunk = min(F, NEAR_CHUNK)

    def one(args):
        near = _near(*args, bcentre, bradius, wrist_radius, clearance)
        return near.reshape(-1, CANDIDATE_GROUP, nb).any(axis=1)

    parts = [a.reshape(F // chunk, chunk, *a.shape[1:]) for a in (centre, axis, y, normal, r2, w)]
    return jax.lax.map(one, parts).reshape(F // CANDIDATE_GROUP, nb)


def _count_one(centre, axis, y, normal, r2, w, bcentre, bradius, *, wrist_radius, clearance):
    """Number of (candidate group, block) pairs :func:`_groups_near` keeps (int32 scalar)."""
    return jnp.sum(_groups_near(centre, axis, y, normal, r2, w, bcentre, bradius, wrist_radius, clearance),
                   dtype=jnp.int32)


def _hits_pruned(centre, axis, y, normal, r2, w, bpoints, bmask, bcentre, bradius, *, wrist_radius, clearance,
                 capacity):
    """``(F,)`` bool, the same as :func:`_hits_dense` (``F`` a multiple of
    :data:`CANDIDATE_GROUP`): the (candidate group, block) pairs :func:`_groups_near` keeps (at
    most ``capacity``, a multiple of :data:`PAIR_CHUNK` at least their number:
    :func:`_count_one`), compacted, every candidate of the group tested against every point of
    the block, :data:`PAIR_CHUNK` pairs a step. ``bpoints (nb, GROUP, 3)``, ``bmask (nb,
    GROUP)``: the blocks' points and real-point flags."""
    gnear = _groups_near(centre, axis, y, normal, r2, w, bcentre, bradius, wrist_radius, clearance)
    count = jnp.sum(gnear, dtype=jnp.int32)
    g_idx, b_idx = jnp.nonzero(gnear, size=capacity, fill_value=0)
    live = jnp.arange(capacity) < count
    steps = capacity // PAIR_CHUNK
    lane = jnp.arange(CANDIDATE_GROUP)

    def step(acc, chunk):
        g, b, v = chunk
        f = g[:, None] * CANDIDATE_GROUP + lane[None, :]  # (C, CG)
        p, m = bpoints[b], bmask[b] & v[:, None]  # (C, GROUP, 3), (C, GROUP)
        d = p[:, None, :, :] - centre[f][:, :, None, :]  # (C, CG, GROUP, 3)
        qx = geo.dot3(d, axis[f][:, :, None, :])
        qy = geo.dot3(d, y[f][:, :, None, :])
        dz = geo.dot3(d, normal[f][:, :, None, :])
        inside = geo.in_hand_path(qx, qy, dz, r2[f][..., None], w[f][..., None], wrist_radius, clearance)
        hit = jnp.any(inside & m[:, None, :], axis=2)  # (C, CG)
        return acc.at[f.reshape(-1)].add(hit.reshape(-1).astype(jnp.int32)), None

    chunks = (g_idx.reshape(steps, PAIR_CHUNK), b_idx.reshape(steps, PAIR_CHUNK), live.reshape(steps, PAIR_CHUNK))
    acc, _ = jax.lax.scan(step, jnp.zeros(centre.shape[0], jnp.int32), chunks)
    return acc > 0


_count = jax.jit(_count_one, static_argnames=("wrist_radius", "clearance"))
_hits = jax.jit(_hits_pruned, static_argnames=("wrist_radius", "clearance", "capacity"))
""":func:`_count_one`, :func:`_hits_pruned`, jitted (one object)."""


@functools.partial(jax.jit, static_argnames=("wrist_radius", "clearance"))
def _dense_many(centre, axis, y, normal, r2, w, points, mask, *, wrist_radius, clearance):
    """:func:`_hits_dense` over a leading object axis of every array (one dispatch for every object)."""
    one = functools.partial(_hits_dense, wrist_radius=wrist_radius, clearance=clearance)
    return jax.vmap(one)(centre, axis, y, normal, r2, w, points, mask)


def _pruned() -> bool:
    return bool(PRUNED.get(jax.default_backend(), False))


@functools.partial(jax.jit, static_argnames=("wrist_radius", "clearance"))
def _count_many(centre, axis, y, normal, r2, w, bcentre, bradius, *, wrist_radius, clearance):
    """:func:`_count_one` over a leading object axis of every array."""
    one = functools.partial(_count_one, wrist_radius=wrist_radius, clearance=clearance)
    return jax.vmap(one)(centre, axis, y, normal, r2, w, bcentre, bradius)


@functools.partial(jax.jit, static_argnames=("wrist_radius", "clearance", "capacity"))
def _hits_many(centre, axis, y, normal, r2, w, bpoints, bmask, bcentre, bradius, *, wrist_radius, clearance,
               capacity):
    """:func:`_hits_pruned` over a leading object axis of every array (one dispatch for every object)."""
    one = functools.partial(_hits_pruned, wrist_radius=wrist_radius, clearance=clearance, capacity=capacity)
    return jax.vmap(one)(centre, axis, y, normal, r2, w, bpoints, bmask, bcentre, bradius)


def _test(frames, arrays, dtype, search: Search, pruned: bool, many: bool) -> np.ndarray:
    """The obstacle test of padded, Morton-sorted ``frames`` (six arrays, :func:`_sorted_frames`;
    ``many``: with a leading object axis) against ``arrays``: the obstacle blocks
    ``(points, mask, centre, radius)`` of :func:`_blocks` where ``pruned`` (:data:`PRUNED`), else the
    padded ``(points, mask)`` of :func:`_padded_points` (stacked over the objects with ``many``).
    Host bool array of the frames' shape without the vector axis."""
    static = dict(wrist_radius=float(search.wrist_radius), clearance=float(search.neighbour_clearance))
    if pruned:
        bp, bm, bc, br = arrays
        bc, br = jnp.asarray(bc.astype(dtype)), jnp.asarray(br.astype(dtype))
        count, test = (_count_many, _hits_many) if many else (_count, _hits)
        capacity = _capacity(int(np.max(np.asarray(count(*frames, bc, br, **static)))))
        return np.asarray(test(*frames, bp.astype(dtype), bm, bc, br, capacity=capacity, **static))
    pts, msk = arrays
    return np.asarray((_dense_many if many else _hits_dense_jit)(*frames, pts.astype(dtype), msk, **static))


def _capacity(count: int) -> int:
    """Pairs of the exact pass for ``count`` kept ones: a power of two, at least :data:`PAIR_CHUNK`."""
    return max(PAIR_CHUNK, 1 << int(np.ceil(np.log2(max(int(count), 1)))))


def _padded_points(obs: Obstacles, size: int):
    pts = np.zeros((size, 3))
    pts[:obs.points.shape[0]] = obs.points
    msk = np.zeros(size, bool)
    msk[:obs.points.shape[0]] = obs.mask
    return pts, msk


def _block_size(No: int) -> int:
    """Obstacle rows of the dense test: ``No`` itself up to :data:`BLOCK`, else a multiple of it."""
    return No if No <= BLOCK else -(-No // BLOCK) * BLOCK


def _blocks(obs: Obstacles, size: int):
    """The pruned test's blocks of ``obs`` padded to ``size`` rows (a multiple of :data:`GROUP`):
    points ``(nb, GROUP, 3)``, mask ``(nb, GROUP)``, centres ``(nb, 3)`` (the mean of a block's
    real points) and radii ``(nb,)`` (the largest distance of a real point from the centre; -1:
    no real point), float64 numpy. The real points go first, in Morton order over their bounding
    cube (1024 cells a side), so that a block's points lie close together."""
    pts = obs.valid_points()
    n = pts.shape[0]
    pts = pts[_morton_order(pts)]
    nb = size // GROUP
    bp = np.zeros((nb * GROUP, 3))
    bp[:n] = pts
    bm = np.arange(nb * GROUP) < n
    bp, bm = bp.reshape(nb, GROUP, 3), bm.reshape(nb, GROUP)
    cnt = bm.sum(axis=1)
    centre = (bp * bm[..., None]).sum(axis=1) / np.maximum(cnt, 1)[:, None]
    dist = np.where(bm, np.linalg.norm(bp - centre[:, None, :], axis=2), 0.0)
    radius = np.where(cnt > 0, dist.max(axis=1) * (1.0 + 1e-6), -1.0)
    return bp, bm, centre, radius


def _morton_order(xyz: np.ndarray) -> np.ndarray:
    """``(n,)`` permutation of ``xyz (n, 3)`` along a Morton curve over their bounding cube (1024
    cells a side; stable). The host (numpy) twin of the kernel's jitted
    :func:`jaxgrasp.kernel._morton_codes`: the same curve, here on the host because the blocks are
    built there, once per obstacle set and call, and calling the jitted one would compile a program
    per obstacle count."""
    n = xyz.shape[0]
    if n == 0:
        return np.zeros(0, np.int64)
    lo = xyz.min(axis=0)
    span = max(float((xyz.max(axis=0) - lo).max()), 1e-9)
    cell = np.clip(np.floor((xyz - lo) / span * 1023), 0, 1023).astype(np.int64)
    code = np.zeros(n, np.int64)
    for bit in range(10):
        for ax in range(3):
            code |= ((cell[:, ax] >> bit) & 1) << (3 * bit + ax)
    return np.argsort(code, kind="stable")


def _sorted_frames(c: Candidates, flat: np.ndarray, F: int):
    """:func:`_frames` of the candidates ``flat`` in Morton order of their centres (so that the
    pruned test's groups of :data:`CANDIDATE_GROUP` are compact), padded to ``F`` rows with the
    last one, and the order (``out[order] = result rows``)."""
    fr = _frames(c, flat)
    order = _morton_order(fr[0])
    pad = np.concatenate([order, np.full(F - flat.size, order[-1])])
    return [a[pad] for a in fr], order


def _group_size(No: int) -> int:
    """Obstacle rows of the pruned test: ``No`` rounded up to a multiple of :data:`GROUP`."""
    return -(-max(No, 1) // GROUP) * GROUP


def hits(c: Candidates, obstacles, search: Search | None = None, flat_indices=None) -> np.ndarray:
    """``(F,)`` bool: which candidates ``flat_indices`` (into the flattened ``(G, M, K)`` axes;
    default: the feasible ones, reason OK) have an obstacle point in the hand's path
    (:func:`jaxgrasp.geometry.in_hand_path`). ``obstacles``: :class:`Obstacles` or ``(n, 3)``
    [m], camera frame. One jitted call, padded sizes (module docstring)."""
    search = Search() if search is None else search
    obs = _as_obstacles(obstacles)
    flat = (np.flatnonzero(np.asarray(c.reason).ravel() == Reason.OK) if flat_indices is None
            else np.asarray(flat_indices, np.int64).ravel())
    if flat.size == 0 or obs.num_points == 0:
        return np.zeros(flat.size, bool)
    F = max(MIN_FEASIBLE_PAD, 1 << int(np.ceil(np.log2(flat.size))))
    fr, order = _sorted_frames(c, flat, F)
    dtype = jnp.asarray(c.centre).dtype
    frames = [jnp.asarray(a.astype(dtype)) for a in fr]
    No = obs.points.shape[0]
    pruned = _pruned()
    arrays = _blocks(obs, _group_size(No)) if pruned else _padded_points(obs, _block_size(No))
    out = _test(frames, arrays, dtype, search, pruned, many=False)
    result = np.empty(flat.size, bool)
    result[order] = out[: flat.size]
    return result


def apply(c: Candidates, obstacles, search: Search | None = None) -> Candidates:
    """``c`` with the reason ``hits_neighbour`` on the feasible candidates whose hand path holds
    an obstacle point (:func:`hits`); ``c`` itself when there are no obstacles."""
    obs = _as_obstacles(obstacles)
    if obs.num_points == 0:
        return c
    reason = np.array(c.reason, copy=True)
    flat = np.flatnonzero(reason.ravel() == Reason.OK)
    hit = hits(c, obs, search, flat)
    reason.reshape(-1)[flat[hit]] = int(Reason.HITS_NEIGHBOUR)
    return dataclasses.replace(c, reason=jnp.asarray(reason) if isinstance(c.reason, jax.Array) else reason)


def apply_many(cands, obstacles, search: Search | None = None) -> list:
    """:func:`apply` of several objects' candidates at once: ``cands`` a sequence of ``O``
    :class:`Candidates`, ``obstacles`` ``O`` obstacle sets (:class:`Obstacles`, ``(n, 3)``
    points [m], camera frame, or None). The same reasons as one :func:`apply` per object
    (tested), in one transfer of the reasons and frames and one jitted call (feasible candidates
    padded to the largest object's power of two, obstacle points to the largest set): on a GPU the
    fixed cost of a call, not the arithmetic, dominates a test this size."""
    search = Search() if search is None else search
    cands = list(cands)
    if len(obstacles) != len(cands):
        raise InputError(f"obstacles: expected one obstacle set per candidate set ({len(cands)}), got {len(obstacles)}")
    obs = [None if o is None else _as_obstacles(o) for o in obstacles]
    todo = [o for o, ob in enumerate(obs) if ob is not None and ob.num_points > 0]
    if not todo:
        return cands
    host = jax.device_get([(cands[o].reason, cands[o].centre, cands[o].axis, cands[o].normal) for o in todo])
    flats = [np.flatnonzero(np.asarray(h[0]).ravel() == Reason.OK) for h in host]
    if max(f.size for f in flats) == 0:
        return cands
    F = max(MIN_FEASIBLE_PAD, 1 << int(np.ceil(np.log2(max(f.size for f in flats)))))
    pruned = _pruned()
    No = max(obs[o].points.shape[0] for o in todo)
    size = _group_size(No) if pruned else _block_size(No)
    dtype = jnp.asarray(cands[todo[0]].centre).dtype
    frames, blocks, orders = [], [], []
    for o, h, flat in zip(todo, host, flats):
        c = dataclasses.replace(cands[o], reason=h[0], centre=h[1], axis=h[2], normal=h[3])
        if flat.size == 0:
            fr, order = [np.zeros((F, 3))] * 4 + [np.zeros(F)] * 2, None  # nothing to test: no block below
        else:
            fr, order = _sorted_frames(c, flat, F)
        frames.append(fr)
        orders.append(order)
        if pruned:
            bp, bm, bc, br = _blocks(obs[o], size)
            if flat.size == 0:
                bm, br = np.zeros_like(bm), np.full_like(br, -1.0)
            blocks.append((bp, bm, bc, br))
        else:
            p, m = _padded_points(obs[o], size)
            blocks.append((p, m & (flat.size > 0)))
    args = [jnp.asarray(np.stack([fr[i] for fr in frames]).astype(dtype)) for i in range(6)]
    out = _test(args, [np.stack(a) for a in zip(*blocks)], dtype, search, pruned, many=True)
    result = list(cands)
    for row, (o, h, flat, order) in enumerate(zip(todo, host, flats, orders)):
        if flat.size == 0:
            continue
        hit = np.empty(flat.size, bool)
        hit[order] = out[row, :flat.size]
        reason = np.array(h[0], copy=True)
        reason.reshape(-1)[flat[hit]] = int(Reason.HITS_NEIGHBOUR)
        c = cands[o]
        result[o] = dataclasses.replace(c, reason=jnp.asarray(reason) if isinstance(c.reason, jax.Array) else reason)
    return result
