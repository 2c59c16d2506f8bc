"""Several objects on a table (issue "Several objects on a table: grasp one without hitting its
neighbours"): perception keeps every cluster as an object, the caller picks the target, the others
become obstacles (their seen points and their unseen parts).

The scene is synthetic and not rendered: a table grid (world z = 0) and three boxes standing on it,
the faces the camera sees sampled on a 3 mm grid (rays blocked by a box dropped), seen from 0.6 m
at 45 degrees elevation and moved into the camera frame. The points are exact (no noise), so the
table plane RANSAC finds is the same on every call and two calls can be compared point for point.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from jaxgrasp.errors import InputError
from jaxgrasp.objects.scene import look_at
from jaxgrasp.perception import PreprocessConfig, SceneObject, UnseenConfig, preprocess, unseen_points
from jaxgrasp.perception.io import RawCloud
from jaxgrasp.perception.pipeline import DEFAULT_STEP, PerceptionResult, perceive

#: world-frame boxes standing on the table: (centre x, centre y), (size x, y, z) [m]; their ids by
#: size are 0, 1, 2 (A, B, C). B is 5 cm from A, C 4 cm from A and nearest the camera.
BOXES = [((0.0, 0.0), (0.08, 0.06, 0.14)),      # A: the largest
         ((0.03, -0.105), (0.05, 0.05, 0.09)),  # B
         ((-0.10, 0.09), (0.04, 0.04, 0.05))]   # C: the smallest, in front
LOOK_AT = np.array([0.0, 0.0, 0.05])
EYE = LOOK_AT + 0.6 * np.array([-np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4)])  # 0.6 m, 45 deg elevation
POSE = look_at(EYE, LOOK_AT)  # world-from-camera
PRE = PreprocessConfig()
UNSEEN = UnseenConfig()


def _bounds(box):
    (cx, cy), (sx, sy, sz) = box
    return np.array([cx - sx / 2, cy - sy / 2, 0.0]), np.array([cx + sx / 2, cy + sy / 2, sz])


def _blocked(q, boxes):
    """``(n,)`` bool: the ray from the camera to each world point ``q (n, 3)`` passes through a box
    before reaching it (slab test)."""
    d = q - EYE
    out = np.zeros(len(q), bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for box in boxes:
            lo, hi = _bounds(box)
            t1, t2 = (lo - EYE) / d, (hi - EYE) / d
            enter = np.nanmax(np.minimum(t1, t2), axis=1)
            leave = np.nanmin(np.maximum(t1, t2), axis=1)
            out |= (enter < leave) & (enter < 1.0 - 1e-6) & (leave > 0.0)
    return out


def _faces(box, step=0.003):
    """World points on the faces of ``box`` that face the camera (its bottom never), on a grid."""
    lo, hi = _bounds(box)
    out = []
    for axis in range(3):
        for side, value in ((-1, lo[axis]), (1, hi[axis])):
            if axis == 2 and side == -1:
                continue
            normal = np.zeros(3)
            normal[axis] = side
            u, v = [a for a in range(3) if a != axis]
            gu = np.arange(lo[u] + step / 2, hi[u], step)
            gv = np.arange(lo[v] + step / 2, hi[v], step)
            U, V = np.meshgrid(gu, gv, indexing="ij")
            p = np.zeros((U.size, 3))
            p[:, u], p[:, v], p[:, axis] = U.ravel(), V.ravel(), value
            if normal @ (EYE - p.mean(0)) > 1e-9:
                out.append(p)
    return np.concatenate(out)


def _world_cloud(boxes):
    g = np.arange(-0.3, 0.3 + 1e-9, 0.004)  # a 0.6 m square table at 4 mm
    X, Y = np.meshgrid(g, g, indexing="ij")
    table = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    pts = np.concatenate([table] + [_faces(b) for b in boxes])
    return pts[~_blocked(pts, boxes)]


def _to_camera(world):
    return (world - POSE[:3, 3]) @ POSE[:3, :3]


def _to_world(cam):
    return cam @ POSE[:3, :3].T + POSE[:3, 3]


def _raw(boxes=BOXES):
    return RawCloud(_to_camera(_world_cloud(boxes)), POSE.copy(), "clutter")


def _in_box(cam_points, box, margin=0.002):
    lo, hi = _bounds(box)
    w = _to_world(cam_points)
    return np.all((w >= lo - margin) & (w <= hi + margin), axis=1)


def _contains(big, small):
    """Every row of ``small`` is a row of ``big`` (to 1e-9 m)."""
    if len(small) == 0:
        return True
    if len(big) == 0:
        return False
    d, _ = cKDTree(big).query(small, k=1)
    return bool(np.all(d < 1e-9))


def _shares_any(a, b):
    if len(a) == 0 or len(b) == 0:
        return False
    d, _ = cKDTree(a).query(b, k=1)
    return bool(np.any(d < 1e-9))


@pytest.fixture(scope="module")
def raw():
    return _raw()


@pytest.fixture(scope="module")
def results(raw):
    """``perceive`` for each target asked of it, computed once."""
    cache = {}

    def get(target="default"):
        if target not in cache:
            cache[target] = perceive(raw, PRE, UNSEEN) if target == "default" else \
                perceive(raw, PRE, UNSEEN, target=target)
        return cache[target]

    return get


def _same_cloud(a, b):
    for name in ("points", "normals", "mask", "unseen", "unseen_mask", "camera", "plane"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(np.asarray(x), np.asarray(y)), name


# ---------------------------------------------------------------------------- the objects


def test_three_objects_with_ids_by_size(results, raw):
    res = results()
    objs = res.objects
    assert [o.id for o in objs] == [0, 1, 2] and all(isinstance(o, SceneObject) for o in objs)
    counts = [o.count for o in objs]
    assert counts == sorted(counts, reverse=True) and counts[-1] >= PRE.min_object_points
    for o, box in zip(objs, BOXES):  # object i is box i (they are listed by size)
        assert _in_box(o.centroid[None], box).all()
        assert o.centroid.shape == o.bbox_min.shape == o.bbox_max.shape == (3,)
        assert np.all(o.bbox_min <= o.centroid) and np.all(o.centroid <= o.bbox_max)
    pre = preprocess(raw.points, PRE, raw.camera_pose)
    for o in objs:  # the box is the box of the object's points (camera frame)
        p = pre.points if o.id == pre.target_id else pre.other_points[pre.other_ids == o.id]
        assert len(p) == o.count and np.all(_in_box(p, BOXES[o.id]))
        assert np.allclose(p.min(0), o.bbox_min) and np.allclose(p.max(0), o.bbox_max)
        assert np.allclose(p.mean(0), o.centroid)
    assert res.target_id == 0 and np.all(_in_box(res.points, BOXES[0]))
    d = res.to_dict()
    json.dumps(d)
    assert [o["id"] for o in d["objects"]] == [0, 1, 2] and d["target_id"] == 0
    assert d["obstacle_points"] == len(res.obstacles) > 0


def test_largest_is_the_default_and_today_s_cloud(results, raw):
    default, largest, zero = results(), results("largest"), results(0)
    _same_cloud(default.cloud, largest.cloud)
    _same_cloud(default.cloud, zero.cloud)
    assert np.array_equal(default.points, largest.points) and np.array_equal(default.unseen, largest.unseen)
    names = [s.name for s in default.steps]
    assert "largest_cluster" in names and "target_cluster" not in names
    assert "target_cluster" in [s.name for s in zero.steps]
    # the target is DBSCAN's largest cluster of the points the outlier step kept, as before
    import open3d as o3d

    pre = preprocess(raw.points, PRE, raw.camera_pose, keep_stages=True)
    kept = pre.stages["outliers"]
    labels = np.asarray(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(kept)).cluster_dbscan(
        PRE.cluster_eps, PRE.cluster_min_points))
    biggest = kept[labels == np.bincount(labels[labels >= 0]).argmax()]
    assert np.array_equal(pre.stages["largest_cluster"], biggest)
    assert np.array_equal(pre.points, default.points)


def test_nearest_id_and_point_select_the_box(results, raw):
    nearest = results("nearest")
    dist = [np.linalg.norm(o.centroid) for o in nearest.objects]
    assert nearest.target_id == int(np.argmin(dist)) == 2  # C stands in front
    assert np.all(_in_box(nearest.points, BOXES[2]))
    one = results(1)
    assert one.target_id == 1 and np.all(_in_box(one.points, BOXES[1]))
    (cx, cy), (_, _, sz) = BOXES[1]
    above_b = _to_camera(np.array([[cx, cy, sz + 0.01]]))[0]  # 1 cm above B's top
    at = perceive(raw, PRE, UNSEEN, target=tuple(above_b))
    assert at.target_id == 1 and np.array_equal(at.points, one.points)
    assert np.array_equal(results(2).points, nearest.points)


def test_obstacles_are_the_neighbours_seen_and_unseen(results):
    res = results()
    obs, ids = res.obstacles, res.obstacle_ids
    assert obs.ndim == 2 and obs.shape[1] == 3 and ids.shape == (len(obs),) and ids.dtype.kind == "i"
    assert set(ids.tolist()) == {1, 2}
    assert not _shares_any(obs, res.points) and 0 not in ids
    for i in (1, 2):
        own = results(i)  # the same object as the target: its seen points and unseen part
        mine = obs[ids == i]
        assert _contains(mine, own.points)  # every seen point of the neighbour
        unseen = mine[~np.isin(np.arange(len(mine)), cKDTree(mine).query(own.points, k=1)[1])]
        assert len(unseen) > 0 and len(mine) == len(own.points) + len(own.unseen)
        assert _contains(unseen, own.unseen) and _contains(own.unseen, unseen)
        # behind the seen surface and above the table, around the box
        assert np.linalg.norm(unseen, axis=1).mean() > np.linalg.norm(own.points, axis=1).mean()
        assert np.all(_to_world(unseen)[:, 2] > -1e-6)
        assert np.all(_in_box(mine, BOXES[i], margin=0.15))
        # the seen points of id i are box i's
        seen = mine[np.isin(np.arange(len(mine)), cKDTree(mine).query(own.points, k=1)[1])]
        assert np.all(_in_box(seen, BOXES[i]))
    # the same unseen call as the target's
    one = results(1)
    u = unseen_points(one.points, one.normals, one.plane, UNSEEN, PRE.voxel_size or DEFAULT_STEP)
    assert np.array_equal(u.points, one.unseen)
    # the target's obstacles: the other two
    assert set(one.obstacle_ids.tolist()) == {0, 2} and not _shares_any(one.obstacles, one.points)


def test_obstacles_for_each_object_are_all_the_others(results):
    res = results()  # target 0
    pts, ids = res.obstacles_for(0)
    assert np.array_equal(pts, res.obstacles) and np.array_equal(ids, res.obstacle_ids)
    pts, ids = res.obstacles_for(2)  # as if box 2 were grasped: boxes 0 (the target) and 1
    assert set(ids.tolist()) == {0, 1} and pts.shape == (len(ids), 3)
    assert _contains(pts[ids == 0], res.points) and _contains(pts[ids == 0], res.unseen)
    assert len(pts[ids == 0]) == len(res.points) + len(res.unseen)
    assert np.array_equal(pts[ids == 1], res.obstacles[res.obstacle_ids == 1])
    assert not _shares_any(pts, results(2).points)
    with pytest.raises(InputError, match="object_id.*0, 1, 2"):
        res.obstacles_for(7)
    with pytest.raises(InputError, match="object_id"):
        res.obstacles_for(True)


def test_preprocessed_carries_the_other_objects(raw):
    pre = preprocess(raw.points, PRE, raw.camera_pose, target=2)
    assert pre.target_id == 2 and len(pre.objects) == 3
    assert pre.other_points.shape == pre.other_normals.shape and pre.other_points.shape[1] == 3
    assert pre.other_ids.shape == (len(pre.other_points),) and set(pre.other_ids.tolist()) == {0, 1}
    assert np.allclose(np.linalg.norm(pre.other_normals, axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", pre.other_normals, -pre.other_points) >= 0)  # towards the camera
    for i in (0, 1):
        assert np.all(_in_box(pre.other_points[pre.other_ids == i], BOXES[i]))


def test_a_cluster_too_small_for_an_object_stays_an_obstacle(raw):
    """A cluster under ``min_object_points`` is no object (no id, no cloud, not a target), but
    its points are still above the table: every object's obstacles hold them as loose points
    (id ``len(objects)``), seen points only. Clusters within 2 cluster_eps of an object are its
    fringe, and scattered points in no cluster are noise: neither is."""
    counts = [o.count for o in preprocess(raw.points, PRE, raw.camera_pose).objects]
    cfg = PreprocessConfig(min_object_points=counts[2] + 1)
    res = perceive(raw, cfg, UNSEEN)
    assert len(res.objects) == 2 and set(res.obstacle_ids.tolist()) == {1, 2}
    assert len(res.loose) == counts[2] and np.all(_in_box(res.loose, BOXES[2]))
    assert np.array_equal(res.obstacles[res.obstacle_ids == 2], res.loose)
    for i in (0, 1):
        pts, ids = res.obstacles_for(i)
        assert _contains(pts[ids == 2], res.loose) and (ids == 2).sum() == len(res.loose)
    assert set(res.object_clouds()) == {0, 1} and res.to_dict()["loose_points"] == counts[2]
    with pytest.raises(InputError, match=r"target: id 2 out of range: the scene has 2 objects \(ids 0-1\)"):
        preprocess(raw.points, cfg, raw.camera_pose, target=2)
    # with the default sizes there is nothing loose: every point is in an object
    assert len(perceive(raw, PRE, UNSEEN).loose) == 0
    # a small cluster (12 points on a 3 mm grid, under min_object_points) 4.5 cm above A's top is
    # loose; scattered points in no cluster (3 cm apart) are dropped as noise (the statistical
    # outlier filter off: it would drop them all)
    grid = np.stack(np.meshgrid(np.arange(3) * 0.003, np.arange(4) * 0.003, indexing="ij"), -1).reshape(-1, 2)
    far = _to_camera(np.c_[grid, np.full(12, 0.14 + 0.045)])
    stray = _to_camera(np.array([[0.0, 0.08, 0.10], [0.0, 0.11, 0.10]]))
    cfg = PreprocessConfig(outlier_neighbors=0)
    pre = preprocess(np.concatenate([raw.points, far, stray]), cfg, raw.camera_pose)
    assert len(pre.objects) == 3 and len(pre.loose_points) == 12 and _contains(far, pre.loose_points)
    # a fringe cluster is dropped whole: a 2 x 2 x 7 column (28 points, 3 mm apart) from 1.2 to
    # 3.0 cm above A's top, its upper points farther than 2 cluster_eps from A
    col = np.stack(np.meshgrid([0.0, 0.003], [0.0, 0.003], 0.14 + 0.012 + 0.003 * np.arange(7), indexing="ij"),
                   -1).reshape(-1, 3)
    tall = preprocess(np.concatenate([raw.points, _to_camera(col)]), cfg, raw.camera_pose)
    assert len(tall.objects) == 3 and len(tall.loose_points) == 0
    # (the same column 4.5 cm above A's top: loose, all 28)
    col[:, 2] += 0.033
    assert len(preprocess(np.concatenate([raw.points, _to_camera(col)]), cfg, raw.camera_pose).loose_points) == 28


# ---------------------------------------------------------------------------- refusals


@pytest.mark.parametrize("target, match", [
    (-1, r"target: id -1 out of range: the scene has 3 objects \(ids 0-2\)"),
    (3, r"target: id 3 out of range: the scene has 3 objects \(ids 0-2\)"),
    ("biggest", r"target: 'biggest' is not valid.*'largest'.*'nearest'"),
    (tuple(_to_camera(np.array([[0.0, 0.0, 0.5]]))[0]), r"target: the point .* lies 0\.3\d+ m from the nearest object"),
    ((0.1, 0.2), r"target: .*3 coordinates"),
    (True, r"target: "),
    (1.5, r"target: "),
    ((0.0, np.nan, 0.5), r"target: .*finite"),
])
def test_bad_targets_are_refused(raw, target, match):
    with pytest.raises(InputError, match=match):
        preprocess(raw.points, PRE, raw.camera_pose, target=target)


def test_far_point_names_the_distance(raw):
    far = _to_camera(np.array([[0.0, 0.0, 0.5]]))[0]  # 0.36 m above A's top
    with pytest.raises(InputError, match=r"target: the point .* lies 0\.3\d+ m .*farther than 0\.05 m") as exc:
        perceive(raw, PRE, UNSEEN, target=far)
    assert "object 0" in str(exc.value)


def test_one_object_gives_no_obstacles():
    res = perceive(_raw(BOXES[:1]), PRE, UNSEEN)
    assert len(res.objects) == 1 and res.target_id == 0
    assert res.obstacles.shape == (0, 3) and res.obstacle_ids.shape == (0,)
    assert res.to_dict()["obstacle_points"] == 0


def test_result_without_the_new_fields_has_no_obstacles(results):
    """A PerceptionResult built as before (no objects, no obstacles given) is still valid."""
    r = results()
    old = PerceptionResult(r.cloud, r.points, r.normals, r.boundary, r.unseen, r.plane, r.steps, r.camera_pose,
                           r.source, r.seconds)
    assert old.objects == () and old.target_id == 0
    assert old.obstacles.shape == (0, 3) and old.obstacle_ids.shape == (0,)
    d = old.to_dict()
    assert d["objects"] == [] and d["obstacle_points"] == 0


def test_target_point_names_a_large_target_by_a_point_on_it():
    """The benchmarks and ``jaxgrasp demo --clutter`` name the target by a point of it the camera
    sees (a user's click in the middle of what is seen of it), not by its bounding-box centre,
    which lies more than the 5 cm target radius inside a large box (10.7 x 11.8 x 15.3 cm,
    ``heldout_16``): with the centre every view of its tables was refused as naming no object,
    and with the seen point nearest the centre (on a face seen at a grazing angle) some were."""
    from jaxgrasp.benchmarks import clutter as cl
    from jaxgrasp.benchmarks import quality as q
    from jaxgrasp.config import load_config
    from jaxgrasp.objects.heldout import heldout_names
    from jaxgrasp.objects.scene import make_clutter_scene, object_bounds
    from jaxgrasp.perception import cloud_from_scene
    from jaxgrasp.perception.camera import OBJECT_LABEL, render
    from jaxgrasp.perception.preprocess import TARGET_RADIUS
    from jaxgrasp.sources import target_point

    cfg = load_config()
    names, seed = cl.arrangements(20, 0, heldout_names())[3]
    assert names[0] == "heldout_16"
    intr, view, noise = q.view_config(cfg, q.make_views(names[0], 2, 4000, cfg.camera)[0])
    scene = make_clutter_scene(names, seed, view=view, intrinsics=intr)
    lo, hi = object_bounds(scene.obj)
    centre = (np.linalg.inv(scene.camera_pose) @ scene.object_pose @ np.r_[(lo + hi) / 2, 1.0])[:3]
    seen = render(scene).points
    seen = seen[render(scene).point_labels == OBJECT_LABEL]
    assert cKDTree(seen).query(centre)[0] > TARGET_RADIUS  # the centre alone names nothing
    p = target_point(scene, noise)
    truth = render(scene, noise)
    assert cKDTree(truth.points[truth.point_labels == OBJECT_LABEL]).query(p)[0] < 1e-9  # a seen point of the target
    with pytest.raises(InputError, match="names no object"):
        cloud_from_scene(scene, noise, cfg.preprocess, cfg.unseen, target=centre)
    res = cloud_from_scene(scene, noise, cfg.preprocess, cfg.unseen, target=p)
    # the image taken once serves both (the benchmark renders each view once)
    assert np.array_equal(target_point(scene, rendering=truth), p)
    again = cloud_from_scene(scene, noise, cfg.preprocess, cfg.unseen, target=p, rendering=truth)
    assert again.rendering is truth and np.array_equal(again.points, res.points)
    lab = truth.point_labels[cKDTree(truth.points).query(res.points)[1]]
    assert np.mean(lab == OBJECT_LABEL) > 0.95  # the target's points, not a neighbour's
