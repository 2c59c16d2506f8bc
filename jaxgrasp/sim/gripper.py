"""An under-actuated two-finger gripper generated as MJCF from a :class:`jaxgrasp.Gripper`.

Geometry (``hand`` frame = the grasp frame of :class:`jaxgrasp.Grasp`: x the cylinder axis,
y the closing direction, z the outward normal, approach along -z, origin the cylinder centre):
closed, the palm and the four phalanges are five sides of a regular hexagon circumscribing the
circle of radius ``r1`` about the x axis (palm on top at z = r1, fingertips meeting under the
axis); every side is ``t = r2 - r1`` thick, so the outer surface reaches ``r2`` and the closed
inner radius is ``r1``. Each side is a row of ``pads`` capsules along x spanning the finger width
``w`` (MJX collides capsules with boxes, spheres, capsules, ellipsoids and convex meshes).

Actuation: one fixed tendon couples the four finger joints (proximal coefficient 1, distal
``distal_ratio``), driven by one position servo on the tendon: ctrl 0 is open, ctrl 1 the
closed hexagon (inner radius ``r1`` when closing on nothing), ctrl ``1 + squeeze`` (what an
episode commands) over-closes so that the fingers press on an object smaller than ``r1``
(the distal joints may close ``overclose`` degrees past the hexagon; the proximal joints stop
at it). Softer proximal springs make the proximal phalanges close first; a phalanx stopped by
the object lets the others continue (under-actuation: the fingers wrap).
Open, each finger is straight and splayed ``open_angle`` from the vertical.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import InputError
from ..settings import check, setting
from ..types import Gripper

__all__ = ["HandConfig", "HandGeometry", "gripper_mjcf", "inner_radius", "CLOSED_PROXIMAL", "CLOSED_DISTAL"]

#: closed proximal direction, degrees outward from -z (hexagon side at 60 deg from the palm).
CLOSED_PROXIMAL = 30.0
#: closed distal angle relative to the proximal phalanx [deg].
CLOSED_DISTAL = 60.0


@dataclasses.dataclass(frozen=True)
class HandConfig:
    """Options of the generated hand (everything but its sizes, which come from the
    :class:`jaxgrasp.Gripper`); the hand part of :class:`~jaxgrasp.sim.scene.SimConfig`.

    Attributes:
      open_angle: open finger direction, degrees outward from -z, in (30, 90].
      mount_length: flange-to-palm adapter length [m], in [0, 0.5].
      pads: capsules per side (palm and each phalanx), >= 1.
      stiffness: tendon servo gain [N m per rad of tendon length], > 0.
      squeeze: over-closing command above 1 used when grasping, in [0, 0.5].
      overclose: distal joint range past the hexagon [deg], in [0, 60].
      distal_ratio: distal/proximal tendon coefficient, > 0.
      friction: pad friction coefficient, > 0.
    """

    open_angle: float = setting(60.0, "deg", CLOSED_PROXIMAL, 90.0, lo_open=True,
                                help="open finger direction, outward from -z")
    mount_length: float = setting(0.04, "m", 0.0, 0.5, help="flange-to-palm adapter length")
    pads: int = setting(3, lo=1, kind=int, help="capsules per side (palm and each phalanx)")
    stiffness: float = setting(10.0, "N m/rad", 0.0, None, lo_open=True, help="tendon servo gain")
    squeeze: float = setting(0.3, "", 0.0, 0.5, help="over-closing command above 1 when grasping")
    overclose: float = setting(40.0, "deg", 0.0, 60.0, help="distal joint range past the closed hexagon")
    distal_ratio: float = setting(0.6, "", 0.0, None, lo_open=True, help="distal/proximal tendon coefficient")
    friction: float = setting(1.0, "", 0.0, None, lo_open=True, help="pad friction coefficient")

    def __post_init__(self):
        check(self)


@dataclasses.dataclass(frozen=True)
class HandGeometry(HandConfig):
    """The generated hand: the sizes of one :class:`jaxgrasp.Gripper` (host floats, already
    validated there: build with :meth:`from_gripper`) and the :class:`HandConfig` options.

    Attributes:
      r1: closed inner radius [m].
      r2: outer radius [m]; finger thickness is ``r2 - r1``.
      w: finger width along the axis [m].
    """

    r1: float = dataclasses.field(kw_only=True)
    r2: float = dataclasses.field(kw_only=True)
    w: float = dataclasses.field(kw_only=True)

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

    @property
    def closed_tendon(self) -> float:
        """Tendon length of the closed hexagon [rad]: both fingers' proximal travel + ratio x
        distal travel."""
        return 2.0 * (math.radians(self.open_angle - CLOSED_PROXIMAL) + self.distal_ratio * math.radians(CLOSED_DISTAL))

    @property
    def close_command(self) -> float:
        """Grip ctrl an episode sends to close on an object: ``1 + squeeze``."""
        return 1.0 + self.squeeze

    @property
    def mount_radius(self) -> float:
        """Radius of the flange adapter capsule [m] (it stays outside the r2 cylinder)."""
        return float(np.clip(min(0.3 * self.w, self.mount_length / 2 - 0.002, 0.02), 0.004, None))

    @property
    def thickness(self) -> float:
        """``r2 - r1`` [m]."""
        return self.r2 - self.r1

    @property
    def side(self) -> float:
        """Length of each hexagon side (palm and phalanges) [m]: ``2 r1 tan 30``."""
        return 2.0 * self.r1 * math.tan(math.radians(30.0))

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
        """(radius, half-length along x) of each pad capsule [m]."""
        rad = self.thickness / 2
        return rad, max(self.w / 2 - rad, 1e-4)

    def pad_params(self) -> np.ndarray:
        """``(pads,)`` positions of the pads along a side, as fractions of its length."""
        return (np.arange(self.pads) + 0.5) / self.pads


def _quat_x(deg: float) -> str:
    a = math.radians(deg) / 2
    return f"{math.cos(a):.12g} {math.sin(a):.12g} 0 0"


def _box_inertia(m, a, b, c):
    return f"{m * (b * b + c * c) / 12:.6g} {m * (a * a + c * c) / 12:.6g} {m * (a * a + b * b) / 12:.6g}"


def gripper_mjcf(hand: HandGeometry, collide: tuple[int, int] = (4, 3), gravcomp: bool = True):
    """MJCF pieces of the hand: ``(bodies, tendon, actuator)``.

    ``bodies`` goes inside the flange body (flange frame); the hand body ``hand`` has the grasp
    frame (see :meth:`HandGeometry.flange_from_hand`). Geoms are named ``palm_pad{k}``,
    ``{L,R}{1,2}_pad{k}`` (finger L on +y, R on -y; phalanx 1 proximal, 2 distal) and
    ``mount``; joints ``{L,R}{1,2}``; tendon ``fingers``; actuator ``grip`` (ctrl 0 open, 1
    the closed hexagon, ``1 + squeeze`` pressing). ``collide`` = (contype, conaffinity) of every hand geom.
    """
    ct, ca = collide
    r1, t, L = hand.r1, hand.thickness, hand.side
    h = L / 2  # palm half-width
    rad, half = hand.pad_sizes()
    gc = ' gravcomp="1"' if gravcomp else ""
    pad_attr = (
        f'type="capsule" size="{rad:.6g} {half:.6g}" quat="0.707106781187 0 0.707106781187 0" '
        f'contype="{ct}" conaffinity="{ca}" friction="{hand.friction} 0.005 0.0001" '
        f'solref="0.004 1" mass="0"'
    )
    s = hand.pad_params()
    lines = [
        f'<body name="hand" pos="0 0 {hand.palm_offset:.9g}" quat="0 1 0 0"{gc}>',
        f'  <inertial pos="0 0 {r1 + t / 2 + hand.mount_length / 2:.6g}" mass="0.5" '
        f'diaginertia="{_box_inertia(0.5, hand.w, L, t + hand.mount_length)}"/>',
        '  <site name="hand" size="0.004" rgba="1 0 0 1"/>',
    ]
    if hand.mount_length > 0:
        mr = hand.mount_radius
        z0 = hand.r2 + mr
        z1 = max(z0 + 1e-4, hand.palm_offset - mr)
        lines.append(
            f'  <geom name="mount" type="capsule" fromto="0 0 {z0:.6g} 0 0 {z1:.6g}" size="{mr:.4g}" '
            f'contype="{ct}" conaffinity="{ca}" mass="0" rgba="0.25 0.25 0.28 1"/>'
        )
    for k, sk in enumerate(s):
        y = -h + 2 * h * sk
        lines.append(
            f'  <geom name="palm_pad{k}" pos="0 {y:.6g} {r1 + rad:.6g}" {pad_attr} rgba="0.2 0.2 0.22 1"/>'
        )
    dist_coef = hand.distal_ratio
    travel1 = hand.open_angle - CLOSED_PROXIMAL
    for side, sgn in (("L", 1.0), ("R", -1.0)):
        axis = "-1 0 0" if sgn > 0 else "1 0 0"
        lines += [
            f'  <body name="{side}1" pos="0 {sgn * h:.6g} {r1:.6g}" quat="{_quat_x(sgn * hand.open_angle)}"{gc}>',
            f'    <inertial pos="0 {sgn * rad:.6g} {-L / 2:.6g}" mass="0.05" '
            f'diaginertia="{_box_inertia(0.05, hand.w, t, L)}"/>',
            f'    <joint name="{side}1" type="hinge" axis="{axis}" range="0 {math.radians(travel1):.9g}" '
            f'stiffness="0.05" damping="0.05" armature="0.002" solreflimit="0.004 1"/>',
        ]
        for k, sk in enumerate(s):
            lines.append(
                f'    <geom name="{side}1_pad{k}" pos="0 {sgn * rad:.6g} {-L * sk:.6g}" {pad_attr} '
                f'rgba="0.35 0.35 0.4 1"/>'
            )
        lines += [
            f'    <body name="{side}2" pos="0 0 {-L:.6g}"{gc}>',
            f'      <inertial pos="0 {sgn * rad:.6g} {-L / 2:.6g}" mass="0.04" '
            f'diaginertia="{_box_inertia(0.04, hand.w, t, L)}"/>',
            f'      <joint name="{side}2" type="hinge" axis="{axis}" range="0 {math.radians(CLOSED_DISTAL + hand.overclose):.9g}" '
            f'stiffness="0.1" damping="0.05" armature="0.002" solreflimit="0.004 1"/>',
        ]
        for k, sk in enumerate(s):
            lines.append(
                f'      <geom name="{side}2_pad{k}" pos="0 {sgn * rad:.6g} {-L * sk:.6g}" {pad_attr} '
                f'rgba="0.45 0.45 0.5 1"/>'
            )
        lines += ["    </body>", "  </body>"]
    lines.append("</body>")
    tendon = (
        '<fixed name="fingers">'
        f'<joint joint="L1" coef="1"/><joint joint="L2" coef="{dist_coef:.6g}"/>'
        f'<joint joint="R1" coef="1"/><joint joint="R2" coef="{dist_coef:.6g}"/>'
        "</fixed>"
    )
    Lc = hand.closed_tendon
    actuator = (
        f'<position name="grip" tendon="fingers" gear="{1.0 / Lc:.9g}" kp="{hand.stiffness * Lc * Lc:.9g}" '
        f'ctrlrange="0 1.5" ctrllimited="true"/>'
    )
    return "\n".join(lines), tendon, actuator


def inner_radius(pad_xpos: np.ndarray, pad_xmat: np.ndarray, hand_T: np.ndarray, radius: float) -> float:
    """Measured inner radius [m]: min over pads of (distance of the pad's axis line from the hand
    x axis) - pad radius. ``pad_xpos`` ``(P, 3)`` world positions, ``pad_xmat`` ``(P, 9)``
    orientations, ``hand_T`` ``(4, 4)`` world pose of the hand frame."""
    R, p = hand_T[:3, :3], hand_T[:3, 3]
    local = (pad_xpos - p) @ R  # (P, 3) in the hand frame
    rho = np.hypot(local[:, 1], local[:, 2])
    return float(np.min(rho) - radius)
