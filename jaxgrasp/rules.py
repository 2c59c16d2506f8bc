"""Why a candidate is rejected: one table of rules, read by every part of the package.

Each row of the table is a :class:`Rule`: its name, its reason code (:class:`Reason` for the
built-in ones; 12, 13, ... for registered ones), a colour for the figures, its precedence (the
first rule a candidate fails, in ascending precedence, names it) and, for a **point rule**, the
mask function that flags the points that break it and whether it rejects under a given
:class:`~jaxgrasp.types.Search`. The table is read by

* the kernel's XLA passes and the fused Pallas kernels (:mod:`jaxgrasp.kernel`,
  :mod:`jaxgrasp.fused`): one flag bit per point rule, and the reason codes in precedence order;
* the reference (:mod:`jaxgrasp.reference`): the same order, and the masks of registered rules;
* :meth:`jaxgrasp.types.Candidates.counts`, :meth:`Reason.names` and the figures' colours
  (:mod:`jaxgrasp.viz`).

Built-in rows, in precedence order: ``padding`` (not a real candidate), ``approach_below`` and
(after ``no_band_points``) ``hits_support`` (the support plane, ALGORITHM.md 6b), then
``fingers_collide``, ``palm_collides`` and ``corridor_collides`` (point rules, bits 0, 2 and 1),
the registered point rules, ``too_few_slices``, ``unbalanced`` (``sigma_s`` above
``Search.max_sigma_deg``), ``hits_neighbour`` (the other objects of a
scene, tested on the candidates that pass the rules before it: :mod:`jaxgrasp.neighbours`) and
``unreachable`` (set after the kernel by :func:`jaxgrasp.select.reachable_ranking` with an
arm); ``ok`` is what passes them all.

Adding a rule is one function and one :func:`register` call::

    def above_fingers(qx, qy, c, valid, z_c, r1, r2, w, eps):
        return valid & (abs(qx) <= 0.5 * w) & (abs(qy) <= r2) & (c > z_c + r2)

    with rules.registered("above_fingers", above_fingers, colour="#17becf"):
        cands = jaxgrasp.evaluate(cloud, gripper)   # cands.flag("above_fingers"), counts()

Registration changes the table, and the table is part of every compiled kernel's static key
(:attr:`jaxgrasp.plans.Plan.rules`), so kernels compiled before are not reused for the new set.

This module imports nothing but the standard library: a mask is written with Python operators
(``abs``, ``&``, ``|``, ``~``, comparisons, arithmetic) so that the same function runs on numpy
arrays (the reference, float64) and on jax arrays (XLA and Pallas kernels).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import re
from typing import Any, Callable, Iterator

from .errors import InputError

__all__ = [
    "Reason", "Rule", "register", "unregister", "registered", "table", "point_rules", "by_code",
    "by_name", "names", "colours", "bit", "active_bits", "BUILTIN", "MAX_POINT_RULES",
]


class Reason(enum.IntEnum):
    """Codes of the built-in rules (:data:`BUILTIN`). Registered rules take the codes after the
    largest built-in one (12, 13, ...): :func:`by_code` and :func:`names` cover every code."""

    OK = 0
    NO_BAND_POINTS = 1  #: no slab point within r1 of the axis in y: nothing to grasp
    FINGERS_COLLIDE = 2  #: an object or unseen point lies in the fingers' region C_gripper
    CORRIDOR_COLLIDES = 3  #: a point lies in the approach corridor (only with Search.corridor)
    TOO_FEW_SLICES = 4  #: fewer than two occupied slices on a side: no force-balance score
    PADDING = 5  #: not a real candidate: the grasp point is padding of the grasp-point axis
    APPROACH_BELOW = 6  #: the approach descends to the support plane at less than the allowed elevation
    HITS_SUPPORT = 7  #: the hand's volume would come within the clearance of the support plane
    PALM_COLLIDES = 8  #: a point lies behind the fingers' annulus over the palm and wrist column
    UNREACHABLE = 9  #: the arm cannot reach the grasp (IK, joint limits; after the kernel)
    HITS_NEIGHBOUR = 10  #: another object lies in the hand's volume or its approach, or in the arm's way
    UNBALANCED = 11  #: sigma_s above Search.max_sigma_deg: the contact lines nearly perpendicular (a corner)

    @classmethod
    def names(cls) -> list[str]:
        """Names of every reason code of the table, built-in and registered, by code."""
        return names()


Mask = Callable[..., Any]
"""``mask(qx, qy, c, valid, z_c, r1, r2, w, eps) -> bool array``: which points break a point rule.

``qx, qy, c``: the points' local coordinates [m] in the candidate's frame (along the cylinder
axis, along the closing direction, along the normal from the grasp point); ``valid``: real
points (object and unseen); ``z_c``: the candidate's centre height [m]; ``r1, r2, w``: the
gripper [m]; ``eps``: ``Search.eps`` [m]. All broadcast against each other (numpy or jax)."""


def _always(search) -> bool:
    return True


@dataclasses.dataclass(frozen=True, eq=False)
class Rule:
    """One row of the table (compared and hashed by identity: the table is a static key).

    Attributes:
      name: lower-case identifier (``counts()`` key, ``n_<name>`` sweep column, legend label).
      code: the reason code stored in ``Candidates.reason``.
      colour: matplotlib / plotly colour of the figures.
      precedence: order of the tests; the lowest failed one names the candidate.
      mask: a point rule's :data:`Mask` (None: a stage of the search, evaluated by the kernel).
      active: ``active(search) -> bool``: whether the rule rejects (its flag is computed anyway).
      doc: one line of help.
    """

    name: str
    code: int
    colour: str
    precedence: float
    mask: Mask | None = None
    active: Callable[[Any], bool] = _always
    doc: str = ""

    @property
    def is_point_rule(self) -> bool:
        """Whether the rule flags points (it then has a bit in ``Candidates.flags``)."""
        return self.mask is not None

    def __repr__(self) -> str:
        return f"Rule({self.name!r}, code={self.code}, precedence={self.precedence:g})"


# ----------------------------------------------------------------------------- built-in masks


def fingers_collide(qx, qy, c, valid, z_c, r1, r2, w, eps):
    """Points in the fingers' annulus ``r1 + eps < rho <= r2`` about the centre, outside the
    shadow ``|q_y| < r1, q_z < z_c``, in the slab (ALGORITHM.md 5)."""
    slab = valid & (abs(qx) <= 0.5 * w)
    dz = c - z_c
    rho2 = qy * qy + dz * dz
    shadow = (abs(qy) < r1) & (c < z_c)
    return slab & (rho2 > (r1 + eps) ** 2) & (rho2 <= r2 * r2) & ~shadow


def corridor_collides(qx, qy, c, valid, z_c, r1, r2, w, eps):
    """Points in the approach corridor ``r1 < |q_y| <= r2``, ``q_z >= z_c``, in the slab
    (ALGORITHM.md 5)."""
    slab = valid & (abs(qx) <= 0.5 * w)
    aqy = abs(qy)
    return slab & (aqy > r1) & (aqy <= r2) & (c >= z_c)


def palm_collides(qx, qy, c, valid, z_c, r1, r2, w, eps):
    """Points behind the fingers' annulus over the palm, flange adapter and wrist column:
    ``|q_y| <= r1``, ``q_z > z_c``, ``rho > r2``, in the slab (ALGORITHM.md 6b). Together with
    the annulus and the corridor this covers the slab above the centre. First contact keeps
    every point that takes part in it out of this region (a band point above the centre lies
    within ``r1`` of it), so it flags unseen points when ``Search.unseen_in_centre`` is off."""
    slab = valid & (abs(qx) <= 0.5 * w)
    dz = c - z_c
    return slab & (abs(qy) <= r1) & (dz > 0) & (qy * qy + dz * dz > r2 * r2)


def _corridor_on(search) -> bool:
    return bool(search.corridor)


BUILTIN: tuple[Rule, ...] = (
    Rule("padding", Reason.PADDING, "#ffffff", 0.0,
         doc="not a real candidate: the grasp point is padding of the grasp-point axis"),
    Rule("approach_below", Reason.APPROACH_BELOW, "#8c564b", 5.0,
         doc="the approach descends to the support plane at less than search.min_elevation_deg"),
    Rule("no_band_points", Reason.NO_BAND_POINTS, "#9e9e9e", 10.0,
         doc="no slab point within r1 of the axis in y: nothing to grasp"),
    Rule("hits_support", Reason.HITS_SUPPORT, "#e377c2", 15.0,
         doc="the hand would come within search.support_clearance of the support plane"),
    Rule("fingers_collide", Reason.FINGERS_COLLIDE, "#d62728", 20.0, fingers_collide,
         doc="an object or unseen point lies in the fingers' region C_gripper"),
    Rule("palm_collides", Reason.PALM_COLLIDES, "#bcbd22", 25.0, palm_collides,
         doc="a point lies behind the annulus over the palm and wrist column"),
    Rule("corridor_collides", Reason.CORRIDOR_COLLIDES, "#ff7f0e", 30.0, corridor_collides, _corridor_on,
         doc="a point lies in the approach corridor (rejects only with Search.corridor)"),
    Rule("too_few_slices", Reason.TOO_FEW_SLICES, "#9467bd", 100.0,
         doc="fewer than two occupied slices: no force-balance score"),
    Rule("unbalanced", Reason.UNBALANCED, "#aec7e8", 102.0,
         doc="sigma_s above search.max_sigma_deg: the two contact lines nearly perpendicular (a corner "
             "or an edge), the squeeze pushes the part out"),
    Rule("hits_neighbour", Reason.HITS_NEIGHBOUR, "#17becf", 105.0,
         doc="another object of the scene lies in the hand's volume or its approach (with obstacles), "
             "or the arm's links pass within the clearance of it on the path (after the IK, with an arm)"),
    Rule("unreachable", Reason.UNREACHABLE, "#7f7f7f", 110.0,
         doc="the arm cannot reach the grasp (IK with joint limits; set after the kernel)"),
    Rule("ok", Reason.OK, "#2ca02c", float("inf"), doc="feasible and scored"),
)
"""The built-in rows (every :class:`Reason`)."""

MAX_POINT_RULES = 31
"""Point rules the int32 ``Candidates.flags`` holds (one bit each)."""

_FIRST_REGISTERED = 30.0  # precedence of the last built-in point rule
_LAST_REGISTERED = 100.0  # ... and of the first stage after them (too_few_slices)

_registered: list[Rule] = []
_table: tuple[Rule, ...] = tuple(sorted(BUILTIN, key=lambda r: r.precedence))


def table() -> tuple[Rule, ...]:
    """Every row, built-in and registered, in precedence order (``ok`` last). The same tuple
    object until the next :func:`register` / :func:`unregister` (a static key)."""
    return _table


def point_rules(rows: tuple[Rule, ...] | None = None) -> tuple[Rule, ...]:
    """The point rules of ``rows`` (default: :func:`table`) in bit order (by code): bit ``i``
    of ``Candidates.flags`` is set where some point breaks rule ``i``."""
    return tuple(sorted((r for r in (table() if rows is None else rows) if r.is_point_rule), key=lambda r: r.code))


def by_code(rows: tuple[Rule, ...] | None = None) -> tuple[Rule, ...]:
    """The rows of ``rows`` (default: :func:`table`) in code order."""
    return tuple(sorted(table() if rows is None else rows, key=lambda r: r.code))


def by_name(name: str) -> Rule:
    """The row called ``name``."""
    for r in _table:
        if r.name == name:
            return r
    raise InputError(f"rule: no rule named {name!r}; rules: {', '.join(r.name for r in by_code())}")


def names() -> list[str]:
    """Names of every reason code, by code (``Reason.names()``)."""
    return [r.name for r in by_code()]


def colours() -> dict[int, str]:
    """``{reason code: colour}`` of every row."""
    return {r.code: r.colour for r in _table}


def bit(name: str, rows: tuple[Rule, ...] | None = None) -> int:
    """The flag bit of point rule ``name`` (0 for ``fingers_collide``, 1 for
    ``corridor_collides``, 2 for ``palm_collides``, then the registered ones by code)."""
    for i, r in enumerate(point_rules(rows)):
        if r.name == name:
            return i
    raise InputError(f"rule: {name!r} is not a point rule; point rules: "
                     f"{', '.join(r.name for r in point_rules(rows))}")


def active_bits(rows: tuple[Rule, ...], search) -> int:
    """The flag bits (an int mask) of the point rules of ``rows`` that reject under ``search``."""
    return sum(1 << i for i, r in enumerate(point_rules(rows)) if r.active(search))


def register(name: str, mask: Mask, *, colour: str, precedence: float | None = None,
             active: Callable[[Any], bool] | None = None, doc: str = "") -> Rule:
    """Add a point rule to the table; returns its :class:`Rule` (code: the next after the largest).

    Args:
      name: lower-case identifier, new.
      mask: the :data:`Mask`. The kernel only shows it the points that can matter to the
        built-in tests (pruning): it must be False for points outside the slab
        ``|q_x| <= w/2``, beyond ``|q_y| <= r2 + eps`` or below ``q_z >= -(r1 + r2 + eps)``
        (then the kernel and the reference agree).
      colour: a matplotlib colour for the figures.
      precedence: strictly between ``corridor_collides`` (30) and ``too_few_slices`` (100);
        default: after every point rule so far.
      active: ``active(search) -> bool`` (default: always rejects).
      doc: one line of help.
    """
    global _table
    if not isinstance(name, str) or not re.fullmatch(r"[a-z][a-z0-9_]*", name):
        raise InputError(f"rule name: a lower-case identifier, got {name!r}")
    if any(r.name == name for r in _table):
        raise InputError(f"rule name: {name!r} is already in the table")
    if not callable(mask):
        raise InputError(f"rule {name}: mask must be callable, got {type(mask).__name__}")
    if len(point_rules()) >= MAX_POINT_RULES:
        raise InputError(f"rule {name}: at most {MAX_POINT_RULES} point rules (one int32 flag bit each)")
    if precedence is None:
        last = max([r.precedence for r in _registered], default=_FIRST_REGISTERED)
        precedence = last + 1.0 if last + 1.0 < _LAST_REGISTERED else (last + _LAST_REGISTERED) / 2
    precedence = float(precedence)
    if not _FIRST_REGISTERED < precedence < _LAST_REGISTERED:
        raise InputError(f"rule {name}: precedence must lie in ({_FIRST_REGISTERED:g}, {_LAST_REGISTERED:g}) "
                         f"(after corridor_collides, before too_few_slices), got {precedence:g}")
    code = max(r.code for r in _table) + 1
    rule = Rule(name, code, str(colour), precedence, mask, active or _always, doc)
    _registered.append(rule)
    _table = tuple(sorted(BUILTIN + tuple(_registered), key=lambda r: r.precedence))
    return rule


def unregister(name: str) -> None:
    """Remove the registered rule ``name`` (built-in rules stay)."""
    global _table
    keep = [r for r in _registered if r.name != name]
    if len(keep) == len(_registered):
        raise InputError(f"unregister: {name!r} is not a registered rule")
    _registered[:] = keep
    _table = tuple(sorted(BUILTIN + tuple(_registered), key=lambda r: r.precedence))


@contextlib.contextmanager
def registered(name: str, mask: Mask, **kw) -> Iterator[Rule]:
    """:func:`register` for the duration of a ``with`` block, then :func:`unregister`."""
    rule = register(name, mask, **kw)
    try:
        yield rule
    finally:
        unregister(name)
