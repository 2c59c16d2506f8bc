"""Reachability of grasps by the arm (ALGORITHM.md 6b): the UR5's closed-form IK in jax.

A grasp is **reachable** when the episode the physics would run can be planned
(:func:`jaxgrasp.sim.plan_episodes`, the same function the verification uses): the grasp pose or
its 180 deg turn about the normal has an IK branch within the joint limits, and so has every
knot of its path (pre-grasp along the approach, lift) with no joint jump above the episode's
bound. Candidates the kernel found feasible but the arm cannot reach get the reason
``unreachable`` (:func:`mark_unreachable`), and :func:`jaxgrasp.select.best` then picks the best
reachable grasp. With the scene's other objects given (:meth:`Arm.with_obstacles`), a reachable
grasp whose arm links pass within a clearance of an obstacle point at some knot of its path or
between two knots (:func:`arm_hits`: the links' collision capsules of :mod:`jaxgrasp.sim.ur5`, placed by the same
forward kinematics as the physics) gets ``hits_neighbour``: the kernel tests the hand and the
wrist column behind it, this the rest of the arm.

An :class:`Arm` is the arm's placement: the world frame of the cloud (``world_from_camera``, z up
from the table) and the base pose in it, the hand (its flange offset) and the episode settings.
:func:`arm_for_cloud` places it as the physics scene does (:func:`jaxgrasp.sim.scene.default_base_pose`:
``SimConfig.base_distance`` from the object towards the camera, on the table).

jax and numpy only (no mujoco): the IK is :mod:`jaxgrasp.sim.kinematics`.
"""

from __future__ import annotations

import dataclasses
import functools
import types
from typing import Optional

import numpy as np

from .errors import InputError
from .rules import Reason

__all__ = ["Arm", "arm_for_cloud", "reachable", "arm_hits", "arm_capsules", "mark_unreachable", "BETWEEN"]


@dataclasses.dataclass(frozen=True, eq=False)
class Arm:
    """Where the UR5 stands, for reachability.

    Attributes:
      world_from_camera: ``(4, 4)`` the cloud's camera frame in the world (z up, table at
        ``z = table_z``) [m].
      base_pose: ``(4, 4)`` world-from-base of the UR5 [m].
      sim: the :class:`jaxgrasp.sim.SimConfig` of the hand (flange adapter etc.).
      episode: the :class:`jaxgrasp.sim.EpisodeConfig` (approach distance, lift, joint jumps).
      obstacles: ``(n, 3)`` points of the scene's other objects [m], camera frame, that the
        arm's links must clear (None: not checked); :meth:`with_obstacles`.
      clearance: the gap the links keep to them [m] (``search.neighbour_clearance``).
    """

    world_from_camera: np.ndarray
    base_pose: np.ndarray
    sim: object
    episode: object
    obstacles: Optional[np.ndarray] = None
    clearance: float = 0.005

    def with_obstacles(self, points, clearance: float = 0.005) -> "Arm":
        """This arm with obstacle points ``(n, 3)`` [m] (camera frame) its links must clear by
        ``clearance`` [m], in [0, 0.05]; no points: none checked."""
        P = None if points is None else np.asarray(points, float).reshape(-1, 3)
        if P is not None and not np.isfinite(P).all():
            raise InputError("Arm.obstacles: the points must be finite")
        if not (0.0 <= float(clearance) <= 0.05):
            raise InputError(f"Arm.clearance: must be in [0, 0.05] m, got {clearance!r}")
        return dataclasses.replace(self, obstacles=P if P is not None and len(P) else None,
                                   clearance=float(clearance))

    @functools.cached_property
    def obstacle_tree(self):
        """``(points (n, 3), tree)``: :attr:`obstacles` in the world frame [m] and their
        ``scipy.spatial.cKDTree``, built once per arm (every IK batch of a reachability walk
        tests against them); ``(None, None)`` without obstacles."""
        from scipy.spatial import cKDTree

        if self.obstacles is None:
            return None, None
        Twc = self.world_from_camera
        world = self.obstacles @ Twc[:3, :3].T + Twc[:3, 3]
        return world, cKDTree(world)

    def __post_init__(self):
        for name in ("world_from_camera", "base_pose"):
            T = np.asarray(getattr(self, name), float)
            if T.shape != (4, 4) or not np.isfinite(T).all() or not np.allclose(T[3], [0, 0, 0, 1]):
                raise InputError(f"Arm.{name}: expected a finite (4, 4) rigid transform, got shape {T.shape}")
            if not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6):
                raise InputError(f"Arm.{name}: the rotation part is not orthonormal")
            object.__setattr__(self, name, T)


def arm_for_cloud(world_from_camera, object_position, sim=None, episode=None, table_z: float = 0.0) -> Arm:
    """The :class:`Arm` placed as the physics scene places it: the base on the table at
    ``sim.base_distance`` from ``object_position`` ``(3,)`` (world [m]) towards the camera, or at
    ``sim.base_xy``. ``sim``, ``episode``: default :class:`~jaxgrasp.sim.SimConfig`,
    :class:`~jaxgrasp.sim.EpisodeConfig`."""
    from .sim.episode import EpisodeConfig
    from .sim.scene import SimConfig, default_base_pose

    sim = SimConfig() if sim is None else sim
    episode = EpisodeConfig() if episode is None else episode
    Twc = np.asarray(world_from_camera, float)
    obj = np.eye(4)
    obj[:3, 3] = np.asarray(object_position, float).reshape(3)
    return Arm(Twc, default_base_pose(obj, Twc, table_z, sim), sim, episode)


def reachable(poses_camera, gripper, arm: Arm, lift=None, width=None) -> np.ndarray:
    """``(B,)`` bool: which grasp poses ``(B, 4, 4)`` (camera frame, :class:`jaxgrasp.Grasp`
    convention) of one gripper ``(r1, r2, w)`` [m] the arm can execute (module docstring): an IK
    path, and (with :attr:`Arm.obstacles`) no link within the clearance of an obstacle.
    ``lift``, ``width`` ``(B,)`` [m] (:attr:`jaxgrasp.Grasp.lift`, ``width``): the path includes
    the hand's sink while it closes (:func:`jaxgrasp.sim.episode.planned_sink`), as executed."""
    ok, clear = _check(poses_camera, gripper, arm, lift, width)
    return ok & clear


def _check(poses_camera, gripper, arm: Arm, lift=None, width=None) -> tuple[np.ndarray, np.ndarray]:
    """``(reachable (B,), arm clear of the obstacles (B,))`` of :func:`reachable`."""
    from .sim.episode import plan_episodes, planned_sink

    T = np.asarray(poses_camera, float).reshape(-1, 4, 4)
    if T.shape[0] == 0:
        return np.zeros(0, bool), np.zeros(0, bool)
    hand = _hand(tuple(float(v) for v in gripper), arm.sim)
    scene = types.SimpleNamespace(hand=hand, base_pose=arm.base_pose, config=arm.sim)
    sink = None
    if lift is not None:
        lift = np.broadcast_to(np.asarray(lift, float), (T.shape[0],))
        sink = planned_sink(hand, arm.episode, lift, 0.0 if width is None else width)
    plan = plan_episodes(arm.world_from_camera @ T, scene, arm.episode, sink=sink)
    ok = np.asarray(plan.ok, bool)
    clear = np.ones_like(ok)
    if arm.obstacles is not None and ok.any():
        world, tree = arm.obstacle_tree
        clear[ok] = ~arm_hits(np.asarray(plan.knots)[ok], arm.base_pose, world, arm.clearance, tree=tree)
    return ok, clear


def arm_capsules(q, base_pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The UR5's collision capsules (the links that collide in physics,
    :data:`jaxgrasp.sim.ur5.LINK_CAPSULES`) at joint configurations ``q`` ``(..., 6)`` [rad],
    the base at ``base_pose`` ``(4, 4)`` (world-from-base): ``(p0 (..., L, 3), p1 (..., L, 3),
    radius (L,))`` [m], world frame. The link bodies are placed as the MJCF places them (body
    ``link{i+1}`` = DH frame ``i`` rotated by ``q_{i+1}``), so these are MuJoCo's capsules."""
    from .sim.kinematics import dh_transform
    from .sim.ur5 import DH, LINK_CAPSULES

    q = np.asarray(q, float)
    lead = q.shape[:-1]
    q = q.reshape(-1, 6)
    d, a, al = (np.array([r[k] for r in DH]) for k in range(3))
    Ts = np.asarray(dh_transform(q, d, a, al))  # (N, 6, 4, 4)
    frame = np.broadcast_to(np.asarray(base_pose, float), (q.shape[0], 4, 4)).copy()
    p0s, p1s, rads = [], [], []
    for i, (a0, a1, rad, col) in enumerate(LINK_CAPSULES):
        c, s_ = np.cos(q[:, i]), np.sin(q[:, i])
        rz = np.zeros((q.shape[0], 4, 4))
        rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2], rz[:, 3, 3] = c, -s_, s_, c, 1.0, 1.0
        body = frame @ rz
        if col:
            p0s.append(body[:, :3, :3] @ np.asarray(a0, float) + body[:, :3, 3])
            p1s.append(body[:, :3, :3] @ np.asarray(a1, float) + body[:, :3, 3])
            rads.append(rad)
        frame = frame @ Ts[:, i]
    p0 = np.stack(p0s, axis=1).reshape(lead + (len(rads), 3))
    p1 = np.stack(p1s, axis=1).reshape(lead + (len(rads), 3))
    return p0, p1, np.asarray(rads)


BETWEEN = 2
"""Configurations tested between consecutive joint knots by :func:`arm_hits` (the servos follow
the straight joint-space line between knots: with 0 a link could sweep through an obstacle
between two knots that both clear it)."""


def arm_hits(knots, base_pose, points_world, clearance: float = 0.005, between: int = BETWEEN,
             tree=None) -> np.ndarray:
    """``(B,)`` bool: whether some collision capsule of the arm (:func:`arm_capsules`) comes
    within ``clearance`` [m] of some of ``points_world`` ``(n, 3)`` [m] along the joint paths
    ``knots`` ``(B, K, 6)`` [rad] (an episode's joint knots: approach, grasp, lift): at every
    knot and at ``between`` evenly spaced configurations on the straight joint-space segment
    between consecutive knots (the path the servos follow). Exact point-to-segment distances on
    the points a k-d tree finds near each capsule; ``tree``: a ``scipy.spatial.cKDTree`` of
    ``points_world`` built before (reused across calls), or None."""
    from scipy.spatial import cKDTree

    knots = np.asarray(knots, float)
    B = knots.shape[0]
    P = np.asarray(points_world, float).reshape(-1, 3)
    if B == 0 or not len(P):
        return np.zeros(B, bool)
    if isinstance(between, bool) or not isinstance(between, (int, np.integer)) or between < 0:
        raise InputError(f"between: must be an integer >= 0, got {between!r}")
    if between and knots.shape[1] > 1:
        s = np.arange(1, between + 1) / (between + 1)  # (S,) interior fractions
        a, b = knots[:, :-1, None], knots[:, 1:, None]  # (B, K-1, 1, 6)
        inner = (a + s[None, None, :, None] * (b - a)).reshape(B, -1, 6)
        knots = np.concatenate([knots, inner], axis=1)
    p0, p1, rad = arm_capsules(knots, base_pose)  # (B, K', L, 3)
    reach = rad + float(clearance)  # (L,)
    mid = 0.5 * (p0 + p1)
    half = 0.5 * np.linalg.norm(p1 - p0, axis=-1)  # (B, K', L)
    tree = cKDTree(P) if tree is None else tree
    flat_mid = mid.reshape(-1, 3)
    balls = tree.query_ball_point(flat_mid, (half + reach).reshape(-1))
    hit = np.zeros(flat_mid.shape[0], bool)
    a_, b_ = p0.reshape(-1, 3), p1.reshape(-1, 3)
    r_ = np.broadcast_to(reach, half.shape).reshape(-1)
    for j, nb in enumerate(balls):
        if not nb:
            continue
        X = P[nb]
        ab = b_[j] - a_[j]
        t = np.clip(((X - a_[j]) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
        hit[j] = bool((np.linalg.norm(X - (a_[j] + t[:, None] * ab), axis=1) <= r_[j]).any())
    return hit.reshape(half.shape).any(axis=(1, 2))


_HANDS: dict = {}


def _hand(gripper: tuple, sim):
    """The :class:`~jaxgrasp.sim.gripper.HandGeometry` of ``gripper`` with ``sim``'s options,
    built once per pair (its closed pose takes about 12 ms to solve; :func:`reachable` runs once
    per IK batch)."""
    from .sim.gripper import HandGeometry

    try:
        key = (gripper, sim)
        hash(key)
    except TypeError:
        return HandGeometry.from_gripper(gripper, sim)
    if key not in _HANDS:
        if len(_HANDS) > 64:
            _HANDS.clear()
        _HANDS[key] = HandGeometry.from_gripper(gripper, sim)
    return _HANDS[key]


def mark_unreachable(c, flat_indices, arm: Arm):
    """``(candidates, ok)``: ``c`` with the reason ``unreachable`` where the feasible candidates
    ``flat_indices`` (into the flattened ``(G, M, K)`` axes) cannot be reached and
    ``hits_neighbour`` where they can but the arm's links pass through an obstacle
    (:attr:`Arm.obstacles`), and ``(n,)`` bool which of them the arm can execute. Host numpy;
    one IK batch per gripper."""
    idx = np.asarray(flat_indices, np.int64).ravel()
    ok = np.zeros(idx.size, bool)
    if idx.size == 0:
        return c, ok
    G, M, K = c.shape
    g_of, rest = np.divmod(idx, M * K)
    m_of = rest // K
    axis = np.asarray(c.axis, np.float64).reshape(-1, 3)[idx]
    z = np.asarray(c.normal, np.float64)[m_of]
    poses = np.tile(np.eye(4), (idx.size, 1, 1))
    poses[:, :3, 0], poses[:, :3, 1], poses[:, :3, 2] = axis, np.cross(z, axis), z
    poses[:, :3, 3] = np.asarray(c.centre, np.float64).reshape(-1, 3)[idx]
    grip = [np.asarray(getattr(c.gripper, k), np.float64).reshape(-1) for k in ("r1", "r2", "w")]
    lift = np.asarray(c.lift, np.float64).reshape(-1)[idx]
    width = np.asarray(c.width, np.float64).reshape(-1)[idx]
    clear = np.ones(idx.size, bool)
    for g in np.unique(g_of):
        sel = np.nonzero(g_of == g)[0]
        ok[sel], clear[sel] = _check(poses[sel], tuple(float(v[g]) for v in grip), arm, lift[sel], width[sel])
    reason = np.array(c.reason, copy=True)
    flat = reason.reshape(-1)
    bad = idx[~ok]
    flat[bad] = np.where(flat[bad] == Reason.OK, int(Reason.UNREACHABLE), flat[bad])
    hit = idx[ok & ~clear]  # reachable, but the arm's links pass through another object
    flat[hit] = np.where(flat[hit] == Reason.OK, int(Reason.HITS_NEIGHBOUR), flat[hit])
    return dataclasses.replace(c, reason=reason), ok & clear
