"""One grasp episode: the plan (IK waypoints, open-loop joint targets), the disturbance, the record,
the verdict.

The controller is open loop and the same for both backends: joint targets for the UR5's position
servos interpolated linearly between IK knots, a ramp of the grip motor, and a force profile
applied at the object's centre of mass (``xfrc_applied``; C MuJoCo's rollout takes it as part of
the control vector, MJX as ``Data.xfrc_applied``). The default protocol (simulated grasp
benchmarks such as ACRONYM and GraspDataGen lift, then shake or tug the object)::

    settle      0.08 s  arm at the pre-grasp (``approach_distance`` = 10 cm back along the
                        approach line), hand open
    approach    0.48 s  straight line to the grasp pose (``waypoints`` IK knots)
    close       0.36 s  grip ramps open -> closed (the hand's limited force); a hand the
                        plan raised to clear the table sinks back meanwhile (``sink``,
                        :func:`planned_sink`), then
    close_hold  0.16 s  closed, still on the table
    lift        0.48 s  straight up by ``lift_height`` = 10 cm (world z), grasp orientation kept
    hold        1.0 s   still
    tugs        5 x 0.2 s  one force pulse per direction of ``tugs`` (default +x, -x, +y, -y, -z
                        world), each ``tug_force`` = 1 x the object's weight at its peak
                        (a sin^2 pulse: zero at both ends, no impulse), the arm still

A tug of ``k`` weights is the load a shake of the hand at ``k`` g would put on the grasp
(``m a = k m g``): horizontally the fingers must hold ``sqrt(1 + k^2)`` weights, on the
downward tug ``1 + k`` weights (2 g with the default). 1780 physics steps of 2 ms per episode
(3.56 s simulated); a record every ``tick`` = 20 steps (40 ms).

Every ``tick`` steps the backend records a row (object pose, hand pose, contact
flags, and the poses of the other objects of a cluttered scene). :func:`judge` turns the rows
into an :class:`Outcome`; reasons are checked in the order of :class:`OutcomeReason` and the
first failure names the outcome. The object's pose is judged *relative to the hand* (the hand
site = the grasp frame): the reference is its pose in the hand at the end of ``close_hold``
(grasp made, not yet lifted). The other objects do not enter the reason: the outcome reports
whether any was disturbed (moved or tilted past the knock-over limits up to the end of the hold)
or touched.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Optional

import numpy as np

from ..errors import InputError
from ..settings import DIRECTIONS, check, setting
from . import kinematics
from .ur5 import HOME, JOINT_LIMITS, SERVO_LEAD

__all__ = [
    "EpisodeConfig", "OutcomeReason", "Outcome", "EpisodePlan", "Phases", "plan_episodes", "controls",
    "judge", "FLAG_NAMES", "grasp_flip", "disturbance", "GRAVITY", "OTHERS_ROLE", "planned_sink", "close_sink",
]

#: contact flags recorded per tick, in this order ("object" is the target; "others" the other
#: objects of a cluttered scene: ``others_hand`` the hand (palm, mount or a finger) touches one,
#: ``others_arm`` the arm does).
FLAG_NAMES = ("table_hand", "table_arm", "object_left", "object_right", "object_palm", "others_hand", "others_arm")

#: gravity [m/s^2] (MuJoCo's default), the unit of ``tug_force``.
GRAVITY = 9.81


class OutcomeReason(enum.IntEnum):
    """Why an episode failed (``OK`` on success); checked in this order, the first that applies
    names the outcome."""

    OK = 0
    UNREACHABLE = 1  #: no IK branch within joint limits reaches the whole path (not simulated)
    UNSTABLE = 2  #: the simulation produced non-finite values
    HIT_TABLE = 3  #: the hand touched the table on the approach (or within ``contact_window``
    #: after it), or the arm touched it at all
    KNOCKED_OVER = 4  #: the object moved or tilted past the limits before the fingers closed
    MISSED = 5  #: after closing, neither finger touches the object
    SLIPPED = 6  #: at the end of the hold (before the disturbance) the object is not raised
    #: enough, not touched by both fingers, or has moved more than ``max_shift`` or turned more
    #: than ``max_rotation_deg`` in the hand
    DROPPED_IN_DISTURBANCE = 7  #: after the tugs the object is no longer touched by both fingers
    #: (lost during the disturbance)
    ROTATED = 8  #: held after the tugs, but turned more than ``max_rotation_deg`` in the hand
    MOVED = 9  #: held after the tugs, but its grasp point moved more than ``max_shift`` in the hand,
    #: or it hangs lower than ``success_fraction * lift_height`` above its start (slid down)

    @classmethod
    def names(cls) -> list[str]:
        return [r.name.lower() for r in cls]


@dataclasses.dataclass(frozen=True)
class EpisodeConfig:
    """Episode timing [s], distances [m], the disturbance and the verdict thresholds.

    Defaults follow simulated grasp benchmarks (lift >= 10 cm, hold 1 s, then shake or tug):

    * ``tugs`` +x, -x, +y, -y, -z (world) with ``tug_force`` 1 weight: the grasp must resist
      1 g sideways in four directions and 2 g downwards (a shaken hand's inertial load); the
      upward direction is left out (it only unloads the grasp).
    * ``max_shift`` 2 cm and ``max_rotation_deg`` 15 deg relative to the hand: a grasp that lets
      the object pivot or slide this far between grasping and the end of the tugs no longer
      holds it where the plan put it (a place or hand-over downstream would miss); smaller motions
      are the settling of soft contacts and under-actuated fingers under load.

    Attributes:
      settle, approach_time, close_time, close_hold, lift_time, hold_time, tug_time: phase
        durations [s], each in [0, 60] (approach, close and lift > 0), rounded to whole ticks.
      approach_distance: pre-grasp standoff along the approach line [m], in [0, 0.5].
      lift_height: lift [m], in (0, 1].
      tugs: world directions of the force tugs, ``(T, 3)`` (empty: no disturbance); stored as
        unit vectors.
      tug_force: peak force of each tug, in weights of the object (``m g``), in [0, 20].
      waypoints: IK knots per straight segment (approach, lift), in [1, 100].
      tick: physics steps between two records, in [1, 1000].
      success_fraction: fraction of ``lift_height`` the object must be raised, in (0, 1].
      max_shift: largest displacement of the grasp point in the hand frame [m], in (0, 1].
      max_rotation_deg: largest rotation of the object in the hand frame [deg], in (0, 180].
      knock_distance: displacement of the object's centre of mass before closing that counts as knocked over [m], in
        (0, 1].
      knock_tilt_deg: object tilt before closing that counts as knocked over [deg], in (0, 90].
      max_joint_jump: largest joint change between consecutive knots [rad] (IK branch flips
        above it make the path unreachable), in (0, 6.3].
      contact_window: a finger "touches" at a moment if it touched within this window [s], in
        (0, 1].
      sink: ``"follow"``: a hand that the plan raised above its first contact to clear the table
        (:attr:`jaxgrasp.Grasp.lift`) sinks back along its approach while its fingertips close,
        keeping them at their open height (:func:`planned_sink`, :func:`close_sink`); ``"stay"``:
        it closes where it stands (the tips swing up by up to 27 mm as the fingers curl).
      sink_past_contact: with ``sink: follow``, how much further [m] the hand keeps following
        its fingertips once they reach the sides of the grasped part (:func:`planned_sink`),
        in [0, 0.05]: the tips go on curling and sliding down a low part's side instead of
        riding up over it. Keep it at most the table clearance the planner leaves
        (``search.support_clearance``; both default to 5 mm): tips the part blocks are then
        driven at most down to the table plane, not into it; with ``tip_drop`` the bound is
        ``sink_past_contact + tip_drop - support_clearance`` below the plane (3 mm at the defaults).
        Traced: of the raised top-1 episodes of 12 low objects x 3 views in ``jaxgrasp bench
        --quality``, none touched the table while closing (the part stops the tips' sides, not
        their undersides).
      tip_drop: with ``sink: follow``, how far below their open height [m] a raised hand lowers
        its fingertips over the first :data:`TIP_DROP_SHARE` of the close, in [0, 0.05]
        (:func:`close_sink`; the total sink still at most the plan's lift). The planner raises
        the hand until its lowest point clears the table plane by ``search.support_clearance``
        (5 mm), so the default, 3 mm, closes the tips 2 mm above the perceived plane (a margin
        for its error), sweeping just over the table as an under-actuated hand picks a small part
        off a surface, instead of 5 mm above it, where they caught a thin part above its middle
        and it squirted out (ALGORITHM.md 6b). At 5 mm (the whole clearance) the tips pressed
        the table where the perceived plane lay above it (a racket: up to 120 N), for the same
        success.
    """

    settle: float = setting(0.08, "s", 0.0, 60.0, help="arm at the pre-grasp, hand open")
    approach_distance: float = setting(0.10, "m", 0.0, 0.5, help="pre-grasp stand-off along the approach line")
    approach_time: float = setting(0.48, "s", 0.0, 60.0, lo_open=True, help="straight line to the grasp pose")
    close_time: float = setting(0.36, "s", 0.0, 60.0, lo_open=True, help="grip ramps from open to closed")
    close_hold: float = setting(0.16, "s", 0.0, 60.0, help="closed, before the lift")
    lift_height: float = setting(0.10, "m", 0.0, 1.0, lo_open=True, help="lift after closing (world z)")
    lift_time: float = setting(0.48, "s", 0.0, 60.0, lo_open=True, help="duration of the lift")
    hold_time: float = setting(1.0, "s", 0.0, 60.0, help="still, after the lift")
    tugs: tuple = setting(((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)),
                          kind=DIRECTIONS, help="world directions [x, y, z] of the force tugs after the hold")
    tug_force: float = setting(1.0, "weights", 0.0, 20.0,
                               help="peak force of each tug on the object, in multiples of its weight m g")
    tug_time: float = setting(0.2, "s", 0.0, 60.0, help="duration of each tug (a sin^2 pulse)")
    waypoints: int = setting(5, "", 1, 100, kind=int, help="IK knots per straight segment")
    tick: int = setting(20, "", 1, 1000, kind=int, help="physics steps per record")
    success_fraction: float = setting(0.8, "", 0.0, 1.0, lo_open=True,
                                      help="success: raised by this fraction of lift_height, touching both fingers")
    max_shift: float = setting(0.02, "m", 0.0, 1.0, lo_open=True,
                               help="success: the grasp point moved at most this far in the hand")
    max_rotation_deg: float = setting(15.0, "deg", 0.0, 180.0, lo_open=True,
                                      help="success: the object turned at most this much in the hand")
    knock_distance: float = setting(0.03, "m", 0.0, 1.0, lo_open=True,
                                    help="displacement of the object's centre of mass before closing that counts as knocked over")
    knock_tilt_deg: float = setting(20.0, "deg", 0.0, 90.0, lo_open=True,
                                    help="object tilt before closing that counts as knocked over")
    max_joint_jump: float = setting(0.6, "rad", 0.0, 6.3, lo_open=True, help="largest joint change between IK knots")
    contact_window: float = setting(0.06, "s", 0.0, 1.0, lo_open=True,
                                    help="a finger touches at a moment if it touched within this window")
    sink: str = setting("follow", kind=str, choices=("follow", "stay"),
                        help="a hand raised to clear the table sinks back with its fingertips while closing (follow) or closes where it stands (stay)")
    sink_past_contact: float = setting(0.005, "m", 0.0, 0.05,
                                       help="with sink: follow, how much further the hand follows its tips once they reach the grasped width")
    tip_drop: float = setting(0.003, "m", 0.0, 0.05,
                              help="with sink: follow, how far below their open height a raised hand lowers its fingertips early in the close")

    def __post_init__(self):
        check(self)
        tugs = np.asarray(self.tugs, float).reshape(-1, 3) if len(self.tugs) else np.zeros((0, 3))
        n = np.linalg.norm(tugs, axis=1)
        object.__setattr__(self, "tugs", tuple(map(tuple, (tugs / n[:, None]).tolist())))

    def phases(self, dt: float) -> "Phases":
        """Step counts of the phases for physics step ``dt`` [s]."""
        t = self.tick

        def steps(x, at_least=0):
            return max(at_least, int(round(x / dt / t))) * t

        return Phases(
            settle=steps(self.settle, 1),
            approach=steps(self.approach_time, 1),
            close=steps(self.close_time, 1),
            close_hold=steps(self.close_hold),
            lift=steps(self.lift_time, 1),
            hold=steps(self.hold_time, 1),
            tug=steps(self.tug_time, 1) if self.tugs else 0,
            n_tugs=len(self.tugs),
            tick=t,
            dt=dt,
        )


@dataclasses.dataclass(frozen=True)
class VerifyConfig(EpisodeConfig):
    """Physics verification of chosen grasps (the ``verify`` section of a configuration): the
    backend, how many grasps, and the episode (the fields of :class:`EpisodeConfig`).

    Attributes:
      backend: ``cpu`` (MuJoCo's native rollout) or ``mjx`` (batched MJX, for a GPU).
      top_k: grasps of a plan verified, in [1, 100000].
      threads: CPU threads for the cpu backend, in [0, 1024] (0: all cores).
    """

    backend: str = setting("cpu", kind=str, choices=("cpu", "mjx"), help="physics backend")
    top_k: int = setting(8, "", 1, 100_000, kind=int, help="grasps verified per plan")
    threads: int = setting(0, "", 0, 1024, kind=int, help="CPU threads of the cpu backend (0: all cores)")

    def episode(self) -> EpisodeConfig:
        """The episode settings as a plain :class:`EpisodeConfig`."""
        return EpisodeConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(EpisodeConfig)})

    def native(self) -> EpisodeConfig:
        """Same as :meth:`episode`."""
        return self.episode()

    def options(self) -> dict:
        """Keyword arguments of :func:`jaxgrasp.sim.verify` and :func:`~jaxgrasp.sim.verify_many`:
        ``backend``, ``episode``, ``nthread``."""
        return {"backend": self.backend, "episode": self.episode(), "nthread": self.threads or None}


@dataclasses.dataclass(frozen=True)
class Phases:
    """Step counts of each phase (multiples of ``tick``) and derived boundaries."""

    settle: int
    approach: int
    close: int
    close_hold: int
    lift: int
    hold: int
    tug: int
    n_tugs: int
    tick: int
    dt: float

    @property
    def bounds(self) -> dict:
        """End step (exclusive) of each phase."""
        b, out = 0, {}
        for k in ("settle", "approach", "close", "close_hold", "lift", "hold"):
            b += getattr(self, k)
            out[k] = b
        out["tugs"] = b + self.tug * self.n_tugs
        return out

    @property
    def nstep(self) -> int:
        """Physics steps per episode."""
        return self.bounds["tugs"]

    @property
    def nticks(self) -> int:
        return self.nstep // self.tick

    def tick_at(self, step_end: int) -> int:
        """Index of the record taken at the end of step ``step_end - 1``."""
        return step_end // self.tick - 1


@dataclasses.dataclass(frozen=True)
class EpisodePlan:
    """Open-loop plans of ``B`` episodes (numpy).

    Attributes:
      ok: ``(B,)`` bool, reachable (every knot solved, no branch flip).
      q0: ``(B, 6)`` initial arm configuration (the pre-grasp) [rad].
      q_grasp: ``(B, 6)`` configuration at the grasp pose [rad].
      knots: ``(B, K, 6)`` arm joint targets at ``times`` [rad].
      grip: ``(K,)`` grip command at ``times`` (0 open, 1 closed).
      times: ``(K,)`` knot times [s].
      flip: ``(B,)`` bool: the grasp was turned 180 deg about its normal (same grasp, other way
        round) because that reaches better.
    """

    ok: np.ndarray
    q0: np.ndarray
    q_grasp: np.ndarray
    knots: np.ndarray
    grip: np.ndarray
    times: np.ndarray
    flip: np.ndarray


def grasp_flip(T: np.ndarray) -> np.ndarray:
    """The same grasp turned 180 deg about its normal z: ``(..., 4, 4)``."""
    F = np.diag([-1.0, -1.0, 1.0, 1.0])
    return np.asarray(T) @ F


def _path_poses(T_world: np.ndarray, cfg: EpisodeConfig, sink: Optional[np.ndarray] = None) -> tuple[np.ndarray, list]:
    """World grasp-frame poses along the path: ``(B, P, 4, 4)`` and the knot labels. ``sink``
    ``(B, D)``: the hand's offset along the approach (``-z``) at ``D`` knots of the close [m]
    (:func:`close_sink`); the lift starts from the last."""
    B = T_world.shape[0]
    W = cfg.waypoints
    z = T_world[:, :3, 2]
    poses, labels = [], []
    for j in range(W + 1):  # pre-grasp .. grasp
        s = 1.0 - j / W
        T = T_world.copy()
        T[:, :3, 3] += cfg.approach_distance * s * z
        poses.append(T)
        labels.append(("approach", j))
    base = T_world
    if sink is not None:
        for j in range(sink.shape[1]):
            T = T_world.copy()
            T[:, :3, 3] -= sink[:, j, None] * z
            poses.append(T)
            labels.append(("close", j + 1))
        base = poses[-1]
    for j in range(1, W + 1):
        T = base.copy()
        T[:, 2, 3] += cfg.lift_height * j / W
        poses.append(T)
        labels.append(("lift", j))
    return np.stack(poses, axis=1).reshape(B, len(poses), 4, 4), labels


_SOLVE = None


def _solve_padded(T: np.ndarray, ref: np.ndarray):
    """:func:`kinematics.solve` over ``(n, 4, 4)`` poses with per-pose references ``(n, 6)``,
    padded to a power of two so that batches of similar size share one compiled program."""
    global _SOLVE
    import jax
    import jax.numpy as jnp

    if _SOLVE is None:
        _SOLVE = jax.jit(jax.vmap(kinematics.solve, in_axes=(0, 0, None)))
    n = T.shape[0]
    size = 1 << max(4, int(np.ceil(np.log2(max(n, 1)))))
    Tp = np.concatenate([T, np.broadcast_to(np.eye(4), (size - n, 4, 4))]) if size > n else T
    rp = np.concatenate([ref, np.zeros((size - n, 6))]) if size > n else ref
    dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    from .. import programs

    args = (np.asarray(Tp, dtype), np.asarray(rp, dtype), np.asarray(JOINT_LIMITS, dtype))
    q, ok, cost = programs.call("episode.solve", _SOLVE, {}, args)  # the disk cache when it is on
    return np.asarray(q, float)[:n], np.asarray(ok)[:n], np.asarray(cost, float)[:n]


#: knots of the hand's sink during the close (:func:`close_sink`).
SINK_KNOTS = 6
#: share of the close over which a raised hand lowers its tips by ``EpisodeConfig.tip_drop``
#: (:func:`close_sink`): they reach the plane before they reach a part's sides.
TIP_DROP_SHARE = 0.3
#: the fingers' lag behind the grip command [s]: the simulated fingertips follow
#: :meth:`HandGeometry.tip_rise` of the command this much earlier within 2 mm (1.4 mm
#: measured for the default hand; ``tests/test_sink.py``).
FINGER_LAG = 0.02


def close_sink(hand, cfg: EpisodeConfig, dt: float, sink) -> np.ndarray:
    """``(B, SINK_KNOTS)`` the hand's offset along its approach [m] at evenly spaced knots of
    the close phase, for planned sinks ``sink`` ``(B,)`` [m]: the hand follows its fingertips'
    rise (:meth:`HandGeometry.tip_rise` of the grip command :data:`FINGER_LAG` earlier) and
    lowers them by ``cfg.tip_drop`` over the first :data:`TIP_DROP_SHARE` of the close, so that
    the tips close just above the table plane, until it has sunk by ``sink``. A pinch of a low
    object (ALGORITHM.md 6b): the tips close along the table instead of swinging up over the
    object. ``sink`` 0: the hand stays at the grasp pose."""
    sink = np.asarray(sink, float).reshape(-1)
    ph = cfg.phases(dt)
    tau = (np.arange(1, SINK_KNOTS + 1) / SINK_KNOTS) * ph.close * dt  # knot times after the close starts
    frac = np.clip((tau - FINGER_LAG) / (ph.close * dt), 0.0, 1.0)
    drop = cfg.tip_drop * np.clip((tau / (ph.close * dt)) / TIP_DROP_SHARE, 0.0, 1.0)
    return np.minimum(sink[:, None], np.asarray(hand.tip_rise(hand.close_command * frac))[None, :] + drop[None, :])


def planned_sink(hand, cfg: EpisodeConfig, lift, width) -> np.ndarray:
    """``(B,)`` how far the hand sinks along its approach while it closes [m]
    (ALGORITHM.md 6b): with ``cfg.sink == "follow"``,
    ``min(lift, contact_rise(width / 2) + cfg.sink_past_contact + cfg.tip_drop)``
    (:meth:`HandGeometry.contact_rise`): a hand that the plan raised by ``lift`` above its first
    contact so that its open fingertips clear the table sinks back while they close, lowering
    them by ``tip_drop`` towards the table plane and keeping them there until they reach the sides
    of the grasped part (``width`` [m] across) and ``sink_past_contact`` beyond (the tips keep
    curling down a low part's side), and never below the first contact (the palm stays off the
    object). ``"stay"``: 0."""
    lift = np.asarray(lift, float).reshape(-1)
    if cfg.sink == "stay":
        return np.zeros_like(lift)
    width = np.broadcast_to(np.asarray(width, float), lift.shape)
    return np.minimum(lift, np.asarray(hand.contact_rise(width / 2.0)) + cfg.sink_past_contact + cfg.tip_drop)


def plan_episodes(T_world, scene, cfg: EpisodeConfig, home: Optional[np.ndarray] = None,
                  sink=None) -> EpisodePlan:
    """IK plans for grasp poses ``T_world`` ``(B, 4, 4)`` (world frame, grasp convention of
    :class:`jaxgrasp.Grasp`) in ``scene`` (:class:`jaxgrasp.sim.scene.SimScene`).

    ``sink`` ``(B,)`` [m] (or a scalar; in [0, 0.5]): how far each hand sinks along its
    approach while it closes (:func:`planned_sink`, :func:`close_sink`: ``SINK_KNOTS`` more knots
    in the close; the lift starts from the sunk pose); None or all 0: the hand stays.

    Both the grasp and its 180 deg turn about the normal are solved (branch nearest ``home``,
    default :data:`jaxgrasp.sim.ur5.HOME`); the path (approach, lift, tugs) is then solved
    nearest the grasp configuration, and the better reachable variant is kept. The arm stays at
    the top of the lift through the hold and the tugs (the tugs are forces on the object, see
    :func:`disturbance`).
    """
    T_world = np.asarray(T_world, float).reshape(-1, 4, 4)
    B = T_world.shape[0]
    home = np.asarray(HOME if home is None else home, float)
    knots_sink = None
    if sink is not None:
        sink = np.broadcast_to(np.asarray(sink, float), (B,))
        if not np.all(np.isfinite(sink)) or np.any(sink < 0) or np.any(sink > 0.5):
            raise InputError(f"sink: the hand's sink during the close must be in [0, 0.5] m, got {sink}")
        if np.any(sink > 0):
            knots_sink = np.repeat(close_sink(scene.hand, cfg, scene.config.timestep, sink), 2, axis=0)
    inv_hand = np.linalg.inv(scene.hand.flange_from_hand())
    inv_base = np.linalg.inv(scene.base_pose)
    variants = np.stack([T_world, grasp_flip(T_world)], axis=1)  # (B, 2, 4, 4)
    paths, labels = _path_poses(variants.reshape(2 * B, 4, 4), cfg, knots_sink)  # (2B, P, 4, 4)
    P = paths.shape[1]
    flange = inv_base @ paths @ inv_hand  # base-frame flange targets
    ig = [i for i, lab in enumerate(labels) if lab == ("approach", cfg.waypoints)][0]

    qg, okg, cost = _solve_padded(flange[:, ig], np.broadcast_to(home, (2 * B, 6)))
    qp, okp, _ = _solve_padded(flange.reshape(-1, 4, 4), np.repeat(qg, P, axis=0))
    qp = qp.reshape(2 * B, P, 6)
    okp = okp.reshape(2 * B, P)
    # continuity: consecutive knots of the approach+lift chain
    jumps = np.abs(np.diff(qp, axis=1)).max(axis=(1, 2))
    ok = np.asarray(okg) & okp.all(axis=1) & (jumps < cfg.max_joint_jump)
    cost = np.where(ok, np.asarray(cost, float), np.inf).reshape(B, 2)
    ok = ok.reshape(B, 2)
    pick = np.argmin(cost, axis=1)  # 0 when both are unreachable
    sel = np.arange(B) * 2 + pick
    qpath = qp[sel]  # (B, P, 6)

    ph = cfg.phases(scene.config.timestep)
    dt = ph.dt
    b = ph.bounds
    W = cfg.waypoints
    times, knots, grip = [0.0], [qpath[:, 0]], [0.0]
    t0 = b["settle"] * dt
    times.append(t0), knots.append(qpath[:, 0]), grip.append(0.0)
    for j in range(1, W + 1):
        times.append(t0 + ph.approach * dt * j / W), knots.append(qpath[:, j]), grip.append(0.0)
    D = 0 if knots_sink is None else knots_sink.shape[1]
    if D:
        tc = b["approach"] * dt
        for j in range(1, D + 1):  # the grip ramps linearly over the close: its value at the knot
            times.append(tc + ph.close * dt * j / D), knots.append(qpath[:, W + j]), grip.append(j / D)
    else:
        times.append(b["close"] * dt), knots.append(qpath[:, W]), grip.append(1.0)
    times.append(b["close_hold"] * dt), knots.append(qpath[:, W + D]), grip.append(1.0)
    t1 = b["close_hold"] * dt
    for j in range(1, W + 1):
        times.append(t1 + ph.lift * dt * j / W), knots.append(qpath[:, W + D + j]), grip.append(1.0)
    times.append(b["hold"] * dt), knots.append(qpath[:, 2 * W + D]), grip.append(1.0)
    if b["tugs"] > b["hold"]:
        times.append(b["tugs"] * dt), knots.append(qpath[:, 2 * W + D]), grip.append(1.0)
    return EpisodePlan(
        ok=ok[np.arange(B), pick],
        q0=qpath[:, 0],
        q_grasp=qpath[:, W],
        knots=np.stack(knots, axis=1),
        grip=np.asarray(grip),
        times=np.asarray(times),
        flip=pick == 1,
    )


def controls(plan: EpisodePlan, phases: Phases, close_command: float = 1.0, dtype=np.float64,
             lead: Optional[np.ndarray] = None) -> np.ndarray:
    """Control sequences ``(B, nstep, 7)``: 6 arm joint targets [rad] and the grip command
    (plan's grip 0..1 scaled by ``close_command``, see :attr:`HandGeometry.close_command`), for
    step ``k`` at time ``k * dt``.

    The planned joint path is the linear interpolation between knots; each arm target leads it
    by ``lead`` ``(6,)`` [s] (default :data:`jaxgrasp.sim.ur5.SERVO_LEAD`, the servos' ``kv / kp``)
    times the planned joint velocity: velocity feed-forward, so the servos' velocity term does
    not make the arm lag its path (without it the arm fell 3-4 cm behind and off the straight
    approach line, pushing objects before the fingers closed)."""
    t = np.arange(phases.nstep) * phases.dt
    i = np.clip(np.searchsorted(plan.times, t, side="right") - 1, 0, len(plan.times) - 2)
    span = plan.times[i + 1] - plan.times[i]
    w = np.where(span > 0, (t - plan.times[i]) / np.where(span > 0, span, 1.0), 1.0)
    w = np.clip(w, 0.0, 1.0)
    arm = plan.knots[:, i] * (1 - w)[None, :, None] + plan.knots[:, i + 1] * w[None, :, None]
    inside = (span > 0) & (t < plan.times[-1])
    vel = (plan.knots[:, i + 1] - plan.knots[:, i]) / np.where(inside, span, np.inf)[None, :, None]
    arm = arm + vel * np.asarray(SERVO_LEAD if lead is None else lead, float)[None, None, :]
    grip = (plan.grip[i] * (1 - w) + plan.grip[i + 1] * w) * close_command
    out = np.concatenate([arm, np.broadcast_to(grip[None, :, None], arm.shape[:2] + (1,))], axis=2)
    return out.astype(dtype)


def disturbance(phases: Phases, cfg: EpisodeConfig, mass: float, gravity: float = GRAVITY,
                dtype=np.float64) -> np.ndarray:
    """``(nstep, 3)`` world force [N] on the object's centre of mass at each step: one
    ``sin^2`` pulse of peak ``cfg.tug_force * mass * gravity`` per direction of ``cfg.tugs``, one
    after the other after the hold (zero elsewhere). The same open-loop input on both backends
    (C MuJoCo: ``xfrc_applied`` in the rollout's control vector; MJX: ``Data.xfrc_applied``)."""
    f = np.zeros((phases.nstep, 3))
    n = phases.tug
    if n and phases.n_tugs and cfg.tug_force > 0:
        s = np.sin(np.pi * (np.arange(n) + 0.5) / n) ** 2
        start = phases.bounds["hold"]
        peak = cfg.tug_force * float(mass) * gravity
        for k, d in enumerate(cfg.tugs):
            f[start + k * n:start + (k + 1) * n] = peak * s[:, None] * np.asarray(d, float)[None]
    return f.astype(dtype)


#: :func:`contact_roles` code of the other objects' geoms.
OTHERS_ROLE = 7


def contact_roles(scene) -> np.ndarray:
    """``(ngeom,)`` int role per geom: 0 unclassified, 1 table, 2 object (the target), 3 arm,
    4 palm/mount, 5 left finger, 6 right finger, 7 (:data:`OTHERS_ROLE`) another object of a
    cluttered scene."""
    roles = np.zeros(scene.model.ngeom, np.int32)
    for code, key in ((1, "table"), (2, "object"), (3, "arm"), (4, "palm"), (5, "left"), (6, "right"),
                      (OTHERS_ROLE, "others")):
        roles[scene.groups.get(key, np.zeros(0, np.int32))] = code
    return roles


def contact_flags(role_pairs, active, xp=np):
    """``(7,)`` bool flags (:data:`FLAG_NAMES`) from contact geom roles ``(n, 2)`` and
    ``active`` ``(n,)`` (penetrating contacts). ``xp`` is numpy or jax.numpy."""
    a, b = role_pairs[:, 0], role_pairs[:, 1]

    def pair(r1, r2s):
        hit = xp.zeros_like(active)
        for r2 in r2s:
            hit = hit | ((a == r1) & (b == r2)) | ((a == r2) & (b == r1))
        return xp.any(hit & active)

    return xp.stack([
        pair(1, (4, 5, 6)),
        pair(1, (3,)),
        pair(2, (5,)),
        pair(2, (6,)),
        pair(2, (4,)),
        pair(OTHERS_ROLE, (4, 5, 6)),
        pair(OTHERS_ROLE, (3,)),
    ])


@dataclasses.dataclass(frozen=True)
class Outcome:
    """The verdict of one episode.

    Attributes:
      success: after the tugs the object is raised with the hand by >= ``success_fraction`` of
        the lift, touched by both fingers, and has moved <= ``max_shift`` and turned <=
        ``max_rotation_deg`` relative to the hand.
      reason: :class:`OutcomeReason` (``OK`` on success).
      lift: object raise at the end of the hold [m] (nan when not simulated).
      final_lift: object raise at the end of the episode (after the tugs) [m].
      displacement: displacement of the object's centre of mass before the fingers closed [m].
      tilt_deg: object tilt before the fingers closed [deg].
      shift: displacement of the grasp point in the hand frame at the end, from its place at the
        end of ``close_hold`` [m].
      rotation_deg: rotation of the object in the hand frame at the end, from the end of
        ``close_hold`` [deg].
      touching: (left, right) finger touches the object at the end.
      reachable: an IK path exists.
      q_grasp: ``(6,)`` arm configuration at the grasp [rad] (nan when unreachable).
      flipped: the grasp was executed turned 180 deg about its normal.
      approximate: the object was a convex proxy of a point cloud.
      backend: ``"cpu"`` or ``"mjx"``.
      index: position of the grasp in the verified batch.
      others_displacement: the largest displacement [m] of any other object's centre of mass (a
        neighbour of a cluttered scene, ``TableScene.others``) from its initial position, from the start to the
        end of the hold (what the grasp did: the tugs after it push the target, which a failed
        grasp left on the table, into its neighbours; 0 without others; nan when not simulated).
      others_tilt_deg: the largest tilt [deg] of any other object's z axis from its initial
        orientation, over the same records (0 without others; nan when not simulated).
      disturbed: some other object moved more than ``knock_distance`` or tilted more than
        ``knock_tilt_deg`` (:class:`EpisodeConfig`), or its state became non-finite. ``success``
        does not include it: success in clutter is ``success and not disturbed``.
      touched_others: the hand or the arm touched another object at some record of the episode
        (contacts are sampled every ``tick`` steps).
      arm_touched_others: the UR5's links (not the hand: palm, flange adapter, fingers)
        touched another object at some record: the part of ``touched_others`` outside the
        kernel's hand volume (:func:`jaxgrasp.reach.arm_hits` checks it).
    """

    success: bool
    reason: OutcomeReason
    lift: float
    final_lift: float
    displacement: float
    tilt_deg: float
    touching: tuple
    reachable: bool
    q_grasp: np.ndarray
    flipped: bool
    approximate: bool
    backend: str
    index: int
    shift: float = float("nan")
    rotation_deg: float = float("nan")
    others_displacement: float = float("nan")
    others_tilt_deg: float = float("nan")
    disturbed: bool = False
    touched_others: bool = False
    arm_touched_others: bool = False

    @property
    def reason_name(self) -> str:
        return self.reason.name.lower()

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "index": self.index, "success": bool(self.success), "reason": self.reason_name,
            "lift_m": float(self.lift), "final_lift_m": float(self.final_lift),
            "displacement_m": float(self.displacement), "tilt_deg": float(self.tilt_deg),
            "shift_in_hand_m": float(self.shift), "rotation_in_hand_deg": float(self.rotation_deg),
            "touching": [bool(t) for t in self.touching], "reachable": bool(self.reachable),
            "q_grasp_rad": np.asarray(self.q_grasp).tolist(), "flipped": bool(self.flipped),
            "approximate": bool(self.approximate), "backend": self.backend,
            "others_displacement_m": float(self.others_displacement), "others_tilt_deg": float(self.others_tilt_deg),
            "disturbed": bool(self.disturbed), "touched_others": bool(self.touched_others),
            "arm_touched_others": bool(self.arm_touched_others),
        }


def _quat_mat(q) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices of quaternions (w, x, y, z) ``(..., 4)``."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _tilt_deg(q0, q1) -> np.ndarray:
    """Angle between the object z axes of quaternions (w, x, y, z) ``q0`` and ``q1`` [deg]."""

    def zaxis(q):
        w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
        return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], -1)

    c = np.clip(np.sum(zaxis(q0) * zaxis(q1), -1), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def in_hand_motion(obj_pos, obj_quat, hand_pos, hand_mat, ref: int) -> tuple[np.ndarray, np.ndarray]:
    """Motion of the object relative to the hand since record ``ref``: ``(shift [m], rotation
    [deg])``, each ``(T,)``, from one episode's records ``obj_pos (T, 3)``, ``obj_quat (T, 4)``,
    ``hand_pos (T, 3)``, ``hand_mat (T, 3, 3)`` (world frame).

    ``shift`` is the displacement, in the hand frame, of the object point that was at the hand
    origin (the grasp centre) at ``ref``: a pure turn about the grasp centre does not count as
    shift. ``rotation`` is the angle of the object's orientation in the hand relative to ``ref``.
    """
    Ro = _quat_mat(obj_quat)
    Rh = np.asarray(hand_mat, float).reshape(-1, 3, 3)
    po, ph = np.asarray(obj_pos, float), np.asarray(hand_pos, float)
    c = Ro[ref].T @ (ph[ref] - po[ref])  # grasp centre in the object frame
    pt = po + np.einsum("tij,j->ti", Ro, c)  # that point now (world)
    shift = np.linalg.norm(np.einsum("tji,tj->ti", Rh, pt - ph), axis=-1)
    Rho = np.einsum("tji,tjk->tik", Rh, Ro)  # object in the hand
    Rrel = np.einsum("ji,tjk->tik", Rho[ref], Rho)
    cos = np.clip((np.trace(Rrel, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
    return shift, np.degrees(np.arccos(cos))


def _recent(flag: np.ndarray, i: int, w: int) -> bool:
    """Whether ``flag`` ``(T,)`` is set in one of the ``w`` rows ending at ``i`` (contacts chatter
    from step to step; a grasp touches within a short window)."""
    return bool(flag[max(0, i - w + 1): i + 1].any())


def _rotate(quat, v) -> np.ndarray:
    """``v`` ``(..., 3)`` turned by the unit quaternions ``quat`` ``(..., 4)`` (w, x, y, z)."""
    w, u = quat[..., :1], quat[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def judge(records: dict, plan: EpisodePlan, phases: Phases, cfg: EpisodeConfig, backend: str,
          approximate: bool = False, offset: int = 0, others_start=None, com=None) -> list[Outcome]:
    """Outcomes from records: ``obj_pos`` ``(B, T, 3)``, ``obj_quat`` ``(B, T, 4)``, ``hand_pos``
    ``(B, T, 3)``, ``hand_mat`` ``(B, T, 3, 3)``, ``flags`` ``(B, T, 7)`` bool (:data:`FLAG_NAMES`;
    a record of the 5 flags before the other objects' reads as theirs unset), and optionally
    ``others_pos`` ``(B, T, K, 3)`` [m] / ``others_quat`` ``(B, T, K, 4)`` (w, x, y, z) of the other
    objects, world frame (T = ``phases.nticks``; row ``i`` after step ``(i+1) tick - 1``).
    ``others_start``: ``(positions (K, 3) [m], quaternions (K, 4))`` of the other objects at the
    start (:meth:`SimScene.others_start`); None takes the first record row. ``com``: ``(target
    (3,), others (K, 3))`` [m], each body's centre of mass in its own frame
    (:meth:`SimScene.com_offsets`): displacements (the target's before closing, the others')
    are then those of the centres of mass, not of the body origins (which the scenes put on the
    table under each object, where a ball rolling or a box tipping over an edge barely moves
    them); None: the body origins.

    The other objects do not change ``success`` or ``reason``; they give
    ``others_displacement``, ``others_tilt_deg``, ``disturbed`` and ``touched_others``.

    Checked in the order of :class:`OutcomeReason`: unreachable, unstable (non-finite state),
    hit_table (hand on the table up to ``contact_window`` after the approach, or the arm at
    any time), knocked_over (object moved or tilted before closing), missed (no finger on the
    object after ``close_hold``), slipped (at the end of the hold: raised less than
    ``success_fraction * lift_height``, not both fingers touching, or moved/turned past the
    bounds in the hand), dropped_in_disturbance (after the tugs not both fingers touching),
    rotated, moved (at the end, in the hand, past ``max_rotation_deg``, past ``max_shift`` or
    slid below the raise needed)."""
    pos = np.asarray(records["obj_pos"], float)
    quat = np.asarray(records["obj_quat"], float)
    hpos = np.asarray(records["hand_pos"], float)
    hmat = np.asarray(records["hand_mat"], float).reshape(pos.shape[:2] + (3, 3))
    flags = np.asarray(records["flags"], bool)
    if flags.shape[-1] < len(FLAG_NAMES):
        flags = np.concatenate([flags, np.zeros(flags.shape[:-1] + (len(FLAG_NAMES) - flags.shape[-1],), bool)], -1)
    opos = records.get("others_pos")
    oquat = records.get("others_quat")
    if opos is None or oquat is None:
        opos, oquat = np.zeros(pos.shape[:2] + (0, 3)), np.zeros(pos.shape[:2] + (0, 4))
    opos, oquat = np.asarray(opos, float), np.asarray(oquat, float)
    if others_start is None:
        p0s, q0s = opos[:, 0], oquat[:, 0]  # (B, K, 3), (B, K, 4)
    else:
        p0, q0 = (np.asarray(x, float) for x in others_start)
        p0s = np.broadcast_to(p0.reshape(-1, 3), (pos.shape[0],) + p0.reshape(-1, 3).shape)
        q0s = np.broadcast_to(q0.reshape(-1, 4), (pos.shape[0],) + q0.reshape(-1, 4).shape)
    if com is not None:
        c_obj, c_oth = (np.asarray(x, float) for x in com)
        cpos = pos + _rotate(quat, np.broadcast_to(c_obj.reshape(3), pos.shape))
        if opos.shape[2]:
            c_oth = c_oth.reshape(-1, 3)
            opos = opos + _rotate(oquat, np.broadcast_to(c_oth, opos.shape))
            p0s = p0s + _rotate(q0s, np.broadcast_to(c_oth, p0s.shape))
    else:
        cpos = pos
    b = phases.bounds
    i_settle = phases.tick_at(b["settle"])
    i_app = phases.tick_at(b["approach"])
    i_close = phases.tick_at(b["close_hold"])
    i_hold = phases.tick_at(b["hold"])
    i_end = phases.nticks - 1
    F = {n: flags[..., k] for k, n in enumerate(FLAG_NAMES)}
    w = max(1, int(round(cfg.contact_window / (phases.tick * phases.dt))))
    need = cfg.success_fraction * cfg.lift_height
    out = []
    for e in range(pos.shape[0]):
        reachable = bool(plan.ok[e])
        finite = bool(np.isfinite(pos[e]).all() and np.isfinite(quat[e]).all() and np.isfinite(hpos[e]).all()
                      and np.isfinite(hmat[e]).all())
        z0 = pos[e, i_settle, 2]
        lift = float(pos[e, i_hold, 2] - z0)
        final = float(pos[e, i_end, 2] - z0)
        disp = float(np.linalg.norm(cpos[e, i_app] - cpos[e, i_settle]))
        tilt = float(_tilt_deg(quat[e, i_settle], quat[e, i_app]))
        touch = (_recent(F["object_left"][e], i_end, w), _recent(F["object_right"][e], i_end, w))
        if reachable and finite:
            with np.errstate(invalid="ignore"):
                sh, rot = in_hand_motion(pos[e], quat[e], hpos[e], hmat[e], i_close)
        else:
            sh = rot = np.full(pos.shape[1], np.nan)
        shift, rotation = float(sh[i_end]), float(rot[i_end])
        held = lambda i: _recent(F["object_left"][e], i, w) and _recent(F["object_right"][e], i, w)  # noqa: E731
        if opos.shape[2] == 0:
            o_disp = o_tilt = 0.0
        else:
            with np.errstate(invalid="ignore"):
                o_disp = float(np.linalg.norm(opos[e, :i_hold + 1] - p0s[e][None], axis=-1).max())
                o_tilt = float(_tilt_deg(q0s[e][None], oquat[e, :i_hold + 1]).max())
        touched = bool((F["others_hand"][e] | F["others_arm"][e]).any())
        arm_touched = bool(F["others_arm"][e].any())
        if not reachable:
            reason = OutcomeReason.UNREACHABLE
            lift = final = disp = tilt = shift = rotation = o_disp = o_tilt = float("nan")
            touch = (False, False)
            touched = arm_touched = False
        elif not finite:
            reason = OutcomeReason.UNSTABLE
        elif F["table_hand"][e, : i_app + w + 1].any() or F["table_arm"][e].any():
            # (the window after the approach catches the servos' lag behind the targets)
            reason = OutcomeReason.HIT_TABLE
        elif disp > cfg.knock_distance or tilt > cfg.knock_tilt_deg:
            reason = OutcomeReason.KNOCKED_OVER
        elif not (_recent(F["object_left"][e], i_close, w) or _recent(F["object_right"][e], i_close, w)):
            reason = OutcomeReason.MISSED
        elif (lift < need or not held(i_hold) or sh[i_hold] > cfg.max_shift
              or rot[i_hold] > cfg.max_rotation_deg):
            reason = OutcomeReason.SLIPPED
        elif not all(touch):
            reason = OutcomeReason.DROPPED_IN_DISTURBANCE
        elif rotation > cfg.max_rotation_deg:
            reason = OutcomeReason.ROTATED
        elif shift > cfg.max_shift or final < need:
            reason = OutcomeReason.MOVED
        else:
            reason = OutcomeReason.OK
        out.append(
            Outcome(
                success=reason == OutcomeReason.OK,
                reason=reason,
                lift=lift,
                final_lift=final,
                displacement=disp,
                tilt_deg=tilt,
                touching=touch,
                reachable=reachable,
                q_grasp=plan.q_grasp[e] if reachable else np.full(6, np.nan),
                flipped=bool(plan.flip[e]),
                approximate=approximate,
                backend=backend,
                index=offset + e,
                shift=shift,
                rotation_deg=rotation,
                others_displacement=o_disp,
                others_tilt_deg=o_tilt,
                disturbed=bool(reachable and not (o_disp <= cfg.knock_distance and o_tilt <= cfg.knock_tilt_deg)),
                touched_others=touched,
                arm_touched_others=arm_touched,
            )
        )
    return out
