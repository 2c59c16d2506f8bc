"""The UR5 (CB3) arm as MJCF, written from UR's published DH table (no downloaded assets).

Frames: body ``link{i}`` (i = 1..6) carries joint ``i`` about its local z and has the frame of DH
frame ``i-1`` rotated by ``q_i``; its child sits at ``(a_i, 0, d_i)`` rotated by ``Rx(alpha_i)``
(``T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``). The site ``flange`` is DH frame 6 (tool0): z out
of the flange. So :func:`jaxgrasp.sim.kinematics.fk` is exactly MuJoCo's kinematics of this model.

Masses are UR's published link masses [kg]; inertias are those of solid cylinders of the link
sizes. Collision geoms are capsules (MJX collides capsules with every primitive); they collide
with the table only (``contype``/``conaffinity`` bits, see :mod:`jaxgrasp.sim.scene`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["DH", "JOINT_LIMITS", "HOME", "LINK_MASSES", "LINK_CAPSULES", "TORQUE_LIMITS", "SERVO_LEAD", "arm_mjcf",
           "JOINT_NAMES"]

#: (d [m], a [m], alpha [rad]) per joint, UR5 CB3.
DH = (
    (0.089159, 0.0, math.pi / 2),
    (0.0, -0.425, 0.0),
    (0.0, -0.39225, 0.0),
    (0.10915, 0.0, math.pi / 2),
    (0.09465, 0.0, -math.pi / 2),
    (0.0823, 0.0, 0.0),
)

JOINT_NAMES = (
    "shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3",
)

#: ``(6, 2)`` joint ranges [rad]: +-2 pi except the elbow (+-pi: the arm folds onto itself).
JOINT_LIMITS = np.array(
    [[-2 * math.pi, 2 * math.pi]] * 2 + [[-math.pi, math.pi]] + [[-2 * math.pi, 2 * math.pi]] * 3
)

#: ``(6,)`` home configuration [rad]: elbow up, flange pointing down, hand in front of the base
#: along the base's -x.
HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])

#: link masses [kg] (base, shoulder, upper arm, forearm, wrist 1, wrist 2, wrist 3).
LINK_MASSES = (4.0, 3.7, 8.393, 2.275, 1.219, 1.219, 0.1879)

#: joint torque limits [N m].
TORQUE_LIMITS = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)

#: joint servo (the arm controller): position gains [N m / rad] and velocity gains [N m s / rad]
#: of MuJoCo ``position`` actuators (``kp``, ``kv``: torque ``kp (ctrl - q) - kv qdot``, clipped to
#: :data:`TORQUE_LIMITS`). The controller adds velocity feed-forward
#: (:func:`jaxgrasp.sim.episode.controls` leads the target by :data:`SERVO_LEAD` times the planned
#: joint velocity), so at a constant planned velocity the ``kv`` term is cancelled and the joint
#: follows its target without lag.
_KP = (12000.0, 12000.0, 8000.0, 2500.0, 2500.0, 1500.0)
_KV = (300.0, 300.0, 200.0, 40.0, 40.0, 25.0)
#: passive joint damping [N m s / rad] (the gearbox's viscous friction: small; the servo's ``kv``
#: damps the arm).
_DAMPING = (2.0, 2.0, 1.5, 0.5, 0.5, 0.3)
#: ``(6,)`` feed-forward lead [s] of the joint targets: ``kv / kp`` per joint.
SERVO_LEAD = np.array(_KV) / np.array(_KP)
_ARMATURE = (0.6, 0.6, 0.4, 0.1, 0.1, 0.05)

#: capsule per link in the link body's coordinates: ``(from (3,), to (3,), radius, collides)`` [m]
#: (``collides`` False: visual only, the base column).
LINK_CAPSULES = (
    ((0, 0, 0.0), (0, 0, DH[0][0]), 0.06, False),
    ((0, 0, 0.136), (DH[1][1], 0, 0.136), 0.055, True),
    ((0, 0, 0.016), (DH[2][1], 0, 0.016), 0.042, True),
    ((0, 0, 0.016), (0, 0, DH[3][0]), 0.040, True),
    ((0, 0, 0.0), (0, 0, DH[4][0] - 0.04), 0.040, True),
    ((0, 0, -0.03), (0, 0, DH[5][0] - 0.012), 0.038, True),
)


def _quat_rx(alpha: float) -> str:
    return f"{math.cos(alpha / 2):.12g} {math.sin(alpha / 2):.12g} 0 0"


def _cyl_inertia(mass, p0, p1, radius):
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    L = float(np.linalg.norm(p1 - p0))
    axis = (p1 - p0) / max(L, 1e-9)
    ia = 0.5 * mass * radius**2
    ip = mass * (3 * radius**2 + L**2) / 12.0
    # inertia tensor in body coordinates (axis-aligned links give a diagonal one)
    I = ip * np.eye(3) + (ia - ip) * np.outer(axis, axis)
    com = (p0 + p1) / 2
    return com, I


def arm_mjcf(collide: tuple[int, int] = (8, 1), gravcomp: bool = True) -> tuple[str, str]:
    """MJCF of the arm: ``(bodies, actuators)``.

    ``bodies`` is the ``<body name="ur5_base">`` element (place it inside a positioned
    ``<body>`` or the worldbody); the flange body ``ur5_flange`` inside it is left open for the
    hand: the string contains ``{hand}`` where the gripper's bodies are inserted.
    ``collide`` = (contype, conaffinity) of the collision capsules.
    """
    ct, ca = collide
    gc = ' gravcomp="1"' if gravcomp else ""
    lines = [
        f'<body name="ur5_base"{gc}>',
        f'  <inertial pos="0 0 0.04" mass="{LINK_MASSES[0]}" diaginertia="0.0072 0.0072 0.0081"/>',
        '  <geom name="ur5_base_vis" type="capsule" fromto="0 0 0.0 0 0 0.04" size="0.065" '
        'contype="0" conaffinity="0" rgba="0.3 0.3 0.35 1"/>',
    ]
    closers = []
    indent = "  "
    pos, quat = "0 0 0", "1 0 0 0"
    for i in range(6):
        d, a, alpha = DH[i]
        p0, p1, rad, col = LINK_CAPSULES[i]
        com, I = _cyl_inertia(LINK_MASSES[i + 1], p0, p1, rad)
        full = f"{I[0,0]:.6g} {I[1,1]:.6g} {I[2,2]:.6g} {I[0,1]:.6g} {I[0,2]:.6g} {I[1,2]:.6g}"
        lo, hi = JOINT_LIMITS[i]
        lines += [
            f'{indent}<body name="link{i + 1}" pos="{pos}" quat="{quat}"{gc}>',
            f'{indent}  <inertial pos="{com[0]:.6g} {com[1]:.6g} {com[2]:.6g}" '
            f'mass="{LINK_MASSES[i + 1]}" fullinertia="{full}"/>',
            f'{indent}  <joint name="{JOINT_NAMES[i]}" type="hinge" axis="0 0 1" '
            f'range="{lo:.9g} {hi:.9g}" damping="{_DAMPING[i]}" armature="{_ARMATURE[i]}"/>',
            f'{indent}  <geom name="link{i + 1}_col" type="capsule" '
            f'fromto="{p0[0]} {p0[1]} {p0[2]} {p1[0]} {p1[1]} {p1[2]}" size="{rad}" '
            f'contype="{ct if col else 0}" conaffinity="{ca if col else 0}" '
            f'rgba="0.55 0.6 0.65 1" mass="0"/>',
        ]
        closers.append(f"{indent}</body>")
        indent += "  "
        # the child (next link, or the flange) sits in DH frame i
        pos, quat = f"{a:.12g} 0 {d:.12g}", _quat_rx(alpha)
    lines += [
        f'{indent}<body name="ur5_flange" pos="{pos}" quat="{quat}"{gc}>',
        f'{indent}  <site name="flange" size="0.005"/>',
        "{hand}",
        f"{indent}</body>",
    ]
    lines += reversed(closers)
    lines.append("</body>")
    acts = []
    for i in range(6):
        lo, hi = JOINT_LIMITS[i]
        acts.append(
            f'<position name="act_{JOINT_NAMES[i]}" joint="{JOINT_NAMES[i]}" kp="{_KP[i]}" kv="{_KV[i]}" '
            f'ctrlrange="{lo:.9g} {hi:.9g}" forcerange="{-TORQUE_LIMITS[i]} {TORQUE_LIMITS[i]}"/>'
        )
    return "\n".join(lines), "\n".join(acts)
