"""`jaxgrasp verify` on any cloud with a table: a rendered scene saved as a bare PLY (no camera
pose) is verified in the world frame the perception estimates from the table plane, with a
convex proxy (approximate) or with the object's mesh placed by its pose (exact)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from jaxgrasp.cli import main
from jaxgrasp.config import load_config
from jaxgrasp.objects import get_object, make_scene, object_mesh, write_mesh
from jaxgrasp.objects import meshfile

FAST = ["--top-k", "2", "--normals", "48", "--no-png"]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """The water bottle rendered by the configuration's camera, saved as a bare PLY (points only),
    its mesh as OBJ (object frame) and its mesh-to-camera pose as JSON."""
    from jaxgrasp.perception import render, write_point_cloud

    folder = tmp_path_factory.mktemp("scene")
    cfg = load_config()
    intr, view, noise = cfg.camera.native()
    scene = make_scene(get_object("water_bottle"), view, intr)
    ply = write_point_cloud(folder / "bottle_scene.ply", render(scene, noise).points)
    v, f = object_mesh(scene.obj)
    mesh = write_mesh(folder / "bottle.obj", v, f)
    pose = np.linalg.inv(scene.camera_pose) @ scene.object_pose
    pose_json = folder / "pose.json"
    pose_json.write_text(json.dumps({"pose": pose.tolist(), "frame": "camera"}))
    return folder, scene, ply, mesh, pose_json


def _record(prefix):
    return json.loads(prefix.with_name(prefix.name + ".json").read_text())


@pytest.mark.slow
def test_verify_bare_ply_with_a_table_uses_an_approximate_proxy(rendered, capsys):
    folder, scene, ply, _, _ = rendered
    prefix = folder / "proxy"
    assert main(["verify", str(ply), *FAST, "--out", str(prefix)]) == 0
    out = capsys.readouterr().out
    assert "convex proxy of the cloud, approximate" in out
    rec = _record(prefix)
    assert rec["approximate_object"] is True
    assert rec["object"]["kind"] == "cloud proxy" and rec["object"]["approximate"] is True
    assert rec["object"]["world_frame"] == "table estimate"
    assert rec["object"]["proxy_shape"] == "depth_capped" and 0.02 <= rec["object"]["mass_kg"] <= 5.0
    assert len(rec["grasps"]) == 2
    for g in rec["grasps"]:
        assert g["outcome"]["reason"] and isinstance(g["outcome"]["success"], bool)
    # the estimated world: z up (the true world's up), camera at the true height above the table
    W = np.asarray(rec["object"]["world_from_camera"])
    up_cam = np.linalg.inv(W)[:3, 2]
    true_up = np.linalg.inv(scene.camera_pose)[:3, 2]
    assert np.degrees(np.arccos(np.clip(up_cam @ true_up, -1, 1))) < 2.0
    assert W[2, 3] == pytest.approx(scene.camera_pose[2, 3] - scene.table_z, abs=0.005)


@pytest.mark.slow
def test_verify_with_mesh_and_pose_is_exact(rendered, capsys, monkeypatch):
    folder, scene, ply, mesh, pose_json = rendered
    monkeypatch.setenv(meshfile.CACHE_ENV, str(folder / "cache"))
    prefix = folder / "mesh"
    assert main(["verify", str(ply), *FAST, "--mesh", str(mesh), "--mesh-pose", str(pose_json),
                 "--out", str(prefix)]) == 0
    out = capsys.readouterr().out
    assert "(object: mesh, exact)" in out
    rec = _record(prefix)
    assert rec["approximate_object"] is False
    o = rec["object"]
    assert o["kind"] == "mesh" and o["approximate"] is False and o["world_frame"] == "table estimate"
    assert o["mesh"]["origin"] == "file" and o["mesh"]["parts"] >= 1
    assert abs(o["table_snap_m"]) < 0.005  # the pose put the mesh on the estimated table
    assert len(rec["grasps"]) == 2 and all(g["outcome"]["reason"] for g in rec["grasps"])


def test_verify_refuses_early_what_cannot_work(rendered, tmp_path, capsys, monkeypatch):
    """Bad input fails before the plan, with the option or field named."""
    folder, scene, ply, mesh, pose_json = rendered
    from jaxgrasp.commands import plan as plan_module

    def no_plan(*a, **k):
        raise AssertionError("planned although the input is refused")

    monkeypatch.setattr(plan_module, "plan", no_plan)
    bad = tmp_path / "bad.json"
    cases = []
    for text, match in (('{"pose": [[1, 0, 0], [0, 1, 0]]}', "field 'pose': expected a 4x4 array"),
                        ('{"pos": []}', "unknown field"),
                        ('{"frame": "camera"}', "missing field 'pose'"),
                        ('{"pose": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], "frame": "table"}',
                         "field 'frame': must be one of camera, world"),
                        ('{"pose": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}', "must be a rotation"),
                        ("not json", "not valid JSON")):
        cases.append((["--mesh", str(mesh), "--mesh-pose", str(bad)], text, match))
    cases += [
        (["--mesh", str(mesh)], None, "--mesh and --mesh-pose go together"),
        (["--mesh", str(folder / "none.obj"), "--mesh-pose", str(pose_json)], None, "--mesh: .*does not exist"),
        (["--mesh", str(mesh), "--mesh-pose", str(pose_json), "--mesh-decompose", "vhacd"], None,
         "--mesh-decompose: must be one of auto, coacd, hull"),
        (["--mesh", str(mesh), "--mesh-pose", str(pose_json), "--mesh-scale", "0"], None, "--mesh-scale: must be"),
        (["--mesh", str(pose_json), "--mesh-pose", str(pose_json)], None, "--mesh: .*unknown mesh format '.json'"),
        (["--set", "preprocess.remove_table=false"], None, "carries no camera pose and preprocess.remove_table"),
    ]
    world = tmp_path / "world.json"
    world.write_text(json.dumps({"pose": np.eye(4).tolist(), "frame": "world"}))
    cases.append((["--mesh", str(mesh), "--mesh-pose", str(world)], None,
                  "'world' needs a source with a given camera pose"))
    for extra, text, match in cases:
        if text is not None:
            bad.write_text(text)
        assert main(["verify", str(ply), *FAST, *extra]) == 2, extra
        err = capsys.readouterr().err
        import re

        assert re.search(match, err), (match, err)
    # sources without a world frame
    for source, match in (("shape:cylinder", "synthetic cloud without a table"),):
        assert main(["verify", source, *FAST]) == 2
        assert match in capsys.readouterr().err
    from jaxgrasp.sources import load_object_cloud

    npz = load_object_cloud(str(ply)).cloud.save(tmp_path / "object.npz")
    assert main(["verify", str(npz or tmp_path / "object.npz"), *FAST]) == 2
    assert "saved ObjectCloud" in capsys.readouterr().err


def test_table_frame_from_the_support_plane():
    """z along the plane's normal towards the camera, origin under the centroid, x along the view
    projected on the plane; a plane seen straight down still gives a frame."""
    from jaxgrasp.perception.preprocess import table_frame

    # a camera 0.5 m above a table, looking down at 45 deg: world up in the camera frame
    up = np.array([0.0, -np.sqrt(0.5), -np.sqrt(0.5)])
    centre = np.array([0.0, 0.0, 0.7071])  # a point of the table in front of the camera
    plane = np.append(up, -up @ centre)
    pts = centre + 0.05 * up + np.random.default_rng(0).normal(0, 0.01, (50, 3))
    for p in (plane, -3.0 * plane):  # any scale and sign
        W = table_frame(p, pts)
        assert np.allclose(W[:3, :3] @ W[:3, :3].T, np.eye(3), atol=1e-12)
        assert np.allclose(W[:3, :3] @ up, [0, 0, 1], atol=1e-9)
        assert W[2, 3] == pytest.approx(0.5, abs=1e-3)  # the camera's height above the table
        o = W[:3, :3] @ pts.mean(0) + W[:3, 3]
        assert np.allclose(o[:2], 0.0, atol=1e-9) and o[2] > 0  # the origin under the centroid
        view = W[:3, :3] @ [0, 0, 1.0]
        assert view[0] > 0.7 and abs(view[1]) < 1e-9  # the camera looks along +x
    W = table_frame([0, 0, -1.0, 0.8], np.array([[0.0, 0.0, 0.7]]))  # straight down
    assert np.allclose(W[:3, 3], [0, 0, 0.8]) and np.allclose(W[:3, :3] @ [0, 0, -1.0], [0, 0, 1])
    from jaxgrasp.errors import PerceptionError

    with pytest.raises(PerceptionError, match="table_frame"):
        table_frame([0, 0, 0, 1.0], np.zeros((3, 3)))


def test_loaded_cloud_world_pose(rendered, tmp_path):
    from jaxgrasp.sources import load_object_cloud

    folder, scene, ply, _, _ = rendered
    got = load_object_cloud(str(ply))
    assert got.perception.camera_pose is None and got.perception.world_frame == "table estimate"
    assert np.allclose(got.world_pose, got.perception.table_frame)
    lib = load_object_cloud("object:water_bottle")
    assert lib.perception.world_frame == "given" and np.allclose(lib.world_pose, lib.scene.camera_pose)
    syn = load_object_cloud("shape:cylinder")
    W = syn.world_pose
    assert np.allclose(W @ syn.info.camera_from_world, np.eye(4))
    npz = tmp_path / "o.npz"
    got.cloud.save(npz)
    assert load_object_cloud(str(npz)).world_pose is None
