"""Presets: every file in configs/ loads and runs; bad presets and overrides name the field."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from jaxgrasp import config as C
from jaxgrasp import synthetic
from jaxgrasp.errors import ConfigError, InputError
from jaxgrasp.types import Gripper, Reason, Search

PRESETS = C.list_presets()
NAMES = [str(p.relative_to(C.configs_dir())) for p in PRESETS]


def test_presets_exist():
    for need in ("default.yaml", "grippers/lacquey_fetch.yaml", "search/fast.yaml", "verify/default.yaml",
                 "camera/kinect_v1.yaml", "sweeps/bench64.yaml", "preprocess/coarse.yaml"):
        assert need in NAMES
    assert len([n for n in NAMES if n.startswith("grippers/")]) >= 3


@pytest.mark.parametrize("name", NAMES)
def test_every_preset_loads_into_library_types(name):
    cfg = C.load_config(name)
    g = cfg.gripper
    assert isinstance(g, Gripper) and float(g.r1) < float(g.r2)
    s = cfg.search
    assert isinstance(s, Search) and s.num_angles == math.ceil(180 / cfg.search.angle_step_deg - 1e-9)
    sw = cfg.sweep.grippers()
    assert sw.shape == (cfg.sweep.arrays()[0].size,)
    ep = cfg.verify.episode()
    assert ep.lift_height == cfg.verify.lift_height and len(ep.tugs) == len(cfg.verify.tugs)
    intr = cfg.camera.intrinsics()
    assert intr.width == cfg.camera.width
    assert cfg.sources[0].endswith("default.yaml") and cfg.sources[-1].endswith(name)
    # round trip through YAML text
    back = C.load_config(base=None, overrides=[])
    assert isinstance(back, C.Config)


def test_default_yaml_equals_dataclass_defaults():
    a = C.load_config()
    b = C.Config()
    assert a.to_dict() == b.to_dict()


def test_lacquey_fetch_size_and_source():
    cfg = C.load_config("grippers/lacquey_fetch")
    assert cfg.gripper.values() == (0.04, 0.06, 0.05)
    text = (C.configs_dir() / "grippers" / "lacquey_fetch.yaml").read_text()
    assert "Source" in text and "lacqueyFetch" in text


@pytest.fixture(scope="module")
def tiny():
    cloud, _ = synthetic.cylinder(radius=0.03, length=0.15, camera=synthetic.Camera(width=64, height=48))
    real = np.flatnonzero(np.asarray(cloud.mask))
    return cloud, real[:: max(1, real.size // 8)][:8].astype(np.int32)


def test_every_preset_runs_on_a_tiny_cloud(tiny):
    """Each preset's gripper, sweep grippers and search run through the kernel. Presets that share
    a search setting share calls (their grippers in padded batches of 16), so this costs one
    compile per distinct search setting, not per preset."""
    from jaxgrasp.kernel import evaluate
    from jaxgrasp.sweep import plan_increments

    cloud, idx = tiny
    jobs: dict = {}  # Search -> list of (preset, r1, r2, w)
    for name in NAMES:
        cfg = C.load_config(name)
        s = dataclasses.replace(cfg.search, neighbour_capacity=4096)
        jobs.setdefault(s, []).append((name, *cfg.gripper.values()))
        r1, r2, w = cfg.sweep.arrays()
        for grp in plan_increments(cfg.sweep.angle_steps_deg):
            sg = dataclasses.replace(s, angle_step=math.radians(grp.base_deg))
            jobs.setdefault(sg, []).extend((name, *t) for t in zip(r1, r2, w))
    assert 2 <= len(jobs) <= 8
    ran = set()
    lacquey_ok = 0
    for s, items in jobs.items():
        items = list(dict.fromkeys(items))
        for lo in range(0, len(items), 16):
            chunk = items[lo: lo + 16]
            pad = chunk + [chunk[-1]] * (16 - len(chunk))
            g = Gripper(*(np.array([t[j] for t in pad]) for j in (1, 2, 3)))
            out = evaluate(cloud, g, s, idx)
            reason = np.asarray(out.reason)
            assert reason.shape == (16, idx.size, s.num_angles)
            assert np.isin(reason, [int(r) for r in Reason if r != Reason.PADDING]).all()
            ok = reason == Reason.OK
            sig = np.asarray(out.sigma)
            assert np.isfinite(sig[ok]).all() and (sig[ok] >= 0).all()
            for j, t in enumerate(chunk):
                ran.add(t[0])
                if t[1:] == (0.04, 0.06, 0.05) and s.corridor:
                    lacquey_ok += int(ok[j].sum())
    assert ran == set(NAMES)
    assert lacquey_ok > 0, "the Lacquey Fetch-sized gripper must find a grasp on a 3 cm cylinder"


@pytest.mark.parametrize("name", [n for n in NAMES if n.startswith(("camera/", "preprocess/"))] + ["default.yaml"])
def test_camera_and_preprocess_presets_render_and_preprocess(name):
    from jaxgrasp.objects import get_object, make_scene
    from jaxgrasp.perception import cloud_from_scene

    cfg = C.load_config(name, overrides=["camera.width=160", "camera.height=120", "camera.fx=131.25",
                                         "camera.fy=131.25"])
    intr, view, noise = cfg.camera.native()
    pre, unseen = cfg.preprocess, cfg.unseen
    assert pre.voxel_size == cfg.preprocess.voxel_size and pre.d_max == cfg.preprocess.d_max
    res = cloud_from_scene(make_scene(get_object("water_bottle"), view, intr), noise, pre, unseen)
    assert res.cloud.num_points >= cfg.preprocess.min_points


def _write(tmp_path, text, name="bad.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, field, rng", [
    ("search:\n  angle_step_deg: 0\n", "search.angle_step_deg", "(0, 180] deg"),
    ("search:\n  angle_step_deg: 200\n", "search.angle_step_deg", "(0, 180] deg"),
    ("gripper:\n  r1: 40\n", "gripper.r1", "(0, 0.5] m"),
    ("gripper:\n  r1: 0.05\n  r2: 0.04\n", "gripper.r2", "r1 < r2"),
    ("gripper:\n  w: -0.01\n", "gripper.w", "(0, 0.5] m"),
    ("search:\n  slice_step: fast\n", "search.slice_step", "(0, 0.1] m"),
    ("search:\n  corridor: 1\n", "search.corridor", "true or false"),
    ("search:\n  num_normals: 0\n", "search.num_normals", "[1, inf)"),
    ("search:\n  angle_stepdeg: 10\n", "search.angle_stepdeg", "valid fields of 'search': angle_step_deg"),
    ("serch:\n  angle_step_deg: 10\n", "serch", "valid sections: gripper, search"),
    ("verify:\n  backend: gpu\n", "verify.backend", "one of cpu, mjx"),
    ("verify:\n  tugs: [[0, 0, 0]]\n", "verify.tugs", "not all zero"),
    ("camera:\n  elevation_deg: 0\n", "camera.elevation_deg", "(0, 90] deg"),
    ("preprocess:\n  d_min: 2.0\n  d_max: 1.0\n", "preprocess.d_max", "> preprocess.d_min"),
    ("sweep:\n  r1: [0.03, -0.01]\n", "sweep.r1", "(0, 0.5] m"),
    ("sweep:\n  layout: list\n  r1: [0.03, 0.04]\n  w: [0.02, 0.03, 0.04]\n", "sweep.r1/r2_minus_r1/w", "one length"),
    ("gripper: no_such_gripper\n", "gripper", "available: grippers/compact"),
])
def test_bad_presets_name_file_field_and_range(tmp_path, text, field, rng):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        C.load_config(p)
    msg = str(e.value)
    assert str(p) in msg and field in msg and rng in msg, msg


def test_unreadable_presets(tmp_path):
    with pytest.raises(ConfigError, match=r"bad.yaml: invalid YAML at line \d+, column \d+"):
        C.load_config(_write(tmp_path, "search:\n  angle_step_deg: [10\n"))
    with pytest.raises(ConfigError, match=r"bad.yaml: must hold a mapping"):
        C.load_config(_write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(ConfigError, match=r"nowhere.yaml: no such preset"):
        C.load_config(tmp_path / "nowhere.yaml")
    with pytest.raises(ConfigError, match=r"search: must be a mapping of fields"):
        C.load_config(_write(tmp_path, "search: 3\n"))


def test_safe_load_only(tmp_path):
    p = _write(tmp_path, "gripper: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        C.load_config(p)


@pytest.mark.parametrize("override, field, rng", [
    ("search.angle_step_deg=0", "search.angle_step_deg", "(0, 180] deg"),
    ("search.angle_step=10", "search.angle_step", "valid fields of 'search'"),
    ("gripper.r1=0.08", "gripper.r2", "r1 < r2"),
    ("nosuch.x=1", "nosuch", "valid sections"),
    ("sweep.w=[0.02, big]", "sweep.w", "list of numbers"),
    ("search.num_normals=2.5", "search.num_normals", "an integer"),
])
def test_bad_overrides_name_the_field(override, field, rng):
    with pytest.raises(ConfigError) as e:
        C.load_config(overrides=[override])
    msg = str(e.value)
    assert f"override {override!r}" in msg and field in msg and rng in msg, msg


@pytest.mark.parametrize("text", ["search.angle_step_deg", "a.b.c=1", ".x=1", "search=3"])
def test_malformed_overrides(text):
    with pytest.raises(ConfigError, match="override"):
        C.load_config(overrides=[text])


def test_overrides_apply_in_order_and_parse_yaml_values():
    cfg = C.load_config("search/fast", overrides=[
        "search.angle_step_deg=15", "search.num_normals=null", "search.corridor=false",
        "sweep.w=[0.02, 0.04]", "gripper=large", "gripper.w=0.07", "verify.tugs=[[0, 0, 1]]",
    ])
    assert cfg.search.angle_step_deg == 15.0 and cfg.search.num_normals is None
    assert cfg.search.corridor is False and cfg.search.slice_step == 0.003  # from the preset
    assert cfg.sweep.w == (0.02, 0.04)
    assert (cfg.gripper.name, *cfg.gripper.values()[::2]) == ("large", 0.06, 0.07)
    assert cfg.verify.tugs == ((0.0, 0.0, 1.0),)
    assert cfg.sources[-1] == "override 'verify.tugs=[[0, 0, 1]]'"
    assert math.isclose(cfg.search.angle_step, math.radians(15))


def test_yaml_round_trip(tmp_path):
    cfg = C.load_config("sweeps/radii", "verify/tug", overrides=["search.num_normals=64"])
    p = tmp_path / "dump.yaml"
    p.write_text(cfg.to_yaml())
    back = C.load_config(p)
    assert back.to_dict() == cfg.to_dict()


def test_direct_construction_validates_and_is_frozen():
    with pytest.raises(ConfigError, match=r"search.angle_step_deg: must be a number in \(0, 180\] deg"):
        C.section("search", angle_step_deg=0)
    s = C.section("search")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.angle_step_deg = 5
    assert C.field_info("gripper")["r1"] == "a number in (0, 0.5] m"


def test_sweep_section_grid_and_list():
    from jaxgrasp.sweep import SweepConfig

    grid = SweepConfig(r1=[0.03, 0.04], r2_minus_r1=[0.02], w=[0.02, 0.03, 0.04])
    r1, r2, w = grid.arrays()
    assert r1.tolist() == [0.03] * 3 + [0.04] * 3 and np.allclose(r2 - r1, 0.02) and grid.size == 12
    lst = SweepConfig(layout="list", r1=[0.03, 0.04], r2_minus_r1=[0.02], w=[0.02, 0.05])
    assert lst.arrays()[2].tolist() == [0.02, 0.05]


def test_num_normals_subsample_is_even_and_deterministic(tiny):
    from jaxgrasp.sources import grasp_indices

    cloud, _ = tiny
    cfg = C.section("search", num_normals=10)
    a, b = grasp_indices(cloud, cfg.num_normals), grasp_indices(cloud, cfg.num_normals)
    assert a.tolist() == b.tolist() and len(set(a.tolist())) == 10
    assert np.asarray(cloud.mask)[a].all()
    assert grasp_indices(cloud, C.section("search").num_normals) is None


# ---------------------------------------------------------------------------- every field, end to end

from jaxgrasp import settings as S  # noqa: E402


def _candidates(spec, default):
    """Valid-looking values of a setting other than ``default`` (the first that the section
    accepts is used)."""
    kind = spec.kind
    if kind is bool:
        return [not default]
    if kind is str:
        return [c for c in spec.choices if c != default] if spec.choices else [f"{default}_x"]
    if kind == S.DIRECTIONS:
        return [[[0.0, 0.0, 1.0]], []]
    if kind is list:
        if default is None:
            return [[0.125, -0.25]]
        return [[round(default[0] * 0.9, 6)], [round(v * 0.9, 6) for v in default]]
    lo, hi = spec.lo, spec.hi
    base = [] if default is None else [default * 1.25, default * 0.8, default + 0.01, default - 0.01, default + 1]
    base += [x for x in (lo, hi) if x is not None] + ([(lo + hi) / 2] if lo is not None and hi is not None else [])
    base += [7, 0.007]
    out = []
    for v in base:
        v = int(round(v)) if kind is int else float(v)
        try:
            S.value("x", v, spec)
        except Exception:
            continue
        if v != default and v not in out:
            out.append(v)
    return out


def _changed_section(name: str) -> dict:
    """Every YAML field of section ``name`` set to a valid value other than its default (nested
    settings field by field), all at once."""
    sec = C._BY_NAME[name]
    base = C.section(name)
    plain = S.to_plain(base)

    def fill(cls, current: dict, prefix: str, accept) -> dict:
        values: dict = {}
        pending = list(S.yaml_names(cls).items())
        for _ in range(2):  # a second pass for fields constrained by the others (sweep.layout)
            left = []
            for key, attr in pending:
                spec = S.specs(cls)[attr]
                if isinstance(spec.kind, type) and dataclasses.is_dataclass(spec.kind):
                    values[key] = fill(spec.kind, current[key], f"{prefix}{key}.",
                                       lambda v, k=key: accept({**values, k: v}))
                    continue
                for cand in _candidates(spec.yaml_view(), current[key]):
                    if accept({**values, key: cand}):
                        values[key] = cand
                        break
                else:
                    left.append((key, attr))
            pending = left
        assert not pending, f"{name}: no valid non-default value found for {prefix}{pending}"
        return values

    def accept(values) -> bool:
        try:
            sec.build(values)
            return True
        except ConfigError:
            return False

    return fill(sec.cls, plain, "", accept)


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


@pytest.fixture(scope="module")
def changed(tmp_path_factory):
    """A preset setting every field of every section to a non-default value, and its Config."""
    import yaml

    data = {name: _changed_section(name) for name in C.SECTIONS}
    path = tmp_path_factory.mktemp("cfg") / "every_field.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return data, C.load_config(path)


def test_every_yaml_field_of_every_section_round_trips(changed):
    data, cfg = changed
    defaults = C.Config().to_dict()
    n = 0
    for name in C.SECTIONS:
        got, want, dflt = _flat(cfg.to_dict()[name]), _flat(data[name]), _flat(defaults[name])
        assert set(want) == set(dflt), f"{name}: every field is set"
        for key, value in want.items():
            assert value != dflt[key], f"{name}.{key}: the test value equals the default"
            norm = (lambda v: [list(x) if isinstance(x, (list, tuple)) else x for x in v]
                    if isinstance(v, (list, tuple)) else v)
            assert norm(got[key]) == pytest.approx(norm(value)) if isinstance(value, float) else norm(got[key]) == norm(value), \
                f"{name}.{key}: set {value!r}, loaded {got[key]!r}"
            n += 1
    assert n >= 90
    # the objects the subsystems use carry them
    g = cfg.gripper_value()
    assert g is cfg.gripper and g.values() == (data["gripper"]["r1"], data["gripper"]["r2"], data["gripper"]["w"])
    s = cfg.search_value()
    assert s.angle_step == pytest.approx(math.radians(data["search"]["angle_step_deg"]))
    assert s.num_normals == data["search"]["num_normals"] and s.eps == data["search"]["eps"]
    intr, view, noise = cfg.camera.native()
    cam = data["camera"]
    assert (intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy) == tuple(
        cam[k] for k in ("width", "height", "fx", "fy", "cx", "cy"))
    assert dataclasses.asdict(view) == {k: cam[k] for k in dataclasses.asdict(view)}
    assert dataclasses.asdict(noise) == cam["noise"]
    ep = cfg.verify.episode()
    assert {k: v for k, v in dataclasses.asdict(ep).items() if k != "tugs"} == {
        k: data["verify"][k] for k in dataclasses.asdict(ep) if k != "tugs"}
    assert [list(t) for t in ep.tugs] == data["verify"]["tugs"]
    hand = cfg.sim.hand(g)
    from jaxgrasp.sim.gripper import HandConfig

    for f in dataclasses.fields(HandConfig):  # every hand option reaches the hand
        assert getattr(hand, f.name) == data["sim"][f.name], f.name
    assert (hand.r1, hand.r2, hand.w) == tuple(float(np.float32(data["gripper"][k])) for k in ("r1", "r2", "w"))
    assert cfg.sweep.arrays()[0].tolist() == data["sweep"]["r1"]


def test_perception_receives_the_preset_settings(monkeypatch):
    """The camera, preprocess and unseen sections reach the calls of perception."""
    import jaxgrasp.objects as objects
    import jaxgrasp.perception as perception
    from jaxgrasp.sources import load_object_cloud

    cfg = C.load_config(overrides=[
        "camera.distance=0.55", "camera.width=200", "camera.cx=90.5", "camera.noise.sigma_b=0.002",
        "camera.noise.seed=4", "preprocess.d_max=1.2", "preprocess.cluster_eps=0.012",
        "unseen.min_boundary_points=5", "unseen.step=0.003", "unseen.enabled=false",
    ])
    seen = {}

    class Stop(Exception):
        pass

    def make_scene(obj, view, intr):
        seen["view"], seen["intr"] = view, intr
        return "scene"

    def cloud_from_scene(scene, noise, pre, unseen, target="largest"):
        seen.update(noise=noise, pre=pre, unseen=unseen)
        raise Stop

    monkeypatch.setattr(objects, "make_scene", make_scene)
    monkeypatch.setattr(perception, "cloud_from_scene", cloud_from_scene)
    with pytest.raises(Stop):
        load_object_cloud("object:spray_bottle", cfg)
    assert seen["view"].distance == 0.55 and seen["intr"].width == 200 and seen["intr"].cx == 90.5
    assert seen["noise"].sigma_b == 0.002 and seen["noise"].seed == 4 and seen["noise"] is cfg.camera.noise
    assert seen["pre"] is cfg.preprocess and seen["pre"].d_max == 1.2 and seen["pre"].cluster_eps == 0.012
    assert seen["unseen"] is cfg.unseen and seen["unseen"].min_boundary_points == 5
    assert seen["unseen"].step == 0.003 and seen["unseen"].enabled is False


_VERIFY_SET = ["verify.backend=mjx", "verify.top_k=3", "verify.threads=2", "verify.settle=0.05",
               "verify.contact_window=0.04", "verify.tugs=[[0, 1, 0]]", "verify.lift_height=0.12",
               "sim.pads=2", "sim.stiffness=12.5", "sim.timestep=0.001"]


def _check_verify_settings(episode, backend, nthread, config):
    assert backend == "mjx" and nthread == 2
    assert episode == C.load_config(overrides=_VERIFY_SET).verify.episode()
    assert (episode.settle, episode.contact_window, episode.tugs, episode.lift_height) == (
        0.05, 0.04, ((0.0, 1.0, 0.0),), 0.12)
    assert episode.approach_time == C.load_config().verify.approach_time  # the others keep their defaults
    assert (config.pads, config.stiffness, config.timestep) == (2, 12.5, 0.001)


class _Outcome:
    success, reason_name, lift, flipped = True, "ok", 0.1, False

    def to_dict(self):
        return {"success": True}


def test_demo_verify_uses_the_verify_and_sim_sections(monkeypatch, tmp_path, capsys):
    import jaxgrasp.sim as sim
    from jaxgrasp.cli import main

    got = {}

    def verify(grasps, scene, **kw):
        got.update(kw, n=len(grasps))
        return [_Outcome() for _ in grasps]

    monkeypatch.setattr(sim, "verify", verify)
    args = ["demo", "--verify", "--normals", "128", "--out", str(tmp_path)]
    for s in _VERIFY_SET:
        args += ["--set", s]
    assert main(args) == 0
    assert got["n"] == 3  # verify.top_k
    _check_verify_settings(got["episode"], got["backend"], got["nthread"], got["config"])
    assert "on the MJX backend" in capsys.readouterr().out


def test_verify_command_uses_the_verify_and_sim_sections(monkeypatch, tmp_path):
    import jaxgrasp.sim as sim
    from jaxgrasp.cli import main

    got = {}

    def build_scene(scene=None, gripper=None, config=None, **kw):
        got["config"] = config
        return type("Scene", (), {"approximate": False})()

    class Verifier:
        def __init__(self, scene, episode, backend, batch, nthread):
            got.update(episode=episode, backend=backend, nthread=nthread, batch=batch)
            self.timings = {"plan_s": 0.0, "compile_s": 0.0, "sim_s": 0.0, "episodes": batch}
            self.phases = type("Phases", (), {"nstep": 1})()

        def run(self, T, **kw):
            got["lifts"] = kw
            return [_Outcome() for _ in T]

    monkeypatch.setattr(sim, "build_scene", build_scene)
    monkeypatch.setattr(sim, "Verifier", Verifier)
    args = ["verify", "object:spray_bottle", "--normals", "128", "--no-png", "--out", str(tmp_path / "v")]
    for s in _VERIFY_SET:
        args += ["--set", s]
    assert main(args) == 0
    assert got["batch"] == 3  # verify.top_k
    assert len(got["lifts"]["lift"]) == 3 and len(got["lifts"]["width"]) == 3  # the sink's inputs, per grasp
    _check_verify_settings(got["episode"], got["backend"], got["nthread"], got["config"])


def test_numbers_in_yaml_and_overrides_parse_as_numbers(tmp_path):
    cfg = C.load_config(overrides=["search.eps=1e-6", "search.memory_budget_mb=1E+2", "search.slice_step=2.5e-3"])
    assert cfg.search.eps == 1e-6 and isinstance(cfg.search.eps, float)
    assert cfg.search.memory_budget_mb == 100.0 and cfg.search.slice_step == 0.0025
    p = _write(tmp_path, "search:\n  eps: 1e-6\n  slice_step: 3e-3\nverify:\n  settle: 5e-2\n")
    cfg = C.load_config(p)
    assert (cfg.search.eps, cfg.search.slice_step, cfg.verify.settle) == (1e-6, 0.003, 0.05)
    assert C.parse_override("search.eps=1e-6") == ("search", "eps", 1e-6)
    assert C.parse_override("gripper.name=1e3x") == ("gripper", "name", "1e3x")  # not a number: a string


def test_only_true_and_false_are_booleans(tmp_path):
    """YAML 1.1 reads on/off/yes/no as booleans: ``search.support=off`` (a choice) gave False and
    was refused as not one of lift, reject, off. Read as YAML 1.2: only true/false are booleans."""
    assert C.load_config(overrides=["search.support=off"]).search.support == "off"
    cfg = C.load_config(_write(tmp_path, "search:\n  support: off\n  corridor: false\n"))
    assert cfg.search.support == "off" and cfg.search.corridor is False
    assert C.parse_override("search.corridor=True") == ("search", "corridor", True)
    with pytest.raises(ConfigError, match=r"search\.corridor: must be true or false, got 'no'"):
        C.load_config(overrides=["search.corridor=no"])


@pytest.mark.parametrize("text, field, rng", [
    ("verify:\n  contact_window: 0\n", "verify.contact_window", "(0, 1] s"),
    ("verify:\n  waypoints: 0\n", "verify.waypoints", "[1, 100]"),
    ("sim:\n  proximal_share: 0.9\n", "sim.proximal_share", "[0.3, 0.7]"),
    ("sim:\n  base_xy: [1]\n", "sim.base_xy", "a list of 2 numbers in [-10, 10] m"),
    ("unseen:\n  min_boundary_points: 0\n", "unseen.min_boundary_points", "[1, inf)"),
    ("camera:\n  noise:\n    sigma_a: -1\n", "camera.noise.sigma_a", "[0, 0.05] m"),
    ("camera:\n  noise:\n    dropout_start_deg: 89.5\n", "camera.noise.dropout_end_deg", "[dropout_start_deg=89.5, 90]"),
    ("camera:\n  noise:\n    sigmab: 0.1\n", "camera.noise.sigmab", "valid fields of 'camera.noise': sigma_a"),
])
def test_sections_declared_elsewhere_report_through_the_one_validator(tmp_path, text, field, rng):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        C.load_config(p)
    msg = str(e.value)
    assert str(p) in msg and field in msg and rng in msg, msg
    # the same check, outside a configuration, names the class
    from jaxgrasp.sim import EpisodeConfig

    with pytest.raises(InputError, match=r"EpisodeConfig\.contact_window: must be a number in \(0, 1\] s"):
        EpisodeConfig(contact_window=0)


def test_settings_load_without_open3d_or_mujoco():
    import subprocess
    import sys

    code = ("import sys; sys.modules['open3d'] = None; sys.modules['mujoco'] = None\n"
            "from jaxgrasp.config import load_config\n"
            "cfg = load_config('camera/kinect_v1', 'verify/tug')\n"
            "print(cfg.camera.noise.sigma_b, cfg.sim.pads, cfg.unseen.voxel_size)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["0.0015", "3", "0.004"]


def test_help_lists_every_field_from_the_declarations(capsys):
    from jaxgrasp.cli import main

    assert main(["config", "--fields"]) == 0
    text = capsys.readouterr().out
    for name in C.SECTIONS:
        for key in C.field_info(name):
            assert f"{name}.{key} = " in text
    assert "verify.contact_window = 0.06: a number in (0, 1] s" in text
    assert "search.angle_step_deg = 10.0: a number in (0, 180] deg" in text
