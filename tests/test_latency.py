"""Time to first grasp: the program cache (jaxgrasp.programs), the Planner, coarse padding,
several files per ``jaxgrasp plan``, the reachability walk and ``bench --latency``."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from jaxgrasp import Planner, Search, kernel, programs, select, synthetic
from jaxgrasp.cli import main
from jaxgrasp.config import load_config
from jaxgrasp.planner import coarse_padding

FAST = ["search.angle_step_deg=30", "preprocess.voxel_size=0.003"]


def _same(a, b):
    for name in ("reason", "sigma", "centre", "n_grasped", "width"):
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.shape == y.shape and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name


@pytest.fixture(scope="module")
def sphere():
    cloud, _ = synthetic.sphere()
    return cloud


def test_coarse_padding_pads_to_powers_of_two_and_keeps_results(sphere):
    c = coarse_padding(sphere)
    n, u = c.points.shape[0], c.unseen.shape[0]
    assert n & (n - 1) == 0 and u & (u - 1) == 0 and n >= 256 and u >= 256
    assert n >= sphere.points.shape[0] and u >= sphere.unseen.shape[0]
    assert c.num_points == sphere.num_points and c.num_unseen == sphere.num_unseen
    assert coarse_padding(c) is c  # already coarse: the same object
    g, s = load_config().gripper_value(), Search.from_degrees(30.0)
    idx = np.arange(0, sphere.num_points, 7, dtype=np.int32)
    _same(kernel.evaluate(sphere, g, s, idx), kernel.evaluate(c, g, s, idx))


def test_program_cache_gives_the_same_candidates_and_reloads_in_a_fresh_process(sphere, tmp_path):
    g, s = load_config().gripper_value(), Search.from_degrees(30.0)
    idx = np.arange(0, sphere.num_points, 5, dtype=np.int32)
    plain = kernel.evaluate(sphere, g, s, idx)
    folder = tmp_path / "cache"
    before = programs.stats()
    programs.enable(folder)
    try:
        cached = kernel.evaluate(sphere, g, s, idx)
        again = kernel.evaluate(sphere, g, s, idx)
    finally:
        programs.disable()
    after = programs.stats()
    _same(plain, cached)
    _same(plain, again)
    assert after["exported"] > before["exported"] and after["memory"] > before["memory"]
    files = list((folder / "programs").glob("*.jaxexport"))
    assert files and (folder / "xla").is_dir()
    # a fresh process loads the exported programs (no tracing) and finds the same candidates
    np.save(tmp_path / "reason.npy", np.asarray(plain.reason))
    code = (
        "import numpy as np; from jaxgrasp import programs, kernel, synthetic, Search; "
        "from jaxgrasp.config import load_config; "
        f"programs.enable({str(folder)!r}); cloud, _ = synthetic.sphere(); "
        f"c = kernel.evaluate(cloud, load_config().gripper_value(), Search.from_degrees(30.0), "
        f"np.arange(0, cloud.num_points, 5, dtype=np.int32)); "
        f"assert np.array_equal(np.asarray(c.reason), np.load({str(tmp_path / 'reason.npy')!r})); "
        "print(programs.stats())"
    )
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=1")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    stats = eval(res.stdout.strip().splitlines()[-1])  # noqa: S307 - our own dict literal
    assert stats["loaded"] >= 1 and stats["exported"] == 0, stats


def test_program_key_depends_on_statics_shapes_and_source():
    a = (np.zeros((4, 3), np.float32),)
    k = programs.program_key("f", {"x": 1}, a)
    assert k == programs.program_key("f", {"x": 1}, a)
    assert k != programs.program_key("f", {"x": 2}, a)
    assert k != programs.program_key("f", {"x": 1}, (np.zeros((8, 3), np.float32),))
    assert k != programs.program_key("f", {"x": 1}, (np.zeros((4, 3), np.float64),))
    assert k != programs.program_key("g", {"x": 1}, a)


def test_enable_refuses_an_unwritable_folder(tmp_path):
    from jaxgrasp.errors import InputError

    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    with pytest.raises(InputError, match="cache folder .*file.txt.*cannot be written.*--no-cache"):
        programs.enable(blocker / "sub")
    assert programs.enabled_dir() is None


def test_disable_stops_both_caches(tmp_path):
    """After programs.disable() jax's persistent compilation cache is off too: a later compile
    writes nothing to the folder (a test that turned the CLI's cache on leaves no cache behind)."""
    import jax
    import jax.numpy as jnp

    programs.enable(tmp_path)
    jax.jit(lambda x: x * 7.0 + 2.0)(jnp.ones(5)).block_until_ready()
    before = sorted(p.name for p in (tmp_path / "xla").iterdir())
    assert before
    programs.disable()
    assert jax.config.jax_compilation_cache_dir is None and programs.enabled_dir() is None
    jax.jit(lambda x: x * 11.0 - 3.0)(jnp.ones(5)).block_until_ready()
    assert sorted(p.name for p in (tmp_path / "xla").iterdir()) == before


def test_xla_cache_moves_only_jax_cache(tmp_path):
    """programs.xla_cache points jax's persistent cache at a folder (compiles are written there)
    without turning the exported-program cache on; the test run's folder is put back after."""
    import jax
    import jax.numpy as jnp

    programs.xla_cache(tmp_path / "x")
    assert jax.config.jax_compilation_cache_dir == str(tmp_path / "x") and programs.enabled_dir() is None
    jax.jit(lambda x: x * 13.0 + 5.0)(jnp.ones(3)).block_until_ready()
    assert any((tmp_path / "x").iterdir())


def test_planner_plans_clouds_and_files_repeatedly(tmp_path):
    cfg = load_config(overrides=FAST)
    planner = Planner(cfg, num_normals=24, top_k=3)
    cloud, _ = synthetic.default_scene()
    first = planner.plan(cloud)
    second = planner.plan(cloud)
    assert first.grasp is not None and len(first.grasps) == 3
    _same(first.candidates, second.candidates)
    assert first.grasp.index == second.grasp.index
    assert set(first.seconds) == {"perception", "kernel", "select", "total"}
    # the same result as the library path on the padded cloud
    c = kernel.evaluate(first.cloud, cfg.gripper_value(), cfg.search_value(), first.indices)
    assert select.best(c, search=cfg.search_value(), centre=select.reference(first.cloud)).index == first.grasp.index
    rec = first.to_dict(cfg)
    assert rec["grasp"]["index"] == list(first.grasp.index) and sum(rec["reasons"].values()) == 24 * 6
    from jaxgrasp.errors import InputError

    with pytest.raises(InputError, match="top_k"):
        planner.plan(cloud, top_k=0)
    with pytest.raises(InputError, match="--normals"):
        Planner(cfg, num_normals=0)


def test_reachability_walk_is_the_same_with_a_small_first_batch():
    cfg = load_config(overrides=FAST)
    planner = Planner(cfg, num_normals=200)
    r = planner.plan("object:soda_can")
    assert r.arm is not None
    c = r.candidates
    reason = np.asarray(c.reason).copy()
    reason[reason == 9] = 0  # un-mark: walk again from the kernel's reasons
    import dataclasses

    c = dataclasses.replace(c, reason=reason)
    order_all, _ = select.reachable_ranking(c, r.arm, None, search=planner.search, centre=r.centre)
    order_1, _ = select.reachable_ranking(c, r.arm, 1, search=planner.search, centre=r.centre)
    order_3, _ = select.reachable_ranking(c, r.arm, 3, chunk=16, search=planner.search, centre=r.centre)
    assert order_all.size >= 3
    assert np.array_equal(order_1, order_all[:1]) and np.array_equal(order_3, order_all[:3])


def test_plan_several_files_in_one_process(tmp_path, capsys):
    a, b = synthetic.sphere()[0], synthetic.box()[0]
    a.save(tmp_path / "a.npz")
    b.save(tmp_path / "b.npz")
    (tmp_path / "bad.npz").write_text("not an archive")
    out = tmp_path / "out"
    args = ["--cache-dir", str(tmp_path / "cache"), "plan", str(tmp_path / "a.npz"), str(tmp_path / "bad.npz"),
            str(tmp_path / "b.npz"), "--set", FAST[0], "--normals", "16", "--out", str(out)]
    rc = main(args)
    programs.disable()
    cap = capsys.readouterr()
    assert rc == 2  # one source failed; the others were planned and written
    assert "bad.npz" in cap.err and "Traceback" not in cap.err
    assert "planned 2 of 3 sources" in cap.out
    for name in ("a", "b"):
        rec = json.loads((out / f"{name}.json").read_text())
        assert rec["source"] == name and rec["figures"]["png"] == str(out / f"{name}.png")
        assert (out / f"{name}.png").stat().st_size > 5_000
        assert sum(rec["reasons"].values()) == 16 * 6
    assert not (out / "bad.json").exists()
    assert list((tmp_path / "cache" / "programs").glob("*.jaxexport"))


def test_no_cache_leaves_the_folder_empty(tmp_path, capsys):
    synthetic.sphere()[0].save(tmp_path / "a.npz")
    folder = tmp_path / "cache"
    before = programs.stats()
    rc = main(["--no-cache", "--cache-dir", str(folder), "plan", str(tmp_path / "a.npz"), "--set", FAST[0],
               "--normals", "8", "--out", str(tmp_path / "a"), "--no-png"])
    assert rc in (0, 3) and programs.enabled_dir() is None
    assert not folder.exists() or not any(folder.rglob("*.jaxexport"))
    rec = json.loads((tmp_path / "a.json").read_text())
    assert rec["figures"] == {}
    assert rec["programs"]["exported"] == before["exported"] and rec["programs"]["plain"] > before["plain"]


@pytest.mark.slow
def test_bench_latency_end_to_end(tmp_path, capsys, monkeypatch):
    """Every run of the latency benchmark, each fresh process once (the benchmark's median of
    three warm runs is one here: each is a fresh process of several seconds)."""
    from jaxgrasp.benchmarks import latency

    monkeypatch.setattr(latency, "WARM_REPEATS", 1)
    monkeypatch.delenv(latency.PREALLOCATE, raising=False)
    envs = []
    spawn = latency.subprocess.run

    def spy(cmd, **kw):
        envs.append(kw.get("env"))
        return spawn(cmd, **kw)

    monkeypatch.setattr(latency.subprocess, "run", spy)
    out = tmp_path / "lat.json"
    rc = main(["bench", "--latency", "--normals", "64", "--repeats", "2", "--warm-points", "0", "--set", FAST[0],
               "--json", str(out)])
    # this process grows its GPU memory as it needs it; the fresh ones start as a user's would
    assert os.environ[latency.PREALLOCATE] == "false"
    assert len(envs) == 4 and all(e is not None and latency.PREALLOCATE not in e for e in envs)
    captured = capsys.readouterr()
    text = captured.out
    rec = json.loads(out.read_text())
    assert rc in (0, 1)
    for name in ("cold", "warm_same", "warm_unseen", "warm_png"):  # each run reported as it ended
        assert f"({name}: " in captured.err
    assert "fresh process, empty cache" in text and "Planner.plan steady" in text and "targets:" in text
    cold, warm = rec["fresh"]["cold"], rec["fresh"]["warm_same"]
    assert cold["programs"].get("exported", 0) >= 1 and warm["programs"].get("loaded", 0) >= 1
    assert warm["programs"].get("exported", 0) == 0
    assert warm["kernel_s"] < cold["kernel_s"]  # loaded, not compiled
    for row in rec["fresh"].values():
        assert row["startup_s"] > 0 and row["wall_s"] > row["startup_s"]
    assert rec["sizes"]["grasp_points"] == 64 and rec["sizes"]["angles"] == 6


def test_warm_up_compiles_a_shape_that_a_never_seen_cloud_then_reuses(tmp_path):
    from jaxgrasp.types import ObjectCloud

    programs.enable(tmp_path / "cache")
    try:
        planner = Planner(load_config(overrides=FAST), num_normals=64)
        assert planner.warm_up(points=(512,), ratios=(1,)) == [(512, 512)]
        sphere, _ = synthetic.sphere()
        cloud = ObjectCloud.create(sphere.valid_points()[::4][:400], sphere.valid_normals()[::4][:400],
                                   sphere.valid_unseen()[:300], plane=np.asarray(sphere.plane))
        before = programs.stats()
        r = planner.plan(cloud)
        after = programs.stats()
    finally:
        programs.disable()
    assert (r.cloud.points.shape[0], r.cloud.unseen.shape[0]) == (512, 512)
    assert after["exported"] == before["exported"] and after["memory"] > before["memory"]


def test_cache_command_shows_clears_and_refuses_when_off(tmp_path, capsys):
    synthetic.sphere()[0].save(tmp_path / "a.npz")
    folder = tmp_path / "cache"
    try:
        assert main(["--cache-dir", str(folder), "plan", str(tmp_path / "a.npz"), "--set", FAST[0], "--normals", "8",
                     "--out", str(tmp_path / "a"), "--no-png"]) in (0, 3)
        assert main(["--cache-dir", str(folder), "cache"]) == 0
        out = capsys.readouterr().out
        assert f"{folder}: " in out and " 0 exported programs" not in out
        assert main(["--cache-dir", str(folder), "cache", "--clear"]) == 0
        assert "0 exported programs, 0 XLA cache files" in capsys.readouterr().out
        assert not list(folder.rglob("*.jaxexport"))
    finally:
        programs.disable()
    assert main(["--no-cache", "cache"]) == 2
    assert "the cache is off" in capsys.readouterr().err


def test_long_calls_run_in_chunks_with_progress_and_the_same_candidates(monkeypatch):
    from jaxgrasp import workload

    cloud, _ = synthetic.sphere()
    g, s = load_config().gripper_value(), Search.from_degrees(30.0)
    idx = np.arange(0, cloud.num_points, 3, dtype=np.int32)[:150]
    whole = kernel.evaluate(cloud, g, s, idx)
    monkeypatch.setattr(kernel, "PROGRESS_CHUNK", 64 * 6)  # chunks of 64 grasp points: 3 calls, one padded
    calls = []
    parts = kernel.evaluate(cloud, g, s, idx, progress=lambda done, total, msg: calls.append((done, total)))
    assert calls == [(64 * 6, 150 * 6), (128 * 6, 150 * 6), (150 * 6, 150 * 6)]
    # reasons identical; floats to rounding (a chunk groups its grasp points differently, and the
    # first-axis sums run over each group's shared neighbours)
    for name in ("reason", "n_grasped"):
        assert np.array_equal(np.asarray(getattr(whole, name)), np.asarray(getattr(parts, name))), name
    for name in ("sigma", "centre", "width", "z_c"):
        np.testing.assert_allclose(np.asarray(getattr(parts, name)), np.asarray(getattr(whole, name)),
                                   rtol=1e-5, atol=5e-5, err_msg=name)
    # atol [m, deg]: float32 sums over a group's neighbours at 0.5 m from the camera, in another
    # order per chunk: one centre of 2700 differed by 10.6 um on one machine (its x about 8 mm,
    # so rtol does not cover it); 50 um is still 40x below the 2 mm slice step
    # the Planner passes its progress only to calls above the warning bound
    monkeypatch.setitem(workload.LIMITS, "cpu", (100, 10**9))
    seen = []
    planner = Planner(load_config(overrides=FAST), num_normals=100, progress=lambda d, t, m: seen.append(d))
    planner.plan(cloud)
    assert seen and seen[-1] == 100 * 6
    monkeypatch.setitem(workload.LIMITS, "cpu", (10**8, 10**9))
    seen.clear()
    planner.plan(cloud)
    assert not seen


def test_the_default_warm_up_covers_the_shapes_of_perceived_views():
    """``jaxgrasp cache --warm``'s default shapes (``warm_shapes()``) hold the padded shape of
    clouds perceived from the default camera: the latency benchmark's two scans (the soda can's
    448 unseen points on 1458 object points, padded 2048 + 512, fell outside the earlier ratios
    0.5-4 and compiled after the warm-up) and a small and a flat object."""
    from jaxgrasp.objects import get_object, make_scene
    from jaxgrasp.perception import cloud_from_scene
    from jaxgrasp.planner import WARM_POINTS, warm_shapes

    cfg = load_config()
    intr, view, noise = cfg.camera.native()
    shapes = set(warm_shapes())
    assert len(shapes) == len(warm_shapes()) and {n for n, _ in shapes} == set(WARM_POINTS)

    def pad(n):
        return max(256, 1 << max(0, (n - 1).bit_length()))

    for name in ("mug", "soda_can", "golf_ball", "hammer"):
        res = cloud_from_scene(make_scene(get_object(name), view, intr), noise, cfg.preprocess, cfg.unseen)
        shape = (pad(len(res.points)), pad(len(res.unseen)))
        assert shape in shapes, (name, len(res.points), len(res.unseen), shape)
    assert (2048, 512) in shapes and (2048, 512) not in set(warm_shapes(ratios=(0.5, 1, 2, 4)))


def test_a_stalled_fresh_process_ends_the_benchmark_with_a_message(monkeypatch):
    """A process the latency benchmark starts that runs past ``FRESH_TIMEOUT_S`` is stopped and
    named (seen on a GPU machine: a plan that printed nothing for minutes)."""
    from jaxgrasp.benchmarks import latency

    monkeypatch.setattr(latency, "FRESH_TIMEOUT_S", 0.5)
    with pytest.raises(RuntimeError, match="jaxgrasp plan x.ply ran longer than 0.5 s"):
        latency._spawn([sys.executable, "-c", "import time; time.sleep(10)"], dict(os.environ), "jaxgrasp plan x.ply")
