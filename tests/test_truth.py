"""The true-surface cloud (perfect perception, ``jaxgrasp bench --quality --true-surface``): on
the object's outer surface only, outward normals, nothing under the object, the true table plane,
and the benchmark's case planned on it."""

from __future__ import annotations

import numpy as np
import pytest

from jaxgrasp.cli import main
from jaxgrasp.errors import InputError
from jaxgrasp.objects import get_object, make_scene
from jaxgrasp.objects.base import ObjectModel, Primitive
from jaxgrasp.perception.truth import ON_TABLE, surface_samples, true_cloud


def _world(scene, cloud):
    P = np.asarray(cloud.valid_points(), np.float64)
    N = np.asarray(cloud.normals, np.float64)[np.asarray(cloud.mask)]
    R, t = scene.camera_pose[:3, :3], scene.camera_pose[:3, 3]
    return P @ R.T + t, N @ R.T


def test_can_surface_normals_plane():
    obj = get_object("soup_can")  # a 20-sided prism, 33.5 mm across the corners, 102 mm tall
    scene = make_scene(obj)
    cloud = true_cloud(scene, 0.003)
    W, N = _world(scene, cloud)
    x0, y0 = scene.object_pose[:2, 3]
    rad = np.hypot(W[:, 0] - x0, W[:, 1] - y0)
    R, H = 0.0335, 0.102
    apothem = R * np.cos(np.pi / 20)
    side = W[:, 2] > 0.004
    side &= W[:, 2] < H - 0.004
    # the side's points lie on the prism's wall (between its apothem and its corners), the top's
    # on the lid, and nothing lies below the lid inside the wall (no interior, no bottom face)
    assert np.all((rad[side] > apothem - 0.001) & (rad[side] < R + 1e-4))
    top = W[:, 2] > H - 1e-4
    assert top.sum() > 0.5 * np.pi * apothem**2 / 0.003**2  # the lid is covered
    inner = (rad < apothem - 0.004) & (W[:, 2] < H - 0.001)
    assert not inner.any()
    assert not np.any((W[:, 2] < ON_TABLE) & (N[:, 2] < -0.5))
    # normals: unit, outward (radial on the wall, up on the lid)
    assert np.allclose(np.linalg.norm(N, axis=1), 1.0, atol=1e-6)
    radial = np.stack([W[:, 0] - x0, W[:, 1] - y0], 1) / rad[:, None]
    assert np.all(np.einsum("ij,ij->i", N[side, :2], radial[side]) > 0.95)
    assert np.all(N[top & (rad < apothem - 0.003), 2] > 0.99)
    # the true plane: the table top (world z = table_z) in the camera frame, oriented to the camera
    plane = np.asarray(cloud.plane, np.float64)
    P = np.asarray(cloud.valid_points(), np.float64)
    assert np.allclose(P @ plane[:3] + plane[3], W[:, 2] - scene.table_z, atol=1e-6)
    assert plane[3] > 0
    assert cloud.num_unseen == 0


def test_overlapping_parts_leave_no_interior_samples():
    a = Primitive("box", (0.02, 0.02, 0.02), pos=(0.0, 0.0, 0.02))
    b = Primitive("box", (0.02, 0.02, 0.02), pos=(0.02, 0.0, 0.02))  # overlaps a over x in [0, 0.02]
    obj = ObjectModel("two_boxes", (a, b), 0.1, 0.5)
    pts, nrm, part = surface_samples(obj, np.eye(4), 0.003, seed=1)
    # the union is x in [-0.02, 0.04], |y| <= 0.02, z in [0, 0.04]: every sample on its boundary
    lo, hi = np.array([-0.02, -0.02, 0.0]), np.array([0.04, 0.02, 0.04])
    gap = np.minimum(pts - lo, hi - pts).min(axis=1)
    assert np.all(gap > -1e-9) and np.all(gap < 1e-6)
    assert set(np.unique(part)) == {0, 1}
    # b's face at x = 0 and a's at x = 0.02 lie inside the union: none of their samples is kept
    assert not np.any(np.isclose(pts[part == 1, 0], 0.0, atol=1e-9))
    assert not np.any(np.isclose(pts[part == 0, 0], 0.02, atol=1e-9))


def test_voxel_is_checked():
    scene = make_scene(get_object("soup_can"))
    for bad in (0.0, -0.001, 0.2, "3 mm"):
        with pytest.raises(InputError, match=r"voxel: must lie in \(0, 0.05\] m"):
            true_cloud(scene, bad)


def test_benchmark_case_on_the_true_surface():
    import zlib

    from jaxgrasp.benchmarks import quality as Q
    from jaxgrasp.config import load_config

    cfg = load_config(overrides=Q.NOISE)
    obj = get_object("soup_can")
    view = Q.make_views("soup_can", 1, 0, cfg.camera)[0]
    timing = {"perception_s": 0.0, "reach_s": 0.0, "kernel_compiles": 0, "kernel_compile_s": 0.0,
              "kernel_steady_s": []}
    rng = np.random.default_rng([0, zlib.crc32(b"soup_can"), 1])
    case = Q._plan_case(obj, view, cfg, 256, rng, timing, Q.QUICK_PAD, true_surface=True)
    intr, v, _ = Q.view_config(cfg, view)
    want = true_cloud(make_scene(obj, v, intr), Q.TRUE_VOXEL)
    assert case["status"] == "ok" and case["points"] == want.num_points and case["unseen"] == 0
    assert case["feasible"] > 0 and len(case["picks"]["top"]) == Q.TOP


def test_true_surface_needs_single_object_quality(capsys):
    assert main(["bench", "--quality", "--clutter", "--true-surface"]) == 2
    assert "--true-surface: needs --quality" in capsys.readouterr().err
    assert main(["bench", "--true-surface"]) == 2
