"""Perception under sensor noise (issue 17): the virtual camera's artefacts, the noise-aware table
band, outlier removal and the cluster checks that refuse a table cloud with a clear message."""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import open3d as o3d
import pytest

from jaxgrasp.errors import InputError, PerceptionError
from jaxgrasp.objects import Intrinsics, ViewConfig, get_object, make_scene
from jaxgrasp.perception import CameraNoise, PreprocessConfig, cloud_from_scene, preprocess, render
from jaxgrasp.perception.camera import FLYING_LABEL, NO_RETURN, OBJECT_LABEL, SENSOR_PROFILES, sensor_profile
from jaxgrasp.perception.preprocess import check_cluster, table_noise

SMALL = Intrinsics().scaled(0.5)  # 320 x 240
PRE = PreprocessConfig()


@pytest.fixture(scope="module")
def can_scene():
    return make_scene(get_object("soup_can"), ViewConfig(distance=0.6, elevation_deg=45.0), SMALL)


def _mesh_distance(rendering, pts):
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(rendering.object_vertices.astype(np.float32)),
                     o3d.core.Tensor(rendering.object_faces.astype(np.uint32)))
    return rc.compute_distance(o3d.core.Tensor(np.asarray(pts, np.float32))).numpy()


def _table_share(res, scene) -> float:
    """Share of perceived points nearer the true table top than the object and > 3 mm off it."""
    d_obj = _mesh_distance(res.rendering, res.points)
    T = np.asarray(scene.camera_pose)
    z = res.points @ T[:3, :3].T[:, 2] + T[2, 3]
    return float(np.mean((np.abs(z - scene.table_z) < d_obj) & (d_obj > 0.003)))


# ----------------------------------------------------------------------------------- camera


@pytest.mark.parametrize("field, value", [
    ("flying_fraction", 0.8), ("hole_fraction", 0.05), ("quantization", 0.003), ("direction", "isotropic"),
])
def test_each_artefact_is_deterministic_for_a_seed(can_scene, field, value):
    """Same seed, same image; another seed, another image; and the artefact changes the image."""
    nz = CameraNoise(sigma_a=0.001, sigma_b=0.0, seed=5, **{field: value})
    a, b = render(can_scene, nz), render(can_scene, nz)
    assert np.array_equal(a.depth, b.depth) and np.array_equal(a.labels, b.labels)
    assert np.array_equal(a.points, b.points)
    c = render(can_scene, dataclasses.replace(nz, seed=6))
    assert not np.array_equal(a.depth, c.depth)
    plain = render(can_scene, CameraNoise(sigma_a=0.001, sigma_b=0.0, seed=5))
    assert not np.array_equal(a.depth, plain.depth)


def test_flying_pixels_lie_between_the_surfaces_at_depth_edges(can_scene):
    clean = render(can_scene, CameraNoise(0.0, 0.0, 90.0, 90.0, 0))
    r = render(can_scene, CameraNoise(0.0, 0.0, 90.0, 90.0, seed=1, flying_fraction=1.0, flying_edge=0.02))
    fly = r.labels == FLYING_LABEL
    assert fly.sum() > 50
    # only where the clean image has a depth edge, and with a depth between its near and far sides
    d = np.where(clean.depth > 0, clean.depth, np.nan)
    pad = np.pad(d, 1, constant_values=np.nan)
    H, W = d.shape
    st = np.stack([pad[i:i + H, j:j + W] for i in range(3) for j in range(3)])
    with np.errstate(all="ignore"), pytest.warns(RuntimeWarning):  # all-NaN neighbourhoods off the scene
        near, far = np.nanmin(st, 0), np.nanmax(st, 0)
    assert np.all(far[fly] - near[fly] > 0.02)
    assert np.all((r.depth[fly] >= near[fly] - 1e-5) & (r.depth[fly] <= far[fly] + 1e-5))
    # everything else is untouched (no noise configured)
    same = ~fly & (r.depth > 0)
    assert np.allclose(r.depth[same], clean.depth[same])


def test_holes_cover_their_fraction_in_blobs(can_scene):
    clean = render(can_scene, CameraNoise(0.0, 0.0, 90.0, 90.0, 0))
    r = render(can_scene, CameraNoise(0.0, 0.0, 90.0, 90.0, seed=2, hole_fraction=0.1, hole_size=10))
    lost = (clean.depth > 0) & (r.depth == 0)
    assert lost.mean() == pytest.approx(0.1 * (clean.depth > 0).mean(), rel=0.25)
    assert np.all(r.labels[lost] == NO_RETURN)
    # blobs, not salt-and-pepper: most lost pixels have a lost 4-neighbour
    nb = np.zeros_like(lost)
    nb[1:] |= lost[:-1]
    nb[:-1] |= lost[1:]
    nb[:, 1:] |= lost[:, :-1]
    nb[:, :-1] |= lost[:, 1:]
    assert (nb[lost]).mean() > 0.9


def test_quantisation_steps_disparity(can_scene):
    q = 0.003
    r = render(can_scene, CameraNoise(0.0, 0.0, 90.0, 90.0, seed=0, quantization=q))
    inv = 1.0 / r.depth[r.depth > 0].astype(np.float64)
    k = inv / q
    assert np.allclose(k, np.round(k), atol=2e-3)  # float32 depth
    clean = render(can_scene, CameraNoise(0.0, 0.0, 90.0, 90.0, 0))
    on = clean.depth > 0
    z = clean.depth[on].astype(float)
    assert np.all(np.abs(r.depth[on] - z) <= 0.5 * q * z * z * 1.05 + 1e-6)


def test_ray_noise_moves_points_along_their_rays(can_scene):
    r = render(can_scene, CameraNoise(0.003, 0.0, 90.0, 90.0, seed=4))
    clean = render(can_scene, CameraNoise(0.0, 0.0, 90.0, 90.0, 0))
    assert len(r.points) == len(clean.points)
    cross = np.linalg.norm(np.cross(r.points, clean.points), axis=1) / np.linalg.norm(clean.points, axis=1)
    assert cross.max() < 1e-5  # same ray
    iso = render(can_scene, CameraNoise(0.003, 0.0, 90.0, 90.0, seed=4, direction="isotropic"))
    off = np.linalg.norm(np.cross(iso.points, clean.points), axis=1) / np.linalg.norm(clean.points, axis=1)
    assert np.median(off) > 0.001  # off the ray


def test_sensor_profiles_validate_and_render(can_scene):
    assert set(SENSOR_PROFILES) == {"structured_light", "stereo", "tof"}
    for name in SENSOR_PROFILES:
        nz = sensor_profile(name, seed=3)
        assert nz.seed == 3
        assert (render(can_scene, nz).labels == OBJECT_LABEL).sum() > 500
    with pytest.raises(InputError, match="sensor profile: must be one of"):
        sensor_profile("lidar")
    with pytest.raises(InputError, match="direction"):
        CameraNoise(direction="sideways")


# ---------------------------------------------------------------------------- preprocessing


@pytest.mark.parametrize("sigma", [0.001, 0.003])
def test_table_noise_is_estimated_along_the_rays(can_scene, sigma):
    res = cloud_from_scene(can_scene, CameraNoise(sigma, 0.0, 75.0, 88.0, seed=7), PRE)
    assert res.depth_noise == pytest.approx(sigma, rel=0.2)
    # the band follows the noise normal to the table (3.5 sigma within the floor and ceiling)
    assert PRE.plane_distance <= res.plane_band <= PRE.plane_distance_max
    table = [s for s in res.steps if s.name == "table_plane"][0]
    assert "depth noise" in table.parameter and "band" in table.parameter
    assert res.to_dict()["depth_noise_m"] == pytest.approx(res.depth_noise)


def test_table_noise_from_points_below_the_plane():
    rng = np.random.default_rng(0)
    n = 20000
    xy = rng.uniform(-0.2, 0.2, (n, 2))
    pts = np.c_[xy, np.full(n, 0.6)] + rng.normal(0, 0.002, n)[:, None] * np.array([0, 0, 1.0])
    obj = np.c_[rng.uniform(-0.03, 0.03, (3000, 2)), rng.uniform(0.5, 0.59, 3000)]  # above (nearer the camera)
    plane = np.array([0, 0, -1.0, 0.6])  # normal towards the camera at the origin
    sn, sr = table_noise(np.concatenate([pts, obj]), plane, 0.04)
    assert sn == pytest.approx(0.002, rel=0.1)
    assert sr >= sn
    assert table_noise(obj, plane, 0.04) == (None, None)


def test_three_mm_scene_gives_an_object_cloud_without_table_points(can_scene):
    """3 mm along the rays at 0.6 m with flying pixels and holes: no table points, >= 95 % of the
    points within 5 mm of the can, and the noise reported."""
    nz = CameraNoise(0.003, 0.0, 75.0, 88.0, seed=11, flying_fraction=0.5, hole_fraction=0.02)
    res = cloud_from_scene(can_scene, nz, PRE)
    d = _mesh_distance(res.rendering, res.points)
    assert _table_share(res, can_scene) == 0.0
    assert np.mean(d < 0.005) >= 0.95
    assert res.depth_noise == pytest.approx(0.003, rel=0.25)


def test_outlier_step_removes_flying_pixels(can_scene):
    """Flying pixels float between the can and the table behind it: the outlier step removes most
    of those left after the table band, and few points on the can."""
    r = render(can_scene, CameraNoise(0.0, 0.0, 90.0, 90.0, seed=3, flying_fraction=1.0))
    pre = preprocess(r.points, PRE, can_scene.camera_pose, keep_stages=True)
    before, after = pre.stages["far_side"], pre.stages["outliers"]
    off = lambda p: _mesh_distance(r, p) > 0.005  # noqa: E731
    assert off(before).sum() > 20
    assert off(after).sum() < 0.5 * off(before).sum()
    assert (~off(after)).sum() > 0.97 * (~off(before)).sum()


@pytest.mark.parametrize("sigma, object_loss", [(0.0, 0.02), (0.003, 0.05)])
def test_flying_pixel_filter_on_the_image_grid(can_scene, sigma, object_loss):
    """With the image grid known, mixed pixels (fewer than 2 of 8 neighbours at their depth) are
    removed: most of the flying pixels, few of the object's own points (silhouette pixels beside
    mixed ones; at 3 mm noise also its noisiest, under 5 %) and of the table's; without
    intrinsics the step is off."""
    from jaxgrasp.perception.preprocess import flying_pixels

    r = render(can_scene, CameraNoise(sigma, 0.0, 90.0, 90.0, seed=3, flying_fraction=0.5))
    fly = r.point_labels == FLYING_LABEL
    drop = flying_pixels(r.points, can_scene.intrinsics, PRE.flying_tolerance, PRE.flying_neighbors)
    assert fly.sum() > 100
    assert drop[fly].mean() > 0.6
    assert drop[r.point_labels == OBJECT_LABEL].mean() < object_loss
    assert drop[~fly].mean() < 0.03
    pre = preprocess(r.points, PRE, can_scene.camera_pose, intrinsics=can_scene.intrinsics)
    step = {s.name: s for s in pre.steps}["flying_pixels"]
    assert step.kept == len(r.points) - drop.sum()
    pre0 = preprocess(r.points, PRE, can_scene.camera_pose)
    step0 = {s.name: s for s in pre0.steps}["flying_pixels"]
    assert step0.kept == len(r.points) and "no image grid" in step0.parameter


def test_a_cluster_that_is_the_table_is_refused_with_what_was_seen():
    """The failure this issue reported: a table band too narrow for the noise (here a fixed 3 mm
    band, no outlier removal, isotropic 3 mm noise at 640 x 480) leaves table points above the
    plane that join the mug's cluster: refused, with what was seen. The noise-aware band removes
    them from the same image."""
    scene = make_scene(get_object("mug"), ViewConfig(distance=0.6, elevation_deg=45.0), Intrinsics())
    nz = CameraNoise(0.003, 0.0, 88.0, 88.0, seed=1, direction="isotropic")
    narrow = dataclasses.replace(PRE, plane_distance=0.003, plane_sigmas=0.0, outlier_neighbors=0,
                                 max_depth_noise=0.1)
    with pytest.raises(PerceptionError) as e:
        cloud_from_scene(scene, nz, narrow)
    msg = str(e.value)
    assert msg.startswith("scene:mug: the object cluster contains the table: ")
    assert "mm of the plane and more than 2 cm from anything higher; depth noise estimated at" in msg
    assert "plane_sigmas" in msg and "not planned on" in msg
    res = cloud_from_scene(scene, nz, dataclasses.replace(narrow, plane_sigmas=PRE.plane_sigmas))
    assert _table_share(res, scene) < 0.01


def test_a_flat_cluster_in_the_table_plane_is_refused():
    rng = np.random.default_rng(0)
    plane = np.array([0, 0, -1.0, 0.6])
    flat = np.c_[rng.uniform(-0.05, 0.05, (500, 2)), 0.6 - rng.uniform(0.0, 0.006, 500)]
    with pytest.raises(PerceptionError, match=r"flat\.ply: the object cluster is planar and lies in the table plane: "
                                              r"all of its 500 points lie within 7\.0 mm"):
        check_cluster(flat, plane, 0.005, 0.001, PRE, None, "flat.ply")


def test_cluster_checks_size_and_border():
    rng = np.random.default_rng(1)
    plane = np.array([0, 0, -1.0, 0.6])
    big = np.c_[rng.uniform(-0.5, 0.5, (2000, 2)), rng.uniform(0.45, 0.55, 2000)]
    with pytest.raises(PerceptionError, match=r"spans 1\.\d\d m .*max_object_size=0.6 m"):
        check_cluster(big, plane, 0.005, 0.001, PRE, None, "big")
    intr = types.SimpleNamespace(fx=262.5, fy=262.5, cx=159.5, cy=119.5, width=320, height=240)
    # a blob whose right part projects beyond the image's right edge
    z = rng.uniform(0.5, 0.55, 2000)
    u = rng.uniform(250, 330, 2000)
    v = rng.uniform(100, 140, 2000)
    pts = np.c_[(u - 159.5) * z / 262.5, (v - 119.5) * z / 262.5, z]
    with pytest.raises(PerceptionError, match="reaches the image's right edge"):
        check_cluster(pts, plane, 0.005, 0.001, PRE, intr, "cut")
    inside = pts[u < 300]
    check_cluster(inside, plane, 0.005, 0.001, PRE, intr, "inside")  # no error


def test_too_noisy_a_cloud_is_refused(can_scene):
    with pytest.raises(PerceptionError, match=r"depth noise estimated from the table is \d\.\d mm along the rays, "
                                              r"more than preprocess.max_depth_noise=4.5 mm"):
        cloud_from_scene(can_scene, CameraNoise(0.006, 0.0, 75.0, 88.0, seed=2), PRE)


def test_band_settings_validated():
    with pytest.raises(InputError, match="plane_distance_max"):
        PreprocessConfig(plane_distance=0.01, plane_distance_max=0.005)


# ------------------------------------------------------------------------------- benchmark


def test_perception_benchmark_small(tmp_path, capsys):
    """``jaxgrasp bench --perception`` on one object, one view, two levels: the table, the JSON
    (written atomically) and the verdicts; the pipeline before this issue is measured alongside."""
    import json

    from jaxgrasp.cli import main

    js = tmp_path / "perc.json"
    rc = main(["bench", "--perception", "--objects", "soup_can", "--views", "1", "--noise-levels", "0,3,6",
               "--json", str(js)])
    out = capsys.readouterr().out
    assert "device: cpu" in out and "sizes: 1 objects x 1 views x 3 noise levels" in out
    assert "target (current): up to 3 mm every run good: met" in out
    data = json.loads(js.read_text())
    rows = {(r["level_mm"], r["pipeline"]): r for r in data["summary"]}
    assert rows[(3.0, "current")]["good"] == 1
    # 6 mm is refused with the noise named, never perceived silently
    six = [r for r in data["runs"] if r["level_mm"] == 6.0][0]["current"]
    assert six["status"] == "error" and "depth noise estimated from the table" in six["error"]
    assert rows[(6.0, "before")]["errors"] == {}  # the old pipeline had no such check
    run3 = [r for r in data["runs"] if r["level_mm"] == 3.0][0]["current"]
    assert run3["within"] >= 0.95 and run3["table"] < 0.01 and run3["depth_noise_mm"] == pytest.approx(3.0, rel=0.4)
    assert rc == 0
    rc = main(["bench", "--perception", "--objects", "soup_can", "--views", "1", "--noise-levels", "a,b"])
    err = capsys.readouterr().err
    assert rc != 0 and "--noise-levels: expected comma-separated millimetres, got 'a,b'" in err
