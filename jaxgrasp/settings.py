"""Settings: each one declared once, as a dataclass field with its unit, range and help text.

A settings dataclass (:class:`jaxgrasp.Search`, :class:`~jaxgrasp.perception.PreprocessConfig`,
:class:`~jaxgrasp.sim.EpisodeConfig`, ...) lives beside the code it configures; each field is
declared with :func:`setting`, and its ``__post_init__`` calls :func:`check`, the one validator
of the package::

    @dataclasses.dataclass(frozen=True)
    class Example:
        voxel_size: float = setting(0.002, "m", 0.0, 0.1, help="voxel edge (0: off)")
        seed: int = setting(0, lo=0, kind=int, help="random seed")

        def __post_init__(self):
            check(self)

Errors are :class:`~jaxgrasp.errors.InputError` naming ``Class.field``, the valid values and the
unit (``Example.voxel_size: must be a number in [0, 0.1] m, got 2 (must be <= 0.1; lengths are
metres: did you give millimetres?)``). While :mod:`jaxgrasp.config` builds a section (inside
:func:`labelled`), the same checks raise :class:`~jaxgrasp.errors.ConfigError` naming
``section.field`` instead. The YAML loader, the ``--set`` overrides and the help text read the
same metadata (:func:`specs`, :func:`describe`, :func:`build`, :func:`to_plain`).

numpy only.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import math
from typing import Any, Callable, Iterator, Mapping, Optional

import numpy as np

from .errors import ConfigError, InputError

__all__ = [
    "Spec", "Alias", "setting", "specs", "check", "value", "fail", "qualified", "describe",
    "labelled", "build", "to_plain", "yaml_names", "field_help", "degrees", "ARRAY", "DIRECTIONS",
    "MISSING",
]

MISSING = dataclasses.MISSING
#: ``kind`` of a numeric array field (any shape; the range applies to every element).
ARRAY = "array"
#: ``kind`` of a list of 3-vector directions (finite, not all zero; may be empty).
DIRECTIONS = "directions"

_MM_HINT = "lengths are metres: did you give millimetres?"


@dataclasses.dataclass(frozen=True)
class Alias:
    """How a field appears in YAML under another name and unit (e.g. radians as degrees).

    Attributes:
      name: the YAML key.
      unit: the unit of the YAML value.
      to_yaml, from_yaml: conversions between the field's value and the YAML value.
    """

    name: str
    unit: str
    to_yaml: Callable[[float], float]
    from_yaml: Callable[[float], float]


def _to_degrees(x: float) -> float:
    # 12 significant digits: math.degrees(math.radians(15.0)) is 14.999999999999998
    return float(f"{math.degrees(x):.12g}")


def degrees(name: str) -> Alias:
    """An :class:`Alias` showing a field in radians as ``name`` in degrees."""
    return Alias(name, "deg", _to_degrees, math.radians)


@dataclasses.dataclass(frozen=True)
class Spec:
    """Validation metadata of one setting (see :func:`setting` for the meaning of each field)."""

    unit: str = ""
    lo: Optional[float] = None
    hi: Optional[float] = None
    lo_open: bool = False
    hi_open: bool = False
    kind: Any = float
    item: Any = None
    length: Optional[int] = None
    choices: Optional[tuple] = None
    nullable: bool = False
    help: str = ""
    alias: Optional[Alias] = None

    def yaml_view(self) -> "Spec":
        """This spec as the YAML value sees it (the alias's unit and range)."""
        a = self.alias
        if a is None:
            return self
        conv = lambda v: None if v is None else a.to_yaml(v)  # noqa: E731
        return dataclasses.replace(self, unit=a.unit, lo=conv(self.lo), hi=conv(self.hi), alias=None)


def setting(default: Any = MISSING, unit: str = "", lo: Optional[float] = None, hi: Optional[float] = None, *,
            lo_open: bool = False, hi_open: bool = False, kind: Any = float, item: Any = None,
            length: Optional[int] = None, choices=None, nullable: bool = False, help: str = "",
            alias: Optional[Alias] = None, compare: bool = True):
    """A dataclass field carrying its validation metadata (a :class:`Spec`).

    Args:
      default: the default value (a list default becomes a tuple, through a factory); omit for a
        required field.
      unit: unit of the value, shown in messages and help (``m``, ``deg``, ``s``, ``px``, ...).
      lo, hi: range ends (None: unbounded); ``lo_open``/``hi_open`` exclude the end.
      kind: ``float``, ``int``, ``bool``, ``str``, ``list`` (elements of kind ``item``, float or
        int, ``length`` of them when given; the range applies to each), :data:`ARRAY` (a numeric
        array, range per element), :data:`DIRECTIONS` (a list of 3-vectors), or a settings
        dataclass (a nested section).
      choices: the valid strings of a ``str`` field.
      nullable: ``None`` (YAML ``null``) is valid.
      help: one line for ``--help`` and the documentation.
      alias: the field's YAML name and unit when they differ (:func:`degrees`).
      compare: part of equality and hash (False: a setting that does not change the value's
        identity, e.g. for jit caches).
    """
    spec = Spec(unit=unit, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open, kind=kind, item=item,
                length=length, choices=tuple(choices) if choices else None, nullable=nullable,
                help=help, alias=alias)
    meta = {"setting": spec}
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda d=tuple(default): d, metadata=meta, compare=compare)
    return dataclasses.field(default=default, metadata=meta, compare=compare)


_SPECS: dict = {}


def specs(cls) -> dict[str, Spec]:
    """``{field name: Spec}`` of a settings dataclass (or instance), in field order."""
    cls = cls if isinstance(cls, type) else type(cls)
    out = _SPECS.get(cls)
    if out is None:
        out = {f.name: f.metadata["setting"] for f in dataclasses.fields(cls) if "setting" in f.metadata}
        _SPECS[cls] = out
    return out


# --------------------------------------------------------------------------------------------
# names and errors

_LABELS: contextvars.ContextVar = contextvars.ContextVar("jaxgrasp_settings_labels", default=None)


@contextlib.contextmanager
def labelled(labels: Mapping[type, str]) -> Iterator[None]:
    """Within this block, errors of the given classes name ``label.field`` (a configuration
    section, e.g. ``search``) and are :class:`ConfigError`."""
    outer = _LABELS.get() or {}
    token = _LABELS.set({**outer, **labels})
    try:
        yield
    finally:
        _LABELS.reset(token)


def _label(obj) -> tuple[str, bool]:
    cls = obj if isinstance(obj, type) else type(obj)
    labels = _LABELS.get()
    if labels and cls in labels:
        return labels[cls], True
    return cls.__name__, False


def qualified(obj, field: str) -> str:
    """``section.field`` while loading a configuration, else ``Class.field`` (the YAML name of an
    aliased field while loading)."""
    label, in_config = _label(obj)
    if in_config:
        spec = specs(obj).get(field)
        if spec is not None and spec.alias is not None:
            field = spec.alias.name
    return f"{label}.{field}"


def _error(obj) -> type:
    return ConfigError if _label(obj)[1] else InputError


def fail(obj, field: str, text: str):
    """Raise the error of a cross-field check: ``qualified(obj, field) + ': ' + text``."""
    raise _error(obj)(f"{qualified(obj, field)}: {text}")


# --------------------------------------------------------------------------------------------
# descriptions


def _range_text(s: Spec) -> str:
    if s.lo is None and s.hi is None:
        return ""
    left = "(" if s.lo_open or s.lo is None else "["
    right = ")" if s.hi_open or s.hi is None else "]"
    lo = "-inf" if s.lo is None else f"{s.lo:g}"
    hi = "inf" if s.hi is None else f"{s.hi:g}"
    return f"{left}{lo}, {hi}{right}"


def describe(s: Spec) -> str:
    """The valid values of a setting in words: ``a number in (0, 180] deg``."""
    kind = s.kind
    if kind == DIRECTIONS:
        base = "a list of directions [x, y, z] (finite, not all zero; [] for none)"
    elif kind is list:
        what = "integers" if s.item is int else "numbers"
        base = f"a list of {s.length} {what}" if s.length else f"a list of {what}"
    elif kind is bool:
        base = "true or false"
    elif kind is int:
        base = "an integer"
    elif kind is str:
        base = "one of " + ", ".join(s.choices) if s.choices else "a string"
    elif isinstance(kind, type) and dataclasses.is_dataclass(kind):
        base = f"a mapping of {kind.__name__} fields"
    else:
        base = "a number"
    rng = _range_text(s)
    if rng:
        base += f" in {rng}" + (f" {s.unit}" if s.unit else "")
    elif s.unit:
        base += f" [{s.unit}]"
    if s.nullable:
        base += ", or null"
    return base


def field_help(cls) -> list[tuple[str, str, Any, str]]:
    """``(YAML name, valid values, default, help)`` of every field of a settings dataclass;
    nested sections give ``name.sub`` rows."""
    rows = []
    for f in dataclasses.fields(cls):
        s = f.metadata.get("setting")
        if s is None:
            continue
        name = s.alias.name if s.alias else f.name
        default = f.default if f.default is not MISSING else (
            f.default_factory() if f.default_factory is not MISSING else None)
        if isinstance(s.kind, type) and dataclasses.is_dataclass(s.kind):
            sub = to_plain(default) if default is not None else {}
            for sname, desc, sdef, shelp in field_help(s.kind):
                rows.append((f"{name}.{sname}", desc, sub.get(sname, sdef), shelp))
            continue
        if s.alias and isinstance(default, (int, float)):
            default = s.alias.to_yaml(default)
        rows.append((name, describe(s.yaml_view()), _plain(default), s.help))
    return rows


# --------------------------------------------------------------------------------------------
# the validator

_BAD = object()


def _number(v, s: Spec, kind):
    """``v`` as a number of ``kind`` within ``s``'s range, or a string saying why not."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        return _BAD, ""
    if kind is int:
        if isinstance(v, (float, np.floating)) and not float(v).is_integer():
            return _BAD, ""
        v = int(v)
    else:
        v = float(v)
        if not math.isfinite(v):
            return _BAD, "not finite"
    lo, hi = s.lo, s.hi
    if lo is not None and (v <= lo if s.lo_open else v < lo):
        return _BAD, f"must be {'>' if s.lo_open else '>='} {lo:g}"
    if hi is not None and (v >= hi if s.hi_open else v > hi):
        return _BAD, f"must be {'<' if s.hi_open else '<='} {hi:g}"
    return v, ""


def _array(v, s: Spec):
    try:
        arr = np.asarray(v)
    except Exception:  # noqa: BLE001 - reported as a bad value
        return _BAD, "not numeric"
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        return _BAD, "not numeric"
    flat = arr.reshape(-1).astype(np.float64)
    if not np.all(np.isfinite(flat)):
        n = int(np.sum(~np.isfinite(flat)))
        return _BAD, "not finite" if flat.size == 1 else f"{n} value(s) not finite"
    lo, hi = s.lo, s.hi
    bad = np.zeros(flat.shape, bool)
    if lo is not None:
        bad |= flat <= lo if s.lo_open else flat < lo
    if hi is not None:
        bad |= flat >= hi if s.hi_open else flat > hi
    if bad.any():
        i = int(np.argmax(bad))
        x = flat[i]
        _, why = _number(float(x), s, float)
        at = f"element {i}: {x:.6g}; " if flat.size > 1 else ""
        return _BAD, at + why
    return arr, ""


def _coerce(value, s: Spec):
    """``(value converted to the setting's kind, "")`` or ``(_BAD, why)``."""
    if value is None:
        return (None, "") if s.nullable else (_BAD, "")
    kind = s.kind
    if kind is bool:
        return (bool(value), "") if isinstance(value, (bool, np.bool_)) else (_BAD, "")
    if kind is str:
        if not isinstance(value, str) or (s.choices and value not in s.choices):
            return _BAD, ""
        return value, ""
    if kind == ARRAY:
        return _array(value, s)
    if kind == DIRECTIONS:
        items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
        out = []
        for v in items:
            if not isinstance(v, (list, tuple, np.ndarray)) or len(v) != 3:
                return _BAD, ""
            t = [_number(x, s, float)[0] for x in v]
            if any(x is _BAD for x in t) or max(abs(x) for x in t) < 1e-9:
                return _BAD, ""
            out.append(tuple(t))
        return tuple(out), ""
    if kind is list:
        items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
        if not items or (s.length is not None and len(items) != s.length):
            return _BAD, ""
        out = []
        for v in items:
            x, why = _number(v, s, s.item or float)
            if x is _BAD:
                return _BAD, why
            out.append(x)
        return tuple(out), ""
    if isinstance(kind, type) and dataclasses.is_dataclass(kind):
        if isinstance(value, kind):
            return value, ""
        if isinstance(value, Mapping):
            return kind(**value), ""
        return _BAD, ""
    return _number(value, s, kind)


def _shown(value) -> str:
    if isinstance(value, np.ndarray) or type(value).__module__.startswith("jax"):
        arr = np.asarray(value)
        return f"{arr.item():.6g}" if arr.size == 1 else f"an array of shape {arr.shape}"
    return repr(value)


def _message(name: str, s: Spec, value, why: str) -> str:
    notes = [why] if why else []
    if (s.unit == "m" and isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and value > 1):
        notes.append(_MM_HINT)
    note = f" ({'; '.join(notes)})" if notes else ""
    return f"{name}: must be {describe(s)}, got {_shown(value)}{note}"


def value(name: str, v, s: Spec, error: type = InputError):
    """``v`` validated against ``s`` and converted to its kind; ``error`` naming ``name``, the
    valid values and the unit otherwise. The validator of :func:`check` and of function
    arguments."""
    out, why = _coerce(v, s)
    if out is _BAD:
        raise error(_message(name, s, v, why))
    return out


def check(obj) -> None:
    """Validate and convert every :func:`setting` field of the frozen dataclass ``obj`` (call
    from ``__post_init__``)."""
    label, in_config = _label(obj)
    error = ConfigError if in_config else InputError
    for name, s in specs(obj).items():
        raw = getattr(obj, name)
        out, why = _coerce(raw, s)
        if out is _BAD:
            if in_config and s.alias is not None:  # name and range as the YAML shows them
                ys = s.yaml_view()
                shown = raw if not isinstance(raw, (int, float)) or isinstance(raw, bool) else s.alias.to_yaml(raw)
                raise error(_message(f"{label}.{s.alias.name}", ys, shown, why))
            raise error(_message(f"{label}.{name}", s, raw, why))
        if out is not raw:
            object.__setattr__(obj, name, out)


# --------------------------------------------------------------------------------------------
# plain values (YAML) in and out


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return v


def to_plain(obj) -> dict[str, Any]:
    """A settings dataclass as a YAML-ready dict: YAML names, lists for tuples, nested dicts
    for nested sections, plain floats for arrays of one element."""
    out = {}
    given = getattr(obj, "_given", None) or {}
    for name, s in specs(obj).items():
        v = given.get(name, getattr(obj, name))
        if s.alias is not None and v is not None:
            out[s.alias.name] = s.alias.to_yaml(v)
            continue
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            v = to_plain(v)
        elif s.kind == ARRAY:
            arr = np.asarray(v)
            v = arr.item() if arr.size == 1 else arr.tolist()
        out[name] = _plain(v)
    return out


def yaml_names(cls) -> dict[str, str]:
    """``{YAML name: field name}`` of a settings dataclass, in field order."""
    return {(s.alias.name if s.alias else name): name for name, s in specs(cls).items()}


def build(cls, values: Mapping[str, Any], label: str):
    """``cls`` from a mapping of YAML names to plain values, errors naming ``label.field`` (a
    :class:`ConfigError`). Nested sections are mappings; unknown names are errors."""
    names = yaml_names(cls)
    spec = specs(cls)
    kwargs = {}
    labels = {cls: label}
    for key, v in values.items():
        if key not in names:
            raise ConfigError(f"{label}.{key}: unknown field; valid fields of '{label}': {', '.join(names)}")
        name = names[key]
        s = spec[name]
        if s.alias is not None:
            v = value(f"{label}.{key}", v, s.yaml_view(), ConfigError)
            v = None if v is None else s.alias.from_yaml(v)
        elif isinstance(s.kind, type) and dataclasses.is_dataclass(s.kind):
            if isinstance(v, Mapping):
                v = build(s.kind, v, f"{label}.{key}")
            elif not isinstance(v, s.kind):
                raise ConfigError(f"{label}.{key}: must be {describe(s)}, got {v!r}")
            labels[s.kind] = f"{label}.{key}"
        kwargs[name] = v
    try:
        with labelled(labels):
            return cls(**kwargs)
    except ConfigError:
        raise
    except InputError as exc:  # a check written without this module's helpers
        raise ConfigError(f"{label}: {exc}") from None
