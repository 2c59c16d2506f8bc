"""An under-actuated two-finger hand generated as MJCF from a :class:`jaxgrasp.Gripper`.

Frame (``hand`` = the grasp frame of :class:`jaxgrasp.Grasp`): x the cylinder axis, y the
closing direction, z the outward normal (approach along -z), origin the cylinder centre. All
lengths are metres, angles radians unless a name says ``deg``.

Geometry (ALGORITHM.md sections 0, 5 and 6b: the two-layer cylinder is the *open* hand):

* every pad is a capsule along x spanning the finger width ``w`` (a line contact along the
  grasp axis; MJX collides capsules with every primitive and convex mesh);
* palm: ``2 pads - 1`` capsules from ``y = -y_base`` to ``y_base`` (the finger bases at the
  ends). With ``palm: arc`` (default) the rows between the bases lie on the kernel's inner arc,
  their inner face at ``rho = r1``: the palm is the inner cylinder of the two-layer model where
  the object touches it (the centre row at ``z = r1``), inside the annulus the kernel keeps free
  of object and unseen points, and it is a pocket that centres a round object the fingers press
  into it. With ``palm: flat`` every row's inner face is the plane ``z = r1``. (Measured in the
  quality benchmark, jaxgrasp/BENCHMARKS.md: with the flat palm and equal pulleys a 4.3 cm ball pinched below
  its equator popped up into the palm, rolled 12 mm aside and lost one finger; the pocket
  centres it.);
* two fingers (L on +y, R on -y), each a proximal and a distal phalanx of ``pads`` capsules
  along its length (the last distal one is the fingertip). The finger is
  ``t = finger_thickness * (r2 - r1)`` thick; its base joint sits at the palm's end,
  ``(y, z) = (+-y_base, r1 + t/2)``, ``y_base = r1 + c + t/2`` with a clearance
  ``c = 0.1 (r2 - r1 - t)``;
* open (ctrl 0) the fingers hang straight along -z in the kernel's free region: above the axis
  in the approach corridor ``r1 < |y| <= r2``, below it inside the annulus ``rho <= r2`` and
  outside the shadow ``|y| < r1``. That fixes the finger length: the open fingertip reaches
  ``rho = r2`` (:attr:`HandGeometry.finger_length`); the proximal phalanx is
  ``proximal_share`` of it;
* closed on nothing the fingers curl until the tips are ``tip_gap`` apart below the axis (the
  joint limits, :attr:`HandGeometry.closed_angles`: of those poses the one that leaves the
  smallest circle free at the palm, :attr:`HandGeometry.closed_radius`, about 0.45 ``r1``).
  So an object held against the palm (where the kernel puts it) is squeezed down to that
  radius, not only objects of radius ``r1``; a thinner one is caged. (With the open fingers in
  the annulus and the tips meeting below the axis no tighter closure exists: the enclosure
  spans from the palm at ``z = r1`` to below the axis.)

Actuation (under-actuated, Lacquey Fetch-like): one fixed tendon ``fingers`` over the four
joints, moment arms ``PULLEY`` [m] at the proximal joints and ``distal_ratio * PULLEY`` at the
distal ones (both fingers share the tension: a differential). One actuator ``grip`` pulls the
tendon: a position servo on its length (ctrl 0 open, ctrl 1 the closed-on-nothing length,
``close_command = 1 + squeeze`` what an episode sends), with the tension limited by MuJoCo's
``forcerange`` (MJX honours it) to :attr:`HandGeometry.tendon_force`, derived from ``grip_force``.
The servo is stiff, so against an object the tension sits at the limit: a force-controlled
grip. Joint springs open the hand; the distal springs are preloaded (to hold the distal joints
open up to :attr:`HandGeometry.distal_start`, 5 N of tension) so that the proximal phalanx
closes first and the distal one curls only once the proximal stops (on the object or its
limit). ``distal_ratio`` 1 (default: equal pulleys) makes the tension limit rate *both*
phalanges at ``grip_force`` (:attr:`HandGeometry.tendon_force`: the proximal and the distal
tension within 1 % of each other); with 0.6 the distal phalanx pressed at most half of it.

Grip force: ``grip_force`` [N] is the normal force of one finger pressing an object with the
middle of a phalanx (the tension limit, :attr:`HandGeometry.tendon_force`, is the largest at
which neither phalanx pushes harder there). As on any tendon-driven under-actuated hand the
force depends on where the object touches (force = joint torque / lever arm): a contact nearer a
joint presses harder, one towards the tip softer, and a finger touching with both phalanges
presses with both. Measured per finger at the default (mean over the hold, tests/test_hand.py):
9.5 N on a 56 mm bottle held with the distal tips, 15 and 11 N on boxes 5 and 6 cm wide pinched
by the distal phalanges, 31 N on an 80 mm cylinder wrapped by both phalanges; with the earlier
``distal_ratio`` 0.6 and the same tension limit (42 N) 7.5, 9.8, 6.4 and 17 N.
Default 20 N: the low end of the Robotiq 2F-85 range (grip force 20-235 N on Robotiq's 2F-85 /
2F-140 specification sheet; the 2F-140 lists 10-125 N) and below the Franka Hand's 70 N
continuous force (Franka Emika's data sheet); both figures from memory of those sheets, not
re-checked here. No published grip force of the Lacquey Fetch was found, so none is claimed. 20 N
is a moderate, not a generous force: a heavy or slippery object does slip (before this limit the
servo pressed 102 N on a 1.4 N bottle).

Commanded grip force (:meth:`HandConfig.grip_command`): like a force-controlled gripper set per
grasp, the hand is built for each grasp with the force the planner commands from the object's
estimated volume (:func:`jaxgrasp.select.object_volume`, carried by :attr:`jaxgrasp.Grasp.volume`):
``grip_force`` (20 N) for a small object, rising by ``grip_per_litre`` (50 N per litre) to at
most ``max_grip_force`` (70 N, the Franka Hand's continuous force above) for a large one, in
steps of :data:`GRIP_STEP`. The planner knows no object's mass or friction; the volume stands for
its weight. Fixed at 20 N the development set's large objects slip and the small ones hold;
fixed at 70 N the small light ones (a candle, a spatula, a tape roll) squirt out of the fingers
(jaxgrasp/BENCHMARKS.md). ``grip_per_litre`` 0 keeps ``grip_force`` for every grasp.

Pad friction 0.6: rubber-like pads on plastic, glass or cardboard are about 0.5-1.0; the lower
middle is taken so as not to be generous. With the scene's geom priorities
(:mod:`jaxgrasp.sim.scene`) the object's friction governs every hand-object contact, so this value
matters only where the other geom has a lower priority.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from ..errors import InputError
from ..settings import check, setting
from ..types import Gripper

__all__ = ["HandConfig", "HandGeometry", "HandShape", "gripper_mjcf", "inner_radius", "PULLEY", "GRIP_STEP"]

#: proximal tendon moment arm (pulley radius) [m].
PULLEY = 0.01
#: joint springs [N m/rad] and the proximal preload [rad] (springref below the open limit 0).
_K_PROX, _REF_PROX = 0.05, -0.1
_K_DIST = 0.05
#: tendon tension [N] at which the open distal joint starts to curl (its spring's preload, whatever
#: the distal pulley; :attr:`HandGeometry.distal_start`), and its least multiple of the tension
#: that closes the proximal joint to its limit (so that the proximal phalanx closes first).
_DISTAL_START, _DISTAL_OVER_PROXIMAL = 5.0, 3.0
#: servo damping ratio and the tendon-space inertia of the fingers it is set for [kg].
_SERVO_DAMPING, _TENDON_INERTIA = 0.5, 15.0
#: phalanx masses [kg], palm (hand body) mass [kg].
_M_PROX, _M_DIST, _M_PALM = 0.05, 0.04, 0.5


@dataclasses.dataclass(frozen=True)
class HandConfig:
    """Options of the generated hand (everything but its sizes, which come from the
    :class:`jaxgrasp.Gripper`); the hand part of :class:`~jaxgrasp.sim.scene.SimConfig`.

    Attributes:
      mount_length: flange-to-palm adapter length [m], in [0, 0.5].
      pads: capsules per phalanx (and palm) across the finger width, >= 1.
      finger_thickness: finger (and palm) thickness as a fraction of ``r2 - r1``, in (0, 1].
      proximal_share: proximal phalanx length / finger length, in [0.3, 0.7].
      tip_gap: gap between the fingertips closed on nothing [m], in [0, 0.02].
      grip_force: normal force of one finger pressing with the middle of a phalanx [N], in (0, 500] (module
        docstring: default and source); the least force the planner commands (:meth:`grip_command`),
        and the hand's force wherever no object volume is known.
      stiffness: tendon servo gain, as the stiffness it gives a proximal joint [N m/rad], > 0.
      squeeze: command above the closed-on-nothing length when grasping, in [0, 0.5].
      distal_ratio: distal/proximal tendon moment arm, > 0 (module docstring: default 1, equal
        pulleys, so that the tension limit rates both phalanges at ``grip_force``).
      palm: ``"arc"`` (default) or ``"flat"``: where the palm's inner pads lie (module docstring).
      friction: pad friction coefficient, > 0 (the scene's geom priorities decide whether the
        pad's or the object's friction applies: see :mod:`jaxgrasp.sim.scene`).
      max_grip_force: the most grip force the planner commands [N], in (0, 500] (default 70 N:
        the Franka Hand's continuous force; :meth:`grip_command`; below ``grip_force``: every
        grasp gets ``grip_force``).
      grip_per_litre: how the commanded grip force rises with the object's estimated volume
        [N per litre], in [0, 1000] (0: always ``grip_force``; :meth:`grip_command`).
    """

    mount_length: float = setting(0.04, "m", 0.0, 0.5, help="flange-to-palm adapter length")
    pads: int = setting(3, lo=1, kind=int, help="capsules per phalanx (and palm) across the finger width")
    finger_thickness: float = setting(0.5, "", 0.0, 1.0, lo_open=True,
                                      help="finger thickness as a fraction of r2 - r1")
    proximal_share: float = setting(0.55, "", 0.3, 0.7, help="proximal phalanx length / finger length")
    tip_gap: float = setting(0.002, "m", 0.0, 0.02, help="gap between the fingertips closed on nothing")
    grip_force: float = setting(20.0, "N", 0.0, 500.0, lo_open=True,
                                help="normal force of one finger pressing with a phalanx middle, the least commanded "
                                     "(Robotiq 2F-85: 20-235 N)")
    stiffness: float = setting(10.0, "N m/rad", 0.0, None, lo_open=True,
                               help="tendon servo gain, as proximal joint stiffness")
    squeeze: float = setting(0.3, "", 0.0, 0.5, help="command above the closed length when grasping")
    distal_ratio: float = setting(1.0, "", 0.0, None, lo_open=True,
                                  help="distal/proximal tendon moment arm (1: equal pulleys, both phalanges rated)")
    palm: str = setting("arc", kind=str, choices=("arc", "flat"),
                        help="palm pads on the kernel's inner arc rho = r1 (arc) or in the plane z = r1 (flat)")
    friction: float = setting(0.6, "", 0.0, None, lo_open=True, help="pad friction coefficient")
    max_grip_force: float = setting(70.0, "N", 0.0, 500.0, lo_open=True,
                                    help="most grip force the planner commands (the Franka Hand's continuous 70 N)")
    grip_per_litre: float = setting(50.0, "N/L", 0.0, 1000.0,
                                    help="commanded grip force's rise with the object's estimated volume (0: grip_force always)")

    def __post_init__(self):
        check(self)

    def grip_command(self, volume) -> np.ndarray:
        """The grip force [N] commanded for an object of estimated volume ``volume`` [m^3]
        (scalar or array; :func:`jaxgrasp.select.object_volume`, 0 where unknown):
        ``clip(grip_force + grip_per_litre * 1000 volume, grip_force, max_grip_force)``, rounded
        down to :data:`GRIP_STEP` (at least ``grip_force``; a ``grip_force`` at or above
        ``max_grip_force`` is every grasp's force). A small light object gets the gentle
        least force (pressed harder it squirts out of the fingers), a big one more, as a
        force-controlled gripper is set per grasp; the hand is then built with that
        ``grip_force`` (module docstring: the tendon limit follows it). Measured on the
        development set: jaxgrasp/BENCHMARKS.md."""
        v = np.maximum(np.nan_to_num(np.asarray(volume, np.float64), nan=0.0), 0.0)
        top = max(self.grip_force, self.max_grip_force)
        f = np.clip(self.grip_force + self.grip_per_litre * 1e3 * v, self.grip_force, top)
        stepped = np.floor(f / GRIP_STEP + 1e-9) * GRIP_STEP
        return np.maximum(stepped, self.grip_force)


#: [N] the commanded grip forces are multiples of this (:meth:`HandConfig.grip_command`): each
#: distinct force is its own compiled scene in a physics batch.
GRIP_STEP = 5.0


@dataclasses.dataclass(frozen=True)
class HandShape:
    """One simple solid of the hand in the grasp frame [m].

    Attributes:
      name: ``palm``, ``mount``, ``wrist``, ``{L,R}{1,2}`` (phalanges).
      kind: ``"box"`` or ``"capsule"``.
      centre: ``(3,)`` centre.
      rotation: ``(3, 3)`` box axes (columns) in the grasp frame; a capsule's axis is its third
        column.
      size: box: ``(3,)`` half-sizes along the box axes; capsule: ``(radius, half_length)``.
    """

    name: str
    kind: str
    centre: np.ndarray
    rotation: np.ndarray
    size: tuple

    def segment(self) -> np.ndarray:
        """``(2, 3)`` end points of a capsule's axis (a box: of its third axis) [m]."""
        h = self.size[1] if self.kind == "capsule" else self.size[2]
        a = self.rotation[:, 2] * h
        return np.stack([self.centre - a, self.centre + a])


@dataclasses.dataclass(frozen=True)
class HandGeometry(HandConfig):
    """The generated hand: the sizes of one :class:`jaxgrasp.Gripper` (host floats, already
    validated there: build with :meth:`from_gripper`) and the :class:`HandConfig` options.

    Attributes:
      r1: inner radius of the open hand [m] (the fingers open outside it).
      r2: outer radius of the open hand [m] (the open fingers stay inside it).
      w: finger width along the axis [m].
    """

    r1: float = dataclasses.field(kw_only=True)
    r2: float = dataclasses.field(kw_only=True)
    w: float = dataclasses.field(kw_only=True)

    def __post_init__(self):
        check(self)
        self.closed_angles  # noqa: B018 - raises InputError when the fingers cannot close

    @staticmethod
    def from_gripper(gripper, options: HandConfig | None = None, **kw) -> "HandGeometry":
        """The hand of a single :class:`jaxgrasp.Gripper` (its values as the kernel evaluated
        them) or of an ``(r1, r2, w)`` tuple [m] (validated as a Gripper, used as given), with
        the options of ``options`` (a :class:`HandConfig`, e.g. a ``SimConfig``; default
        :class:`HandConfig`), keyword arguments overriding single options."""
        if isinstance(gripper, Gripper):
            if np.size(gripper.r1) != 1:
                raise InputError(f"Gripper: the simulated hand needs one gripper, got shape {gripper.shape}")
            sizes = [float(np.asarray(getattr(gripper, k)).reshape(())) for k in ("r1", "r2", "w")]
        else:
            sizes = [float(np.asarray(v).reshape(())) for v in gripper]
            Gripper(*sizes)
        base = {} if options is None else {f.name: getattr(options, f.name) for f in dataclasses.fields(HandConfig)}
        r1, r2, w = sizes
        return HandGeometry(r1=r1, r2=r2, w=w, **{**base, **kw})

    # -- sizes [m] ------------------------------------------------------------------------------

    @functools.cached_property
    def _open(self) -> tuple[float, float, float, float]:
        # the one definition the kernel's hand volume uses too (jaxgrasp.geometry.open_hand)
        from ..geometry import open_hand

        return tuple(float(v) for v in open_hand(self.r1, self.r2, self.finger_thickness, xp=np))

    @property
    def thickness(self) -> float:
        """Finger and palm thickness [m]: ``finger_thickness * (r2 - r1)``."""
        return 2.0 * self._open[0]

    @property
    def pad_radius(self) -> float:
        """Radius of every pad capsule [m]: half the thickness."""
        return self._open[0]

    @property
    def clearance(self) -> float:
        """Gap between the open finger's inner face and ``r1`` [m]."""
        return self.base_y - self.pad_radius - self.r1

    @property
    def base_y(self) -> float:
        """``|y|`` of the finger base joints and of the open fingers' centre lines [m]."""
        return self._open[1]

    @property
    def base_z(self) -> float:
        """``z`` of the finger base joints (= the palm pads' centre line) [m]."""
        return self._open[2]

    @property
    def finger_length(self) -> float:
        """Finger length, base joint to fingertip centre [m]: the open fingertip's outer
        surface reaches ``rho = r2`` below the axis (99.5 %, so it stays inside)."""
        return self.base_z + self._open[3]

    @property
    def phalanx_lengths(self) -> tuple[float, float]:
        """(proximal, distal) phalanx lengths, joint to joint / tip centre [m]."""
        L = self.finger_length
        return self.proximal_share * L, (1 - self.proximal_share) * L

    @functools.cached_property
    def _closed(self) -> tuple[float, float, float]:
        return _closed_pose(self)

    @property
    def closed_angles(self) -> tuple[float, float]:
        """(proximal, distal) joint angles closed on nothing [rad] (the joint ranges' upper
        ends): the fingertips ``tip_gap`` apart at ``y = 0``, below the axis, leaving the
        smallest free circle at the palm (:attr:`closed_radius`)."""
        return self._closed[:2]

    @property
    def tips_below_axis(self) -> bool:
        """Whether the fingertips closed on nothing meet below the grasp axis (False for an
        annulus too thin for its ``r1``: the open fingers are too short, they meet above it)."""
        return bool(self.finger_pose(*self.closed_angles)[2][1] < 0)

    @property
    def closed_radius(self) -> float:
        """Radius [m] of the largest circle tangent to the palm's inner face (at ``z = r1``)
        that the fingers closed on nothing do not touch: a cylinder of larger radius held
        against the palm is squeezed, a thinner one is only caged (about 0.45 r1)."""
        return self._closed[2]

    def finger_pose(self, q1: float, q2: float, side: int = 1) -> np.ndarray:
        """``(3, 2)`` (y, z) of the base joint, the distal joint and the fingertip centre [m]
        of finger L (``side`` 1, on +y) or R (``side`` -1) at joint angles ``q1, q2`` [rad]."""
        L1, L2 = self.phalanx_lengths
        j = np.array([side * self.base_y, self.base_z])
        k = j + L1 * np.array([-side * math.sin(q1), -math.cos(q1)])
        t = k + L2 * np.array([-side * math.sin(q1 + q2), -math.cos(q1 + q2)])
        return np.stack([j, k, t])

    def free_close(self, u) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles ``(q1, q2)`` [rad] of a finger closing on nothing at tendon fraction ``u``
        (array, 0 open, 1 :attr:`closed_tendon`; clipped to [0, 1]): the under-actuated order,
        the proximal joint first up to its limit, then the distal one (the preloaded distal
        spring). A kinematic model: read 20 ms behind the command (the servo's lag), the
        simulated fingertips' height follows it within 2 mm (``tests/test_sink.py``)."""
        a1, a2 = self.closed_angles
        u = np.clip(np.asarray(u, float), 0.0, 1.0)
        u1 = a1 / (a1 + self.distal_ratio * a2)  # tendon share of the proximal travel
        q1 = a1 * np.minimum(u / u1, 1.0)
        q2 = a2 * np.maximum(u - u1, 0.0) / (1.0 - u1)
        return q1, q2

    def tip_rise(self, u) -> np.ndarray:
        """How far the fingertips have risen along the grasp frame's ``+z`` [m] at tendon
        fraction ``u`` of a close on nothing (:meth:`free_close`), from the open pose: the tips
        swing up as the fingers curl (about 27 mm for the default hand closed)."""
        q1, q2 = self.free_close(u)
        L1, L2 = self.phalanx_lengths
        z = -L1 * np.cos(q1) - L2 * np.cos(q1 + q2)
        return z + L1 + L2

    def contact_rise(self, half_width) -> np.ndarray:
        """The fingertips' rise [m] (:meth:`tip_rise`) at the moment their surfaces reach
        ``|y| = half_width`` [m] on the free closing path: where the tips of a pinch meet the
        sides of an object ``2 half_width`` wide. 0 where the open tips are already inside, the
        full rise where the closed ones stay outside."""
        u = np.linspace(0.0, 1.0, 401)
        q1, q2 = self.free_close(u)
        L1, L2 = self.phalanx_lengths
        y = self.base_y - L1 * np.sin(q1) - L2 * np.sin(q1 + q2) - self.pad_radius  # falls with u
        rise = self.tip_rise(u)
        h = np.asarray(half_width, float)
        k = np.clip(np.searchsorted(-y, -h, side="left"), 0, u.size - 1)
        return np.where(h >= y[0], 0.0, rise[k])

    @property
    def closed_tendon(self) -> float:
        """Tendon length closed on nothing [m] (both fingers)."""
        a1, a2 = self.closed_angles
        return 2.0 * PULLEY * (a1 + self.distal_ratio * a2)

    @property
    def close_command(self) -> float:
        """Grip ctrl an episode sends to close on an object: ``1 + squeeze``."""
        return 1.0 + self.squeeze

    @property
    def tendon_force(self) -> float:
        """Tendon tension limit [N] (the actuator's ``forcerange``): the tension at which a finger
        pressing an object with the middle of either phalanx pushes with at most
        ``grip_force``. Pressing with the middle of phalanx ``i`` (length ``L_i``, moment arm
        ``c_i``) balances ``c_i T = grip_force L_i / 2 + spring_i`` (spring at half its closed
        travel); the smaller of the two tensions is used."""
        a1, a2 = self.closed_angles
        (L1, L2), c1 = self.phalanx_lengths, PULLEY
        t1 = (self.grip_force * L1 / 2 + _K_PROX * (a1 / 2 - _REF_PROX)) / c1
        t2 = (self.grip_force * L2 / 2 + _K_DIST * (a2 / 2 - self.distal_springref)) / (self.distal_ratio * c1)
        return min(t1, t2)

    @property
    def distal_start(self) -> float:
        """Tendon tension [N] at which the open distal joints start to curl: 5 N, or 3x the
        tension that closes the proximal joints to their limit (``k (a1 - springref) / PULLEY``)
        where that is more (a wide proximal range), so that the proximal phalanx closes first
        (tests/test_hand.py). 5 N for the default hand (its proximal closes at 1.4 N)."""
        a1 = self.closed_angles[0]
        return max(_DISTAL_START, _DISTAL_OVER_PROXIMAL * _K_PROX * (a1 - _REF_PROX) / PULLEY)

    @property
    def distal_springref(self) -> float:
        """Rest angle of the distal joints' springs [rad], below their open limit 0: the preload
        that holds them open up to :attr:`distal_start`
        (``-distal_start * distal_ratio * PULLEY / k``; -1 rad for the default hand)."""
        return -self.distal_start * self.distal_ratio * PULLEY / _K_DIST

    @property
    def servo_gain(self) -> float:
        """Tendon servo gain [N/m]: ``stiffness / PULLEY**2``."""
        return self.stiffness / PULLEY**2

    @property
    def mount_radius(self) -> float:
        """Radius of the flange adapter capsule [m]."""
        return float(np.clip(min(0.3 * self.w, self.mount_length / 2 - 0.002, 0.02), 0.004, None))

    @property
    def palm_offset(self) -> float:
        """Distance from the flange to the hand origin (grasp centre) along the flange z [m]."""
        return self.r2 + self.mount_length

    def flange_from_hand(self) -> np.ndarray:
        """``(4, 4)`` pose of the hand (grasp) frame in the flange frame: ``x_h = x_f``,
        ``y_h = -y_f``, ``z_h = -z_f`` (the approach -z_h is the flange's +z), origin
        ``palm_offset`` along the flange z."""
        T = np.diag([1.0, -1.0, -1.0, 1.0])
        T[2, 3] = self.palm_offset
        return T

    def pad_sizes(self) -> tuple[float, float]:
        """(radius, half-length along x) of every pad capsule [m]: each spans the width ``w``."""
        return self.pad_radius, max(self.w / 2 - self.pad_radius, 1e-4)

    def pad_params(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where the capsule rows sit: palm ``(y, z)`` centres [m] ``(2 pads - 1, 2)``, and the
        ``pads`` proximal / distal rows as fractions of the phalanx length from its joint
        (proximal at ``(k + 0.5) / pads``, distal at ``(k + 1) / pads``: the last row is the
        fingertip).

        The palm rows are evenly spaced in ``y`` from ``-base_y`` to ``base_y``, one on the centre
        line (``2 pads - 1`` rows; with one pad the single row sits there). The two end rows are
        the finger bases, at ``z = base_z``; with :attr:`palm` ``"arc"`` every other row lies on
        the kernel's inner arc, its inner face at ``rho = r1`` (centre at
        ``z = sqrt((r1 + t/2)^2 - y^2)``), with ``"flat"`` at ``z = base_z`` (inner face
        ``z = r1``). The centre row is at ``z = base_z`` either way."""
        n = self.pads
        y = np.linspace(-self.base_y, self.base_y, 2 * n - 1) if n > 1 else np.zeros(1)
        z = np.full_like(y, self.base_z)
        if self.palm == "arc":
            inner = np.abs(y) < self.base_y - 1e-9
            R = self.r1 + self.pad_radius
            z[inner] = np.sqrt(np.maximum(R * R - y[inner] ** 2, 0.0))
        return np.stack([y, z], axis=1), (np.arange(n) + 0.5) / n, (np.arange(n) + 1.0) / n

    # -- simple solids in the grasp frame -----------------------------------------------------

    def phalanx_shapes(self, pose: str = "open") -> list[HandShape]:
        """Boxes of the four phalanges (bounding their pad capsules: width ``w`` along x,
        thickness ``t``, length incl. the caps) in the grasp frame [m]; ``pose`` ``"open"``
        (ctrl 0) or ``"closed"`` (closed on nothing)."""
        if pose not in ("open", "closed"):
            raise InputError(f"pose: must be 'open' or 'closed', got {pose!r}")
        q1, q2 = (0.0, 0.0) if pose == "open" else self.closed_angles
        rad = self.pad_radius
        half_x = max(self.w / 2, rad)
        out = []
        for side, sgn in (("L", 1), ("R", -1)):
            pts = self.finger_pose(q1, q2, sgn)
            for k, ang in ((1, q1), (2, q1 + q2)):
                a, b = pts[k - 1], pts[k]
                dy, dz = -sgn * math.sin(ang), -math.cos(ang)  # along the phalanx, base to tip
                R = np.array([[1.0, 0.0, 0.0], [0.0, dz, dy], [0.0, -dy, dz]])  # columns x, e3 x x, e3
                c = np.array([0.0, *(a + b) / 2])
                half_len = np.linalg.norm(b - a) / 2 + rad
                out.append(HandShape(f"{side}{k}", "box", c, R, (half_x, rad, half_len)))
        return out

    def behind_shapes(self, wrist: bool = True) -> list[HandShape]:
        """The volume behind the grasp along +z, in the grasp frame [m]: the palm (a box over
        its pads and the finger bases: ``|x| <= w/2``, ``|y| <= base_y + t/2``,
        ``z_low <= z <= r1 + t`` with ``z_low`` the lowest palm pad surface: ``r1`` for the
        flat palm, below it for the arc, whose pads stay in the annulus ``r1 <= rho``), the
        flange adapter ``mount`` (capsule up to the flange at ``z = palm_offset``) and, with
        ``wrist``, the UR5's wrist-3 link capsule behind the flange (radius 38 mm, as
        :mod:`jaxgrasp.sim.ur5` collides it)."""
        rad = self.pad_radius
        eye = np.eye(3)
        lo, hi = float(self.pad_params()[0][:, 1].min()) - rad, self.r1 + self.thickness
        out = [HandShape("palm", "box", np.array([0.0, 0.0, (lo + hi) / 2]), eye,
                         (max(self.w / 2, rad), self.base_y + rad, (hi - lo) / 2))]
        if self.mount_length > 0:
            z0, z1 = self._mount_span()
            mr = self.mount_radius
            out.append(HandShape("mount", "capsule", np.array([0.0, 0.0, (z0 + z1) / 2]), eye,
                                 (mr, (z1 - z0) / 2)))
        if wrist:
            from .ur5 import LINK_CAPSULES, DH

            (p0, p1, r, _), d6 = LINK_CAPSULES[5], DH[5][0]
            # link-6 body = DH frame 5; the flange is d6 along its z; grasp z = palm_offset - flange z
            za, zb = self.palm_offset - (p0[2] - d6), self.palm_offset - (p1[2] - d6)
            out.append(HandShape("wrist", "capsule", np.array([0.0, 0.0, (za + zb) / 2]), eye,
                                 (float(r), abs(za - zb) / 2)))
        return out

    def shapes(self, pose: str = "open", wrist: bool = True) -> list[HandShape]:
        """Every solid of the hand in the grasp frame: :meth:`behind_shapes` then
        :meth:`phalanx_shapes` of ``pose``."""
        return self.behind_shapes(wrist) + self.phalanx_shapes(pose)

    def _mount_span(self) -> tuple[float, float]:
        mr = self.mount_radius
        z0 = self.r1 + self.thickness + mr
        return z0, max(z0 + 1e-4, self.palm_offset - mr)


def _seg_dist(py, pz, ay, az, by, bz) -> float:
    """Distance of point p from segment ab in the (y, z) plane."""
    uy, uz = by - ay, bz - az
    t = min(max(((py - ay) * uy + (pz - az) * uz) / (uy * uy + uz * uz), 0.0), 1.0)
    return math.hypot(py - ay - t * uy, pz - az - t * uz)


def _finger_yz(hand, q1, q2):
    L1, L2 = hand.phalanx_lengths
    jy, jz = hand.base_y, hand.base_z
    ky, kz = jy - L1 * math.sin(q1), jz - L1 * math.cos(q1)
    return jy, jz, ky, kz, ky - L2 * math.sin(q1 + q2), kz - L2 * math.cos(q1 + q2)


def _palm_circle(hand, q1, q2) -> float:
    """Radius [m] of the largest circle tangent to the palm's inner face at ``(0, r1)`` that
    the fingers at ``(q1, q2)`` do not touch (bisection)."""
    jy, jz, ky, kz, ty, tz = _finger_yz(hand, q1, q2)
    rad, lo, hi = hand.pad_radius, 0.0, hand.r1
    for _ in range(32):
        rho = (lo + hi) / 2
        cz = hand.r1 - rho
        d = min(_seg_dist(0.0, cz, jy, jz, ky, kz), _seg_dist(0.0, cz, ky, kz, ty, tz)) - rad
        lo, hi = (rho, hi) if d >= rho else (lo, rho)
    return lo


#: smallest distal closing range [rad]: the distal phalanx wraps (a two-phalanx finger).
_MIN_CURL = math.radians(10.0)


def _closed_pose(hand: HandGeometry) -> tuple[float, float, float]:
    """Closed-on-nothing joint angles ``(q1, q2)`` [rad] and the palm circle [m] they leave.

    Among the poses whose fingertip centre is at ``|y| = rad + tip_gap / 2`` and below the axis
    (by at least a fifth of the pad radius), with a distal range of at least 10 deg, the one
    leaving the smallest circle at the palm (:func:`_palm_circle`), i.e. the tightest squeeze on
    a small object held against the palm; ties within 0.2 % of ``r1`` go to the larger proximal
    angle."""
    target = hand.pad_radius + hand.tip_gap / 2
    if hand.base_y <= target:
        raise InputError(f"HandGeometry: the open fingertips already meet (r1 {hand.r1} m, r2 {hand.r2} m)")
    below, above = [], []
    for q1 in np.radians(np.arange(0.0, 80.01, 0.5)):
        q1 = float(q1)
        if _finger_yz(hand, q1, 0.0)[4] <= target:
            break  # a straight finger already reaches the other: larger q1 crosses
        lo, hi = 0.0, math.radians(90.0) - q1  # tip y falls monotonically up to a horizontal distal
        if _finger_yz(hand, q1, hi)[4] > target:
            continue
        for _ in range(48):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if _finger_yz(hand, q1, mid)[4] > target else (lo, mid)
        q2 = (lo + hi) / 2
        if q2 < _MIN_CURL:
            continue  # the distal would not wrap
        ok = _finger_yz(hand, q1, q2)[5] <= -0.2 * hand.pad_radius
        (below if ok else above).append((_palm_circle(hand, q1, q2), q1, q2))
    # an annulus too thin for its r1 has fingers too short to meet below the axis: they meet
    # above it (HandGeometry.tips_below_axis is False)
    found = below or above
    if not found:
        raise InputError(f"HandGeometry: the fingers cannot close to touching (r1 {hand.r1} m, r2 {hand.r2} m)")
    best = min(f[0] for f in found)
    rho, q1, q2 = max((f for f in found if f[0] <= best + 0.002 * hand.r1), key=lambda f: f[1])
    return q1, q2, rho


def _box_inertia(m, a, b, c):
    return f"{m * (b * b + c * c) / 12:.6g} {m * (a * a + c * c) / 12:.6g} {m * (a * a + b * b) / 12:.6g}"


def gripper_mjcf(hand: HandGeometry, collide: tuple[int, int] = (4, 3), gravcomp: bool = True):
    """MJCF pieces of the hand: ``(bodies, tendon, actuator)``.

    ``bodies`` goes inside the flange body (flange frame); the hand body ``hand`` has the grasp
    frame (see :meth:`HandGeometry.flange_from_hand`). Geoms are named ``palm_pad{k}``,
    ``{L,R}{1,2}_pad{k}`` (finger L on +y, R on -y; phalanx 1 proximal, 2 distal; ``k`` the
    row across the width) and ``mount``; joints ``{L,R}{1,2}`` (0 open, increasing inwards);
    tendon ``fingers``; actuator ``grip`` (ctrl 0 open, 1 closed on nothing, ``close_command``
    pressing; tension limited to :attr:`HandGeometry.tendon_force`). ``collide`` =
    (contype, conaffinity) of every hand geom.
    """
    ct, ca = collide
    rad = hand.pad_radius
    L1, L2 = hand.phalanx_lengths
    a1, a2 = hand.closed_angles
    t = hand.thickness
    yb, zb = hand.base_y, hand.base_z
    gc = ' gravcomp="1"' if gravcomp else ""
    _, hx = hand.pad_sizes()
    pad_attr = (
        f'type="capsule" size="{rad:.6g} {hx:.6g}" quat="0.707106781187 0 0.707106781187 0" '
        f'contype="{ct}" conaffinity="{ca}" friction="{hand.friction:.6g} 0.005 0.0001" solref="0.004 1" mass="0"'
    )
    palm_yz, s1, s2 = hand.pad_params()
    lines = [
        f'<body name="hand" pos="0 0 {hand.palm_offset:.9g}" quat="0 1 0 0"{gc}>',
        f'  <inertial pos="0 0 {hand.r1 + t / 2 + hand.mount_length / 2:.6g}" mass="{_M_PALM}" '
        f'diaginertia="{_box_inertia(_M_PALM, hand.w, 2 * yb, t + hand.mount_length)}"/>',
        '  <site name="hand" size="0.004" rgba="1 0 0 1"/>',
    ]
    if hand.mount_length > 0:
        z0, z1 = hand._mount_span()
        lines.append(
            f'  <geom name="mount" type="capsule" fromto="0 0 {z0:.6g} 0 0 {z1:.6g}" size="{hand.mount_radius:.4g}" '
            f'contype="{ct}" conaffinity="{ca}" mass="0" rgba="0.25 0.25 0.28 1"/>'
        )
    for k, (y, z) in enumerate(palm_yz):
        lines.append(f'  <geom name="palm_pad{k}" pos="0 {y:.6g} {z:.9g}" {pad_attr} rgba="0.2 0.2 0.22 1"/>')
    for side, sgn in (("L", 1.0), ("R", -1.0)):
        axis = "-1 0 0" if sgn > 0 else "1 0 0"
        lines += [
            f'  <body name="{side}1" pos="0 {sgn * yb:.6g} {zb:.6g}"{gc}>',
            f'    <inertial pos="0 0 {-L1 / 2:.6g}" mass="{_M_PROX}" diaginertia="{_box_inertia(_M_PROX, hand.w, t, L1)}"/>',
            f'    <joint name="{side}1" type="hinge" axis="{axis}" range="0 {a1:.9g}" stiffness="{_K_PROX}" '
            f'springref="{_REF_PROX}" damping="0.005" armature="0.002" solreflimit="0.004 1"/>',
        ]
        for k, f in enumerate(s1):
            lines.append(f'    <geom name="{side}1_pad{k}" pos="0 0 {-L1 * f:.6g}" {pad_attr} rgba="0.35 0.35 0.4 1"/>')
        lines += [
            f'    <body name="{side}2" pos="0 0 {-L1:.6g}"{gc}>',
            f'      <inertial pos="0 0 {-L2 / 2:.6g}" mass="{_M_DIST}" diaginertia="{_box_inertia(_M_DIST, hand.w, t, L2)}"/>',
            f'      <joint name="{side}2" type="hinge" axis="{axis}" range="0 {a2:.9g}" stiffness="{_K_DIST}" '
            f'springref="{hand.distal_springref:.9g}" damping="0.005" armature="0.002" solreflimit="0.004 1"/>',
        ]
        for k, f in enumerate(s2):
            lines.append(f'      <geom name="{side}2_pad{k}" pos="0 0 {-L2 * f:.6g}" {pad_attr} rgba="0.45 0.45 0.5 1"/>')
        lines += ["    </body>", "  </body>"]
    lines.append("</body>")
    c2 = hand.distal_ratio * PULLEY
    tendon = (
        '<fixed name="fingers">'
        f'<joint joint="L1" coef="{PULLEY:.6g}"/><joint joint="L2" coef="{c2:.6g}"/>'
        f'<joint joint="R1" coef="{PULLEY:.6g}"/><joint joint="R2" coef="{c2:.6g}"/>'
        "</fixed>"
    )
    kp, Lc, T = hand.servo_gain, hand.closed_tendon, hand.tendon_force
    kv = _SERVO_DAMPING * 2.0 * math.sqrt(kp * _TENDON_INERTIA)  # [N s/m]
    actuator = (
        f'<general name="grip" tendon="fingers" gainprm="{kp * Lc:.9g}" biastype="affine" '
        f'biasprm="0 {-kp:.9g} {-kv:.6g}" ctrlrange="0 1.5" ctrllimited="true" '
        f'forcelimited="true" forcerange="{-T:.9g} {T:.9g}"/>'
    )
    return "\n".join(lines), tendon, actuator


def inner_radius(pad_xpos: np.ndarray, pad_xmat: np.ndarray, hand_T: np.ndarray, radius: float,
                 half_length=0.0) -> float:
    """Measured inner radius [m]: min over pad capsules of the distance of their axis segment
    from the hand x axis, minus the pad radius. ``pad_xpos`` ``(P, 3)`` world centres,
    ``pad_xmat`` ``(P, 9)`` orientations (capsule axis = local z), ``hand_T`` ``(4, 4)`` world
    pose of the hand frame, ``half_length`` scalar or ``(P,)`` capsule half-lengths [m]
    (``model.geom_size[:, 1]``)."""
    R, p = hand_T[:3, :3], hand_T[:3, 3]
    ax = np.asarray(pad_xmat).reshape(-1, 3, 3)[:, :, 2]  # world capsule axes
    h = np.broadcast_to(np.asarray(half_length, float), (len(ax),))
    s = np.linspace(-1.0, 1.0, 41)
    pts = pad_xpos[:, None, :] + s[None, :, None] * (h[:, None, None] * ax[:, None, :])  # (P, S, 3)
    local = (pts - p) @ R
    rho = np.hypot(local[..., 1], local[..., 2])
    return float(np.min(rho) - radius)
