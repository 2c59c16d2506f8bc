"""A development set of procedural household objects at realistic sizes and masses.

The paper's five objects (:mod:`.library`) are a narrow sample: the planner is judged on objects it
has never seen. These are modelled on the kinds of the YCB object set and everyday retail items:
boxes from 2.8 cm thin to 21 cm tall, cans and cylinders 5-10 cm across (standing and lying),
bottles with necks, fruit and balls from 4.3 cm, a mug with a handle, a bowl, a tape roll (a
torus), a banana, tools, tall thin objects and seeded irregular blobs. Every object is a union of
MuJoCo-friendly convex parts (boxes, capsules, spheres, ellipsoids, convex prisms of at most 40
vertices, at most 20 on a flat face: MJX's polygon cap), so a non-convex object (the mug's
cavity, the bowl, the torus) keeps its cavity in physics. Object frame as everywhere in :mod:`jaxgrasp.objects`: z up, resting on z = 0, origin at
the footprint's centre; metres and kilograms.

Masses are those of the real items (full containers where the item is sold full; fruit as
weighed); friction is the sliding coefficient against a gripper pad of rubber-like material,
set low for smooth plastic, metal and glass (0.4-0.5) and higher for cardboard, fruit and wood
(0.6-0.7). Everything is deterministic: the blobs are drawn from a seeded generator.

Use :data:`HOUSEHOLD` (name -> factory), :func:`household_names`, or
:func:`jaxgrasp.objects.library.development_set` (the paper's five, then these).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .base import ObjectModel, Primitive
from .mesh import convex_prism, quat_axis_angle

__all__ = ["HOUSEHOLD", "household_names"]

_Y90 = quat_axis_angle((0, 1, 0), math.pi / 2)  # part z axis -> object x axis


def _box(name, sx, sy, sz, mass, friction):
    """A box of full sides ``sx, sy, sz`` [m] resting on the table."""
    return ObjectModel(name, (Primitive("box", (sx / 2, sy / 2, sz / 2), pos=(0, 0, sz / 2)),), mass, friction)


def _can(name, radius, height, mass, friction, sides=20):
    """A standing cylinder (a convex prism of ``sides`` sides)."""
    return ObjectModel(name, (convex_prism(radius, radius, 0.0, height, sides=sides),), mass, friction)


def _lying_prism(radius, length, sides=20):
    """A cylinder of ``radius`` and ``length`` [m] lying along x on the table: a convex prism of
    ``sides`` sides (``radius`` to its edges) resting on one of its faces, its axis at the
    faces' distance ``radius cos(pi / sides)`` above the table. (Resting on an edge, as an
    unturned prism would, is an unstable balance: it tips onto a face by half a side's angle at
    the first nudge, which a cluttered table's judge would count as a neighbour disturbed.)"""
    part = convex_prism(radius, radius, -length / 2, length / 2, sides=sides, phase=math.pi / sides)  # a face down
    return Primitive("mesh", pos=(0.0, 0.0, radius * math.cos(math.pi / sides)), quat=_Y90, vertices=part.vertices,
                     faces=part.faces)


def _ring(r_in, r_out, z0, z1, segments, pos=(0.0, 0.0), tilt=0.0):
    """A ring wall of ``segments`` boxes between radii ``r_in`` and ``r_out`` from ``z0`` to
    ``z1`` [m]; ``tilt`` [rad] leans each segment outwards (a flared bowl wall)."""
    parts = []
    t = 0.5 * (r_out - r_in)
    r_mid = 0.5 * (r_in + r_out)
    r_top = r_out + (z1 - z0) * math.tan(tilt)
    half_len = r_top * math.tan(math.pi / segments) * 1.05  # segments overlap (closed at the top too)
    h = 0.5 * (z1 - z0) / math.cos(tilt)
    for j in range(segments):
        phi = 2 * math.pi * j / segments
        lean = r_mid + h * math.sin(tilt)
        q_yaw = quat_axis_angle((0, 0, 1), phi)
        q_tilt = quat_axis_angle((0, 1, 0), tilt)
        q = _qmul(q_yaw, q_tilt)
        parts.append(Primitive("box", (t, half_len, h),
                               pos=(pos[0] + lean * math.cos(phi), pos[1] + lean * math.sin(phi), 0.5 * (z0 + z1)),
                               quat=q))
    return parts


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def _capsule_between(p0, p1, radius):
    """A capsule of ``radius`` [m] whose segment runs from ``p0`` to ``p1`` (object frame)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    length = float(np.linalg.norm(d))
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d / length)
    s = float(np.linalg.norm(axis))
    angle = math.atan2(s, float(z @ (d / length)))
    quat = (1.0, 0.0, 0.0, 0.0) if s < 1e-9 else quat_axis_angle(axis / s, angle)
    return Primitive("capsule", (radius, 0.5 * length), pos=tuple(0.5 * (p0 + p1)), quat=quat)


def _arc_capsules(centre, radius, a0, a1, n, r_tube, z, plane="xy"):
    """``n`` capsules of tube radius ``r_tube`` along a circular arc of ``radius`` about
    ``centre`` from angle ``a0`` to ``a1`` [rad], in the horizontal plane at height ``z`` (or the
    vertical xz plane); ``r_tube`` may be a sequence of ``n`` radii and ``z`` (in the horizontal
    plane) a sequence of ``n + 1`` heights, one per capsule end."""
    ang = np.linspace(a0, a1, n + 1)
    rt = np.broadcast_to(np.asarray(r_tube, float), (n,))
    zs = np.broadcast_to(np.asarray(z, float), (n + 1,))
    pts = []
    for a, zk in zip(ang, zs):
        if plane == "xy":
            pts.append((centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), float(zk)))
        else:
            pts.append((centre[0] + radius * math.cos(a), 0.0, float(zk) + radius * math.sin(a)))
    return [_capsule_between(pts[i], pts[i + 1], float(rt[i])) for i in range(n)]


# ------------------------------------------------------------------------------------ boxes


def cracker_box():
    """A cereal/cracker box standing on its end: 6 x 15.8 x 21 cm, 411 g."""
    return _box("cracker_box", 0.060, 0.158, 0.210, 0.411, 0.6)


def sugar_box():
    """A 1 kg sugar box standing: 3.8 x 8.9 x 17.5 cm, 514 g."""
    return _box("sugar_box", 0.038, 0.089, 0.175, 0.514, 0.6)


def pudding_box():
    """A pudding box lying flat: 11 x 8.9 x 3.5 cm, 187 g (a low object)."""
    return _box("pudding_box", 0.110, 0.089, 0.035, 0.187, 0.6)


def gelatin_box():
    """A gelatin box lying flat: 8.5 x 7.3 x 2.8 cm, 97 g (a low, thin object)."""
    return _box("gelatin_box", 0.085, 0.073, 0.028, 0.097, 0.6)


def book():
    """A paperback book lying flat: 21 x 14.8 x 3 cm, 450 g."""
    return _box("book", 0.210, 0.148, 0.030, 0.450, 0.6)


def wood_block():
    """A tall wooden block standing: 8.5 x 8.5 x 20 cm, 729 g."""
    return _box("wood_block", 0.085, 0.085, 0.200, 0.729, 0.7)


def foam_brick():
    """A foam brick: 5 x 7.5 x 5 cm, 28 g."""
    return _box("foam_brick", 0.050, 0.075, 0.050, 0.028, 0.7)


def tea_box():
    """A tea box standing: 7 x 13 x 8 cm, 120 g."""
    return _box("tea_box", 0.070, 0.130, 0.080, 0.120, 0.6)


# ------------------------------------------------------------------------- cans, cylinders


def soup_can():
    """A soup can standing: 6.7 cm across, 10.2 cm tall, 349 g."""
    return _can("soup_can", 0.0335, 0.102, 0.349, 0.45)


def tuna_can():
    """A tuna can: 8.5 cm across, 3.3 cm tall, 171 g (a low cylinder)."""
    return _can("tuna_can", 0.0425, 0.033, 0.171, 0.45)


def soda_can():
    """A full 330 ml soda can standing: 6.6 cm across, 12.2 cm tall, 370 g."""
    return _can("soda_can", 0.033, 0.122, 0.370, 0.4)


def coffee_can():
    """A coffee can standing: 10.2 cm across, 13.9 cm tall, 414 g."""
    return _can("coffee_can", 0.051, 0.139, 0.414, 0.45)


def chips_can():
    """A tall crisps tube standing: 7.5 cm across, 25 cm tall, 205 g."""
    return _can("chips_can", 0.0375, 0.250, 0.205, 0.45)


def lying_can():
    """A soup can lying on its side: 6.7 cm across, 10.2 cm long, 349 g."""
    return ObjectModel("lying_can", (_lying_prism(0.0335, 0.102),), 0.349, 0.45)


def rolling_pin():
    """A wooden rolling pin lying: 5 cm across, 30 cm long, 300 g."""
    return ObjectModel("rolling_pin", (_lying_prism(0.025, 0.30, sides=20),), 0.300, 0.6)


# --------------------------------------------------------------------------------- bottles


def _bottle(name, rx, ry, body, shoulder, neck_r, neck_top, cap_r, cap_top, mass, friction):
    parts = [
        convex_prism(rx, ry, 0.0, body, sides=20),
        Primitive("ellipsoid", (rx, ry, shoulder), pos=(0.0, 0.0, body)),
        convex_prism(neck_r, neck_r, body, neck_top, sides=16),
    ]
    if cap_top > neck_top:
        parts.append(convex_prism(cap_r, cap_r, neck_top, cap_top, sides=16))
    return ObjectModel(name, tuple(parts), mass, friction)


def mustard_bottle():
    """A squeeze mustard bottle: elliptic 9.6 x 5.8 cm body, 19 cm tall, 603 g."""
    return _bottle("mustard_bottle", 0.048, 0.029, 0.150, 0.025, 0.012, 0.175, 0.014, 0.190, 0.603, 0.45)


def bleach_bottle():
    """A 1 l cleanser bottle: elliptic 10 x 6.8 cm body, 25 cm tall, 1.13 kg."""
    return _bottle("bleach_bottle", 0.050, 0.034, 0.195, 0.030, 0.015, 0.235, 0.017, 0.250, 1.131, 0.45)


def wine_bottle():
    """A full 750 ml wine bottle: 7.5 cm across, 30 cm tall, long neck, 1.25 kg (glass)."""
    return _bottle("wine_bottle", 0.0375, 0.0375, 0.190, 0.040, 0.0145, 0.290, 0.0155, 0.300, 1.25, 0.4)


def sauce_bottle():
    """A small sauce bottle: 5 cm across, 15 cm tall, 250 g."""
    return _bottle("sauce_bottle", 0.025, 0.025, 0.100, 0.020, 0.010, 0.135, 0.012, 0.150, 0.250, 0.45)


# ------------------------------------------------------------------------- fruit and balls


def _ball(name, radius, mass, friction):
    return ObjectModel(name, (Primitive("sphere", (radius,), pos=(0.0, 0.0, radius)),), mass, friction)


def apple():
    """An apple: 7.5 cm across, 180 g."""
    return _ball("apple", 0.0375, 0.180, 0.6)


def orange():
    """An orange: 7.6 cm across, 200 g."""
    return _ball("orange", 0.038, 0.200, 0.6)


def plum():
    """A plum: 4.8 cm across, 65 g."""
    return _ball("plum", 0.024, 0.065, 0.6)


def golf_ball():
    """A golf ball: 4.3 cm across, 46 g (the smallest object of the set)."""
    return _ball("golf_ball", 0.0214, 0.046, 0.5)


def tennis_ball():
    """A tennis ball: 6.7 cm across, 58 g."""
    return _ball("tennis_ball", 0.0335, 0.058, 0.7)


def lemon():
    """A lemon lying on its side: ellipsoid 6.8 x 5.2 x 5.2 cm, 100 g."""
    return ObjectModel("lemon", (Primitive("ellipsoid", (0.034, 0.026, 0.026), pos=(0.0, 0.0, 0.026)),), 0.100, 0.6)


def banana():
    """A banana lying on the table: a curved tube of 7 capsules along an arc of radius 11 cm over
    100 deg (about 19 cm along the curve), 3.4 cm thick in the middle, thinner at the ends, 120 g.
    Every capsule touches the table (each end as high as the thicker capsule meeting there is
    thick), so it rests on the whole arc, its centre of mass inside the support, rather than
    on the thick middle alone, from which it would tip onto an end."""
    r_tube = [0.012, 0.015, 0.017, 0.017, 0.017, 0.015, 0.012]
    a0, a1 = math.radians(-140), math.radians(-40)
    R = 0.11
    cy = R * math.sin(math.radians(90))  # the arc's middle passes near the origin
    ends = [r_tube[0]] + [max(a, b) for a, b in zip(r_tube[:-1], r_tube[1:])] + [r_tube[-1]]
    parts = _arc_capsules((0.0, cy - 0.015), R, a0, a1, 7, r_tube, ends)
    return ObjectModel("banana", tuple(parts), 0.120, 0.6)


# --------------------------------------------------------------------- mugs, bowls, rings


def mug():
    """A ceramic mug with a handle: 8 cm across, 9.5 cm tall, 5 mm wall, open cavity, 350 g."""
    parts = [convex_prism(0.040, 0.040, 0.0, 0.008, sides=20)]  # bottom
    parts += _ring(0.035, 0.040, 0.008, 0.095, 16)  # wall around the cavity
    parts += _arc_capsules((0.040, 0.0), 0.030, math.radians(-80), math.radians(80), 4, 0.006, 0.050, plane="xz")
    return ObjectModel("mug", tuple(parts), 0.350, 0.5)


def bowl():
    """A plastic bowl: 9 cm floor, 16 cm rim, 5.5 cm tall, flared 4 mm wall, 147 g."""
    parts = [convex_prism(0.045, 0.045, 0.0, 0.005, sides=20)]  # foot and floor
    parts += _ring(0.041, 0.045, 0.004, 0.055, 20, tilt=math.radians(34))
    return ObjectModel("bowl", tuple(parts), 0.147, 0.45)


def tape_roll():
    """A roll of packing tape lying flat (a torus): 10 cm across, 5 cm hole, 2.5 cm thick, 160 g."""
    parts = _arc_capsules((0.0, 0.0), 0.0375, 0.0, 2 * math.pi, 12, 0.0125, 0.0125)
    return ObjectModel("tape_roll", tuple(parts), 0.160, 0.6)


# ------------------------------------------------------------------------------------ tools


def hammer():
    """A claw hammer lying flat: 32 cm wooden handle, 11 cm steel head, 660 g."""
    parts = (
        Primitive("box", (0.140, 0.013, 0.016), pos=(-0.030, 0.0, 0.016)),  # handle
        Primitive("box", (0.014, 0.055, 0.016), pos=(0.120, 0.0, 0.016)),  # head
    )
    return ObjectModel("hammer", parts, 0.660, 0.6)


def screwdriver():
    """A screwdriver lying: 11 cm handle 3 cm thick, 10 cm shaft 6 mm thick, 110 g."""
    parts = (
        Primitive("capsule", (0.015, 0.040), pos=(-0.055, 0.0, 0.015), quat=_Y90),  # handle
        Primitive("capsule", (0.003, 0.050), pos=(0.045, 0.0, 0.015), quat=_Y90),  # shaft, held above
    )
    return ObjectModel("screwdriver", parts, 0.110, 0.5)


def spatula():
    """A kitchen spatula lying: 8 x 6 cm blade 3 mm thick, 20 cm handle, 80 g."""
    parts = (
        Primitive("box", (0.040, 0.030, 0.0015), pos=(0.100, 0.0, 0.0015)),  # blade
        Primitive("box", (0.100, 0.010, 0.008), pos=(-0.040, 0.0, 0.008)),  # handle
    )
    return ObjectModel("spatula", parts, 0.080, 0.5)


def glue_gun():
    """A drill-like hot glue gun standing on its grip: barrel 16 cm, grip 11 cm, 280 g."""
    parts = (
        Primitive("box", (0.030, 0.017, 0.008), pos=(0.0, 0.0, 0.008)),  # foot
        Primitive("capsule", (0.016, 0.045), pos=(0.0, 0.0, 0.070), quat=quat_axis_angle((0, 1, 0), 0.25)),
        Primitive("capsule", (0.024, 0.055), pos=(0.040, 0.0, 0.140), quat=_Y90),  # barrel
        Primitive("capsule", (0.006, 0.015), pos=(0.115, 0.0, 0.140), quat=_Y90),  # nozzle
    )
    return ObjectModel("glue_gun", parts, 0.280, 0.5)


# ------------------------------------------------------------------------------ tall, thin


def candle():
    """A tall pillar candle standing: 4 cm across, 20 cm tall, 230 g."""
    return _can("candle", 0.020, 0.200, 0.230, 0.5, sides=20)


def marker():
    """A marker lying: 1.8 cm across, 13.5 cm long, 16 g (a small, thin object)."""
    return ObjectModel("marker", (_lying_prism(0.009, 0.135, sides=12),), 0.016, 0.5)


# ------------------------------------------------------------------------------------ blobs


def _blob(name, seed, n, size, height, mass):
    """A seeded irregular object: ``n`` overlapping ellipsoids over a ``size`` [m] footprint,
    ``height`` [m] tall at most, resting on the table."""
    rng = np.random.default_rng(seed)
    parts = []
    for _ in range(n):
        semi = rng.uniform(0.5, 0.8, 3) * np.array([size, size, height]) * 0.5
        semi[2] = rng.uniform(0.75, 1.0) * 0.5 * height
        centre = np.r_[rng.uniform(-0.25, 0.25, 2) * size, semi[2]]
        q = quat_axis_angle((0, 0, 1), float(rng.uniform(0, math.pi)))
        parts.append(Primitive("ellipsoid", tuple(semi), pos=tuple(centre), quat=q))
    return ObjectModel(name, tuple(parts), mass, 0.6)


def blob_low():
    """A low irregular blob (a bread roll, a stone): about 8 x 9 cm, 4 cm tall, 120 g."""
    return _blob("blob_low", 11, 4, 0.09, 0.045, 0.120)


def blob_tall():
    """An irregular blob (a potato, a toy): about 8 x 8 cm, 7 cm tall, 200 g."""
    return _blob("blob_tall", 23, 5, 0.08, 0.07, 0.200)


#: name -> factory of the household development objects.
HOUSEHOLD: dict[str, Callable[[], ObjectModel]] = {
    f.__name__: f
    for f in (
        cracker_box, sugar_box, pudding_box, gelatin_box, book, wood_block, foam_brick, tea_box,
        soup_can, tuna_can, soda_can, coffee_can, chips_can, lying_can, rolling_pin,
        mustard_bottle, bleach_bottle, wine_bottle, sauce_bottle,
        apple, orange, plum, golf_ball, tennis_ball, lemon, banana,
        mug, bowl, tape_roll,
        hammer, screwdriver, spatula, glue_gun,
        candle, marker, blob_low, blob_tall,
    )
}


def household_names() -> list[str]:
    """Names of the household development objects."""
    return list(HOUSEHOLD)
