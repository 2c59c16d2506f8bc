"""The whole path: ``jaxgrasp plan`` on files, and the Table I benchmark's row (small sizes)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from jaxgrasp.cli import main
from jaxgrasp.objects import Intrinsics, ViewConfig, get_object, make_scene
from jaxgrasp.perception import CameraNoise, render, write_depth, write_point_cloud

FAST = ["--set", "search.angle_step_deg=30", "--set", "preprocess.voxel_size=0.003", "--normals", "24"]


@pytest.fixture(scope="session")
def depth_file(tmp_path_factory):
    intr = Intrinsics().scaled(0.5)
    scene = make_scene(get_object("water_bottle"), ViewConfig(distance=0.5, elevation_deg=35.0), intr)
    r = render(scene, CameraNoise(seed=1))
    path = tmp_path_factory.mktemp("plan") / "bottle.png"
    write_depth(path, r.depth, intr, scene.camera_pose)
    return path, r, scene


@pytest.fixture(scope="session")
def planned(depth_file, tmp_path_factory):
    path, _, _ = depth_file
    out = tmp_path_factory.mktemp("plan_out") / "bottle"
    rc = main(["plan", str(path), *FAST, "--out", str(out), "--unseen-png"])
    return rc, out


def test_plan_depth_png_writes_json_and_png(planned, capsys):
    rc, out = planned
    assert rc == 0
    rec = json.loads(out.with_name("bottle.json").read_text())
    assert out.with_name("bottle.png").stat().st_size > 10_000
    assert out.with_name("bottle.unseen.png").stat().st_size > 10_000
    steps = [s["name"] for s in rec["perception"]["steps"]]
    assert steps[:4] == ["input", "flying_pixels", "voxel_down_sample", "distance_filter"] and "unseen" in steps
    assert rec["search"]["num_angles"] == 6 and rec["search"]["num_grasp_points"] == 24
    assert sum(rec["reasons"].values()) == 24 * 6
    g = rec["grasp"]
    assert g is not None, rec["reasons"]
    # a feasible grasp on the bottle: centre near the seen surface, world pose given
    pose_w = np.asarray(g["pose_world"])
    assert np.allclose(pose_w[:3, :3].T @ pose_w[:3, :3], np.eye(3), atol=1e-4)
    assert 0.0 < pose_w[2, 3] < 0.25  # world height of the grasp centre: on the bottle
    assert abs(pose_w[0, 3]) < 0.08 and abs(pose_w[1, 3]) < 0.08
    # the ranking's estimate of the bottle's centre of mass: on its axis, about half its height up
    centre = rec["object_centre"]
    assert centre["estimate"] == "columns"
    cw, cc = np.asarray(centre["world_m"]), np.asarray(centre["camera_m"])
    world_from_camera = pose_w @ np.linalg.inv(np.asarray(g["pose"]))
    np.testing.assert_allclose(world_from_camera[:3, :3] @ cc + world_from_camera[:3, 3], cw, atol=1e-6)
    assert np.hypot(cw[0], cw[1]) < 0.015 and 0.06 < cw[2] < 0.14, cw
    # the grip force commanded from the bottle's estimated volume (sim.grip_command), carried by
    # the grasp too
    grip = rec["grip"]
    assert grip["object_volume_m3"] == g["object_volume_m3"] > 1e-4, grip
    assert grip["force_n"] == 20.0 + 5.0 * int(min(50.0 * 1e3 * grip["object_volume_m3"], 50.0) / 5.0 + 1e-9)


def test_plan_reports_a_raised_hand(tmp_path, capsys):
    """A lying toy gun (3 cm tall): the best grasp is top-down, raised to clear the table; the
    JSON carries ``lift_m`` and the report tells the executor to sink back while closing."""
    out = tmp_path / "gun"
    assert main(["plan", "object:toy_gun", "--set", "search.angle_step_deg=30", "--normals", "256", "--no-png",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    g = json.loads(out.with_name("gun.json").read_text())["grasp"]
    assert g["lift_m"] > 0.005, g["lift_m"]
    assert f"raised {g['lift_m'] * 1e3:.1f} mm above first contact" in text
    assert "mm from the object's estimated centre of mass" in text
    grip = json.loads(out.with_name("gun.json").read_text())["grip"]
    assert f"grip {grip['force_n']:g} N for the object's estimated volume of" in text


def test_plan_saved_object_cloud_and_point_file(depth_file, tmp_path, capsys):
    from jaxgrasp.perception import cloud_from_file

    path, r, scene = depth_file
    res = cloud_from_file(path)
    res.cloud.save(tmp_path / "cloud.npz")
    assert main(["plan", str(tmp_path / "cloud.npz"), *FAST, "--out", str(tmp_path / "a"), "--no-png"]) == 0
    assert "saved ObjectCloud" in capsys.readouterr().out
    write_point_cloud(tmp_path / "raw.ply", r.points)
    assert main(["plan", str(tmp_path / "raw.ply"), *FAST, "--out", str(tmp_path / "b"), "--no-png"]) == 0
    text = capsys.readouterr().out
    assert "largest_cluster" in text and "fingers_collide" in text
    assert json.loads((tmp_path / "b.json").read_text())["perception"]["camera_pose"] is None


def test_plan_bad_input_is_a_clean_error(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "missing.ply")]) == 2
    err = capsys.readouterr().err
    assert "missing.ply" in err and "does not exist" in err
    bad = tmp_path / "few.npz"
    np.savez(bad, points=np.random.default_rng(0).uniform(size=(10, 3)) + [0, 0, 0.5])
    assert main(["plan", str(bad)]) == 2
    assert "'input'" in capsys.readouterr().err


def test_table1_row_small(tmp_path):
    from jaxgrasp.benchmarks import table1

    args = argparse.Namespace(
        preset=[], repeats=1, normals=24, objects=["toy_gun"], json=str(tmp_path / "t1.json"),
        overrides=["camera.width=320", "camera.height=240", "camera.fx=262.5", "camera.fy=262.5",
                   "preprocess.voxel_size=0.003", "search.angle_step_deg=30"],
    )
    assert table1.run(args) == 0
    rec = json.loads((tmp_path / "t1.json").read_text())
    (row,) = rec["rows"]
    assert row["object"] == "toy_gun" and row["points"] > 500 and row["normals"] == 24
    assert row["num_angles"] == 18  # Table I is always at 10 degrees
    for key in ("pipeline_s", "one_normal_s", "many_normals_s", "one_normal_compile_s"):
        assert row[key] >= 0
    assert "cpu" in rec["device"]


def test_plan_without_a_feasible_grasp_has_its_own_exit_code(depth_file, tmp_path, capsys):
    """Approaches allowed only within 1 deg of straight down (none of the sampled normals is): the
    plan runs through, writes its record with ``"grasp": null`` and exits with EXIT_NO_GRASP (3),
    not 0 and not the bad-input 2."""
    from jaxgrasp.cli import EXIT_NO_GRASP

    path, _, _ = depth_file
    out = tmp_path / "none"
    rc = main(["plan", str(path), *FAST, "--set", "search.min_elevation_deg=89", "--out", str(out), "--no-png"])
    assert EXIT_NO_GRASP == 3 and rc == EXIT_NO_GRASP
    assert "best grasp: none" in capsys.readouterr().out
    rec = json.loads(out.with_name("none.json").read_text())
    assert rec["grasp"] is None
