"""A held-out set of seeded random objects: shapes the planner was never tuned on.

The development set (:mod:`.library`, :mod:`.household`) is what every rule and default of the
planner was chosen on, by measurement; a success rate measured on it is optimistic for objects
the planner has never seen. These objects are drawn by a seeded generator from eight families
of table-top shapes with random sizes, proportions, masses and friction, so that the quality
benchmark (``jaxgrasp bench --quality --objects heldout``) reports a figure on shapes that no
rule was fitted to. **Do not tune on them**: a rule or default chosen by its effect here makes
the figure as optimistic as the development set's.

Families (object ``heldout_<i>`` is of family ``i mod 8``; sizes are full extents):

==========  =========================================================================
``box``     a box, two sides 3-12 cm, height 2-20 cm
``can``     a standing cylinder (a 20-sided prism), radius 2.5-5 cm, 4-20 cm tall
``rod``     a cylinder lying on a face of its 16-sided prism, radius 1-4 cm, 8-22 cm long
``blob``    2-5 overlapping ellipsoids over a 5-11 cm footprint, 3-9 cm tall
``bottle``  an elliptic body 5-9 cm across, a shoulder, a neck and a cap, 11-29 cm tall
``tool``    a lying handle (radius 0.9-1.8 cm, 8-16 cm long) with a box head at one end
``pebble``  an ellipsoid on its shortest axis, 4-10 cm across
``step``    a box with a smaller box on top, off-centre (an L-shaped block)
==========  =========================================================================

**A generated development set** of the same families: ``generated_<i>`` (:func:`generated_object`,
:data:`GENERATED_SEED`, ``jaxgrasp bench --quality --objects generated``) draws its objects with
another seed. It belongs to the development side: rules may be chosen on it (and then checked
once on the held-out set), so that the development set covers these families too, not only the
42 named objects; a held-out figure stays a figure on instances no rule was fitted to.

Mass: a density of 300-900 kg/m^3 times the parts' volume (overlaps counted twice; the blob's
parts at 0.6 of their sum), clipped to 20 g - 1.2 kg; sliding friction 0.4-0.7. Every object
rests on ``z = 0`` in a stable pose (boxes on a face, prisms on a face, ellipsoids on their
shortest axis, the step's upper box over the lower one), its origin at the centre of its
footprint, as everywhere in :mod:`jaxgrasp.objects`; convex parts within MJX's limits (prisms
of at most 20 vertices on a face). Deterministic: the same index gives the same object.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ..errors import InputError
from .base import ObjectModel, Primitive
from .household import _lying_prism  # a cylinder lying along x on a face of its prism (stable, not on an edge)
from .mesh import convex_prism, object_mesh, quat_axis_angle

__all__ = ["FAMILIES", "HELDOUT_COUNT", "HELDOUT_SEED", "heldout_object", "heldout_names", "is_heldout_name",
           "family_of", "GENERATED_COUNT", "GENERATED_SEED", "generated_object", "generated_names",
           "is_generated_name", "is_random_name"]

FAMILIES = ("box", "can", "rod", "blob", "bottle", "tool", "pebble", "step")
HELDOUT_COUNT = 24  #: objects of ``--objects heldout`` (three of each family)
HELDOUT_SEED = 20261224  #: the generator's seed (fixed: the set must not move)
MAX_INDEX = 9999  #: largest index of ``heldout_<i>``
GENERATED_COUNT = 24  #: objects of ``--objects generated`` (three of each family)
GENERATED_SEED = 20261225  #: the generated development set's seed (another draw of the same families)
_NAME = re.compile(r"^heldout_(\d{1,4})$")
_GENERATED = re.compile(r"^generated_(\d{1,4})$")


def is_heldout_name(name: str) -> bool:
    """Whether ``name`` is of the form ``heldout_<i>``, ``i`` an integer in [0, :data:`MAX_INDEX`]."""
    return bool(_NAME.match(str(name)))


def is_generated_name(name: str) -> bool:
    """Whether ``name`` is of the form ``generated_<i>``, ``i`` an integer in [0, :data:`MAX_INDEX`]."""
    return bool(_GENERATED.match(str(name)))


def is_random_name(name: str) -> bool:
    """Whether ``name`` names a seeded random object: ``heldout_<i>`` or ``generated_<i>``."""
    return is_heldout_name(name) or is_generated_name(name)


def _names(prefix: str, count: int) -> list[str]:
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= MAX_INDEX + 1:
        raise InputError(f"count: must be an integer in [1, {MAX_INDEX + 1}], got {count!r}")
    return [f"{prefix}_{i}" for i in range(int(count))]


def heldout_names(count: int = HELDOUT_COUNT) -> list[str]:
    """``["heldout_0", ..., "heldout_<count-1>"]``; ``count`` in [1, MAX_INDEX + 1]."""
    return _names("heldout", count)


def generated_names(count: int = GENERATED_COUNT) -> list[str]:
    """``["generated_0", ..., "generated_<count-1>"]``; ``count`` in [1, MAX_INDEX + 1]."""
    return _names("generated", count)


def family_of(index: int) -> str:
    """The family of ``heldout_<index>`` (:data:`FAMILIES`)."""
    return FAMILIES[int(index) % len(FAMILIES)]


def _prism_volume(part: Primitive) -> float:
    from scipy.spatial import ConvexHull

    return float(ConvexHull(np.asarray(part.vertices, float)).volume)


def _volume(part: Primitive) -> float:
    s = part.size
    if part.kind == "box":
        return 8.0 * s[0] * s[1] * s[2]
    if part.kind == "ellipsoid":
        return 4.0 / 3.0 * math.pi * s[0] * s[1] * s[2]
    if part.kind == "sphere":
        return 4.0 / 3.0 * math.pi * s[0] ** 3
    if part.kind == "capsule":
        return math.pi * s[0] ** 2 * (2 * s[1] + 4.0 / 3.0 * s[0])
    return _prism_volume(part)


def _parts(family: str, rng: np.random.Generator) -> tuple[tuple, float]:
    """``(parts, volume factor)`` of one object of ``family``."""
    u = rng.uniform
    if family == "box":
        sx, sy, sz = u(0.03, 0.12), u(0.03, 0.12), u(0.02, 0.20)
        return (Primitive("box", (sx / 2, sy / 2, sz / 2), pos=(0, 0, sz / 2)),), 1.0
    if family == "can":
        r, h = u(0.025, 0.05), u(0.04, 0.20)
        return (convex_prism(r, r, 0.0, h, sides=20),), 1.0
    if family == "rod":
        return (_lying_prism(u(0.01, 0.04), u(0.08, 0.22), sides=16),), 1.0
    if family == "blob":
        n, size, height = int(rng.integers(2, 6)), u(0.05, 0.11), u(0.03, 0.09)
        parts = []
        for _ in range(n):
            semi = u(0.5, 0.8, 3) * np.array([size, size, height]) * 0.5
            semi[2] = u(0.75, 1.0) * 0.5 * height
            centre = np.r_[u(-0.25, 0.25, 2) * size, semi[2]]
            q = quat_axis_angle((0, 0, 1), float(u(0, math.pi)))
            parts.append(Primitive("ellipsoid", tuple(semi), pos=tuple(centre), quat=q))
        return tuple(parts), 0.6
    if family == "bottle":
        rx = u(0.025, 0.045)
        ry = rx * u(0.6, 1.0)
        body, shoulder = u(0.08, 0.18), u(0.015, 0.035)
        neck_r = u(0.008, 0.016)
        neck_top = body + shoulder + u(0.01, 0.06)
        cap_r, cap_top = neck_r + u(0.001, 0.004), neck_top + u(0.005, 0.015)
        return (convex_prism(rx, ry, 0.0, body, sides=20),
                Primitive("ellipsoid", (rx, ry, shoulder), pos=(0.0, 0.0, body)),
                convex_prism(neck_r, neck_r, body, neck_top, sides=16),
                convex_prism(cap_r, cap_r, neck_top, cap_top, sides=16)), 1.0
    if family == "tool":
        r, length = u(0.009, 0.018), u(0.08, 0.16)
        hx, hy = u(0.01, 0.03), u(0.02, 0.06)
        hz = r * u(1.0, 1.6)  # the head at least as tall as the handle: both rest on the table
        head = Primitive("box", (hx, hy, hz), pos=(length / 2 + hx * 0.8, 0.0, hz))
        return (_lying_prism(r, length, sides=16), head), 1.0
    if family == "pebble":
        a, b = u(0.02, 0.05), u(0.02, 0.05)
        c = min(a, b) * u(0.4, 0.95)  # the shortest semi-axis vertical: it rests on its flattest side
        return (Primitive("ellipsoid", (a, b, c), pos=(0.0, 0.0, c)),), 1.0
    if family == "step":
        sx, sy, sz = u(0.05, 0.12), u(0.03, 0.08), u(0.02, 0.06)
        tx, ty, tz = sx * u(0.3, 0.6), sy * u(0.6, 1.0), u(0.02, 0.08)
        off = (sx - tx) / 2 * u(0.3, 1.0)  # the upper box's centre over the lower box
        return (Primitive("box", (sx / 2, sy / 2, sz / 2), pos=(0, 0, sz / 2)),
                Primitive("box", (tx / 2, ty / 2, tz / 2), pos=(off, 0.0, sz + tz / 2))), 1.0
    raise AssertionError(family)


def _recentred(parts: tuple) -> tuple:
    """The parts moved so that the footprint's box is centred on the origin (z unchanged)."""
    tmp = ObjectModel("tmp", parts, 1.0, 0.5)
    v, _ = object_mesh(tmp)
    mid = (v[:, :2].min(0) + v[:, :2].max(0)) / 2
    out = []
    for p in parts:
        pos = (p.pos[0] - mid[0], p.pos[1] - mid[1], p.pos[2])
        out.append(Primitive(p.kind, p.size, pos=pos, quat=p.quat, vertices=p.vertices, faces=p.faces))
    return tuple(out)


def _random_object(prefix: str, seed: int, index: int) -> ObjectModel:
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index <= MAX_INDEX:
        raise InputError(f"index: a {prefix} object's index must be an integer in [0, {MAX_INDEX}], got {index!r}")
    index = int(index)
    rng = np.random.default_rng([seed, index])
    family = family_of(index)
    parts, factor = _parts(family, rng)
    parts = _recentred(parts)
    density = rng.uniform(300.0, 900.0)
    mass = float(np.clip(density * factor * sum(_volume(p) for p in parts), 0.02, 1.2))
    friction = float(rng.uniform(0.4, 0.7))
    return ObjectModel(f"{prefix}_{index}", parts, mass, friction)


def heldout_object(index: int) -> ObjectModel:
    """The held-out object ``heldout_<index>`` (``index`` in [0, :data:`MAX_INDEX`]), of family
    :func:`family_of` ``(index)``; object frame z up, resting on ``z = 0``, metres and kilograms."""
    return _random_object("heldout", HELDOUT_SEED, index)


def generated_object(index: int) -> ObjectModel:
    """The generated development object ``generated_<index>`` (``index`` in [0, :data:`MAX_INDEX`]):
    :func:`heldout_object`'s families, sizes, masses and friction drawn with
    :data:`GENERATED_SEED`; object frame z up, resting on ``z = 0``, metres and kilograms."""
    return _random_object("generated", GENERATED_SEED, index)


def from_name(name: str) -> ObjectModel:
    """:func:`heldout_object` of a ``heldout_<i>`` name, :func:`generated_object` of a
    ``generated_<i>`` one; :class:`InputError` naming the valid forms."""
    for pattern, make in ((_NAME, heldout_object), (_GENERATED, generated_object)):
        m = pattern.match(str(name))
        if m and int(m.group(1)) <= MAX_INDEX:
            return make(int(m.group(1)))
    raise InputError(f"object name: {name!r} is not a seeded random object; valid: heldout_0 ... heldout_{MAX_INDEX}, "
                     f"generated_0 ... generated_{MAX_INDEX}")
