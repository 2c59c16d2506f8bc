"""Reachability of grasps by the arm (ALGORITHM.md 6b): the UR5's closed-form IK in jax.

A grasp is **reachable** when the episode the physics would run can be planned
(:func:`jaxgrasp.sim.plan_episodes`, the same function the verification uses): the grasp pose or
its 180 deg turn about the normal has an IK branch within the joint limits, and so has every
knot of its path (pre-grasp along the approach, lift) with no joint jump above the episode's
bound. Candidates the kernel found feasible but the arm cannot reach get the reason
``unreachable`` (:func:`mark_unreachable`), and :func:`jaxgrasp.select.best` then picks the best
reachable grasp.

An :class:`Arm` is the arm's placement: the world frame of the cloud (``world_from_camera``, z up
from the table) and the base pose in it, the hand (its flange offset) and the episode settings.
:func:`arm_for_cloud` places it as the physics scene does (:func:`jaxgrasp.sim.scene.default_base_pose`:
``SimConfig.base_distance`` from the object towards the camera, on the table).

jax and numpy only (no mujoco): the IK is :mod:`jaxgrasp.sim.kinematics`.
"""

from __future__ import annotations

import dataclasses
import types

import numpy as np

from .errors import InputError
from .rules import Reason

__all__ = ["Arm", "arm_for_cloud", "reachable", "mark_unreachable"]


@dataclasses.dataclass(frozen=True, eq=False)
class Arm:
    """Where the UR5 stands, for reachability.

    Attributes:
      world_from_camera: ``(4, 4)`` the cloud's camera frame in the world (z up, table at
        ``z = table_z``) [m].
      base_pose: ``(4, 4)`` world-from-base of the UR5 [m].
      sim: the :class:`jaxgrasp.sim.SimConfig` of the hand (flange adapter etc.).
      episode: the :class:`jaxgrasp.sim.EpisodeConfig` (approach distance, lift, joint jumps).
    """

    world_from_camera: np.ndarray
    base_pose: np.ndarray
    sim: object
    episode: object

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


def reachable(poses_camera, gripper, arm: Arm) -> np.ndarray:
    """``(B,)`` bool: which grasp poses ``(B, 4, 4)`` (camera frame, :class:`jaxgrasp.Grasp`
    convention) of one gripper ``(r1, r2, w)`` [m] the arm can execute (module docstring)."""
    from .sim.episode import plan_episodes

    T = np.asarray(poses_camera, float).reshape(-1, 4, 4)
    if T.shape[0] == 0:
        return np.zeros(0, bool)
    hand = _hand(tuple(float(v) for v in gripper), arm.sim)
    scene = types.SimpleNamespace(hand=hand, base_pose=arm.base_pose, config=arm.sim)
    return np.asarray(plan_episodes(arm.world_from_camera @ T, scene, arm.episode).ok, bool)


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
    ``flat_indices`` (into the flattened ``(G, M, K)`` axes) cannot be reached, and ``(n,)``
    bool which of them can. Host numpy; one IK batch per gripper."""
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
    for g in np.unique(g_of):
        sel = np.nonzero(g_of == g)[0]
        ok[sel] = reachable(poses[sel], tuple(float(v[g]) for v in grip), arm)
    reason = np.array(c.reason, copy=True)
    flat = reason.reshape(-1)
    bad = idx[~ok]
    flat[bad] = np.where(flat[bad] == Reason.OK, int(Reason.UNREACHABLE), flat[bad])
    return dataclasses.replace(c, reason=reason), ok
