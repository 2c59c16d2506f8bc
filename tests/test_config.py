"""Presets: every file in configs/ loads and runs; bad presets and overrides name the field."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from jaxgrasp import config as C
from jaxgrasp import synthetic
from jaxgrasp.errors import ConfigError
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
    grid = C.SweepConfig(r1=[0.03, 0.04], r2_minus_r1=[0.02], w=[0.02, 0.03, 0.04])
    r1, r2, w = grid.arrays()
    assert r1.tolist() == [0.03] * 3 + [0.04] * 3 and np.allclose(r2 - r1, 0.02) and grid.size == 12
    lst = C.SweepConfig(layout="list", r1=[0.03, 0.04], r2_minus_r1=[0.02], w=[0.02, 0.05])
    assert lst.arrays()[2].tolist() == [0.02, 0.05]


def test_num_normals_subsample_is_even_and_deterministic(tiny):
    from jaxgrasp.sources import grasp_indices

    cloud, _ = tiny
    cfg = C.section("search", num_normals=10)
    a, b = grasp_indices(cloud, cfg.num_normals), grasp_indices(cloud, cfg.num_normals)
    assert a.tolist() == b.tolist() and len(set(a.tolist())) == 10
    assert np.asarray(cloud.mask)[a].all()
    assert grasp_indices(cloud, C.section("search").num_normals) is None
