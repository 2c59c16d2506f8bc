"""Planning on a table with several objects: ``Planner.plan(target=...)``, ``jaxgrasp plan --target``,
the other objects as obstacles (``hits_neighbour``)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
from test_clutter_perception import POSE, _raw  # the synthetic three-box table scene

from jaxgrasp import reference
from jaxgrasp.cli import main
from jaxgrasp.commands.plan import parse_target
from jaxgrasp.config import load_config
from jaxgrasp.errors import InputError
from jaxgrasp.perception import write_point_cloud
from jaxgrasp.planner import Planner
from jaxgrasp.rules import Reason

FAST = ["--set", "search.angle_step_deg=30", "--normals", "48"]


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("clutter") / "table.ply"
    return write_point_cloud(path, _raw().points, camera_pose=POSE)


@pytest.fixture(scope="module")
def planner():
    return Planner(load_config(overrides=["search.angle_step_deg=30"]), num_normals=48, top_k=3)


def test_the_other_objects_are_obstacles(scene_file, planner):
    assert planner.plan(scene_file).perception.target_id == 0  # the largest by default
    r = planner.plan(scene_file, target=1)  # box B, 5 cm from the largest box
    res = r.perception
    assert len(res.objects) == 3 and res.target_id == 1
    assert r.obstacles is not None and 0 < r.obstacles.num_points <= len(res.obstacles)  # thinned (VOXEL)
    assert set(np.unique(r.obstacles.ids[r.obstacles.mask])) == {0, 2}
    counts = r.candidates.counts()
    assert counts["hits_neighbour"] > 0
    assert r.grasps
    for g in r.grasps:  # none of the grasps returned has a neighbour in its hand's path
        assert not reference.neighbour_hit(g.pose[:3, 3], g.pose[:3, 0], g.pose[:3, 2], g.gripper[1], g.gripper[2],
                                           r.obstacles.valid_points(), planner.search)
    # the hand blind to the neighbours (an empty obstacle set): those candidates are feasible again
    blind = planner.plan(scene_file, target=1, obstacles=np.zeros((0, 3)))
    assert blind.obstacles is None and blind.candidates.counts()["hits_neighbour"] == 0
    was = np.asarray(r.candidates.reason) == Reason.HITS_NEIGHBOUR
    assert np.isin(np.asarray(blind.candidates.reason)[was], [Reason.OK, Reason.UNREACHABLE]).all()  # (the arm: after the kernel)


def test_target_options(scene_file, planner):
    nearest = planner.plan(scene_file, target="nearest").perception
    by_id = planner.plan(scene_file, target=2).perception
    assert nearest.target_id == by_id.target_id == 2  # the small box in front
    c1 = np.asarray(nearest.objects[1].centroid)
    assert planner.plan(scene_file, target=c1).perception.target_id == 1
    with pytest.raises(InputError, match="target"):
        planner.plan(scene_file, target=3)


def test_parse_target():
    assert parse_target("largest") == "largest" and parse_target("Nearest") == "nearest"
    assert parse_target("2") == 2
    np.testing.assert_allclose(parse_target("0.1,-0.2,0.6"), [0.1, -0.2, 0.6])
    for bad in ("biggest", "-1", "1,2", "a,b,c", "nan,0,0"):
        with pytest.raises(argparse.ArgumentTypeError, match="largest, nearest"):
            parse_target(bad)


def test_plan_command_target(scene_file, tmp_path, capsys):
    out = tmp_path / "one"
    assert main(["plan", str(scene_file), *FAST, "--target", "1", "--out", str(out), "--no-png"]) == 0
    text = capsys.readouterr().out
    assert "objects: 3 (target id 1" in text and "<- target" in text
    rec = json.loads(out.with_suffix(".json").read_text())
    assert rec["perception"]["target_id"] == 1 and rec["cloud"]["obstacle_points"] > 0
    assert "hits_neighbour" in rec["reasons"]
    assert main(["plan", str(scene_file), *FAST, "--target", "7", "--out", str(tmp_path / "two"), "--no-png"]) == 2
    assert "target: id 7 out of range" in capsys.readouterr().err
    assert not (tmp_path / "two.json").exists()
    with pytest.raises(SystemExit) as e:
        main(["plan", str(scene_file), "--target", "biggest"])
    assert e.value.code == 2 and "--target" in capsys.readouterr().err


def test_plan_all_objects_in_one_call(scene_file, planner):
    from jaxgrasp import kernel
    from jaxgrasp.sweep import count_compiles

    every = planner.plan_all(scene_file)
    assert sorted(every) == [0, 1, 2]
    single = planner.plan(scene_file, target=1)
    one = every[1]
    # the same candidates as planning object 1 alone with the others as obstacles
    np.testing.assert_array_equal(np.asarray(one.candidates.reason), np.asarray(single.candidates.reason))
    assert set(np.unique(one.obstacles.ids[one.obstacles.mask])) == {0, 2}
    for i, r in every.items():
        for g in r.grasps:
            assert not reference.neighbour_hit(g.pose[:3, 3], g.pose[:3, 0], g.pose[:3, 2], g.gripper[1],
                                               g.gripper[2], r.obstacles.valid_points(), planner.search)
    # one compiled program for every object: a second scene call compiles nothing
    with count_compiles() as n:
        planner.plan_all(scene_file)
    assert n.count == 0
    with pytest.raises(InputError, match="clouds"):
        kernel.evaluate_objects([], planner.gripper)
