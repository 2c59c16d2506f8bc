"""Perception input/output: PLY/PCD/NPZ/NPY/depth round trips and every bad-input error."""

from __future__ import annotations

import json

import numpy as np
import open3d as o3d
import pytest

from jaxgrasp.errors import InputError
from jaxgrasp.objects import Intrinsics, ViewConfig, get_object, make_scene
from jaxgrasp.perception import (
    NO_NOISE, PreprocessConfig, UnseenConfig, cloud_from_file, cloud_from_scene, read_cloud, read_depth,
    read_point_file, render, write_depth, write_point_cloud,
)
from jaxgrasp.perception.io import depth_to_points, is_object_cloud_file, sidecar_path

SMALL = Intrinsics().scaled(0.5)
PRE = PreprocessConfig(voxel_size=0.003)


@pytest.fixture(scope="session")
def scene():
    return make_scene(get_object("water_bottle"), ViewConfig(distance=0.55, elevation_deg=35.0), SMALL)


@pytest.fixture(scope="session")
def rendering(scene):
    return render(scene, NO_NOISE)


@pytest.fixture(scope="session")
def cloud_points(rendering):
    return rendering.points[::7]


# ---------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("suffix", [".ply", ".pcd", ".npz", ".npy"])
def test_point_cloud_round_trip(tmp_path, cloud_points, suffix):
    path = tmp_path / f"cloud{suffix}"
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.2, 0.3]
    write_point_cloud(path, cloud_points, camera_pose=pose)
    raw = read_point_file(path)
    tol = 1e-6 if suffix == ".pcd" else 1e-12  # PCD stores float32 coordinates
    assert raw.points.shape == cloud_points.shape
    assert np.allclose(raw.points, cloud_points, atol=tol)
    assert raw.source == str(path)
    if suffix == ".npz":
        assert np.allclose(raw.camera_pose, pose)


def test_ascii_ply_and_pcd_from_open3d(tmp_path, cloud_points):
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud_points))
    for suffix in (".ply", ".pcd"):
        path = tmp_path / f"ascii{suffix}"
        o3d.io.write_point_cloud(str(path), pcd, write_ascii=True)
        assert np.allclose(read_cloud(path).points, cloud_points, atol=1e-5)


@pytest.mark.parametrize("suffix,tol", [(".png", 0.0006), (".npy", 1e-6)])
def test_depth_round_trip(tmp_path, rendering, scene, suffix, tol):
    path = tmp_path / f"depth{suffix}"
    write_depth(path, rendering.depth, SMALL, scene.camera_pose)
    meta = json.loads(sidecar_path(path).read_text())
    assert meta["fx"] == SMALL.fx and len(meta["camera_pose"]) == 4
    raw = read_depth(path)
    assert raw.intrinsics == SMALL
    assert np.allclose(raw.camera_pose, scene.camera_pose)
    assert raw.points.shape == rendering.points.shape
    # depth quantised to 1 mm in PNG: points move along their rays by at most 0.5 mm * |ray|
    assert np.max(np.abs(raw.points[:, 2] - rendering.points[:, 2])) <= tol
    assert np.allclose(depth_to_points(rendering.depth, SMALL), rendering.points, atol=1e-5)


def test_pipeline_from_depth_file_matches_scene(tmp_path, rendering, scene):
    path = tmp_path / "depth.png"
    write_depth(path, rendering.depth, SMALL, scene.camera_pose)
    from_file = cloud_from_file(path, PRE, UnseenConfig())
    from_scene = cloud_from_scene(scene, NO_NOISE, PRE, UnseenConfig())
    assert from_file.cloud.num_points == pytest.approx(from_scene.cloud.num_points, rel=0.05)
    assert from_file.seconds["read"] > 0
    assert from_file.camera_pose is not None


def test_object_cloud_npz_detected(tmp_path, scene):
    res = cloud_from_scene(scene, NO_NOISE, PRE, UnseenConfig())
    path = tmp_path / "object.npz"
    res.cloud.save(path)
    assert is_object_cloud_file(path)
    write_point_cloud(tmp_path / "raw.npz", res.points)
    assert not is_object_cloud_file(tmp_path / "raw.npz")


def test_presets_map_onto_perception_configs():
    from jaxgrasp.config import load_config

    cfg = load_config("camera/kinect_v1", overrides=["preprocess.voxel_size=0.004"])
    pre, un = cfg.preprocess, cfg.unseen
    intr, view, noise = cfg.camera.native()
    assert pre.voxel_size == 0.004 and pre.d_max == cfg.preprocess.d_max
    assert un.step == 0.0 and un.boundary_radius == cfg.unseen.boundary_radius
    assert (intr.width, intr.height) == (640, 480) and view.distance == cfg.camera.distance
    assert noise.sigma(1.0) == pytest.approx(cfg.camera.noise.sigma_b)


# ---------------------------------------------------------------------------- bad inputs


def _write(path, data: bytes):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("suffix", [".ply", ".pcd", ".npz", ".npy", ".png"])
def test_missing_file(tmp_path, suffix):
    path = tmp_path / f"nothing{suffix}"
    with pytest.raises(InputError, match="does not exist") as exc:
        read_cloud(path, SMALL)
    assert str(path) in str(exc.value)


@pytest.mark.parametrize("suffix", [".ply", ".pcd", ".npz", ".npy", ".png"])
def test_unparsable_file(tmp_path, suffix):
    path = _write(tmp_path / f"garbage{suffix}", b"\x00\x01 this is not a point cloud \xff" * 10)
    with pytest.raises(InputError, match="cannot be") as exc:
        read_cloud(path, SMALL)
    assert str(path) in str(exc.value)


def test_truncated_ply(tmp_path):
    path = _write(tmp_path / "trunc.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 100\n"
                  b"property float x\nproperty float y\nproperty float z\nend_header\n" + b"\x00" * 12)
    with pytest.raises(InputError, match="cannot be parsed") as exc:
        read_cloud(path)
    assert str(path) in str(exc.value)


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
def test_truncated_binary_file(tmp_path, cloud_points, suffix):
    path = tmp_path / f"full{suffix}"
    write_point_cloud(path, cloud_points)
    data = path.read_bytes()
    cut = _write(tmp_path / f"cut{suffix}", data[: len(data) - 100])
    with pytest.raises(InputError, match="truncated") as exc:
        read_cloud(cut)
    assert str(cut) in str(exc.value)


def test_unknown_suffix(tmp_path):
    path = _write(tmp_path / "cloud.xyz", b"1 2 3\n")
    with pytest.raises(InputError, match="unknown point-cloud format"):
        read_cloud(path)


@pytest.mark.parametrize("kind", ["ply", "pcd", "npz", "npy", "png", "depth_npy"])
def test_empty_file(tmp_path, kind):
    if kind == "ply":
        path = _write(tmp_path / "e.ply", b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n"
                      b"property float y\nproperty float z\nend_header\n")
    elif kind == "pcd":
        path = _write(tmp_path / "e.pcd", b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                      b"WIDTH 0\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA ascii\n")
    elif kind == "npz":
        path = tmp_path / "e.npz"
        np.savez(path, points=np.zeros((0, 3)))
    elif kind == "npy":
        path = tmp_path / "e.npy"
        np.save(path, np.zeros((0, 3)))
    else:
        path = tmp_path / ("e.png" if kind == "png" else "e_depth.npy")
        write_depth(path, np.zeros((SMALL.height, SMALL.width)), SMALL)
    with pytest.raises(InputError, match="no points") as exc:
        read_cloud(path, SMALL)
    assert str(path) in str(exc.value)


@pytest.mark.parametrize("kind", ["ply", "pcd", "npz", "npy"])
def test_rows_of_nan_are_pixels_without_a_return(tmp_path, kind, cloud_points):
    """An organized cloud (PCL, a ROS PointCloud2 that is not dense) marks a pixel without a
    return by a point of three NaN: such rows are dropped, the rest read unchanged; a cloud of
    nothing but them holds no points."""
    pts = cloud_points.copy()
    holes = np.zeros(len(pts), bool)
    holes[::7] = True
    pts[holes] = np.nan
    for name, arr in (("some", pts), ("all", np.full((20, 3), np.nan))):
        path = tmp_path / f"{name}.{kind}"
        if kind in ("ply", "pcd"):
            o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(arr)))
        elif kind == "npz":
            np.savez(path, points=arr)
        else:
            np.save(path, arr)
        if name == "some":
            np.testing.assert_allclose(read_cloud(path, SMALL).points, cloud_points[~holes], atol=1e-6)
        else:
            with pytest.raises(InputError, match="holds no points .*all 20 rows are NaN"):
                read_cloud(path, SMALL)


@pytest.mark.parametrize("kind", ["ply", "pcd", "npz", "npy", "depth_npy"])
def test_non_finite_values(tmp_path, kind, cloud_points):
    pts = cloud_points.copy()
    pts[5, 1] = np.nan
    pts[9, 2] = np.inf
    if kind in ("ply", "pcd"):
        path = tmp_path / f"nan.{kind}"
        o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)))
    elif kind == "npz":
        path = tmp_path / "nan.npz"
        np.savez(path, points=pts)
    elif kind == "npy":
        path = tmp_path / "nan.npy"
        np.save(path, pts)
    else:
        path = tmp_path / "nan_depth.npy"
        d = np.full((SMALL.height, SMALL.width), 0.5, np.float32)
        d[3, 4] = np.nan
        np.save(path, d)
    with pytest.raises(InputError, match="non-finite") as exc:
        read_cloud(path, SMALL)
    assert str(path) in str(exc.value)


def test_depth_without_intrinsics(tmp_path):
    path = tmp_path / "d.npy"
    np.save(path, np.full((24, 32), 0.5, np.float32))
    with pytest.raises(InputError, match="needs intrinsics"):
        read_cloud(path)
    with pytest.raises(InputError, match="intrinsics say"):
        read_cloud(path, SMALL)


def test_depth_png_must_be_16_bit(tmp_path):
    path = tmp_path / "eight.png"
    o3d.io.write_image(str(path), o3d.geometry.Image(np.full((SMALL.height, SMALL.width), 7, np.uint8)))
    with pytest.raises(InputError, match="16-bit"):
        read_cloud(path, SMALL)


def test_bad_shapes_and_pose(tmp_path):
    path = tmp_path / "bad.npz"
    np.savez(path, points=np.zeros((5, 2)))
    with pytest.raises(InputError, match=r"shape \(n, 3\)"):
        read_cloud(path)
    np.savez(path, xyz_wrong=np.zeros((5, 3)))
    with pytest.raises(InputError, match="no array 'points'"):
        read_cloud(path)
    np.savez(path, points=np.ones((5, 3)), camera_pose=np.full((4, 4), 2.0))
    with pytest.raises(InputError, match="rotation"):
        read_cloud(path)
