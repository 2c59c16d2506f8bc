"""Where clouds come from (:func:`jaxgrasp.sources.load_object_cloud`), which points are grasp
points (:func:`jaxgrasp.sources.grasp_indices`), and the commands' shared helpers."""

from __future__ import annotations

import io
import subprocess
import sys

import numpy as np
import pytest

from jaxgrasp.commands import check_normals, progress_bar
from jaxgrasp.config import load_config
from jaxgrasp.errors import InputError
from jaxgrasp.sources import grasp_indices, load_object_cloud
from jaxgrasp.types import ObjectCloud

CFG = load_config(overrides=["camera.width=320", "camera.height=240", "camera.fx=262.5", "camera.fy=262.5",
                             "preprocess.voxel_size=0.003"])


def _strided(mask, count):
    """The subsample every command used before :func:`grasp_indices` (its definition)."""
    real = np.flatnonzero(np.asarray(mask))
    if count >= real.size:
        return real.astype(np.int32)
    pick = np.floor(np.arange(count) * (real.size / count)).astype(np.int64)
    return real[pick].astype(np.int32)


class _Masked:
    def __init__(self, mask):
        self.mask = np.asarray(mask, bool)


@pytest.mark.parametrize("n,valid,counts", [
    (10, slice(None), (1, 3, 7, 10, 11)),
    (100, slice(0, 37), (1, 5, 24, 36, 37, 50)),
    (4096, slice(0, 3001), (1, 1000, 3000, 3001)),
])
def test_grasp_indices_is_the_strided_subsample(n, valid, counts):
    mask = np.zeros(n, bool)
    mask[valid] = True
    for count in counts:
        got = grasp_indices(_Masked(mask), count)
        assert got.dtype == np.int32 and np.array_equal(got, _strided(mask, count))
        assert mask[got].all() and np.all(np.diff(got) > 0)
    holes = np.random.default_rng(0).uniform(size=n) < 0.6
    for count in counts:
        assert np.array_equal(grasp_indices(_Masked(holes), count), _strided(holes, count))


def test_grasp_indices_none_and_bad_counts():
    mask = np.ones(8, bool)
    assert grasp_indices(_Masked(mask), None) is None
    for bad in (0, -3, 2.5, "4", True):
        with pytest.raises(InputError, match=">= 1"):
            grasp_indices(_Masked(mask), bad)
    assert np.array_equal(grasp_indices(_Masked(mask), np.int64(3)), _strided(mask, 3))


def test_check_normals_names_the_flag_and_range():
    assert check_normals(None) is None and check_normals("12") == 12 and check_normals(5) == 5
    for bad in (0, "0", -1, "x", 1.5):
        with pytest.raises(InputError, match=r"--normals: must be an integer >= 1"):
            check_normals(bad)


@pytest.mark.parametrize("command", [["plan", "shape:sphere"], ["sweep"], ["verify", "shape:sphere"]])
def test_normals_zero_is_a_clear_error(command, capsys):
    from jaxgrasp.cli import main

    try:
        rc = main([*command, "--normals", "0"])  # an error of the command: exit status 2
    except SystemExit as exc:  # a usage error of argparse: exit status 2
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert "--normals" in err and ">= 1" in err and "ZeroDivision" not in err


def test_plan_library_call_rejects_zero_normals():
    from jaxgrasp.commands.plan import plan

    with pytest.raises(InputError, match="--normals"):
        plan("shape:sphere", CFG, 0)


def test_saved_object_cloud(tmp_path):
    from jaxgrasp import synthetic

    cloud, _ = synthetic.sphere()
    cloud.save(tmp_path / "s.npz")
    got = load_object_cloud(tmp_path / "s.npz")
    ref = ObjectCloud.load(tmp_path / "s.npz")
    assert got.label == "s" and got.perception is None and got.scene is None
    for a, b in zip((got.cloud.points, got.cloud.normals, got.cloud.unseen, got.cloud.camera),
                    (ref.points, ref.normals, ref.unseen, ref.camera)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    # the configuration's min_points applies to a saved cloud as to a perceived one
    with pytest.raises(InputError, match="at least 100000"):
        load_object_cloud(tmp_path / "s.npz", load_config(overrides=["preprocess.min_points=100000"]))
    with pytest.raises(InputError, match="does not exist"):
        load_object_cloud(tmp_path / "none.npz")


def test_saved_object_cloud_loads_without_open3d(tmp_path):
    from jaxgrasp import synthetic

    synthetic.box()[0].save(tmp_path / "b.npz")
    code = (
        "import sys; sys.modules['open3d'] = None; "
        "from jaxgrasp.sources import load_object_cloud, grasp_indices; "
        f"got = load_object_cloud({str(tmp_path / 'b.npz')!r}); "
        "assert got.cloud.num_points > 100 and len(grasp_indices(got.cloud, 16)) == 16; "
        "import jaxgrasp.commands.plan, jaxgrasp.commands.sweep, jaxgrasp.benchmarks.kernel; "
        "assert 'open3d' not in [m for m in sys.modules if sys.modules[m] is not None]; print('ok')"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and res.stdout.strip().endswith("ok"), res.stderr[-2000:]


def test_synthetic_shapes():
    from jaxgrasp import synthetic

    got = load_object_cloud(None)
    ref, _ = synthetic.default_scene()
    assert got.label == "bottle" and got.info is not None and got.scene is None
    assert np.array_equal(np.asarray(got.cloud.points), np.asarray(ref.points))
    cone = load_object_cloud("shape:cone")
    assert cone.label == "cone" and np.array_equal(np.asarray(cone.cloud.points),
                                                   np.asarray(synthetic.cone()[0].points))
    with pytest.raises(InputError, match="valid: cylinder"):
        load_object_cloud("shape:teapot")


@pytest.fixture(scope="module")
def scene_render():
    from jaxgrasp.objects import get_object, make_scene
    from jaxgrasp.perception import render

    intr, view, noise = CFG.camera.native()
    scene = make_scene(get_object("water_bottle"), view, intr)
    return scene, render(scene, noise)


def _deterministic_steps(res):
    """Points kept by the perception steps before RANSAC (open3d's plane fit runs on several
    threads and may keep a few points more or less from one call to the next)."""
    return {k: v for k, v in res.counts().items() if k in ("input", "voxel_down_sample", "distance_filter")}


def test_library_object_goes_through_the_configured_camera_and_pipeline(scene_render):
    from jaxgrasp.perception import perceive
    from jaxgrasp.perception.io import RawCloud

    scene, r = scene_render
    got = load_object_cloud("object:Water Bottle", CFG)
    assert got.label == "water_bottle" and got.scene is not None and got.perception is not None
    assert np.array_equal(got.perception.rendering.depth, r.depth)
    assert np.array_equal(got.scene.camera_pose, scene.camera_pose)
    ref = perceive(RawCloud(r.points, scene.camera_pose, intrinsics=scene.intrinsics), CFG.preprocess, CFG.unseen)
    assert _deterministic_steps(got.perception) == _deterministic_steps(ref)
    assert got.cloud.num_points > 500 and got.cloud.num_unseen > 0
    with pytest.raises(InputError, match="valid: spray_bottle"):
        load_object_cloud("object:teapot", CFG)


def test_point_file_and_depth_image(tmp_path, scene_render):
    from jaxgrasp.perception import cloud_from_file, write_depth, write_point_cloud

    scene, r = scene_render
    ply = write_point_cloud(tmp_path / "raw.ply", r.points)
    got = load_object_cloud(ply, CFG)
    ref = cloud_from_file(ply, CFG.preprocess, CFG.unseen)
    assert got.label == "raw" and got.perception is not None and got.scene is None
    assert _deterministic_steps(got.perception) == _deterministic_steps(ref)
    assert got.perception.counts()["voxel_down_sample"] < got.perception.counts()["input"]
    # a depth image without its sidecar takes the configuration's camera
    png = write_depth(tmp_path / "d.png", r.depth, CFG.camera.intrinsics(), scene.camera_pose)
    with_side = load_object_cloud(png, CFG)
    png.with_suffix(".json").unlink()
    without = load_object_cloud(png, CFG)
    assert with_side.perception.camera_pose is not None and without.perception.camera_pose is None
    assert _deterministic_steps(without.perception) == _deterministic_steps(with_side.perception)
    with pytest.raises(InputError, match="intrinsics say 64x48"):
        load_object_cloud(png, load_config(overrides=["camera.width=64", "camera.height=48"]))


def test_progress_bar_draws_and_quiet_is_none():
    assert progress_bar("x", enabled=False) is None
    buf = io.StringIO()
    p = progress_bar("sweep", stream=buf)
    p(1, 4, "first")
    p(4, 4, "last")
    p(0, 1, "again")  # a new bar after one closed
    p(1, 1, "done")
    text = buf.getvalue()
    assert "sweep" in text and "4/4" in text and "last" in text and "1/1" in text


def test_numpy_voxels_are_open3ds_on_the_same_grid():
    from jaxgrasp.perception.preprocess import voxel_down_sample
    from jaxgrasp.synthetic import voxel_downsample

    pts = np.random.default_rng(3).normal(size=(4000, 3)) * 0.05 + 0.3
    voxel = 0.004
    anchor = pts.min(0) - voxel / 2  # open3d's grid origin
    ours = voxel_downsample(pts - anchor, voxel) + anchor
    theirs = voxel_down_sample(pts, voxel)

    def rows(a):
        return a[np.lexsort(a.T[::-1])]

    assert ours.shape == theirs.shape
    assert np.allclose(rows(ours), rows(theirs), atol=1e-12)
