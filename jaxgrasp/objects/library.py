"""The paper's five test objects, built from MuJoCo-friendly primitives at realistic sizes.

Lei & Wisse (ICMV 2016), Table I: spray bottle, electric drill, table tennis racket, toy gun, water
bottle. Each model is a union of boxes, capsules, spheres, ellipsoids and small convex meshes
(round bodies are convex prisms of 16 to 24 sides: MJX collides cylinders poorly), in the object
frame (z up, resting on z = 0, origin at the footprint's centre). Dimensions in metres, masses in
kilograms, from typical retail items:

==================  =====================================  ========  ==================
object              overall size (x, y, z) [m]             mass      pose on the table
==================  =====================================  ========  ==================
spray_bottle        0.118 x 0.064 x 0.254                  0.45 kg   standing
electric_drill      0.26 x 0.08 x 0.243                    1.3 kg    standing on battery
table_tennis_racket 0.255 x 0.15 x 0.024                   0.17 kg   lying flat
toy_gun             0.214 x 0.128 x 0.03                   0.25 kg   lying on its side
water_bottle        0.066 x 0.066 x 0.232                  0.52 kg   standing
==================  =====================================  ========  ==================

Use :func:`get_object` (by name; it also knows the household objects of :mod:`.household`) or
:data:`OBJECTS` (name -> factory of the five).
"""

from __future__ import annotations

import math
from typing import Callable

from ..errors import InputError
from .base import ObjectModel, Primitive
from .household import HOUSEHOLD
from .mesh import convex_prism, quat_axis_angle

__all__ = [
    "OBJECTS", "get_object", "object_names", "development_names", "development_set", "quat_axis_angle",
    "convex_prism",
]


_Y90 = quat_axis_angle((0, 1, 0), math.pi / 2)  # part z axis -> object x axis


def spray_bottle() -> ObjectModel:
    """A 500 ml trigger spray bottle, standing: elliptic body, shoulder, neck, sprayer head."""
    parts = (
        convex_prism(0.050, 0.032, 0.0, 0.170, sides=24),  # body
        Primitive("ellipsoid", (0.050, 0.032, 0.022), pos=(0.0, 0.0, 0.170)),  # shoulder
        convex_prism(0.015, 0.015, 0.170, 0.212, sides=16),  # neck
        Primitive("box", (0.036, 0.018, 0.021), pos=(0.010, 0.0, 0.233)),  # sprayer head
        Primitive("box", (0.012, 0.008, 0.008), pos=(0.056, 0.0, 0.240)),  # nozzle
        Primitive("box", (0.005, 0.009, 0.022), pos=(0.036, 0.0, 0.200),
                  quat=quat_axis_angle((0, 1, 0), -0.25)),  # trigger
    )
    return ObjectModel("spray_bottle", parts, mass=0.45, friction=0.8)


def electric_drill() -> ObjectModel:
    """A cordless drill standing on its battery: battery, handle, motor housing, chuck, bit."""
    parts = (
        Primitive("box", (0.055, 0.040, 0.030), pos=(0.0, 0.0, 0.030)),  # battery pack
        Primitive("capsule", (0.021, 0.055), pos=(0.004, 0.0, 0.128),
                  quat=quat_axis_angle((0, 1, 0), 0.2)),  # handle, raked back
        Primitive("capsule", (0.036, 0.060), pos=(0.020, 0.0, 0.207), quat=_Y90),  # motor housing
        Primitive("capsule", (0.019, 0.018), pos=(0.118, 0.0, 0.207), quat=_Y90),  # chuck
        Primitive("capsule", (0.004, 0.020), pos=(0.160, 0.0, 0.207), quat=_Y90),  # bit
    )
    return ObjectModel("electric_drill", parts, mass=1.3, friction=0.8)


def table_tennis_racket() -> ObjectModel:
    """A table tennis racket lying flat: elliptic blade with rubbers, throat, handle."""
    parts = (
        Primitive("ellipsoid", (0.079, 0.075, 0.006), pos=(0.0, 0.0, 0.006)),  # blade + rubbers
        Primitive("box", (0.016, 0.016, 0.009), pos=(0.080, 0.0, 0.009)),  # throat
        Primitive("box", (0.050, 0.0135, 0.012), pos=(0.126, 0.0, 0.012)),  # handle
    )
    return ObjectModel("table_tennis_racket", parts, mass=0.17, friction=0.9)


def toy_gun() -> ObjectModel:
    """A toy pistol lying on its side (gun's up along +y): slide/barrel, frame, grip, guard."""
    parts = (
        Primitive("box", (0.095, 0.017, 0.015), pos=(0.025, 0.045, 0.015)),  # slide and barrel
        Primitive("box", (0.050, 0.009, 0.013), pos=(0.010, 0.020, 0.014)),  # frame under slide
        Primitive("box", (0.019, 0.048, 0.014), pos=(-0.048, -0.015, 0.014),
                  quat=quat_axis_angle((0, 0, 1), -0.28)),  # grip
        Primitive("box", (0.017, 0.004, 0.005), pos=(0.000, -0.003, 0.014)),  # trigger guard
        Primitive("capsule", (0.008, 0.004), pos=(0.122, 0.045, 0.015), quat=_Y90),  # muzzle
    )
    return ObjectModel("toy_gun", parts, mass=0.25, friction=0.8)


def water_bottle() -> ObjectModel:
    """A 500 ml water bottle, standing: round body, shoulder, neck, cap."""
    parts = (
        convex_prism(0.033, 0.033, 0.0, 0.165, sides=24),  # body
        Primitive("ellipsoid", (0.033, 0.033, 0.030), pos=(0.0, 0.0, 0.165)),  # shoulder
        convex_prism(0.0135, 0.0135, 0.165, 0.214, sides=16),  # neck
        convex_prism(0.016, 0.016, 0.214, 0.232, sides=16),  # cap
    )
    return ObjectModel("water_bottle", parts, mass=0.52, friction=0.8)


#: name -> factory of the paper's five objects, in Table I order.
OBJECTS: dict[str, Callable[[], ObjectModel]] = {
    "spray_bottle": spray_bottle,
    "electric_drill": electric_drill,
    "table_tennis_racket": table_tennis_racket,
    "toy_gun": toy_gun,
    "water_bottle": water_bottle,
}


def object_names() -> list[str]:
    """Names of the library objects, in Table I order."""
    return list(OBJECTS)


def get_object(name: str) -> ObjectModel:
    """The object ``name``, a fresh :class:`ObjectModel`: one of the paper's five (:data:`OBJECTS`),
    of the household development set (:data:`jaxgrasp.objects.household.HOUSEHOLD`), or a
    held-out one, ``heldout_<i>`` (:func:`jaxgrasp.objects.heldout.heldout_object`), or a generated
    development one, ``generated_<i>`` (:func:`jaxgrasp.objects.heldout.generated_object`)."""
    from . import heldout

    key = str(name).strip().lower().replace("-", "_").replace(" ", "_")
    if heldout.is_random_name(key):
        return heldout.from_name(key)
    known = development_set()
    if key not in known:
        raise InputError(f"object name: unknown object {name!r}; valid: {', '.join(known)}, heldout_0 ... "
                         f"heldout_{heldout.MAX_INDEX} (the held-out set, jaxgrasp.objects.heldout), or generated_0 ... "
                         f"generated_{heldout.MAX_INDEX} (its families drawn with another seed)")
    return known[key]()


def development_names() -> list[str]:
    """The development set: the paper's five objects, then the household ones
    (:data:`jaxgrasp.objects.household.HOUSEHOLD`)."""
    return list(OBJECTS) + list(HOUSEHOLD)


def development_set() -> dict[str, Callable[[], ObjectModel]]:
    """name -> factory of the whole development set (see :func:`development_names`)."""
    return {**OBJECTS, **HOUSEHOLD}
