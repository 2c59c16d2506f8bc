"""A background behind the table (a wall, a cabinet): perception finds the table and the object.

A wall rising behind the table is the largest surface above the table's plane in most
real views. It must not be taken for the table (RANSAC with the known camera pose), its points
where it crosses the plane must not be taken for table noise (the noise estimate decides the
table band and refuses noisy clouds), and the largest cluster (the wall) must be passed over
for the object on the table, the wall staying an obstacle.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jaxgrasp.errors import InputError, PerceptionError
from jaxgrasp.objects import Intrinsics, ViewConfig, get_object, make_scene
from jaxgrasp.objects.base import Primitive
from jaxgrasp.objects.scene import with_wall
from jaxgrasp.perception import CameraNoise, PreprocessConfig, UnseenConfig, cloud_from_scene, preprocess, render
from jaxgrasp.perception.preprocess import background_footprints, crossing_columns, ransac_plane

SMALL = Intrinsics().scaled(0.5)  # 320 x 240
NOISE = CameraNoise(sigma_a=0.0005, sigma_b=0.0028, seed=3)  # the benchmark's sensor
PRE = PreprocessConfig()


def _wall_scene(beyond: float, top: float, name: str = "spray_bottle"):
    """The object at the table's centre without and with a wall 2 m wide and 2 cm thick facing
    the camera, ``beyond`` [m] behind the object (the table reaches 0.4 m), from 1 m below the
    table top to ``top`` [m] above it."""
    sc = make_scene(get_object(name), ViewConfig(distance=0.6, elevation_deg=40.0), SMALL)
    return sc, with_wall(sc, beyond, top)


@pytest.fixture(scope="module")
def bare():
    sc, _ = _wall_scene(0.6, 0.5)
    return cloud_from_scene(sc, NOISE, PRE, UnseenConfig())


@pytest.mark.parametrize("beyond, top", [(0.6, 0.5), (0.45, 0.3), (0.41, 0.6)],
                         ids=["wall-beyond-the-edge", "wall-just-behind", "wall-at-the-edge"])
def test_a_wall_behind_the_table_is_background_and_the_object_is_planned(bare, beyond, top):
    _, sc = _wall_scene(beyond, top)
    image = render(sc, NOISE)
    wall_points = int(np.sum(image.point_labels == 3))
    assert wall_points > 3 * int(np.sum(image.point_labels == 0))  # the wall is the largest thing in view
    res = cloud_from_scene(sc, NOISE, PRE, UnseenConfig(), rendering=image)
    # the target is the bottle: the same cloud as without the wall, to a few points
    assert res.cloud.num_points == pytest.approx(bare.cloud.num_points, rel=0.03)
    d = np.min(np.linalg.norm(res.points[:, None, :] - bare.points[None, ::4, :], axis=2), axis=1)
    assert np.mean(d < 0.01) > 0.99
    # the noise is the table's (the wall's points below the plane are not table noise), the plane the table's
    assert res.depth_noise == pytest.approx(bare.depth_noise, rel=0.15)
    assert res.plane_band == pytest.approx(bare.plane_band, rel=0.15)
    up = np.linalg.inv(sc.camera_pose)[:3, :3] @ np.array([0.0, 0.0, 1.0])
    assert abs(res.plane[:3] @ up) > np.cos(np.radians(1.0))
    # the wall: the largest cluster, marked background, an obstacle of seen points only
    wall = res.objects[0]
    assert res.target_id != wall.id and not res.objects[res.target_id].background
    assert "footprint of the background" in wall.background and "max_object_size" in wall.background
    assert wall.to_dict()["background"] == wall.background and "background" not in res.objects[res.target_id].to_dict()
    step = [s for s in res.steps if s.name == "largest_cluster"][0]
    assert "background" in step.parameter
    own = res.obstacle_ids == wall.id
    seen = [o for o in res.others if o[0] == wall.id][0]
    assert own.sum() == len(seen[1]) > 1000 and len(seen[3]) == 0


def test_the_wall_alone_is_refused_as_before():
    _, sc = _wall_scene(0.6, 0.5)
    sc = dataclasses.replace(sc, obj=dataclasses.replace(sc.obj, parts=(Primitive("sphere", (0.002,), (0, 0, 0.002),
                                                                                  (1, 0, 0, 0)),)))
    with pytest.raises(PerceptionError, match="footprint of the background .* preprocess.max_object_size"):
        cloud_from_scene(sc, NOISE, PRE, UnseenConfig())


def test_nearest_passes_over_the_background_too():
    _, sc = _wall_scene(0.45, 0.3)
    image = render(sc, NOISE)
    res = cloud_from_scene(sc, NOISE, PRE, UnseenConfig(), rendering=image, target="nearest")
    bottle = image.points[image.point_labels == 0]
    assert np.mean(np.min(np.linalg.norm(res.points[::5, None] - bottle[None, ::5], axis=2), axis=1) < 0.01) > 0.99


def test_ransac_with_the_up_direction_finds_the_table_under_a_larger_wall():
    rng = np.random.default_rng(0)
    table = np.c_[rng.uniform(-0.4, 0.4, (3000, 2)), rng.normal(0, 0.001, 3000)]
    wall = np.c_[rng.uniform(-1, 1, 6000), np.full(6000, 0.5) + rng.normal(0, 0.001, 6000), rng.uniform(-0.3, 0.8, 6000)]
    pts = np.concatenate([table, wall])
    free, _ = ransac_plane(pts, 0.005, 3, 200, seed=0)
    assert abs(free[1]) > 0.99  # without a prior: the wall, the most points
    plane, inl = ransac_plane(pts, 0.005, 3, 200, seed=0, up=[0, 0, 1], max_tilt_deg=30.0)
    assert abs(plane[2]) > 0.999 and abs(plane[3]) < 0.002 and np.mean(inl < 3000) > 0.95  # (the wall crosses z = 0)
    none, no = ransac_plane(wall, 0.005, 3, 50, seed=0, up=[0, 0, 1], max_tilt_deg=30.0)
    assert not np.any(none) and len(no) == 0  # no level plane at all


def test_preprocess_refuses_a_cloud_with_no_level_plane():
    rng = np.random.default_rng(1)
    wall = np.c_[rng.uniform(-0.3, 0.3, 4000), rng.uniform(-0.3, 0.3, 4000), np.full(4000, 0.8)]  # facing the camera
    pose = np.eye(4)
    pose[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # the camera looks along world y: the wall stands upright
    with pytest.raises(PerceptionError, match="no plane within plane_max_tilt_deg=30 deg of horizontal"):
        preprocess(wall, PRE, pose)


def test_crossing_columns_and_background_footprints():
    plane = np.array([0.0, 0.0, 1.0, 0.0])  # z = 0, up +z
    rng = np.random.default_rng(2)
    table = np.c_[rng.uniform(-0.4, 0.4, (2000, 2)), rng.normal(0, 0.002, 2000)]
    can = np.c_[0.03 * np.cos(t := rng.uniform(0, 2 * np.pi, 500)), 0.03 * np.sin(t), rng.uniform(0, 0.1, 500)]
    under = np.c_[can[:100, :2], np.full(100, -0.05)]  # returns 5 cm under the can (a glass table): no surface runs there
    gx, gz = np.meshgrid(np.arange(-1, 1, 0.005), np.arange(-0.5, 0.5, 0.005))  # a depth camera's 5 mm spacing
    wall = np.c_[gx.ravel(), np.full(gx.size, 0.6), gz.ravel()]
    pts = np.concatenate([table, can, under, wall])
    cross = crossing_columns(pts, plane, 0.04)
    assert cross[-len(wall):].all() and not cross[:2600].any()
    # the wall's part above the table alone (its foot hidden): a footprint 2 m long, the can's 6 cm
    above = np.concatenate([can, wall[wall[:, 2] > 0.05]])
    back = background_footprints(above, plane, 0.6)
    assert back[len(can):].all() and not back[:len(can)].any()
    assert not background_footprints(can, plane, 0.6).any() and background_footprints(np.zeros((0, 3)), plane, 0.6).size == 0
    # a short piece of wall is background by crossing the plane beside the table, or by the image border
    piece = np.concatenate([can, wall[(np.abs(wall[:, 0]) < 0.1) & (wall[:, 2] > 0.05)]])
    n = len(can)
    assert not background_footprints(piece, plane, 0.6)[n:].any()
    crossing = np.r_[np.zeros(n, bool), np.ones(len(piece) - n, bool)]
    assert background_footprints(piece, plane, 0.6, crossing=crossing)[n:].all()
    border = np.zeros(len(piece), bool)
    border[n:n + 100] = True  # 2.8 % of the piece at the image border
    flags = background_footprints(piece, plane, 0.6, border=border, max_border_fraction=0.01)
    assert flags[n:].all() and not flags[:n].any()
    # split: the same flags, and "solid" only where the span or a crossing column decides
    flags2, solid = background_footprints(piece, plane, 0.6, border=border, max_border_fraction=0.01, split=True)
    assert np.array_equal(flags2, flags) and not solid.any()
    both, solid = background_footprints(piece, plane, 0.6, border=border, max_border_fraction=0.01,
                                        crossing=crossing, split=True)
    assert both[n:].all() and np.array_equal(solid, both)
    b, s = background_footprints(above, plane, 0.6, split=True)
    assert np.array_equal(b, back) and np.array_equal(s, back)
    b, s = background_footprints(np.zeros((0, 3)), plane, 0.6, split=True)
    assert b.size == 0 and s.size == 0


def test_perception_benchmark_with_a_wall(tmp_path, capsys):
    """``jaxgrasp bench --perception --background wall``: a wall behind the table in every view
    (the view's own, seeded), the three pipelines on the same images; the current one perceives
    the object, without background recognition the same image is refused or mistaken."""
    import json

    from jaxgrasp.benchmarks.perception import WALL_BEYOND, WALL_TOP, wall_of
    from jaxgrasp.cli import main

    js = tmp_path / "wall.json"
    rc = main(["bench", "--perception", "--background", "wall", "--objects", "mustard_bottle", "--views", "2",
               "--noise-levels", "2", "--json", str(js)])
    out = capsys.readouterr().out
    assert rc == 0 and "background: a wall 2 m wide behind the table" in out
    data = json.loads(js.read_text())
    assert data["background"] == "wall" and {r["pipeline"] for r in data["summary"]} == {"current", "before",
                                                                                         "no_background"}
    for r in data["runs"]:
        assert WALL_BEYOND[0] <= r["wall_beyond_m"] <= WALL_BEYOND[1] and WALL_TOP[0] <= r["wall_top_m"] <= WALL_TOP[1]
        assert r["current"]["status"] == "good"
    assert all(r["no_background"]["status"] != "good" for r in data["runs"])
    assert wall_of({"noise_seed": 5}) == wall_of({"noise_seed": 5}) != wall_of({"noise_seed": 6})


def test_plan_command_on_a_depth_image_with_a_wall(tmp_path, capsys):
    """``jaxgrasp plan depth.npy`` (with its intrinsics and pose sidecar) of a view with a wall:
    the bottle is planned, the wall listed as background, in the output and the JSON."""
    import json

    from jaxgrasp.cli import main
    from jaxgrasp.perception.io import write_depth

    _, sc = _wall_scene(0.5, 0.5)
    image = render(sc, NOISE)
    path = write_depth(tmp_path / "wall.npy", image.depth, image.intrinsics, camera_pose=image.camera_pose)
    out = tmp_path / "plan"
    assert main(["plan", str(path), "--set", "search.angle_step_deg=30", "--normals", "48", "--out", str(out),
                 "--no-png"]) == 0
    text = capsys.readouterr().out
    assert "background (seen points only): the cluster stands in the footprint of the background" in text
    assert "<- target" in text
    rec = json.loads(out.with_suffix(".json").read_text())
    objs = rec["perception"]["objects"]
    assert [o["id"] for o in objs if "background" in o] == [0] and rec["perception"]["target_id"] == 1


@pytest.mark.parametrize("name, view, level", [("spatula", 1, 2.0), ("golf_ball", 1, 5.0), ("spray_bottle", 1, 1.0)],
                         ids=["flat-object-low-wall", "small-object-wall-in-pieces", "tall-object-low-wall"])
def test_benchmark_walls_that_broke_a_first_version(name, view, level):
    """Views of ``bench --perception --background wall`` that a first version got wrong: nothing
    but the wall higher than 2 cm over a flat spatula (its foot was taken for the object's and
    the table's far edge for its noise: refused at 18 mm), a wall split by 5 mm noise into pieces
    smaller than any bound beside a golf ball (a piece was planned on), the part of a low wall
    whose foot the table hides (not background by size or border alone: refused at 46 mm)."""
    from jaxgrasp.benchmarks import perception as bench
    from jaxgrasp.benchmarks.quality import make_views
    from jaxgrasp.config import load_config
    from jaxgrasp.perception.io import RawCloud
    from jaxgrasp.perception.pipeline import perceive

    cfg = load_config()
    intr, base, _ = cfg.camera.native()
    v = make_views(name, 3, 0, cfg.camera)[view]
    vc = dataclasses.replace(base, distance=bench.DISTANCE, elevation_deg=v["elevation_deg"],
                             azimuth_deg=v["azimuth_deg"], object_yaw_deg=0.0)
    sc = with_wall(make_scene(get_object(name), vc, intr), *bench.wall_of(v))
    image = render(sc, bench.noise_at(level, v["noise_seed"]))
    res = perceive(RawCloud(image.points, sc.camera_pose, "scene", intr), cfg.preprocess, cfg.unseen)
    obj = image.points[image.point_labels == 0]
    d = np.min(np.linalg.norm(res.points[::3, None] - obj[None], axis=2), axis=1)
    assert np.mean(d < 0.01) > 0.95  # among the object's own (noisy) returns
    assert res.objects[0].background and not res.objects[res.target_id].background


def test_the_wall_is_fixed_in_the_physics():
    """``with_wall`` names the wall in ``TableScene.fixed``: the physics holds it still (a static
    body: no joint, no other free object, its geom in the table's role), and an object thrown at it
    (no gravity, 1 m/s along the camera's direction across the table) stops at its face, where
    without the wall it flies on."""
    import mujoco

    from jaxgrasp.sim import build_scene

    bare_scene, walled = _wall_scene(0.45, 0.3)
    assert walled.fixed == (0,) and bare_scene.fixed == ()
    cam, centre = walled.camera_pose[:3, 3], walled.object_pose[:3, 3]
    u = (centre - cam)[:2] / np.linalg.norm((centre - cam)[:2])
    travelled = []
    for sc in (bare_scene, walled):
        sim = build_scene(sc, (0.03, 0.045, 0.03))
        m = sim.model
        travelled.append(m.njnt)
        m.opt.gravity[:] = 0.0
        d = mujoco.MjData(m)
        d.qpos[sim.obj_qadr + 2] += 0.02  # off the table
        dof = m.jnt_dofadr[m.joint("object").id]
        d.qvel[dof:dof + 2] = u
        for _ in range(int(round(1.0 / m.opt.timestep))):
            mujoco.mj_step(m, d)
        travelled.append(float((d.xipos[m.body("object").id][:2] - centre[:2]) @ u))
        assert sim.n_others == 0
    joints_bare, free, joints_walled, stopped = travelled
    assert joints_walled == joints_bare and free > 0.9
    assert stopped < 0.45 - 0.01 - 0.03  # the wall's face, less the bottle's half width
    with pytest.raises(InputError, match="TableScene.fixed"):
        dataclasses.replace(walled, fixed=(1,))
    with pytest.raises(InputError, match="TableScene.fixed"):
        dataclasses.replace(walled, fixed=(0, 0))


def test_quality_benchmark_with_a_wall(tmp_path, capsys):
    """``jaxgrasp bench --quick --background wall``: the view's wall is rendered (perceived as
    background: its points are obstacles, not the object) and fixed in the physics; the bottle
    is planned and its top grasp simulated; ``--background`` refuses the modes without a view."""
    import json

    from jaxgrasp.cli import main
    from jaxgrasp.sim import OutcomeReason

    js = tmp_path / "q.json"
    assert main(["bench", "--quick", "--background", "wall", "--objects", "water_bottle", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "background: a fixed wall 2 m wide behind the table" in out
    r = json.loads(js.read_text())
    assert r["background"] == "wall" and len(r["cases"]) == 1
    c = r["cases"][0]
    assert c["status"] == "ok" and c["background_objects"] >= 1 and c["obstacle_points"] > c["points"]
    assert c["top1"] in set(OutcomeReason.names()) - {"hit_table"}
    for extra in (["--clutter"], []):
        assert main(["bench", "--background", "wall"] + extra) == 2
        assert "--background: needs --perception or --quality" in capsys.readouterr().err


def test_clutter_benchmark_with_a_wall():
    """``jaxgrasp bench --quality --clutter --background wall`` (its :func:`measure`, one table of
    seed 2, one view, every grasp point): the view's wall is in the image and perceived as
    background although the target is given by a point (its pieces marked too), and fixed in the
    physics, where the target's top grasp is simulated among its neighbours."""
    from jaxgrasp.benchmarks import clutter as C
    from jaxgrasp.benchmarks import quality as Q
    from jaxgrasp.config import load_config

    cfg = load_config(overrides=Q._noise_overrides([]))
    r = C.measure(cfg, scenes=1, views=1, normals=None, seed=2, background="wall")
    (c,) = r["cases"]
    assert c["status"] == "ok" and c["background_objects"] >= 1 and c["objects"] >= 3
    first = c["episodes"][str(c["picks"]["top"][0])]
    assert first["reason"] != "hit_table" and "disturbed" in first


@pytest.mark.parametrize("name, j", [("spray_bottle", 1), ("mug", 2)])
def test_the_wall_leaves_the_objects_outlier_statistics_alone(name, j):
    """The statistical outlier removal judges the background's points (in its footprint) and the
    rest each by their own mean and spread: with one statistic over both, a wall's thousands of
    evenly spaced points moved the objects' threshold, and on these grasp-benchmark views the
    bottle kept 2.8 % more points (3187 against 3099) and the mug's handle joined its body (1824
    against 1321 points). Now the target's cloud is that of the view without the wall, to a few
    points (what remains: the plane refit on other RANSAC samples, the flying pixels between the
    object's edge and the wall)."""
    from jaxgrasp.benchmarks import quality as Q
    from jaxgrasp.benchmarks.perception import wall_of
    from jaxgrasp.config import load_config

    cfg = load_config(overrides=Q._noise_overrides([]))
    view = Q.make_views(name, 3, 0, cfg.camera)[j]
    intr, v, noise = Q.view_config(cfg, view)
    sc = make_scene(get_object(name), v, intr)
    plain, walled = (cloud_from_scene(s, noise, cfg.preprocess, cfg.unseen) for s in (sc, with_wall(sc, *wall_of(view))))
    assert walled.objects[0].background and not walled.objects[walled.target_id].background
    assert abs(walled.cloud.num_points - plain.cloud.num_points) <= 0.005 * plain.cloud.num_points
    fore = lambda r: sorted(o.count for o in r.objects if not o.background)  # noqa: E731
    assert len(fore(walled)) == len(fore(plain))


def _clutter_scene(s: int, j: int):
    """``(scene, noise, cfg)``: view ``j`` of table ``s`` of ``jaxgrasp bench --quality --clutter``
    (the development set, seed 0)."""
    from jaxgrasp.benchmarks import clutter as C
    from jaxgrasp.benchmarks import quality as Q
    from jaxgrasp.config import load_config
    from jaxgrasp.objects.scene import make_clutter_scene

    cfg = load_config(overrides=Q._noise_overrides([]))
    names, scene_seed = C.arrangements(C.SCENES, 0, None)[s]
    view = Q.make_views(names[0], C.VIEWS, 1000 * (s + 1), cfg.camera)[j]
    intr, v, noise = Q.view_config(cfg, view)
    return make_clutter_scene(names, scene_seed, view=v, intrinsics=intr), noise, cfg


def _clutter_view(s: int, j: int, target="largest"):
    """:func:`_clutter_scene` perceived with ``target``."""
    scene, noise, cfg = _clutter_scene(s, j)
    return cloud_from_scene(scene, noise, cfg.preprocess, cfg.unseen, target=target)


@pytest.mark.parametrize("s, j", [(8, 0), (17, 0)])
def test_a_crowded_table_reaching_the_border_is_no_background(s, j):
    """On a crowded table the objects' footprints join, and where one of them is cut by the image
    border the joined footprint is "cut by the border" too. Such footprints made every cluster in
    them a piece of the background: on table 8 the water bottle (the second largest, after the
    target) and on table 17 the spatula lost their unseen parts as obstacles. Only footprints
    wider than any object or crossing the plane make pieces now; a cluster cut by the border is
    still passed over by ``largest`` (``SceneObject.cut_off``) and keeps its unseen part."""
    res = _clutter_view(s, j)
    assert not res.objects[res.target_id].background
    for o in res.objects:
        assert not o.background or o.cut_off, o.background
    hidden = {i: len(h) for i, _, _, h in res.others}
    cut = [o.id for o in res.objects if o.cut_off]
    assert cut == ([] if s == 8 else [0]) and all(hidden[i] > 0 for i in cut)


def test_plan_command_names_a_cluster_passed_over_for_the_border(tmp_path, capsys):
    """``jaxgrasp plan depth.npy`` of clutter table 17 (its largest object, a spatula, cut by the
    image border): the next largest is planned, and the spatula is listed as passed over for the
    border, an obstacle with its unseen part (not as background)."""
    from jaxgrasp.cli import main
    from jaxgrasp.perception.io import write_depth

    scene, noise, _ = _clutter_scene(17, 0)
    image = render(scene, noise)
    path = write_depth(tmp_path / "table.npy", image.depth, image.intrinsics, camera_pose=image.camera_pose)
    assert main(["plan", str(path), "--set", "search.angle_step_deg=30", "--normals", "48", "--out",
                 str(tmp_path / "plan"), "--no-png"]) in (0, 3)
    text = capsys.readouterr().out
    line = next(t for t in text.splitlines() if t.strip().startswith("id 0:"))
    assert "passed over (cut by the image border; an obstacle with its unseen part): the object cluster reaches" in line
    assert "background (seen points only)" not in text and "<- target" not in line


def test_a_cluster_refused_for_the_border_is_marked_cut_off():
    """``check_cluster`` refuses a cluster at the image border with an ``OutOfViewError`` (a
    ``PerceptionError``); an object passed over for it is ``cut_off``, one passed over for its
    size is not (the flag comes from the refusal's type, not from its words)."""
    from jaxgrasp.errors import OutOfViewError
    from jaxgrasp.objects.base import Intrinsics
    from jaxgrasp.perception.preprocess import PreprocessConfig, SceneObject, _marked, check_cluster

    K = Intrinsics()
    rng = np.random.default_rng(0)
    z = 0.6
    u = rng.uniform(0, 40, 400)  # the left 40 px of the image: 25 % of the points within 2 px
    u[:100] = rng.uniform(0, 1, 100)
    v = rng.uniform(200, 280, 400)
    pts = np.c_[(u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, np.full(400, z)]
    cfg = PreprocessConfig()
    with pytest.raises(OutOfViewError, match="left edge"):
        check_cluster(pts, None, None, None, cfg, K)
    check_cluster(pts + [0.3, 0, 0], None, None, None, cfg, K)  # moved into view: accepted
    big = np.r_[pts, pts + [0.0, 0.0, 1.0]]
    with pytest.raises(PerceptionError, match="max_object_size") as exc:
        check_cluster(big, None, None, None, cfg, None)
    assert not isinstance(exc.value, OutOfViewError)
    objs = tuple(SceneObject(i, 100, [0, 0, z], [0, 0, z], [0, 0, z]) for i in range(3))
    try:
        check_cluster(pts, None, None, None, cfg, K)
    except OutOfViewError as e:
        border = e
    marked = _marked(objs, {0: border, 1: exc.value})
    assert [o.cut_off for o in marked] == [True, False, False]
    assert [bool(o.background) for o in marked] == [True, True, False]
    assert marked[0].to_dict()["cut_off"] is True and "cut_off" not in marked[1].to_dict()
    assert marked[0] != dataclasses.replace(marked[0], cut_off=False)


def test_cell_tests_dense_grid_and_sorting_agree(monkeypatch):
    """``_in_cells`` looks the squares up in a dense grid when the footprint is small enough, and
    sorts otherwise: both give the same points, and ``crossing_columns`` the same columns."""
    import importlib

    pre = importlib.import_module("jaxgrasp.perception.preprocess")  # the module (the package exports the function)
    rng = np.random.default_rng(5)
    plane = np.array([0.0, 0.0, 1.0, 0.0])
    pts = np.c_[rng.uniform(-1, 1, (6000, 2)), rng.normal(0, 0.02, 6000)]
    pts[:500, :2] = [0.3, 0.4] + rng.uniform(-0.02, 0.02, (500, 2))  # a column through the plane
    pts[:500, 2] = rng.uniform(-0.05, 0.1, 500)
    cells = pre._cells(pts[::11], plane)
    dense = pre._in_cells(pts, plane, cells)
    cross = pre.crossing_columns(pts, plane, 0.04)
    assert cross[:500].all() and 0 < dense.sum() < len(pts)
    monkeypatch.setattr(pre, "_DENSE_CELLS", 0)
    assert np.array_equal(pre._in_cells(pts, plane, cells), dense)
    assert np.array_equal(pre.crossing_columns(pts, plane, 0.04), cross)
