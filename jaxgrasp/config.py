"""YAML presets (``configs/``) loaded onto the settings dataclasses of the package.

Each section of a preset is one settings dataclass, declared beside the code it configures
(its fields carry unit, range and help text: :mod:`jaxgrasp.settings`); this module only loads,
merges and reports. The registry :data:`REGISTRY` maps each section onto its dataclass by
dotted path, resolved when first used, so loading a preset imports neither open3d nor mujoco::

    gripper     jaxgrasp.Gripper                      r1, r2, w [m], name
    search      jaxgrasp.Search                       angle_step_deg [deg] (angle_step), ..., num_normals
    camera      jaxgrasp.perception.CameraConfig      viewpoint, pinhole, noise (a CameraNoise)
    preprocess  jaxgrasp.perception.PreprocessConfig  voxel, distance filter, RANSAC, cluster, normals
    unseen      jaxgrasp.perception.UnseenConfig      boundary and unseen part
    verify      jaxgrasp.sim.VerifyConfig             backend, top_k, threads + every EpisodeConfig field
    sim         jaxgrasp.sim.SimConfig                physics step, solver, arm base + the hand's options
    sweep       jaxgrasp.sweep.SweepConfig            gripper grid/list and increments for jaxgrasp.sweep

Loading: ``load_config("grippers/lacquey_fetch", overrides=["search.angle_step_deg=10"])``
starts from ``configs/default.yaml``, merges each preset over it (a preset may hold any subset of
the sections and fields), then the dotted overrides (``section.field=value``, or
``section.field.sub=value`` inside a nested setting such as ``camera.noise.sigma_b``). A section
may be given by name: ``gripper: lacquey_fetch`` (or the override ``gripper=lacquey_fetch``)
reads the gripper section of ``configs/grippers/lacquey_fetch.yaml``. Files and override values
are read with a safe YAML loader that also reads ``1e-6`` as a number. Every error is a
:class:`jaxgrasp.errors.ConfigError` that names the file (or override), the field and its valid
range, e.g. ``configs/x.yaml: search.angle_step_deg: must be a number in (0, 180] deg, got 200``.

No side effects at import; numpy and yaml only (the sections' modules load on first use).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import re
from pathlib import Path
from typing import Any, Iterable, Mapping

from . import settings
from .errors import ConfigError

__all__ = [
    "Config", "Section", "REGISTRY", "SECTIONS", "load_config", "load_yaml",
    "apply_overrides", "parse_override", "configs_dir", "list_presets", "resolve_preset",
    "field_info", "fields_help", "override_help", "section",
]


# --------------------------------------------------------------------------------------------
# the registry


@dataclasses.dataclass(frozen=True)
class Section:
    """One section of a configuration.

    Attributes:
      name: the YAML key.
      path: ``module:Class`` of its settings dataclass (imported when first used).
      folder: sub-folder of ``configs/`` searched when the section is given by name.
      defaults: values over the dataclass's own defaults (the gripper: a value type without
        defaults).
    """

    name: str
    path: str
    folder: str
    defaults: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def cls(self) -> type:
        module, _, attr = self.path.partition(":")
        return getattr(importlib.import_module(module), attr)

    def build(self, values: Mapping[str, Any]):
        """The section's dataclass from YAML-named plain values (over :attr:`defaults`)."""
        return settings.build(self.cls, {**self.defaults, **values}, self.name)


REGISTRY: tuple[Section, ...] = (
    Section("gripper", "jaxgrasp.types:Gripper", "grippers",
            {"r1": 0.04, "r2": 0.06, "w": 0.05, "name": "lacquey_fetch"}),
    Section("search", "jaxgrasp.types:Search", "search"),
    Section("camera", "jaxgrasp.perception.camera:CameraConfig", "camera"),
    Section("preprocess", "jaxgrasp.perception.preprocess:PreprocessConfig", "preprocess"),
    Section("unseen", "jaxgrasp.perception.unseen:UnseenConfig", "unseen"),
    Section("verify", "jaxgrasp.sim.episode:VerifyConfig", "verify"),
    Section("sim", "jaxgrasp.sim.scene:SimConfig", "sim"),
    Section("sweep", "jaxgrasp.sweep:SweepConfig", "sweeps"),
)
_BY_NAME = {s.name: s for s in REGISTRY}
SECTIONS = tuple(_BY_NAME)
_TOP_LEVEL_EXTRA = ("description",)


def _section(name: str, where: str) -> Section:
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ConfigError(
            f"{where}: unknown section {name!r}; valid sections: {', '.join(SECTIONS)}"
        ) from None


def _default(name: str):
    return lambda: _BY_NAME[name].build({})


@dataclasses.dataclass(frozen=True)
class Config:
    """A whole configuration: one validated settings value per section (see :data:`REGISTRY`).

    Attributes:
      gripper: :class:`jaxgrasp.Gripper` (with its ``name``).
      search: :class:`jaxgrasp.Search` (with ``num_normals``).
      camera: :class:`jaxgrasp.perception.CameraConfig`.
      preprocess: :class:`jaxgrasp.perception.PreprocessConfig`.
      unseen: :class:`jaxgrasp.perception.UnseenConfig`.
      verify: :class:`jaxgrasp.sim.VerifyConfig`.
      sim: :class:`jaxgrasp.sim.SimConfig`.
      sweep: :class:`SweepConfig`.
      sources: the files and overrides merged, in order (for messages and records).
    """

    gripper: Any = dataclasses.field(default_factory=_default("gripper"))
    search: Any = dataclasses.field(default_factory=_default("search"))
    camera: Any = dataclasses.field(default_factory=_default("camera"))
    preprocess: Any = dataclasses.field(default_factory=_default("preprocess"))
    unseen: Any = dataclasses.field(default_factory=_default("unseen"))
    verify: Any = dataclasses.field(default_factory=_default("verify"))
    sim: Any = dataclasses.field(default_factory=_default("sim"))
    sweep: Any = dataclasses.field(default_factory=_default("sweep"))
    sources: tuple = ()

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested plain dict of every section, YAML names (``sources`` left out)."""
        return {name: settings.to_plain(getattr(self, name)) for name in SECTIONS}

    def to_yaml(self) -> str:
        """The configuration as YAML text (loads back to an equal Config)."""
        import yaml

        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    def with_overrides(self, overrides: Iterable[str]) -> "Config":
        """This configuration with dotted ``section.field=value`` overrides applied."""
        return apply_overrides(self, overrides)

    def gripper_value(self):
        """``self.gripper``: the :class:`jaxgrasp.Gripper`."""
        return self.gripper

    def search_value(self, angle_step_deg: float | None = None):
        """``self.search``, optionally at another axis increment [deg], with the simulated
        hand's finger thickness (``sim.finger_thickness``: the one declaration of the hand, so
        that the kernel's hand volume is the one the physics builds)."""
        s = self.search
        if self.sim is not None and s.finger_thickness != self.sim.finger_thickness:
            s = dataclasses.replace(s, finger_thickness=self.sim.finger_thickness)
        if angle_step_deg is None:
            return s
        return dataclasses.replace(s, angle_step=math.radians(float(angle_step_deg)))


assert tuple(f.name for f in dataclasses.fields(Config))[:-1] == SECTIONS


def section(name: str, **values):
    """One section's dataclass from YAML-named values over its defaults, as a preset would give
    them (errors are :class:`ConfigError` naming ``name.field``), e.g.
    ``section("search", angle_step_deg=15)``."""
    return _section(name, "section").build(values)


def field_info(name: str) -> dict[str, str]:
    """``{field: 'valid values and unit'}`` of a section, YAML names (``noise.sigma_a`` inside
    a nested setting)."""
    cls = _section(name, "field_info").cls
    return {row[0]: row[1] for row in settings.field_help(cls)}


def override_help(example: str = "search.angle_step_deg=15") -> str:
    """The ``--set`` help text of the commands (from the registry)."""
    return (f"dotted override SECTION.FIELD=VALUE (YAML value), e.g. --set {example}; sections: "
            f"{', '.join(SECTIONS)}; `jaxgrasp config --fields` lists every field with its unit and range")


def fields_help(names: Iterable[str] | None = None) -> str:
    """Every field of the given sections (default: all) with valid values, default and help:
    the text of ``jaxgrasp config --fields``."""
    lines = []
    for name in names or SECTIONS:
        sec = _section(name, "fields_help")
        lines.append(f"{name}:  ({sec.path.replace(':', '.')})")
        for key, desc, default, text in settings.field_help(sec.cls):
            default = _yaml_text(sec.defaults.get(key, default))
            lines.append(f"  {name}.{key} = {default}: {desc}" + (f"; {text}" if text else ""))
    return "\n".join(lines)


def _yaml_text(value) -> str:
    import yaml

    return yaml.safe_dump(value, default_flow_style=True, width=1000).strip().removesuffix("...").strip()


# --------------------------------------------------------------------------------------------
# files


def configs_dir() -> Path:
    """The ``configs/`` folder of presets (next to the package in a source checkout)."""
    here = Path(__file__).resolve().parent
    for cand in (here.parent / "configs", here / "configs", Path.cwd() / "configs"):
        if (cand / "default.yaml").is_file():
            return cand
    raise ConfigError(f"configs/default.yaml: not found next to the package ({here.parent})")


def list_presets() -> list[Path]:
    """Every ``*.yaml`` under :func:`configs_dir`, sorted."""
    return sorted(configs_dir().rglob("*.yaml"))


def resolve_preset(name, section: str | None = None) -> Path:
    """A preset path from a path or a name: ``grippers/lacquey_fetch``, ``lacquey_fetch`` (with
    ``section='gripper'``), ``configs/search/fast.yaml`` or an absolute path."""
    p = Path(str(name)).expanduser()
    cands = [p, p.with_suffix(".yaml")] if p.suffix not in (".yaml", ".yml") else [p]
    root = configs_dir()
    local = list(cands)
    folder = _BY_NAME[section].folder if section else None
    if folder:  # a section's own folder first: `verify: default` is configs/verify/default.yaml
        cands = [root / folder / c for c in local] + cands
    cands += [root / c for c in local]
    for c in cands:
        if c.is_file():
            return c
    sub = f" or configs/{folder}/" if folder else ""
    options = sorted(
        str(q.relative_to(root).with_suffix(""))
        for q in (root.rglob("*.yaml") if not folder else (root / folder).glob("*.yaml"))
    )
    raise ConfigError(
        f"{name}: no such preset (looked in configs/{sub}); available: {', '.join(options)}"
    )


_FLOAT = re.compile(r"""^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$""")
_YAML_LOADER = None


def _loader():
    """``yaml.SafeLoader`` read as YAML 1.2 in two places: ``1e-6`` (no decimal point) is a
    float, and only ``true`` / ``false`` are booleans (YAML 1.1 also reads ``on``, ``off``,
    ``yes``, ``no`` as booleans, so ``search.support=off`` would give False, not the choice)."""
    global _YAML_LOADER
    if _YAML_LOADER is None:
        import yaml

        class Loader(yaml.SafeLoader):
            pass

        bool_tag = "tag:yaml.org,2002:bool"
        Loader.yaml_implicit_resolvers = {
            k: [(tag, rx) for tag, rx in v if tag != bool_tag] for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
        Loader.add_implicit_resolver(bool_tag, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
        Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
        _YAML_LOADER = Loader
    return _YAML_LOADER


def _yaml(text: str):
    import yaml

    return yaml.load(text, Loader=_loader())  # noqa: S506 - a SafeLoader subclass


def load_yaml(path) -> dict[str, Any]:
    """Read one YAML file (safe loader) as a dict of sections; errors name the file."""
    import yaml

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        data = _yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{path}: invalid YAML{at} ({getattr(exc, 'problem', exc)})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must hold a mapping of sections ({', '.join(SECTIONS)}), got {type(data).__name__}")
    return data


def _merge_fields(base: dict, cls, value: Mapping, label: str, where: str) -> dict:
    """``base`` (YAML-named plain values of ``cls``) with ``value`` merged over it; nested
    settings merge field by field."""
    names = settings.yaml_names(cls)
    spec = settings.specs(cls)
    out = dict(base)
    for key, v in value.items():
        if key not in names:
            raise ConfigError(
                f"{where}: {label}.{key}: unknown field; valid fields of '{label}': {', '.join(names)}"
            )
        kind = spec[names[key]].kind
        if isinstance(kind, type) and dataclasses.is_dataclass(kind) and isinstance(v, Mapping):
            inner = out.get(key)
            inner = settings.to_plain(inner) if dataclasses.is_dataclass(inner) else dict(inner or {})
            v = _merge_fields(inner, kind, v, f"{label}.{key}", where)
        out[key] = v
    return out


def _merge_raw(base: dict, data: Mapping, where: str) -> dict:
    """Merge a file's (or override's) sections into ``base`` (a dict of plain section dicts)."""
    out = {k: dict(v) for k, v in base.items()}
    for key, value in data.items():
        if key in _TOP_LEVEL_EXTRA:
            continue
        sec = _section(key, where)
        if isinstance(value, str):  # a named preset of this section
            try:
                path = resolve_preset(value, key)
            except ConfigError as exc:
                raise ConfigError(f"{where}: {key}: {exc}") from None
            sub = load_yaml(path).get(key)
            if not isinstance(sub, dict):
                raise ConfigError(f"{path}: has no '{key}' section (referenced from {where})")
            out = _merge_raw(out, {key: sub}, str(path))
            continue
        if value is None:
            continue
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: {key}: must be a mapping of fields or a preset name, got {value!r}")
        out[key] = _merge_fields(out.get(key, {}), sec.cls, value, key, where)
    return out


def _build(raw: dict, sources: Iterable[str], where: str) -> Config:
    sections = {}
    for sec in REGISTRY:
        try:
            sections[sec.name] = sec.build(raw.get(sec.name, {}))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return Config(**sections, sources=tuple(sources))


def load_config(*presets, overrides: Iterable[str] = (), base: str | Path | None = "default") -> Config:
    """Load ``configs/default.yaml`` (``base``; None for the dataclass defaults), merge each
    preset (path or name under ``configs/``) over it in order, then the dotted overrides.

    Raises:
      ConfigError: naming the file or override, the field, and its valid range.
    """
    raw: dict = {name: {} for name in SECTIONS}
    sources: list[str] = []
    cfg = None
    for item in ([base] if base is not None else []) + list(presets):
        path = resolve_preset(item)
        raw = _merge_raw(raw, load_yaml(path), str(path))
        sources.append(str(path))
        cfg = _build(raw, sources, str(path))  # each file checked on its own merged state
    if cfg is None:
        cfg = _build(raw, sources, "defaults")
    return apply_overrides(cfg, overrides)


def parse_override(text: str) -> tuple[str, str | None, Any]:
    """``'search.angle_step_deg=10'`` -> ``('search', 'angle_step_deg', 10)``.

    The value is read as YAML (``10``, ``1e-6``, ``true``, ``null``, ``[0.03, 0.04]``);
    ``gripper=NAME`` (no field) names a preset of that section: ``('gripper', None, 'NAME')``;
    ``camera.noise.sigma_b=0.001`` sets a field of a nested setting: ``('camera',
    'noise.sigma_b', 0.001)``.
    """
    import yaml

    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"override {text!r}: must look like section.field=value (e.g. search.angle_step_deg=10)")
    key, _, value_text = text.partition("=")
    key = key.strip()
    try:
        value = _yaml(value_text) if value_text.strip() else None
    except yaml.YAMLError:
        raise ConfigError(f"override {text!r}: value {value_text!r} is not valid YAML") from None
    parts = key.split(".")
    if not all(parts):
        raise ConfigError(f"override {text!r}: key must be section.field, e.g. search.angle_step_deg")
    _section(parts[0], f"override {text!r}")
    if len(parts) == 1:
        if not isinstance(value, str):
            raise ConfigError(f"override {text!r}: {parts[0]}=VALUE must name a preset; use {parts[0]}.FIELD=VALUE for a field")
        return parts[0], None, value
    return parts[0], ".".join(parts[1:]), value


def apply_overrides(cfg: Config, overrides: Iterable[str]) -> Config:
    """``cfg`` with dotted overrides applied in order (each validated; errors name it)."""
    if isinstance(overrides, str):
        overrides = [overrides]
    raw = cfg.to_dict()
    sources = list(cfg.sources)
    for text in overrides:
        name, fld, value = parse_override(text)
        where = f"override {text!r}"
        if fld is None:
            data = {name: value}
        else:
            for part in reversed(fld.split(".")):
                value = {part: value}
            data = {name: value}
        raw = _merge_raw(raw, data, where)
        sources.append(where)
        cfg = _build(raw, sources, where)
    return cfg
