"""The other objects of a scene: ``hits_neighbour`` (ALGORITHM.md 6d).

On a table with several objects the kernel evaluates the grasps of one **target** cloud; the
other objects (their seen points and their unseen parts: a neighbour's hidden back is as solid
as the target's) are **obstacles**. A candidate that passes every rule of the kernel is
``hits_neighbour`` when an obstacle point lies in the space the hand occupies at the grasp or
sweeps on its way there (:func:`jaxgrasp.geometry.in_hand_path`, grown by
``Search.neighbour_clearance``). Obstacles never take part in first contact, the grasped set or
the score: they only reject.

The test runs right after the kernel on the candidates it found feasible (typically a few per
cent of all), as one jitted program over padded sizes (feasible candidates to a power of two,
obstacle points to :func:`jaxgrasp.types.bucket_size`), in blocks of obstacle points so that
memory stays ``O(F x block)``. :func:`jaxgrasp.evaluate` (``obstacles=``) and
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

__all__ = ["Obstacles", "apply", "apply_many", "hits", "BLOCK", "MIN_FEASIBLE_PAD", "VOXEL"]

VOXEL = 0.004
"""[m] :meth:`Obstacles.create` keeps one point (the first) per cube of this side: every dropped
point lies within ``sqrt(3) VOXEL`` (6.9 mm) of a kept one of its object, so a surface that
enters the hand's path still has kept points there (the path keeps ``neighbour_clearance``,
5 mm, besides). Measured on a standing can with two shifted copies as neighbours (11.5 k
obstacle points, 5.4 k kept; 1514 feasible candidates, padded to 2048; 2-core CPU): 110 ms ->
45 ms per test, the same 1486 candidates rejected."""

BLOCK = 1024
"""Obstacle points per step of the jitted test (memory ``O(feasible x BLOCK)``)."""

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


def _hits_one(centre, axis, y, normal, r2, w, points, mask, *, wrist_radius, clearance):
    """``(F,)`` bool: some real obstacle point of ``points (No, 3)`` lies in the hand's path of
    candidate ``f`` (all arrays padded; ``No`` a multiple of :data:`BLOCK` or smaller)."""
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


_hits = jax.jit(_hits_one, static_argnames=("wrist_radius", "clearance"))
""":func:`_hits_one`, jitted (one object)."""


@functools.partial(jax.jit, static_argnames=("wrist_radius", "clearance"))
def _hits_many(centre, axis, y, normal, r2, w, points, mask, *, wrist_radius, clearance):
    """:func:`_hits_one` over a leading object axis of every array (one dispatch for every object)."""
    one = functools.partial(_hits_one, wrist_radius=wrist_radius, clearance=clearance)
    return jax.vmap(one)(centre, axis, y, normal, r2, w, points, mask)


def _padded_points(obs: Obstacles, size: int):
    pts = np.zeros((size, 3))
    pts[:obs.points.shape[0]] = obs.points
    msk = np.zeros(size, bool)
    msk[:obs.points.shape[0]] = obs.mask
    return pts, msk


def _block_size(No: int) -> int:
    """Obstacle rows of the jitted test: ``No`` itself up to :data:`BLOCK`, else a multiple of it."""
    return No if No <= BLOCK else -(-No // BLOCK) * BLOCK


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
    padded = np.concatenate([flat, np.full(F - flat.size, flat[0])])
    pts, msk = _padded_points(obs, _block_size(obs.points.shape[0]))
    dtype = jnp.asarray(c.centre).dtype
    args = [a.astype(dtype) for a in _frames(c, padded)] + [pts.astype(dtype), msk]
    out = _hits(*args, wrist_radius=float(search.wrist_radius), clearance=float(search.neighbour_clearance))
    return np.asarray(out)[: flat.size]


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
    size = _block_size(max(obs[o].points.shape[0] for o in todo))
    dtype = jnp.asarray(cands[todo[0]].centre).dtype
    frames, points, masks = [], [], []
    for o, h, flat in zip(todo, host, flats):
        c = dataclasses.replace(cands[o], reason=h[0], centre=h[1], axis=h[2], normal=h[3])
        if flat.size == 0:
            fr = [np.zeros((F, 3))] * 4 + [np.zeros(F)] * 2  # nothing to test: an empty obstacle mask below
        else:
            fr = _frames(c, np.concatenate([flat, np.full(F - flat.size, flat[0])]))
        frames.append(fr)
        p, m = _padded_points(obs[o], size)
        points.append(p)
        masks.append(m & (flat.size > 0))
    args = [np.stack([fr[i] for fr in frames]).astype(dtype) for i in range(6)]
    out = np.asarray(_hits_many(*args, np.stack(points).astype(dtype), np.stack(masks),
                                wrist_radius=float(search.wrist_radius),
                                clearance=float(search.neighbour_clearance)))
    result = list(cands)
    for row, (o, h, flat) in enumerate(zip(todo, host, flats)):
        if flat.size == 0:
            continue
        reason = np.array(h[0], copy=True)
        reason.reshape(-1)[flat[out[row, :flat.size]]] = int(Reason.HITS_NEIGHBOUR)
        c = cands[o]
        result[o] = dataclasses.replace(c, reason=jnp.asarray(reason) if isinstance(c.reason, jax.Array) else reason)
    return result
