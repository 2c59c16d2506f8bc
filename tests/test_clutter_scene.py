"""Several objects on a table (issue "Several objects on a table: grasp one without hitting its
neighbours"): seeded clutter arrangements, rendering every object, and physics with every object
present (the target lifted AND the neighbours not disturbed).

Fast: the physics runs a few short episodes on the CPU backend.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from jaxgrasp.errors import InputError
from jaxgrasp.objects import get_object, make_scene
from jaxgrasp.objects.base import ObjectModel, Primitive, TableScene
from jaxgrasp.objects.scene import (
    CLUTTER_COUNT, TOUCHING_GAP, ViewConfig, clutter_names, footprint, footprint_gap, make_clutter_scene,
)
from jaxgrasp.perception.camera import OBJECT_LABEL, TABLE_LABEL, other_label, render
from jaxgrasp.sim import Verifier, build_scene
from jaxgrasp.sim.episode import FLAG_NAMES, judge
from jaxgrasp.sim.verify import RECORDS

from test_sim import GRIPPER, SHORT, side

NAMES = ["soda_can", "water_bottle", "mug", "tea_box", "apple", "book"]


def _poses(scene: TableScene) -> np.ndarray:
    return np.stack([T for _, T in scene.objects])


def _nearest_gaps(scene: TableScene) -> tuple[list, float]:
    """Gap of each neighbour to its nearest earlier-placed object, and the smallest pairwise gap."""
    fps = [footprint(o, T) for o, T in scene.objects]
    nearest = [min(footprint_gap(fps[k], fps[j]) for j in range(k)) for k in range(1, len(fps))]
    pairwise = min(footprint_gap(fps[i], fps[j]) for i in range(len(fps)) for j in range(i))
    return nearest, pairwise


# ---------------------------------------------------------------------------------------------
# arrangement


def test_arrangement_is_seeded():
    a = make_clutter_scene(NAMES[:4], seed=3)
    b = make_clutter_scene(NAMES[:4], seed=3)
    c = make_clutter_scene(NAMES[:4], seed=4)
    np.testing.assert_array_equal(_poses(a), _poses(b))
    np.testing.assert_array_equal(a.camera_pose, b.camera_pose)
    assert not np.allclose(_poses(a), _poses(c))
    assert a.obj.name == "soda_can" and [o.name for o, _ in a.others] == NAMES[1:4]
    np.testing.assert_allclose(a.object_pose[:3, 3], 0.0)  # the target at the world origin
    assert a.n_objects == 4 and len(a.objects) == 4
    # the view's object yaw turns the whole arrangement about the target
    turned = make_clutter_scene(NAMES[:4], seed=3, view=ViewConfig(object_yaw_deg=90.0))
    Rz = np.array([[0.0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    np.testing.assert_allclose(_poses(turned), Rz @ _poses(a), atol=1e-12)
    assert clutter_names(5, seed=7) == clutter_names(5, seed=7)
    assert len(set(clutter_names(6, seed=1))) == 6


@pytest.mark.parametrize("seed", range(4))
def test_gaps_respected_no_overlap_on_the_table(seed):
    names = clutter_names(3 + seed % 4, seed)
    scene = make_clutter_scene(names, seed=seed, gap=(0.03, 0.08), touching=0.0)
    nearest, pairwise = _nearest_gaps(scene)
    assert all(0.03 - 1e-5 <= g <= 0.08 + 1e-5 for g in nearest), nearest
    assert pairwise >= 0.03 - 1e-5
    corners = np.concatenate([footprint(o, T) for o, T in scene.objects])
    assert np.abs(corners).max() <= scene.table_half_extent
    for _, T in scene.objects:  # upright, resting on the table
        np.testing.assert_allclose(T[2, 3], scene.table_z)
        np.testing.assert_allclose(T[:3, 2], [0, 0, 1], atol=1e-12)


def test_touching_neighbours_touch_without_overlap():
    for seed in range(2):
        scene = make_clutter_scene(NAMES[:5], seed=seed, touching=1.0)
        nearest, pairwise = _nearest_gaps(scene)
        lo, hi = TOUCHING_GAP
        assert all(lo - 1e-5 <= g <= hi + 1e-5 for g in nearest), nearest
        assert pairwise > 0.0  # never overlapping


def test_bad_arguments_name_the_argument():
    lo, hi = CLUTTER_COUNT
    with pytest.raises(InputError, match=r"count.*\[3, 6\]"):
        clutter_names(lo - 1, 0)
    with pytest.raises(InputError, match="count"):
        clutter_names(hi + 1, 0)
    with pytest.raises(InputError, match="pool"):
        clutter_names(3, 0, pool=["soda_can", "no_such_thing", "mug"])
    with pytest.raises(InputError, match="names.*3 to 6"):
        make_clutter_scene(["soda_can", "mug"], 0)
    with pytest.raises(InputError, match="object name"):
        make_clutter_scene(["soda_can", "mug", "no_such_thing"], 0)
    with pytest.raises(InputError, match="gap"):
        make_clutter_scene(NAMES[:3], 0, gap=(0.08, 0.03))
    with pytest.raises(InputError, match="gap"):
        make_clutter_scene(NAMES[:3], 0, gap=(0.0, 0.03))
    with pytest.raises(InputError, match="touching"):
        make_clutter_scene(NAMES[:3], 0, touching=1.5)
    with pytest.raises(InputError, match="seed"):
        make_clutter_scene(NAMES[:3], -1)
    with pytest.raises(InputError, match=r"others\[0\]"):
        TableScene(obj=get_object("mug"), object_pose=np.eye(4), camera_pose=None, others=((get_object("mug"),
                                                                                             np.eye(3)),))


# ---------------------------------------------------------------------------------------------
# rendering


def test_render_labels_every_object_and_returns_all_points():
    view = ViewConfig(elevation_deg=70.0, distance=0.7)
    scene = make_clutter_scene(NAMES[:3], seed=2, view=view)
    r = render(scene, resolution=24)
    labels = set(np.unique(r.labels).tolist())
    assert {OBJECT_LABEL, TABLE_LABEL, other_label(0), other_label(1)} <= labels
    assert len({OBJECT_LABEL, TABLE_LABEL, other_label(0), other_label(1)}) == 4  # distinct
    idx = r.point_object_index
    assert len(idx) == len(r.points) and set(np.unique(idx).tolist()) == {-1, 0, 1, 2}
    assert len(r.others_meshes) == 2
    world = r.points @ r.camera_pose[:3, :3].T + r.camera_pose[:3, 3]
    for k, (o, T) in enumerate(scene.objects):
        pts = world[idx == k]
        assert len(pts) > 200, (k, len(pts))
        if k:
            np.testing.assert_array_equal(r.other_points(k - 1), r.points[idx == k])
        fp = footprint(o, T)  # each object's points lie over its own footprint
        c = fp.mean(0)
        radius = np.linalg.norm(fp - c, axis=1).max()
        assert np.linalg.norm(pts[:, :2] - c, axis=1).max() <= radius + 2e-3
    np.testing.assert_array_equal(r.object_points, r.points[r.point_labels == OBJECT_LABEL])
    # one object: labels and fields as before
    single = render(make_scene(get_object("soda_can")), resolution=24)
    assert set(np.unique(single.labels).tolist()) <= {-1, OBJECT_LABEL, TABLE_LABEL} and single.others_meshes == ()


# ---------------------------------------------------------------------------------------------
# physics

CAN = get_object("soda_can")
GAP = 0.05  # between the cans' footprints


def _at(x, y):
    T = np.eye(4)
    T[:2, 3] = (x, y)
    return T


def _cans_scene() -> TableScene:
    """A soda can at the origin, two more 5 cm away on either side along y (the side grasp from
    +x closes its fingers along y, towards them)."""
    off = 2 * 0.033 + GAP
    return TableScene(obj=CAN, object_pose=np.eye(4), camera_pose=None,
                      others=((CAN, _at(0.0, off)), (CAN, _at(0.0, -off))))


@pytest.fixture(scope="module")
def cans():
    return build_scene(_cans_scene(), GRIPPER)


def test_physics_scene_with_two_others_builds(cans):
    m = cans.model
    assert len(cans.others_qadr) == 2 and cans.n_others == 2 and len(cans.others_geoms) == 2
    assert set(cans.groups["others"].tolist()) == set(np.concatenate(cans.others_geoms).tolist())
    assert not set(cans.groups["others"].tolist()) & set(cans.groups["object"].tolist())
    p0, q0 = cans.others_start()
    np.testing.assert_allclose(p0, [[0, 0.116, 0], [0, -0.116, 0]], atol=1e-12)
    np.testing.assert_allclose(q0, [[1, 0, 0, 0]] * 2, atol=1e-12)
    for k in range(2):
        assert m.body_mass[m.body(f"other{k}").id] == pytest.approx(CAN.mass, rel=1e-6)
    # the others collide with the target, the hand, the arm and each other; with the table
    # through explicit pairs (as the target)
    role = {}
    for key in ("table", "object", "arm", "hand", "others"):
        for g in cans.groups[key]:
            role[int(g)] = key
    on = set()
    for g1 in range(m.ngeom):
        for g2 in range(g1 + 1, m.ngeom):
            if (m.geom_contype[g1] & m.geom_conaffinity[g2]) or (m.geom_contype[g2] & m.geom_conaffinity[g1]):
                on.add(frozenset((role.get(g1, "?"), role.get(g2, "?"))))
    for pair in (("others", "object"), ("others", "hand"), ("others", "arm"), ("others",)):
        assert frozenset(pair) in on, pair
    paired = {int(m.pair_geom2[i]) for i in range(m.npair) if int(m.pair_geom1[i]) == cans.groups["table"][0]}
    assert set(cans.groups["others"].tolist()) <= paired


def test_grasp_in_clutter_lifts_target_and_detects_a_hand_in_a_neighbour(cans):
    good = side(GRIPPER[0], height=0.07)  # side grasp from the robot's side, centred on the target
    bad = good.copy()
    bad[1, 3] += 0.06  # off towards the +y can: a finger sweeps through it on the approach
    v = Verifier(cans, SHORT, "cpu")
    ok, hit = v.run(np.stack([good, bad]))
    assert ok.success, ok.reason_name
    assert ok.lift >= 0.8 * SHORT.lift_height
    assert not ok.disturbed and not ok.touched_others and not ok.arm_touched_others
    assert ok.others_displacement < 0.005 and ok.others_tilt_deg < 2.0
    assert hit.reachable and hit.touched_others
    d = hit.to_dict()
    for k in ("others_displacement_m", "others_tilt_deg", "disturbed", "touched_others"):
        assert k in d
    assert d["touched_others"] is True and d["disturbed"] == (hit.others_displacement > SHORT.knock_distance
                                                            or hit.others_tilt_deg > SHORT.knock_tilt_deg)


def test_zero_others_gives_the_single_object_results():
    """A scene with ``others=()`` compiles to the same model as the plain scene and gives the same
    outcomes (the other objects' fields at their empty values)."""
    plain = TableScene(obj=CAN, object_pose=np.eye(4), camera_pose=None)
    empty = TableScene(obj=CAN, object_pose=np.eye(4), camera_pose=None, others=())
    a, b = build_scene(plain, GRIPPER), build_scene(empty, GRIPPER)
    assert a.xml == b.xml and len(a.others_qadr) == 0 and not len(a.groups["others"])
    good = side(GRIPPER[0], height=0.07)
    far = good.copy()
    far[1, 3] += 0.3  # 30 cm to the side of the can: misses it
    oa = Verifier(a, SHORT, "cpu").run(np.stack([good, far]))
    ob = Verifier(b, SHORT, "cpu").run(np.stack([good, far]))
    assert [json.dumps(o.to_dict()) for o in oa] == [json.dumps(o.to_dict()) for o in ob]
    assert oa[0].success and not oa[1].success
    for o in oa:
        assert o.others_displacement == 0.0 and o.others_tilt_deg == 0.0
        assert not o.disturbed and not o.touched_others


def test_judge_reads_records_without_others():
    """Records of a single object without the ``others_*`` entries and with the five flags of
    before judge exactly as with empty ``others_*`` records (shape-stable records)."""
    scene = build_scene(TableScene(obj=CAN, object_pose=np.eye(4), camera_pose=None), GRIPPER)
    v = Verifier(scene, SHORT, "cpu")
    from jaxgrasp.sim.episode import controls, plan_episodes

    T = side(GRIPPER[0], height=0.07)[None]
    plan = plan_episodes(T, scene, SHORT)
    rec = v._run_cpu(v.initial_qpos(plan), controls(plan, v.phases, scene.hand.close_command))
    assert set(rec) == set(RECORDS) and rec["others_pos"].shape == (1, v.phases.nticks, 0, 3)
    assert rec["flags"].shape[-1] == len(FLAG_NAMES)
    new = judge(rec, plan, v.phases, SHORT, "cpu")[0]
    old = {k: rec[k] for k in ("obj_pos", "obj_quat", "hand_pos", "hand_mat")}
    old["flags"] = rec["flags"][..., :5]
    before = judge(old, plan, v.phases, SHORT, "cpu")[0]
    assert new.to_dict() == before.to_dict() and new.success


def test_neighbours_count_until_the_end_of_the_hold():
    """A neighbour pushed during the tugs (after the hold: they push the target, which a failed
    grasp leaves on the table, into it) is not disturbed by the grasp; one moved before is."""
    scene = build_scene(TableScene(obj=CAN, object_pose=np.eye(4), camera_pose=None), GRIPPER)
    v = Verifier(scene, SHORT, "cpu")
    from jaxgrasp.sim.episode import controls, plan_episodes

    T = side(GRIPPER[0], height=0.07)[None]
    plan = plan_episodes(T, scene, SHORT)
    rec = v._run_cpu(v.initial_qpos(plan), controls(plan, v.phases, scene.hand.close_command))
    nt = v.phases.nticks
    i_hold = v.phases.tick_at(v.phases.bounds["hold"])
    pos = np.zeros((1, nt, 1, 3))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (1, nt, 1, 1))
    late = dict(rec, others_pos=pos.copy(), others_quat=quat)
    late["others_pos"][0, i_hold + 1:, 0, 0] = 0.2  # moved 20 cm during the tugs only
    early = dict(rec, others_pos=pos.copy(), others_quat=quat)
    early["others_pos"][0, i_hold:, 0, 0] = 0.2  # moved by the end of the hold
    a = judge(late, plan, v.phases, SHORT, "cpu")[0]
    b = judge(early, plan, v.phases, SHORT, "cpu")[0]
    assert not a.disturbed and a.others_displacement == 0.0
    assert b.disturbed and b.others_displacement == pytest.approx(0.2)


def test_neighbour_displacement_is_its_centre_of_mass():
    """A neighbour whose body origin stays put while the body turns about it (as a ball's origin,
    on the table under it, does while it rolls) is displaced as far as its centre of mass
    moves: with the centre 5 cm from the origin, a 60 deg turn about the vertical moves it 5 cm
    (no tilt), disturbed with ``com``; the body origin alone reads 0."""
    scene = build_scene(TableScene(obj=CAN, object_pose=np.eye(4), camera_pose=None), GRIPPER)
    v = Verifier(scene, SHORT, "cpu")
    from jaxgrasp.sim.episode import controls, plan_episodes

    plan = plan_episodes(side(GRIPPER[0], height=0.07)[None], scene, SHORT)
    rec = v._run_cpu(v.initial_qpos(plan), controls(plan, v.phases, scene.hand.close_command))
    nt = v.phases.nticks
    i_hold = v.phases.tick_at(v.phases.bounds["hold"])
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (1, nt, 1, 1))
    quat[0, i_hold // 2:, 0] = [math.cos(math.pi / 6), 0.0, 0.0, math.sin(math.pi / 6)]  # 60 deg about z
    turned = dict(rec, others_pos=np.zeros((1, nt, 1, 3)), others_quat=quat)
    start = (np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0, 0.0]]))
    own = scene.com_offsets()[0]
    by_com = judge(turned, plan, v.phases, SHORT, "cpu", others_start=start, com=(own, np.array([[0.05, 0.0, 0.0]])))[0]
    by_origin = judge(turned, plan, v.phases, SHORT, "cpu", others_start=start)[0]
    assert by_com.others_displacement == pytest.approx(0.05) and by_com.others_tilt_deg == pytest.approx(0.0, abs=1e-6)
    assert by_com.disturbed
    assert by_origin.others_displacement == 0.0 and not by_origin.disturbed
    # the target's own record is unchanged by ``com`` where it only moves with the hand
    assert by_com.success == by_origin.success and by_com.reason == by_origin.reason


def test_com_offsets_are_the_bodies_centres_of_mass():
    """``SimScene.com_offsets``: the target's and each neighbour's centre of mass in its body
    frame, as MuJoCo computed it from the geoms (a box resting on the table: half its height up)."""
    box = ObjectModel("box", (Primitive("box", (0.02, 0.03, 0.04), pos=(0.0, 0.0, 0.04)),), mass=0.2)
    T = np.eye(4)
    T[0, 3] = 0.2
    scene = build_scene(TableScene(obj=CAN, object_pose=np.eye(4), camera_pose=None, others=((box, T),)), GRIPPER)
    own, rest = scene.com_offsets()
    assert rest.shape == (1, 3)
    np.testing.assert_allclose(rest[0], [0.0, 0.0, 0.04], atol=1e-9)
    assert own[2] > 0.0


def test_touches_of_the_arm_are_told_apart_from_the_hand():
    """``touched_others`` is any robot contact with a neighbour; ``arm_touched_others`` only the
    UR5's links' (the flags ``others_arm``), which the planner's hand volume does not cover."""
    scene = build_scene(TableScene(obj=CAN, object_pose=np.eye(4), camera_pose=None), GRIPPER)
    v = Verifier(scene, SHORT, "cpu")
    from jaxgrasp.sim.episode import controls, plan_episodes

    plan = plan_episodes(side(GRIPPER[0], height=0.07)[None], scene, SHORT)
    rec = v._run_cpu(v.initial_qpos(plan), controls(plan, v.phases, scene.hand.close_command))
    got = {}
    for name in ("others_hand", "others_arm"):
        flags = rec["flags"].copy()
        flags[0, 3, FLAG_NAMES.index(name)] = True
        got[name] = judge(dict(rec, flags=flags), plan, v.phases, SHORT, "cpu")[0]
    clean = judge(rec, plan, v.phases, SHORT, "cpu")[0]
    assert not clean.touched_others and not clean.arm_touched_others
    assert got["others_hand"].touched_others and not got["others_hand"].arm_touched_others
    assert got["others_arm"].touched_others and got["others_arm"].arm_touched_others
    assert got["others_arm"].to_dict()["arm_touched_others"] is True


@pytest.mark.slow
def test_a_table_left_alone_disturbs_no_neighbour():
    """The clutter benchmark's table 16 (a soup can with a marker, two cans and a glue gun),
    the default episode with the hand 25 cm above the target, touching nothing: no neighbour is
    disturbed (every object starts at rest; the marker used to stand on an edge of its prism and
    tip 15-24 deg by itself, counted as disturbed by a grasp that never reached it)."""
    from jaxgrasp.benchmarks.clutter import arrangements
    from jaxgrasp.config import load_config
    from jaxgrasp.benchmarks.quality import _sim_config
    from jaxgrasp.sim import verify_many

    names, seed = arrangements(20, 0)[16]
    assert "marker" in names
    cfg = load_config()
    scene = make_clutter_scene(names, seed)
    T = np.eye(4)  # top-down (the grasp frame's z, the outward normal, up: approach along -z)
    T[:3, 3] = [0.0, 0.0, scene.table_z + 0.35]
    g = cfg.gripper_value()
    grip = tuple(float(np.asarray(v).reshape(-1)[0]) for v in (g.r1, g.r2, g.w))
    o = verify_many(T[None], scene, grip, config=_sim_config(cfg, scene), frame="world", **cfg.verify.options())[0]
    assert o.reachable and o.reason_name == "missed" and not o.touched_others
    assert o.others_displacement < 1e-3 and o.others_tilt_deg < 1.0 and not o.disturbed, o.to_dict()
