"""Perception on a rendered scene: every preprocessing step, normals, unseen part, virtual camera."""

from __future__ import annotations

import dataclasses

import numpy as np
import open3d as o3d
import pytest
from scipy.spatial import cKDTree

from jaxgrasp.errors import InputError, PerceptionError
from jaxgrasp.objects import Intrinsics, ViewConfig, get_object, make_scene
from jaxgrasp.perception import (
    NO_NOISE, CameraNoise, PreprocessConfig, UnseenConfig, cloud_from_scene, preprocess, render,
    unseen_points,
)
from jaxgrasp.perception.camera import OBJECT_LABEL, TABLE_LABEL

SMALL = Intrinsics().scaled(0.5)  # 320 x 240
PRE = PreprocessConfig(voxel_size=0.003)
TOL = 0.005  # [m] "on the object": within 5 mm of its mesh


@pytest.fixture(scope="session")
def scene():
    return make_scene(get_object("spray_bottle"), ViewConfig(distance=0.6, elevation_deg=40.0), SMALL)


@pytest.fixture(scope="session")
def rendering(scene):
    return render(scene, CameraNoise(seed=3))


@pytest.fixture(scope="session")
def mesh_distance(rendering):
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(rendering.object_vertices.astype(np.float32)),
                     o3d.core.Tensor(rendering.object_faces.astype(np.uint32)))

    def dist(points):
        return rc.compute_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy()

    return dist


@pytest.fixture(scope="session")
def pre(rendering, scene):
    return preprocess(rendering.points, PRE, scene.camera_pose, "scene", keep_stages=True)


@pytest.fixture(scope="session")
def result(scene):
    return cloud_from_scene(scene, CameraNoise(seed=3), PRE, UnseenConfig())


def _on_object(dist, pts):
    return float(np.mean(dist(pts) <= TOL))


def _coverage(object_points, kept, plane=None, margin=0.0):
    """Fraction of the object's returns (above the plane by ``margin``) with a kept point within
    5 mm."""
    obj = object_points
    if plane is not None:
        obj = obj[obj @ plane[:3] + plane[3] > margin]
    d, _ = cKDTree(kept).query(obj)
    return float(np.mean(d <= TOL))


# ---------------------------------------------------------------------------- scene sanity


def test_rendered_scene_has_object_and_table(rendering):
    n_obj = int(np.sum(rendering.point_labels == OBJECT_LABEL))
    n_tab = int(np.sum(rendering.point_labels == TABLE_LABEL))
    assert n_obj > 1000 and n_tab > 5 * n_obj
    assert rendering.depth.shape == (240, 320) and rendering.depth.dtype == np.float32


# ---------------------------------------------------------------------------- each step


def test_voxel_step_thins_and_keeps_object(pre, rendering):
    kept = pre.stages["voxel_down_sample"]
    assert len(kept) < 0.9 * len(rendering.points)
    # every object return still has a voxel centroid nearby
    assert _coverage(rendering.object_points, kept) > 0.98


def test_distance_filter_drops_far_table(rendering, scene, mesh_distance):
    obj_far = np.linalg.norm(rendering.object_points, axis=1).max()
    cfg = dataclasses.replace(PRE, d_max=float(obj_far) + 0.01, remove_table=False,
                              max_object_size=10.0)  # the cluster here is the table: only the filter is tested
    out = preprocess(rendering.points, cfg, scene.camera_pose, keep_stages=True)
    kept = out.stages["distance_filter"]
    assert np.linalg.norm(kept, axis=1).max() <= obj_far + 0.01 + 1e-9
    assert len(kept) < len(out.stages["voxel_down_sample"])
    assert _coverage(rendering.object_points, kept) > 0.98


@pytest.mark.parametrize("step", ["table_plane", "far_side", "outliers", "largest_cluster", "smooth", "normals"])
def test_step_keeps_object_drops_table(pre, rendering, mesh_distance, step):
    kept = pre.stages[step]
    assert _on_object(mesh_distance, kept) >= 0.95
    # the object survives: its returns clear of the table are covered
    assert _coverage(rendering.object_points, kept, pre.plane, margin=2 * PRE.plane_distance) > 0.9


def test_plane_is_the_table(pre, scene):
    n_world = scene.camera_pose[:3, :3] @ pre.plane[:3]
    assert n_world[2] > 0.999  # table normal is world up (pointing to the camera side)
    # distance of the camera from the plane equals its height above the table
    assert pre.plane[3] == pytest.approx(scene.camera_pose[2, 3] - scene.table_z, abs=0.003)


def test_far_side_points_removed(rendering, scene):
    cfg = dataclasses.replace(PRE)
    pre0 = preprocess(rendering.points, cfg, scene.camera_pose)
    obj = rendering.object_points[:300]
    signed = obj @ pre0.plane[:3] + pre0.plane[3]
    below = obj - (signed + 0.05)[:, None] * pre0.plane[:3]  # 5 cm under the table
    pts = np.concatenate([rendering.points, below])
    out = preprocess(pts, cfg, scene.camera_pose, keep_stages=True)
    far = out.stages["far_side"]
    assert np.all(far @ out.plane[:3] + out.plane[3] > 0)
    assert len(out.stages["table_plane"]) > len(far)


def test_largest_cluster_drops_a_second_blob(rendering, scene):
    rng = np.random.default_rng(0)
    pre0 = preprocess(rendering.points, PRE, scene.camera_pose)
    c = pre0.points.mean(0) + 0.2 * scene.camera_pose[:3, 0]  # 20 cm to the right
    blob = c + rng.normal(scale=0.01, size=(400, 3))
    out = preprocess(np.concatenate([rendering.points, blob]), PRE, scene.camera_pose, keep_stages=True)
    assert len(out.points) == pytest.approx(len(pre0.points), rel=0.02)
    assert np.min(np.linalg.norm(out.points - c, axis=1)) > 0.05


def test_normals_point_towards_camera(result, mesh_distance):
    n, p = result.normals, result.points
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)
    assert np.all(np.einsum("ij,ij->i", n, -p) > 0)
    cn = np.asarray(result.cloud.normals)[np.asarray(result.cloud.mask)]
    assert np.all(np.einsum("ij,ij->i", cn, -p) > 0)


def test_steps_report_counts(result):
    names = [s.name for s in result.steps]
    assert names == ["input", "flying_pixels", "voxel_down_sample", "distance_filter", "table_plane", "far_side", "outliers",
                     "largest_cluster", "smooth", "normals", "boundary", "unseen"]
    counts = result.counts()
    assert counts["normals"] == result.cloud.num_points == len(result.points)
    assert counts["unseen"] == result.cloud.num_unseen
    assert "table_plane" in result.report()


# ---------------------------------------------------------------------------- unseen


def test_unseen_behind_silhouette_along_rays(result):
    b, u = result.boundary, result.unseen
    assert len(b) > 50 and len(u) > 100
    vox = UnseenConfig().voxel_size
    bd = b / np.linalg.norm(b, axis=1, keepdims=True)
    un = np.linalg.norm(u, axis=1)
    _, idx = cKDTree(bd).query(u / un[:, None], k=min(30, len(b)))
    best_perp = np.full(len(u), np.inf)
    best_depth = np.zeros(len(u))
    for j in range(idx.shape[1]):
        d = bd[idx[:, j]]
        along = np.einsum("ij,ij->i", u, d)
        perp = np.linalg.norm(u - along[:, None] * d, axis=1)
        better = perp < best_perp
        best_perp[better] = perp[better]
        best_depth[better] = along[better] - np.linalg.norm(b[idx[better, j]], axis=1)
    # each unseen point lies (within a voxel) on the ray through a boundary point, behind it
    assert np.all(best_perp <= np.sqrt(3) * vox + 1e-6)
    assert np.all(best_depth >= -np.sqrt(3) * vox)
    assert np.mean(best_depth > 0) > 0.95
    # nothing hidden under the table
    assert np.all(u @ result.plane[:3] + result.plane[3] > -np.sqrt(3) * vox)


def test_unseen_clipping_and_depth(result):
    un = unseen_points(result.points, result.normals, result.plane, UnseenConfig(clip_to_plane=False, depth_cap=False))
    assert np.min(un.points @ result.plane[:3] + result.plane[3]) < -0.02  # rays pass the table
    ext = float(np.max(result.points.max(0) - result.points.min(0)))
    assert un.depth == pytest.approx(ext)
    short = unseen_points(result.points, result.normals, None, UnseenConfig(depth=0.01))
    assert len(short.points) < len(un.points)
    off = unseen_points(result.points, result.normals, None, UnseenConfig(enabled=False))
    assert len(off.points) == 0


def test_ransac_plane_finds_the_table_and_is_deterministic():
    """A tilted plane of 3000 points with 1 mm noise and 40 % clutter above it: the fit is within
    1 mm and 0.5 deg of the truth, the inliers are the plane's points, and every call with the
    seed returns the same (numpy RANSAC: open3d's threaded one does not under load)."""
    from jaxgrasp.perception.preprocess import ransac_plane

    rng = np.random.default_rng(4)
    n = np.array([0.0, -0.6, -0.8])  # towards a camera at the origin, the table 0.6 m away
    e1, e2 = np.array([1.0, 0.0, 0.0]), np.cross(n, [1.0, 0.0, 0.0])
    uv = rng.uniform(-0.3, 0.3, (3000, 2))
    table = 0.6 * -n + uv[:, :1] * e1 + uv[:, 1:] * e2 + rng.normal(0, 0.001, (3000, 1)) * n
    clutter = 0.6 * -n + rng.uniform(-0.1, 0.1, (2000, 3)) + 0.12 * n
    pts = np.concatenate([table, clutter])
    plane, inl = ransac_plane(pts, 0.005, 3, 200, seed=0)
    assert np.degrees(np.arccos(abs(plane[:3] @ n))) < 0.5
    assert abs(abs(plane[3]) - 0.6) < 0.001 and np.linalg.norm(plane[:3]) == pytest.approx(1.0)
    assert set(inl.tolist()) >= set(np.nonzero(np.abs((table - 0.6 * -n) @ n) <= 0.004)[0].tolist())
    assert (inl < 3000).mean() > 0.98
    for _ in range(3):
        again, inl2 = ransac_plane(pts, 0.005, 3, 200, seed=0)
        assert np.array_equal(again, plane) and np.array_equal(inl2, inl)
    line = np.c_[np.linspace(0, 1, 50), np.zeros(50), np.zeros(50)]  # collinear: no plane
    flat, none = ransac_plane(line, 0.005, 3, 20, seed=0)
    assert not flat.any() and none.size == 0


def test_depth_cap_mask_keeps_the_seen_width_behind_the_front():
    """A can of radius 3 cm 0.5 m in front of the camera (z up): its seen front half spans 6 cm
    across, so unseen points are kept up to 6 cm behind its front (x <= 0.47 + 0.06)."""
    from jaxgrasp.perception.unseen import depth_cap_mask

    a = np.linspace(np.pi / 2, 3 * np.pi / 2, 41)
    seen = np.c_[0.5 + 0.03 * np.cos(a), 0.03 * np.sin(a), np.full(41, 0.2)]
    unseen = np.c_[np.linspace(0.48, 0.7, 23), np.zeros(23), np.full(23, 0.2)]
    keep = depth_cap_mask(seen, unseen, (0.0, 0.0, 0.5), (0.0, 0.0, 1.0))  # camera above: v is horizontal
    assert np.array_equal(keep, unseen[:, 0] <= 0.53 + 1e-9)
    # the plane normal's length does not matter; looking straight down the normal keeps everything
    assert np.array_equal(depth_cap_mask(seen, unseen, (0.0, 0.0, 0.5), (0.0, 0.0, 3.0)), keep)
    assert depth_cap_mask(seen, unseen, (0.5, 0.0, 1.0), (0.0, 0.0, 1.0)).all()
    assert depth_cap_mask(seen[:0], unseen, (0.0, 0.0, 0.5), (0.0, 0.0, 1.0)).all()


def test_mirrored_depth_is_exact_on_outlines_symmetric_about_their_centre():
    """mirrored_depth: the seen front of an elliptic cylinder 9 cm wide and 6 cm deep gives its
    6 cm depth (the seen width, 9 cm, would take it as deep as wide); the two seen faces of a
    6 x 10 cm box turned 30 deg give the depth of its far corner; a box seen face-on whose top is
    seen gives at least its depth; with the margin, depth_cap_mask keeps the unseen points up to
    the mirrored depth behind the front and no further."""
    from jaxgrasp.perception.unseen import MIRROR_BAND, depth_cap_mask, mirrored_depth

    cam, up = (0.0, 0.0, 0.5), (0.0, 0.0, 1.0)  # camera above the x axis: v is +x
    a = np.linspace(np.pi / 2, 3 * np.pi / 2, 181)
    ell = np.c_[0.5 + 0.03 * np.cos(a), 0.045 * np.sin(a), np.full(a.size, 0.1)]
    assert abs(mirrored_depth(ell, cam, up) - 0.06) < 1e-3
    assert abs(np.ptp(ell[:, 1]) - 0.09) < 1e-9
    unseen = np.c_[np.linspace(0.47, 0.6, 27), np.zeros(27), np.full(27, 0.1)]
    keep = depth_cap_mask(ell, unseen, cam, up, mirror_margin=0.005)
    assert np.array_equal(keep, unseen[:, 0] <= 0.47 + mirrored_depth(ell, cam, up) + 0.005 + 1e-12)
    assert unseen[keep, 0].max() < 0.54 and depth_cap_mask(ell, unseen, cam, up)[unseen[:, 0] <= 0.56].all()
    # a 6 x 10 cm box at yaw 30 deg: the camera sees the two faces meeting at the nearest corner
    t = np.radians(30.0)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    corners = (np.array([[-0.03, -0.05], [0.03, -0.05], [0.03, 0.05], [-0.03, 0.05]]) @ R.T) + [0.5, 0.0]
    near = int(np.argmin(corners[:, 0]))
    faces = [np.linspace(corners[near], corners[(near + k) % 4], 60) for k in (1, 3)]
    box = np.c_[np.concatenate(faces), np.full(120, 0.1)]
    v = box.mean(0) - cam
    v = v[:2] / np.linalg.norm(v[:2])  # the horizontal viewing direction (the faces are unequal)
    assert abs(mirrored_depth(box, cam, up) - np.ptp(corners @ v)) < 1e-3
    # face-on, its top seen: the top's side edges run back along the view to the back face
    xs, ys = np.meshgrid(np.linspace(0.47, 0.53, 31), np.linspace(-0.05, 0.05, 51))
    top = np.c_[xs.ravel(), ys.ravel(), np.full(xs.size, 0.1)]
    front = np.c_[np.full(51, 0.47), np.linspace(-0.05, 0.05, 51), np.full(51, 0.05)]
    assert mirrored_depth(np.concatenate([top, front]), cam, up) >= 0.06 - 1e-9
    assert MIRROR_BAND > 0 and mirrored_depth(ell[:0], cam, up) == 0.0
    above = (float(ell[:, 0].mean()), float(ell[:, 1].mean()), 1.0)
    assert mirrored_depth(ell, above, up) == 0.0  # looking straight down the normal


def _seen_box(yaw_deg=30.0, half=(0.03, 0.05), height=0.1, centre=(0.5, 0.0), cam=(0.0, 0.0, 0.5), step=0.0025):
    """The faces of an upright box (footprint half sizes ``half`` [m], turned ``yaw_deg`` about z,
    standing on z = 0 at ``centre``) that the camera at ``cam`` sees, sampled every ``step``, with
    the box's corners ``(4, 2)`` and rotation ``(2, 2)``."""
    t = np.radians(yaw_deg)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    hx, hy = half
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ R.T + centre
    cam = np.asarray(cam, float)
    faces = []
    for i in range(4):
        p, q = corners[i], corners[(i + 1) % 4]
        n = np.array([q[1] - p[1], p[0] - q[0]])  # outward (counter-clockwise corners)
        mid = np.r_[(p + q) / 2, height / 2]
        if n @ (cam[:2] - mid[:2]) <= 0:
            continue
        s = np.linspace(0.0, 1.0, int(np.linalg.norm(q - p) / step) + 1)
        z = np.arange(0.0, height + 1e-9, step)
        S, Z = np.meshgrid(s, z)
        xy = p + S.reshape(-1, 1) * (q - p)
        faces.append(np.c_[xy, Z.reshape(-1)])
    u = np.arange(-hx, hx + 1e-9, step)
    w = np.arange(-hy, hy + 1e-9, step)
    U, W = np.meshgrid(u, w)
    faces.append(np.c_[np.c_[U.reshape(-1), W.reshape(-1)] @ R.T + centre, np.full(U.size, height)])
    return np.concatenate(faces), corners, R


def _in_box(xy, corners, R, tol):
    """``(n,)`` bool: the points ``(n, 2)`` within ``tol`` [m] of the footprint of :func:`_seen_box`."""
    centre = corners.mean(0)
    half = np.abs((corners[2] - centre) @ R)  # the corners' half sizes in the box frame
    return (np.abs((np.asarray(xy) - centre) @ R) <= half + tol).all(axis=1)


def test_mirror_profile_keeps_the_symmetric_object_and_drops_the_rays_past_its_sides():
    """mirror_profile_mask: on a box turned 30 deg and on an upright cylinder (outlines symmetric
    about their centre), every point inside the object is kept (the rule never carves the
    object itself), and the rays past the left and right silhouette extremes are dropped beyond
    the margin and a band's slope: the global mirrored depth kept the ray past the box's side
    corner 8 cm deep, 5 cm outside the box. centre_line finds the box's centre line, which the
    silhouette bands over the whole cloud put 4-6 mm too deep (its seen top runs back from the
    corners)."""
    from jaxgrasp.perception.unseen import MIRROR_BAND, _silhouette, centre_line, depth_cap_mask, mirror_profile_mask

    cam, up = np.array([0.0, 0.0, 0.5]), np.array([0.0, 0.0, 1.0])
    seen, corners, R = _seen_box(cam=cam)
    v, across, a_c, d_c = centre_line(seen, cam, up)
    true_c = np.r_[corners.mean(0), 0.0]
    assert abs(d_c - (true_c - cam) @ v) < 5e-4 and abs(a_c - true_c @ across) < 5e-4
    sil = _silhouette(seen, cam, up)
    assert 0.004 < 0.5 * (sil[4] + sil[5]) - (true_c - cam) @ v < 0.007
    assert centre_line(seen[:0], cam, up) is None
    rng = np.random.default_rng(0)
    inside = np.c_[rng.uniform(-0.03, 0.03, 4000), rng.uniform(-0.05, 0.05, 4000)] @ R.T + corners.mean(0)
    inside = np.c_[inside, rng.uniform(0.0, 0.1, 4000)]
    assert mirror_profile_mask(seen, inside, cam, up, 0.0).all()
    # the rays past the box's two side corners (its left and right extremes across the view)
    v = seen.mean(0) - cam
    v = v - (v @ up) * up
    v /= np.linalg.norm(v)
    across = np.cross(up, v)
    a = corners @ across[:2]
    rays = []
    for k in (int(np.argmin(a)), int(np.argmax(a))):
        b = np.r_[corners[k], 0.05]
        d = (b - cam) / np.linalg.norm(b - cam)
        rays.append(b + np.arange(1, 41)[:, None] * 0.0025 * d[None, :])
    rays = np.concatenate(rays)
    global_keep = depth_cap_mask(seen, rays, cam, up, mirror_margin=0.005)
    keep = mirror_profile_mask(seen, rays, cam, up, 0.005)
    outside = ~_in_box(rays[:, :2], corners, R, 0.02)
    assert (global_keep & outside).sum() > 10  # the global cap keeps rays well outside the box
    assert not (keep & outside).any()
    # an upright cylinder of radius 3 cm: its visible half and the rays past its limbs
    ang = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    z = np.arange(0.0, 0.1, 0.0025)
    A, Z = np.meshgrid(ang, z)
    side = np.c_[0.5 + 0.03 * np.cos(A.ravel()), 0.03 * np.sin(A.ravel()), Z.ravel()]
    side = side[(side[:, :2] - [0.5, 0.0]) @ np.array([-1.0, 0.0]) > 0]  # the half facing the camera
    r = np.sqrt(rng.uniform(0, 0.03 ** 2, 3000))
    t = rng.uniform(0, 2 * np.pi, 3000)
    solid = np.c_[0.5 + r * np.cos(t), r * np.sin(t), rng.uniform(0, 0.1, 3000)]
    assert mirror_profile_mask(side, solid, cam, up, 0.001).all()  # 1 mm: the limb sampled 0.26 mm short
    limb = np.array([[0.5, 0.03, 0.05], [0.5, -0.03, 0.05]])
    past = np.concatenate([b + np.arange(1, 30)[:, None] * 0.0025 * ((b - cam) / np.linalg.norm(b - cam))
                           for b in limb])
    far = np.hypot(past[:, 0] - 0.5, past[:, 1]) > 0.03 + 0.005 + 2 * MIRROR_BAND
    assert far.sum() > 20 and not mirror_profile_mask(side, past, cam, up, 0.005)[far].any()
    assert mirror_profile_mask(side[:0], past, cam, up, 0.005).all()
    assert mirror_profile_mask(side, past[:0], cam, up, 0.005).shape == (0,)


def test_unseen_depth_cap(result):
    """depth_cap: the unseen curtain of the spray bottle ends about the seen width behind its
    front (along the viewing direction on the table); without a plane it keeps its depth L."""
    full = unseen_points(result.points, result.normals, result.plane, UnseenConfig(depth_cap=False))
    cap = unseen_points(result.points, result.normals, result.plane, UnseenConfig())
    assert UnseenConfig().depth_cap
    m = result.plane[:3] / np.linalg.norm(result.plane[:3])
    v = result.points.mean(0)
    v = v - (v @ m) * m
    v /= np.linalg.norm(v)
    front = float((result.points @ v).min())
    width = float(np.ptp(result.points @ np.cross(m, v)))
    depth = lambda u: u @ v - front  # noqa: E731
    assert 0 < len(cap.points) < len(full.points)
    assert depth(cap.points).max() <= width + UnseenConfig().voxel_size
    assert depth(full.points).max() > width + 0.02
    assert UnseenConfig().depth_mirror  # the default: no deeper than the mirrored depth either
    from jaxgrasp.perception.unseen import mirrored_depth

    mirrored = mirrored_depth(result.points, np.zeros(3), m) + UnseenConfig().mirror_margin
    assert depth(cap.points).max() <= min(width, mirrored) + UnseenConfig().voxel_size
    wide = unseen_points(result.points, result.normals, result.plane, UnseenConfig(depth_mirror=False))
    assert len(cap.points) <= len(wide.points) and depth(wide.points).max() <= width + UnseenConfig().voxel_size
    bare = unseen_points(result.points, result.normals, None, UnseenConfig())
    assert np.array_equal(bare.points, unseen_points(result.points, result.normals, None, UnseenConfig(depth_cap=False)).points)
    # the mirrored profile: fewer points, each within the mirrored back at its place (voxel tolerance)
    from jaxgrasp.perception.unseen import mirror_profile_mask

    on = dataclasses.replace(UnseenConfig(), mirror_profile=True, depth_mirror=True)
    prof = unseen_points(result.points, result.normals, result.plane, on)
    off = unseen_points(result.points, result.normals, result.plane, dataclasses.replace(on, mirror_profile=False))
    assert 0 < len(prof.points) < len(off.points)
    assert mirror_profile_mask(result.points, prof.points, np.zeros(3), m, on.mirror_margin + on.voxel_size).all()
    assert not mirror_profile_mask(result.points, off.points, np.zeros(3), m, on.mirror_margin + on.voxel_size).all()
    no_mirror = dataclasses.replace(on, depth_mirror=False)  # the profile refines the mirrored depth only
    assert np.array_equal(unseen_points(result.points, result.normals, result.plane, no_mirror).points,
                          unseen_points(result.points, result.normals, result.plane,
                                        dataclasses.replace(no_mirror, mirror_profile=False)).points)


def _unseen_in_object_frame(name, unseen_config, elevation=40.0, azimuth=-90.0):
    """The unseen points of a noise-free view of library object ``name`` in its own frame, the
    horizontal viewing direction ``v`` there, and the object's footprint half sizes."""
    view = ViewConfig(distance=0.6, elevation_deg=elevation, azimuth_deg=azimuth)
    scene = make_scene(get_object(name), view, SMALL)
    res = cloud_from_scene(scene, NO_NOISE, PRE, unseen_config)
    T = np.linalg.inv(scene.object_pose) @ scene.camera_pose  # object-from-camera
    U = np.asarray(res.cloud.valid_unseen(), float) @ T[:3, :3].T + T[:3, 3]
    v = -T[:3, 3].copy()
    v[2] = 0.0
    return U, v / np.linalg.norm(v), res


def test_top_edges_cast_no_unseen_ray():
    """``unseen.top_edges_deg``: a flat box's unseen part stops at its far face (the top's far
    edge casts no ray; off, the shadow reaches more than 5 mm beyond it), while a standing can's
    curved sides keep their rays (unseen points behind its axis, most of them kept). The rule
    alone, without the mirrored profile (which, on by default, also ends the box's shadow near
    its far face)."""
    hx, hy = 0.085 / 2, 0.073 / 2  # the gelatin box lying flat, 2.8 cm tall
    assert UnseenConfig().top_edges_deg > 0 and UnseenConfig().mirror_profile  # the defaults
    cfg = dataclasses.replace(UnseenConfig(), mirror_profile=False)
    off = dataclasses.replace(cfg, top_edges_deg=0.0)
    U, v, _ = _unseen_in_object_frame("gelatin_box", cfg)
    U0, _, _ = _unseen_in_object_frame("gelatin_box", off)
    far = hx * abs(v[0]) + hy * abs(v[1])  # the box's extent along v
    assert (U0 @ v).max() > far + 0.005
    assert len(U) and (U @ v).max() <= far + cfg.voxel_size
    C, vc, _ = _unseen_in_object_frame("soup_can", cfg)
    C0, _, _ = _unseen_in_object_frame("soup_can", off)
    back = lambda X: int(np.sum((X @ vc > 0.01) & (X[:, 2] > 0.02) & (X[:, 2] < 0.08)))  # noqa: E731
    assert back(C) > 0.5 * back(C0) > 0
    D, vd, _ = _unseen_in_object_frame("gelatin_box", UnseenConfig())  # the defaults: both rules
    assert len(D) and (D @ vd).max() <= far + UnseenConfig().voxel_size
    with pytest.raises(InputError, match="top_edges_deg"):
        UnseenConfig(top_edges_deg=90.0)


def test_top_edges_keep_every_limb():
    """:func:`top_edges`: a normal straight up on a ray 40 deg steep is a top edge; the same
    normal on a ray 8 deg steep is not (within the limb margin); a limb's normal (perpendicular
    to its ray) never is, at any steepness and any threshold below 90 deg."""
    from jaxgrasp.perception.unseen import LIMB_MARGIN_DEG, top_edges

    plane = np.array([0.0, 0.0, 1.0, 0.5])  # the table 0.5 m below the camera, z up
    def ray(e):  # a point on the ray descending at e deg, 0.6 m from the camera
        e = np.radians(e)
        return 0.6 * np.array([np.cos(e), 0.0, -np.sin(e)])
    up = np.array([0.0, 0.0, 1.0])
    assert top_edges(ray(40)[None], up[None], plane, 22.0)[0]
    assert not top_edges(ray(8)[None], up[None], plane, 22.0)[0]
    assert not top_edges(ray(40)[None], up[None], plane, 0.0)[0]
    for e in (5.0, 15.0, 25.0, 45.0, 80.0):
        r = np.radians(e)
        limb = np.array([np.sin(r), 0.0, np.cos(r)])  # perpendicular to the ray, on its far side
        assert abs(limb @ ray(e)) < 1e-12
        assert not top_edges(ray(e)[None], limb[None], plane, 89.0)[0]
    tilted = np.array([np.sin(np.radians(30.0 - LIMB_MARGIN_DEG - 1)), 0.0, np.cos(np.radians(30.0 - LIMB_MARGIN_DEG - 1))])
    assert top_edges(ray(30)[None], tilted[None], plane, 45.0)[0]


# ---------------------------------------------------------------------------- too few points


def _plane_cloud(n=3000, z=0.6, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.3, 0.3, size=(n, 2))
    return np.c_[xy, np.full(n, z)]


@pytest.mark.parametrize(
    "step,param,points,cfg",
    [
        ("input", "min_points", lambda: _plane_cloud(10), PRE),
        ("voxel_down_sample", "voxel_size", lambda: _plane_cloud(3000), dataclasses.replace(PRE, voxel_size=0.1)),
        ("distance_filter", "d_max", lambda: _plane_cloud(3000),
         dataclasses.replace(PRE, d_max=0.3)),
        ("table_plane", "plane_distance",
         lambda: np.concatenate([_plane_cloud(3000), _plane_cloud(20, z=0.55)[:20]]), PRE),
        ("far_side", "plane_distance",
         lambda: np.concatenate([_plane_cloud(3000), _plane_cloud(400, z=0.7, seed=1)]),
         dataclasses.replace(PRE, voxel_size=0.001)),
        ("largest_cluster", "cluster_eps",
         lambda: np.random.default_rng(2).uniform(-0.2, 0.2, (300, 3)) + [0, 0, 0.6],
         dataclasses.replace(PRE, remove_table=False, cluster_eps=0.001)),
    ],
)
def test_too_few_points_names_step_and_parameter(step, param, points, cfg):
    with pytest.raises(PerceptionError) as exc:
        preprocess(points(), cfg, source="cloud.ply")
    msg = str(exc.value)
    assert f"'{step}'" in msg and param in msg and "cloud.ply" in msg


def test_too_few_boundary_points(result):
    with pytest.raises(PerceptionError, match="'boundary'.*min_boundary_points"):
        unseen_points(result.points, result.normals, result.plane, UnseenConfig(min_boundary_points=10**6))


# ---------------------------------------------------------------------------- camera


def test_camera_deterministic_per_seed(scene):
    a = render(scene, CameraNoise(seed=5))
    b = render(scene, CameraNoise(seed=5))
    c = render(scene, CameraNoise(seed=6))
    assert np.array_equal(a.depth, b.depth)
    assert not np.array_equal(a.depth, c.depth)


def test_camera_noise_grows_with_depth_squared(scene):
    clean = render(scene, NO_NOISE)
    noise = CameraNoise(sigma_a=0.001, sigma_b=0.01, dropout_start_deg=90.0, dropout_end_deg=90.0)
    noisy = render(scene, noise)
    both = (clean.depth > 0) & (noisy.depth > 0)
    z = clean.depth[both].astype(float)
    err = (noisy.depth[both] - clean.depth[both]).astype(float)
    for lo, hi in [(0.4, 0.55), (0.7, 0.9)]:
        sel = (z >= lo) & (z < hi)
        assert sel.sum() > 500
        expected = np.sqrt(np.mean(noise.sigma(z[sel]) ** 2))
        assert np.std(err[sel]) == pytest.approx(expected, rel=0.1)


def test_camera_grazing_dropout(scene):
    clean = render(scene, NO_NOISE)
    drop = render(scene, CameraNoise(0.0, 0.0, 50.0, 50.0))
    assert (drop.depth > 0).sum() < (clean.depth > 0).sum()
    # remaining table returns are seen at <= 50 deg incidence
    up = np.linalg.inv(scene.camera_pose)[:3, :3] @ np.array([0, 0, 1.0])
    tab = drop.points[drop.point_labels == TABLE_LABEL]
    cosang = np.abs(tab @ up) / np.linalg.norm(tab, axis=1)
    assert np.all(cosang >= np.cos(np.radians(50.0)) - 1e-3)
    # returns are exact points of the clean image where kept
    on = drop.depth > 0
    assert np.allclose(drop.depth[on], clean.depth[on])


def test_camera_points_match_depth(rendering):
    on = rendering.depth > 0
    assert len(rendering.points) == on.sum()
    assert np.allclose(rendering.points[:, 2], rendering.depth[on])


# ---------------------------------------------------------------------------- configs


@pytest.mark.parametrize(
    "cls,kw,field",
    [
        (PreprocessConfig, {"voxel_size": -0.001}, "voxel_size"),
        (PreprocessConfig, {"d_max": 0.05}, "d_max"),
        (PreprocessConfig, {"plane_ransac_n": 2}, "plane_ransac_n"),
        (PreprocessConfig, {"cluster_eps": float("nan")}, "cluster_eps"),
        (PreprocessConfig, {"min_points": 1.5}, "min_points"),
        (UnseenConfig, {"boundary_radius": 0.0}, "boundary_radius"),
        (UnseenConfig, {"boundary_angle_deg": 400.0}, "boundary_angle_deg"),
        (UnseenConfig, {"enabled": 1}, "enabled"),
        (CameraNoise, {"sigma_a": -1.0}, "sigma_a"),
        (CameraNoise, {"dropout_start_deg": 80.0, "dropout_end_deg": 70.0}, "dropout_end_deg"),
        (CameraNoise, {"seed": -1}, "seed"),
    ],
)
def test_config_validation_names_field(cls, kw, field):
    with pytest.raises(InputError, match=f"{cls.__name__}.{field}"):
        cls(**kw)
