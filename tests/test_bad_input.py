"""Bad input and output files (issue 15, sections 2 and 3): each case as a user met it, with the
message naming the file or option and the problem, and on the command line exit status 2 and no
traceback. Small clouds, no physics."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import warnings

import numpy as np
import open3d as o3d
import pytest
import yaml

from jaxgrasp import Gripper, ObjectCloud, Search, cloudcheck, files, synthetic, workload
from jaxgrasp.cli import main
from jaxgrasp.errors import InputError, PerceptionError
from jaxgrasp.objects import Intrinsics
from jaxgrasp.perception import PreprocessConfig, preprocess, read_cloud, read_depth, read_point_file, write_depth
from jaxgrasp.perception import write_point_cloud

MM = "looks like millimetres; jaxgrasp uses metres: divide by 1000"
TINY = Intrinsics(fx=30.0, fy=30.0, cx=15.5, cy=11.5, width=32, height=24)


def _cli(capsys, *argv):
    """``jaxgrasp ARGV``: (exit status, stdout, stderr); a usage error of argparse counts as its
    exit status. No traceback may reach the user."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out = capsys.readouterr()
    assert "Traceback" not in out.err and "Traceback" not in out.out
    return rc, out.out, out.err


@pytest.fixture(scope="module")
def sphere():
    cloud, _ = synthetic.sphere()
    return cloud


@pytest.fixture(scope="module")
def cylinder_points():
    """The visible side of a lying cylinder (r 3 cm) 0.48 m from the camera, without its table."""
    cloud, _ = synthetic.cylinder()
    return cloud.valid_points()


# ------------------------------------------------------------------- 1. truncated point files

ASCII_HEADER = (b"ply\nformat ascii 1.0\nelement vertex 100\nproperty float x\nproperty float y\n"
                b"property float z\nend_header\n")


def test_ascii_ply_declaring_100_rows_with_2_present_is_refused_the_same_each_time(tmp_path, capsys):
    path = tmp_path / "short.ply"
    path.write_bytes(ASCII_HEADER + b"0.1 0.2 0.5\n0.1 0.3 0.6\n")
    messages = set()
    for _ in range(3):  # it used to read uninitialised memory: different each run
        with pytest.raises(InputError) as exc:
            read_point_file(path)
        messages.add(str(exc.value))
    (msg,) = messages
    assert str(path) in msg and "declares 100 vertex rows, 2 found" in msg and "truncated" in msg
    rc, out, err = _cli(capsys, "plan", path, "--no-png", "--out", tmp_path / "o")
    assert rc == 2 and str(path) in err and "declares 100 vertex rows, 2 found" in err


@pytest.mark.parametrize("suffix, element", [(".ply", "vertex"), (".pcd", "point")])
def test_half_an_ascii_file_is_refused(tmp_path, cylinder_points, suffix, element):
    full = tmp_path / f"full{suffix}"
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cylinder_points[:1000]))
    o3d.io.write_point_cloud(str(full), pcd, write_ascii=True)
    assert len(read_point_file(full).points) == 1000  # the whole file reads
    data = full.read_bytes()
    half = tmp_path / f"half{suffix}"
    half.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=rf"truncated: the header declares 1000 {element} rows, \d+ found") as exc:
        read_cloud(half)
    assert str(half) in str(exc.value)


def test_a_corrupt_ascii_row_is_refused(tmp_path):
    path = tmp_path / "bad_row.ply"
    rows = b"".join(b"0.1 0.2 0.5\n" for _ in range(99))
    path.write_bytes(ASCII_HEADER + b"0.1 0.2\n" + rows)
    with pytest.raises(InputError, match=r"vertex row 0 .* has 2 value\(s\), the header declares 3 per row") as exc:
        read_point_file(path)
    assert str(path) in str(exc.value)


# ------------------------------------------------------------------------------ 2. millimetres


def test_saved_object_cloud_in_millimetres_is_refused(tmp_path, capsys, sphere):
    path = tmp_path / "mm.npz"
    np.savez(path, points=sphere.valid_points() * 1000, normals=sphere.valid_normals(),
             unseen=sphere.valid_unseen() * 1000, camera=np.zeros(3), plane=np.zeros(4))
    with pytest.raises(InputError) as exc:
        ObjectCloud.load(path)
    assert str(path) in str(exc.value) and MM in str(exc.value)
    rc, out, err = _cli(capsys, "plan", path, "--no-png", "--out", tmp_path / "o")
    assert rc == 2 and str(path) in err and MM in err and "best grasp" not in out


def test_object_cloud_create_refuses_millimetres_by_range_and_by_extent(sphere):
    p, n = sphere.valid_points(), sphere.valid_normals()
    with pytest.raises(InputError, match=r"ObjectCloud\.points: the points lie a median of .* m from the camera") as e:
        ObjectCloud.create(p * 1000, n)
    assert MM in str(e.value) and f"{cloudcheck.MAX_CAMERA_RANGE:g} m" in str(e.value)
    # a 20 mm ball in millimetres, in a frame centred on it (as a synthetic object might be):
    # near the "camera", but its extent gives it away
    centred = (p - p.mean(0)) * 250
    with pytest.raises(InputError, match=r"ObjectCloud\.points: the object spans .* more than 2 m") as e:
        ObjectCloud.create(centred, n, camera=(0.0, 0.0, 0.0))
    assert MM in str(e.value)
    assert ObjectCloud.create(p, n).num_points == len(p)  # the same cloud in metres


@pytest.mark.parametrize("suffix", [".npy", ".npz", ".ply", ".pcd"])
def test_point_files_in_millimetres_are_refused(tmp_path, cylinder_points, suffix):
    path = tmp_path / f"mm{suffix}"
    write_point_cloud(path, cylinder_points * 1000)
    with pytest.raises(InputError) as exc:
        read_cloud(path)
    assert str(path) in str(exc.value) and MM in str(exc.value)


def test_depth_image_in_millimetres_is_refused(tmp_path, capsys):
    path = tmp_path / "depth_mm.npy"
    write_depth(path, np.full((TINY.height, TINY.width), 600.0), TINY)  # 600 "metres": millimetres
    with pytest.raises(InputError) as exc:
        read_depth(path)
    assert str(path) in str(exc.value) and MM in str(exc.value)
    rc, _, err = _cli(capsys, "plan", path, "--no-png", "--out", tmp_path / "o")
    assert rc == 2 and MM in err


def test_millimetre_bounds_are_the_same_at_every_entry_point(tmp_path):
    """One definition: 15 m from the camera passes everywhere, 25 m is refused everywhere."""
    rng = np.random.default_rng(0)
    blob = rng.normal(scale=0.02, size=(200, 3))
    normals = np.tile([0.0, 0.0, -1.0], (200, 1))
    for z, ok in ((15.0, True), (25.0, False)):
        pts = blob + [0.0, 0.0, z]
        path = tmp_path / f"at{z:g}.npy"
        np.save(path, pts)
        entries = [lambda: ObjectCloud.create(pts, normals), lambda: read_cloud(path),
                   lambda: preprocess(pts, PreprocessConfig(d_max=10.0, remove_table=False))]
        for fn in entries:
            if ok:
                try:
                    fn()
                except PerceptionError:
                    pass  # later steps may refuse a random blob; the units check passed
            else:
                with pytest.raises(InputError, match=MM):
                    fn()


def test_gripper_in_millimetres_is_refused_with_the_config_bounds():
    with pytest.raises(InputError) as api:
        Gripper(40, 60, 50)
    from jaxgrasp.config import load_config
    from jaxgrasp.errors import ConfigError

    with pytest.raises(ConfigError) as cfg:
        load_config(overrides=["gripper.r1=40"])
    for e, name in ((api, "Gripper.r1"), (cfg, "gripper.r1")):
        assert f"{name}: must be a number in (0, 0.5] m, got 40" in str(e.value)
        assert "did you give millimetres?" in str(e.value)


# ------------------------------------------------------------------------------- 3. --normals

NORMALS_COMMANDS = [["plan", "shape:sphere"], ["verify", "shape:sphere"], ["demo", "--synthetic"], ["sweep"],
                    ["bench", "--points", "256"]]


@pytest.mark.parametrize("value", ["0", "-5"])
@pytest.mark.parametrize("command", NORMALS_COMMANDS, ids=lambda c: c[0])
def test_every_normals_option_names_itself(capsys, tmp_path, monkeypatch, command, value):
    monkeypatch.chdir(tmp_path)
    rc, out, err = _cli(capsys, *command, "--normals", value)
    assert rc == 2
    assert "--normals" in err and ">= 1" in err and value in err
    assert "candidates" not in out  # refused before any work


def test_api_grasp_point_errors_name_the_argument(sphere):
    from jaxgrasp import evaluate
    from jaxgrasp.sources import grasp_indices

    g = Gripper(0.04, 0.055, 0.03)
    for bad, words in ((np.array([-1]), f"in [0, {sphere.num_points})"), (np.array([], np.int64), "at least one"),
                       (np.array([0.5]), "integer"), (np.array([sphere.num_points + 5]), "in [0, ")):
        with pytest.raises(InputError, match="^indices: ") as exc:
            evaluate(sphere, g, Search(), bad)
        assert words in str(exc.value)
    for bad in (0, -5):
        with pytest.raises(InputError, match=r"^grasp points: the count must be an integer >= 1"):
            grasp_indices(sphere, bad)


# ------------------------------------------------------------------------------------ 4. --out


def test_check_output_prefix_creates_the_folder(tmp_path):
    prefix = tmp_path / "a" / "b" / "run"
    assert files.check_output_prefix(prefix) == prefix
    assert prefix.parent.is_dir() and not list(prefix.parent.iterdir())  # the probe is gone


def test_check_output_prefix_under_a_file(tmp_path):
    somefile = tmp_path / "somefile.txt"
    somefile.write_text("x")
    for prefix in (somefile / "x", somefile / "deeper" / "x"):
        with pytest.raises(InputError) as exc:
            files.check_output_prefix(prefix)
        msg = str(exc.value)
        assert msg.startswith(f"--out {prefix}:") and f"{somefile} is a file, not a folder" in msg
    assert somefile.read_text() == "x"


def test_check_output_prefix_gives_the_os_reason(tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(files.tempfile, "mkstemp", refuse)
    with pytest.raises(InputError) as exc:
        files.check_output_prefix(tmp_path / "run", "--out")
    msg = str(exc.value)
    assert msg.startswith(f"--out {tmp_path / 'run'}:") and "not writable" not in msg
    assert f"cannot write files in the output folder {tmp_path}" in msg and "Permission denied" in msg
    with pytest.raises(InputError, match="needs a file name part"):
        files.check_output_prefix(".")


@pytest.mark.parametrize("command", [
    ["verify", "shape:sphere", "--out", "{bad}"],
    ["demo", "--synthetic", "--normals", "8", "--out", "{bad}"],
    ["sweep", "--normals", "8", "--out", "{bad}"],
    ["bench", "--points", "256", "--normals", "8", "--json", "{bad}.json"],
    ["bench", "--sweep", "--sweep-json", "{bad}.json"],
], ids=lambda c: "-".join(c[:2]))
def test_unwritable_output_is_refused_before_any_work(tmp_path, capsys, command):
    somefile = tmp_path / "somefile.txt"
    somefile.write_text("x")
    bad = str(somefile / "x")
    rc, out, err = _cli(capsys, *[a.replace("{bad}", bad) for a in command])
    assert rc == 2
    option = command[next(i for i, a in enumerate(command) if "{bad}" in a) - 1]
    assert f"error: {option} {bad}" in err and "is a file, not a folder" in err
    assert out == ""  # nothing planned, simulated or timed first


# ------------------------------------------------------------------------------ 5. --set 1e-6


def test_set_eps_in_exponent_notation_is_accepted(capsys):
    rc, out, err = _cli(capsys, "config", "--set", "search.eps=1e-6")
    assert rc == 0, err
    eps = yaml.safe_load("\n".join(l for l in out.splitlines() if not l.startswith("#")))["search"]["eps"]
    assert isinstance(eps, float) and eps == 1e-6
    rc, out, err = _cli(capsys, "config", "--set", "search.eps=1e-2")
    assert rc == 2 and "search.eps: must be a number in [0, 0.001] m, got 0.01" in err


# --------------------------------------------------------------------------- 6. the messages


def test_cloud_without_a_table_says_so(tmp_path, capsys, cylinder_points):
    path = tmp_path / "no_table.npy"
    np.save(path, cylinder_points)
    for extra in ([], ["--set", "preprocess.max_depth_noise=0.1"]):  # the noise check, the far-side step
        rc, _, err = _cli(capsys, "plan", path, "--no-png", "--out", tmp_path / "o", *extra)
        assert rc == 2 and str(path) in err
        assert "no table (support plane) was found under the object" in err
        assert "remove_table=false" in err and "camera's side" not in err and "depth noise estimated" not in err


def test_table_only_cloud_says_nothing_is_on_the_table(tmp_path):
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.2, 0.2, (5000, 2))
    table = np.c_[xy[:, 0], 0.8 * xy[:, 1], 0.6 + 0.5 * xy[:, 1] + rng.normal(0, 5e-4, 5000)]
    with pytest.raises(PerceptionError) as exc:
        preprocess(table, source="table.npy")
    msg = str(exc.value)
    assert msg.startswith("table.npy: step 'table_plane'")
    assert "nothing is left above the table: the cloud shows no object on it" in msg


def test_identical_points_say_the_cloud_is_degenerate(tmp_path, capsys):
    path = tmp_path / "same.npy"
    np.save(path, np.tile([0.1, 0.0, 0.5], (500, 1)))
    rc, _, err = _cli(capsys, "plan", path, "--no-png", "--out", tmp_path / "o")
    assert rc == 2 and str(path) in err
    assert "all 500 points coincide" in err and "degenerate" in err and "voxel_size" not in err


@pytest.mark.parametrize("shape", [(100, 2), (100, 4), (2, 40), (4, 4, 3)])
def test_npy_of_other_shapes_is_refused_naming_the_shape(tmp_path, capsys, shape):
    path = tmp_path / "odd.npy"
    np.save(path, np.random.default_rng(0).uniform(0.1, 1.0, shape))
    with pytest.raises(InputError) as exc:
        read_cloud(path, TINY)
    msg = str(exc.value)
    assert str(path) in msg and f"shape {shape}" in msg and "negative depth" not in msg
    assert "accepted: (n, 3) points [m], or an (H, W) float depth image [m] with H, W > 3" in msg
    rc, _, err = _cli(capsys, "plan", path, "--no-png", "--out", tmp_path / "o")
    assert rc == 2 and f"shape {shape}" in err


def test_npy_shapes_that_are_accepted(tmp_path):
    pts = np.random.default_rng(0).uniform(0.1, 0.5, (20, 3))
    np.save(tmp_path / "p.npy", pts)
    assert np.allclose(read_cloud(tmp_path / "p.npy").points, pts)
    write_depth(tmp_path / "d.npy", np.full((TINY.height, TINY.width), 0.5), TINY)
    assert read_cloud(tmp_path / "d.npy").intrinsics == TINY


@pytest.mark.parametrize("suffix", [".npz", ".npy"])
def test_text_file_named_npz_or_npy(tmp_path, capsys, suffix):
    path = tmp_path / f"notes{suffix}"
    path.write_text("x y z\n0.1 0.2 0.5\n")
    with pytest.raises(InputError) as exc:
        read_cloud(path, TINY)
    msg = str(exc.value)
    assert str(path) in msg and f"not a valid {suffix} file" in msg
    assert "pickle" not in msg and "unsafe" not in msg and "allow_pickle" not in msg
    rc, _, err = _cli(capsys, "plan", path, "--no-png", "--out", tmp_path / "o")
    assert rc == 2 and f"not a valid {suffix} file" in err


def test_pickled_arrays_are_refused_without_unpickling(tmp_path):
    path = tmp_path / "objects.npz"
    np.savez(path, points=np.array([{"x": 1}], dtype=object))
    with pytest.raises(InputError, match="holds pickled Python objects, which jaxgrasp does not load") as exc:
        files.load_npz(path)
    assert "allow_pickle" not in str(exc.value)


# ---------------------------------------------------------------------------- 7. the workload


def test_workload_refused_above_the_cpu_bound():
    warn, refuse = workload.LIMITS["cpu"]
    assert workload.candidates(10, 18, 2) == 360
    with pytest.raises(InputError) as exc:
        workload.check_workload(3324, 18000, 1, angle_step_deg=0.01, backend="cpu")
    msg = str(exc.value)
    assert msg.startswith("evaluate: 3324 grasp points x 18000 axis angles x 1 gripper(s) = 59,832,000 candidates")
    assert f"more than {refuse:,} on the CPU" in msg
    for option in ("search.angle_step_deg", "now 0.01 deg", "--normals", "search.num_normals", "--gripper-batch"):
        assert option in msg
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert workload.check_workload(1000, 18, 1, backend="cpu") == 18000  # no warning
        with pytest.raises(workload.WorkloadWarning, match="9,000,000 candidates .* search.angle_step_deg"):
            workload.check_workload(500, 18000, 1, angle_step_deg=0.01, backend="cpu")
    workload.check_workload(3324, 18000, 1, backend="gpu")  # an accelerator takes it (with a warning below 1e8)


def test_evaluate_checks_the_workload_first(sphere, monkeypatch, capsys, tmp_path):
    from jaxgrasp import evaluate

    t0 = time.perf_counter()
    # K = 90 000 axis angles on the sphere's 1560 points: 140 million candidates
    with pytest.raises(InputError, match=r"^evaluate: .* x 90000 axis angles .* search\.angle_step_deg"):
        evaluate(sphere, Gripper(0.04, 0.055, 0.03), Search.from_degrees(0.002))
    assert time.perf_counter() - t0 < 5.0  # refused before the kernel
    monkeypatch.setitem(workload.LIMITS, "cpu", (10, 10**9))
    with pytest.warns(workload.WorkloadWarning, match="4 grasp points x 18 axis angles x 1 gripper"):
        evaluate(sphere, Gripper(0.04, 0.055, 0.03), Search(), np.arange(4))
    monkeypatch.undo()
    # the demo's bottle (3324 points) at 0.01 deg (K = 18 000): 60 million candidates
    rc, out, err = _cli(capsys, "demo", "--synthetic", "--set", "search.angle_step_deg=0.01", "--out", tmp_path)
    assert rc == 2 and "search.angle_step_deg" in err and "50,000,000" in err


# ------------------------------------------------------------------------- 8. degenerate clouds


def test_collinear_and_tiny_clouds_are_degenerate(tmp_path, capsys):
    n = np.tile([0.0, 0.0, -1.0], (50, 1))
    line = np.c_[np.linspace(-0.05, 0.05, 50), np.zeros(50), np.full(50, 0.5)]
    speck = np.c_[np.random.default_rng(0).uniform(0, 4e-4, (50, 2)), np.full(50, 0.5)]
    for pts, shape in ((line, "on a line"), (speck, "in a speck")):
        with pytest.raises(InputError) as exc:
            ObjectCloud.create(pts, n)
        msg = str(exc.value)
        assert msg.startswith("ObjectCloud.points: the cloud is degenerate") and shape in msg
        assert f"less than {cloudcheck.MIN_SECOND_EXTENT * 1e3:g} mm" in msg
    path = tmp_path / "line.npz"
    np.savez(path, points=line, normals=n)
    rc, out, err = _cli(capsys, "plan", path, "--no-png", "--out", tmp_path / "o")
    assert rc == 2 and str(path) in err and "degenerate" in err and "best grasp" not in out
    # a flat but wide patch (one face of a box) is not degenerate
    face = np.c_[np.random.default_rng(1).uniform(-0.025, 0.025, (50, 2)), np.full(50, 0.5)]
    assert ObjectCloud.create(face, n).num_points == 50


# ------------------------------------------------------------------------ 9. atomic_write


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_output_files_honour_the_umask(tmp_path, umask, cylinder_points):
    old = os.umask(umask)
    try:
        written = [files.save_json_atomic(tmp_path / "a.json", {"x": 1}),
                   files.save_npz_atomic(tmp_path / "a.npz", x=np.zeros(3)),
                   write_point_cloud(tmp_path / "a.ply", cylinder_points[:10])]
    finally:
        os.umask(old)
    for path in written:
        assert path.stat().st_mode & 0o777 == 0o666 & ~umask, path


def test_atomic_write_syncs_before_the_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (events.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda a, b: (events.append("replace"), real_replace(a, b))[1])
    files.save_json_atomic(tmp_path / "a.json", {"x": 1})
    assert events == ["fsync", "replace", "fsync"]  # the file, the rename, the folder


def test_atomic_write_temporaries_are_named_and_stale_ones_removed(tmp_path):
    target = tmp_path / "r.json"
    seen = []
    files.atomic_write(target, lambda tmp: (seen.append(os.path.basename(tmp)), open(tmp, "w").write("{}")))
    (name,) = seen
    assert name.startswith(f".r.json.{files.TEMPORARY_MARK}.") and f".{os.getpid()}." in name
    assert name.endswith(".json")
    # a writer killed in the middle of its write leaves its temporary behind
    code = ("import os, sys; from jaxgrasp.files import atomic_write\n"
            "def write(tmp):\n    open(tmp, 'w').write('half')\n    os._exit(9)\n"
            f"atomic_write({str(target)!r}, write)\n")
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 9
    killed = [p.name for p in tmp_path.glob(f".r.json.{files.TEMPORARY_MARK}.*")]
    assert len(killed) == 1
    head = f".r.json.{files.TEMPORARY_MARK}."
    old = tmp_path / f"{head}00000000.1.old.json"  # another machine's, 11 minutes old
    old.write_text("old")
    os.utime(old, (time.time() - files.STALE_TEMPORARY_S - 60,) * 2)
    young = tmp_path / f"{head}00000000.1.young.json"  # another machine's, still being written
    young.write_text("young")
    live = tmp_path / f"{head}{files._host_tag()}.{os.getpid()}.live.json"  # this process's
    live.write_text("live")
    other = tmp_path / f".q.json.{files.TEMPORARY_MARK}.{files._host_tag()}.999999999.x.json"  # another target
    other.write_text("other")
    files.save_json_atomic(target, {"y": 2})
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([young.name, live.name, other.name, "r.json"])
    assert json.loads(target.read_text()) == {"y": 2}


def test_failed_write_leaves_nothing(tmp_path):
    def boom(tmp):
        open(tmp, "w").write("partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        files.atomic_write(tmp_path / "x.json", boom)
    assert list(tmp_path.iterdir()) == []
