"""Operability (ALGORITHM.md 6b): the support plane, the palm, the arm's reach, the ranking."""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest

from jaxgrasp import geometry, kernel, reference, synthetic
from jaxgrasp.errors import InputError
from jaxgrasp.reach import arm_for_cloud, mark_unreachable, reachable
from jaxgrasp.select import ranking
from jaxgrasp.sim.gripper import HandGeometry
from jaxgrasp.types import Gripper, ObjectCloud, Reason, Search, coarse_padding

from test_kernel import CAP, _compare, passes, x64  # noqa: F401 - the shared fixtures

N_TEST = 1400


def _with_plane(cloud32, plane, rng, n=N_TEST):
    p, nrm, u = cloud32.valid_points(), cloud32.valid_normals(), cloud32.valid_unseen()
    keep = rng.choice(len(p), size=min(len(p), n), replace=False)
    ukeep = rng.choice(len(u), size=min(len(u), n), replace=False)
    return ObjectCloud.create(np.asarray(p[keep], np.float64), np.asarray(nrm[keep], np.float64),
                              np.asarray(u[ukeep], np.float64), plane=plane)


def test_kernel_equals_reference_with_a_support_plane(x64, passes):
    """Clouds on a table (low box, standing and lying cylinders), both support modes, the palm
    rule active (unseen points not in first contact), float64: reasons identical, z_c, lift,
    centre, sigma and the object centre within 1e-5."""
    rng = np.random.default_rng(11)
    grippers = Gripper(np.array([0.03, 0.045]), np.array([0.042, 0.06]), np.array([0.02, 0.035]))
    seen = set()
    raised = 0.0
    for name, (c32, info) in [("low_box", synthetic.box(size=(0.08, 0.05, 0.03), yaw_deg=20.0)),
                              ("standing", synthetic.cylinder(radius=0.03, length=0.12, standing=True)),
                              ("lying", synthetic.cylinder(radius=0.02, length=0.16))]:
        # the three clouds padded to one shape: one compiled kernel per search, not per cloud
        cloud = coarse_padding(_with_plane(c32, info.table_plane, rng), 2048)
        assert cloud.has_plane
        idx = rng.choice(cloud.num_points, size=6, replace=False)
        for search in (Search.from_degrees(20.0, score_all=True, neighbour_capacity=CAP, support="lift"),
                       Search.from_degrees(30.0, unseen_in_centre=False, neighbour_capacity=CAP, support="reject",
                                           min_elevation_deg=20.0)):
            kc = kernel.evaluate(cloud, grippers, search, indices=idx)
            rc = reference.evaluate(cloud, grippers, search, indices=idx)
            _compare(kc, rc, f"{name} {search.support}", search.score_all)
            np.testing.assert_allclose(np.asarray(kc.lift), rc.lift, rtol=1e-5, atol=1e-9)
            np.testing.assert_allclose(np.asarray(kc.object_centre), rc.object_centre, atol=1e-9)
            np.testing.assert_array_equal(np.asarray(kc.flags), rc.flags)
            seen |= set(np.unique(np.asarray(kc.reason)).tolist())
            if search.support == "lift":
                raised = max(raised, float(np.nanmax(np.asarray(kc.lift))))
    assert {Reason.OK, Reason.HITS_SUPPORT, Reason.APPROACH_BELOW, Reason.FINGERS_COLLIDE} <= seen
    assert raised > 0.01  # the comparison covered candidates raised clear of the table


def _low_box():
    cloud, info = synthetic.box(size=(0.07, 0.06, 0.03), yaw_deg=10.0)
    return cloud, info


def _top_indices(cloud, info, k=8):
    """Grasp points on the top face of the box (normal within 10 deg of the plane's)."""
    m = np.asarray(info.table_plane[:3])
    up = np.nonzero(cloud.valid_normals() @ m > math.cos(math.radians(10)))[0]
    return up[:: max(1, len(up) // k)][:k]


def test_a_hand_that_would_dip_into_the_table_is_hits_support_or_lifted():
    """Top-down candidates on a box 3 cm tall: the open fingers (reaching about 35 mm below the
    centre) would enter the table at first contact. ``reject``: every one is ``hits_support``;
    ``lift``: none is, each is raised to exactly the height where the hand clears the plane by
    the clearance; without the plane neither happens."""
    cloud, info = _low_box()
    idx = _top_indices(cloud, info)
    g = Gripper(0.04, 0.06, 0.05)
    rej = kernel.evaluate(cloud, g, Search(support="reject"), indices=idx)
    assert np.all(np.asarray(rej.reason) == Reason.HITS_SUPPORT)
    lift = kernel.evaluate(cloud, g, Search(support="lift"), indices=idx)
    r = np.asarray(lift.reason)
    assert not np.any(r == Reason.HITS_SUPPORT)
    assert np.all(np.asarray(lift.lift) > 0.005)
    # the raised hand's lowest point is the clearance above the plane
    m = np.asarray(info.table_plane[:3], float)
    d = float(info.table_plane[3])
    rad, base_y, base_z, reach = geometry.open_hand(0.04, 0.06, 0.5, xp=np)
    centre = np.asarray(lift.centre, float)[0]
    normal = np.asarray(lift.normal, float)
    axis = np.asarray(lift.axis, float)[0]
    closing = np.cross(normal[:, None, :], axis)
    depth = geometry.hand_depth(axis @ m, closing @ m, (normal @ m)[:, None], 0.04, 0.06, 0.05, 0.5, 0.15, 0.038, xp=np)
    np.testing.assert_allclose(centre @ m + d - depth, Search().support_clearance, atol=2e-5)
    # straight down, the lowest point is the fingertips': reach + pad radius below the centre
    assert geometry.hand_depth(0.0, 0.0, 1.0, 0.04, 0.06, 0.05, 0.5, 0.15, 0.038, xp=np) == pytest.approx(reach + rad)
    bare = ObjectCloud.create(cloud.valid_points(), cloud.valid_normals(), cloud.valid_unseen())
    off = kernel.evaluate(bare, g, Search(support="reject"), indices=idx)
    assert not np.any(np.asarray(off.reason) == Reason.HITS_SUPPORT)
    assert np.all(np.asarray(off.lift)[np.isfinite(np.asarray(off.lift))] == 0)


def test_approach_from_below_the_cone_is_rejected():
    """Side points of the box (horizontal normals) are ``approach_below`` once the smallest
    elevation is 30 deg, and allowed (another reason or OK) at 0 deg."""
    cloud, info = _low_box()
    m = np.asarray(info.table_plane[:3])
    side = np.nonzero(np.abs(cloud.valid_normals() @ m) < 0.2)[0][:8]
    g = Gripper(0.04, 0.06, 0.05)
    steep = kernel.evaluate(cloud, g, Search(min_elevation_deg=30.0), indices=side)
    assert np.all(np.asarray(steep.reason) == Reason.APPROACH_BELOW)
    flat = kernel.evaluate(cloud, g, Search(min_elevation_deg=0.0), indices=side)
    assert not np.any(np.asarray(flat.reason) == Reason.APPROACH_BELOW)


def test_points_over_the_palm_are_palm_collides():
    """With unseen points out of first contact, unseen points right behind the palm (over the
    centre along the normal, beyond r2) reject the grasp as ``palm_collides``; first contact
    keeps object points out of that region by construction (no flag without them)."""
    cloud, info = synthetic.cylinder(radius=0.02, length=0.16)
    p, n = cloud.valid_points(), cloud.valid_normals()
    i = int(np.argmax(n @ (-p[0] / np.linalg.norm(p[0]))))  # a point facing the camera
    g = Gripper(0.04, 0.06, 0.05)
    s = Search(unseen_in_centre=False, corridor=False)
    base = kernel.evaluate(ObjectCloud.create(p, n), g, s, indices=np.array([i]))
    assert not np.any(np.asarray(base.flag("palm_collides")))
    z = np.asarray(base.z_c)[0, 0]
    above = p[i] + (np.nanmax(z) + 0.07) * n[i]  # 7 cm beyond the highest centre: beyond r2 = 6 cm
    blob = above + np.random.default_rng(0).normal(scale=0.002, size=(20, 3))
    hit = kernel.evaluate(ObjectCloud.create(p, n, blob), g, s, indices=np.array([i]))
    r = np.asarray(hit.reason)[0, 0]
    assert np.any(r == Reason.PALM_COLLIDES)
    ref = reference.evaluate(ObjectCloud.create(p, n, blob), g, s, indices=np.array([i]))
    np.testing.assert_array_equal(np.asarray(hit.reason), ref.reason)


@pytest.mark.parametrize("seed", [0, 1])
def test_every_solid_of_the_open_hand_lies_inside_the_kernels_hand_volume(seed):
    """For 2000 random directions m, no corner of any open-hand box (:meth:`HandGeometry.shapes`,
    palm and phalanges; capsules by their ends and radius) reaches further along -m than
    :func:`jaxgrasp.geometry.hand_depth`, for several grippers."""
    rng = np.random.default_rng(seed)
    for r1, r2, w in ((0.04, 0.06, 0.05), (0.03, 0.05, 0.03), (0.05, 0.065, 0.02)):
        hand = HandGeometry.from_gripper((r1, r2, w))
        dirs = rng.normal(size=(2000, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        lowest = np.full(len(dirs), -np.inf)
        for sh in hand.shapes("open", wrist=False):
            if sh.kind == "box":
                signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
                corners = sh.centre + (signs * np.asarray(sh.size)) @ sh.rotation.T
                lowest = np.maximum(lowest, np.max(-(corners @ dirs.T), axis=0))
            else:
                ends = sh.segment()
                lowest = np.maximum(lowest, np.max(-(ends @ dirs.T), axis=0) + sh.size[0])
        depth = geometry.hand_depth(dirs[:, 0], dirs[:, 1], dirs[:, 2], r1, r2, w, hand.finger_thickness,
                                    0.15, 0.038, xp=np)
        assert np.all(lowest <= depth + 1e-9), float(np.max(lowest - depth))


def test_the_search_copies_the_simulated_hands_finger_thickness():
    from jaxgrasp.config import load_config

    cfg = load_config("default", overrides=["sim.finger_thickness=0.3"])
    assert cfg.search_value().finger_thickness == pytest.approx(0.3)


def test_unreachable_pose_behind_the_base():
    """A grasp 1.2 m behind the UR5's base is unreachable, one 45 cm in front (where the scene
    puts objects) is reachable; :func:`mark_unreachable` turns the first into ``unreachable``."""
    Twc = np.eye(4)
    Twc[:3, :3] = np.array([[0, -1, 0], [-1, 0, 0], [0, 0, -1]], float)  # camera looking down
    Twc[:3, 3] = [0.0, 0.0, 0.6]
    arm = arm_for_cloud(Twc, [0.0, 0.0, 0.0])  # base 45 cm from the object towards the camera
    near = np.eye(4)
    near[:3, :3] = Twc[:3, :3].T @ np.diag([1.0, -1.0, -1.0])  # approach straight down (world z up)
    near[:3, 3] = np.linalg.inv(Twc)[:3, :3] @ np.array([0.0, 0.0, 0.08]) + np.linalg.inv(Twc)[:3, 3]
    base_xy = arm.base_pose[:2, 3]
    far = near.copy()
    away = base_xy / max(np.linalg.norm(base_xy), 1e-9)
    far_world = np.array([*(base_xy + 1.2 * away), 0.08])
    far[:3, 3] = np.linalg.inv(Twc)[:3, :3] @ far_world + np.linalg.inv(Twc)[:3, 3]
    ok = reachable(np.stack([near, far]), (0.04, 0.06, 0.05), arm)
    assert ok.tolist() == [True, False]


def test_mark_unreachable_sets_the_reason_and_keeps_the_rest():
    cloud, info = synthetic.cylinder(radius=0.03, length=0.12, standing=True)
    c = kernel.evaluate(cloud, Gripper(0.04, 0.06, 0.05), Search(), indices=np.arange(0, cloud.num_points, 40))
    order = ranking(c)
    assert order.size >= 2
    Twc = np.linalg.inv(info.camera_from_world)
    far = arm_for_cloud(Twc, [5.0, 5.0, 0.0])  # the base 45 cm from a point 7 m away
    marked, ok = mark_unreachable(c, order[:2], far)
    assert not ok.any()
    r = np.asarray(marked.reason).ravel()
    assert np.all(r[order[:2]] == Reason.UNREACHABLE)
    assert np.array_equal(np.delete(r, order[:2]), np.delete(np.asarray(c.reason).ravel(), order[:2]))
    assert marked.counts()["unreachable"] == 2


def test_centred_ranking_prefers_near_best_sigma_nearest_the_centre():
    """The default ranking puts a candidate within the sigma tolerance and nearest the object
    centre first; ``rank="paper"`` keeps the smallest sigma first."""
    cloud, _ = synthetic.cylinder(radius=0.03, length=0.12, standing=True)
    c = kernel.evaluate(cloud, Gripper(0.04, 0.06, 0.05), Search(), indices=np.arange(0, cloud.num_points, 10))
    paper = ranking(c, Search(rank="paper"))
    cen = ranking(c, Search(rank_width_tol=1.0))  # the width rule off (its own test below)
    sigma = np.asarray(c.sigma, float).ravel()
    assert sigma[paper[0]] == np.nanmin(sigma[paper])
    centre = np.asarray(c.centre, float).reshape(-1, 3)
    dist = np.linalg.norm(centre - np.asarray(c.object_centre, float), axis=1)
    near = sigma[paper] <= sigma[paper].min() + math.radians(Search().rank_sigma_tol_deg)
    assert dist[cen[0]] == pytest.approx(dist[paper][near].min())
    assert sorted(cen.tolist()) == sorted(paper.tolist())


def test_centred_ranking_centre_step_ties_near_distances_to_sigma():
    """With ``rank_centre_step`` the first tier is ordered by the centre distance in steps of that
    size and, within a step, by ``sigma_s``: at 0 the distance alone orders it."""
    cloud, _ = synthetic.cylinder(radius=0.03, length=0.12, standing=True)
    c = kernel.evaluate(cloud, Gripper(0.04, 0.06, 0.05), Search(), indices=np.arange(0, cloud.num_points, 10))
    one_tier = dict(rank_min_grasped=0.0, rank_sigma_tol_deg=180.0, rank_width_tol=1.0)
    sigma = np.asarray(c.sigma, float).ravel()
    centre = np.asarray(c.centre, float).reshape(-1, 3)
    dist = np.linalg.norm(centre - np.asarray(c.object_centre, float), axis=1)
    exact = ranking(c, Search(**one_tier))
    assert np.all(np.diff(dist[exact]) >= 0)
    step = 0.01
    stepped = ranking(c, Search(rank_centre_step=step, **one_tier))
    k = np.floor(dist[stepped] / step)
    assert np.all(np.diff(k) >= 0)
    same = np.diff(k) == 0
    assert same.any() and np.all(np.diff(sigma[stepped])[same] >= 0)
    assert not np.array_equal(exact, stepped) and sorted(exact.tolist()) == sorted(stepped.tolist())
    with pytest.raises(InputError, match="rank_centre_step"):
        Search(rank_centre_step=-0.001)


def test_centred_ranking_prefers_the_narrowest_chord_at_a_grasp_point():
    """A candidate whose grasped width exceeds the narrowest feasible one at its grasp point (same
    gripper, any axis angle) by more than ``rank_width_tol`` goes to the second tier: on a
    standing can (5 cm), ranked against the points' mean (``rank_centre: mean``), the best side
    grasp then closes across the can with the hand's axis along the can's (its narrowest chord)
    at 3 mm, within 11 deg of it at the default 10 mm, where without the rule it is tilted 20 deg
    and grasps a 68 mm oblique section. Against the default column centre (the can's middle,
    lower than the mean of the points seen from above) the best one closes along the narrowest
    chord with or without the rule."""
    from jaxgrasp.select import reference

    cloud, _ = synthetic.cylinder(radius=0.025, length=0.12, standing=True)
    c = kernel.evaluate(cloud, Gripper(0.04, 0.06, 0.05), Search(), indices=np.arange(0, cloud.num_points, 10))
    mean = dict(rank_centre="mean")
    ref = reference(cloud, Search(**mean))
    G, M, K = c.shape
    width = np.asarray(c.width, float).ravel()
    axis = np.asarray(c.axis, float).reshape(-1, 3)
    tol = Search().rank_width_tol
    one_tier = dict(rank_min_grasped=0.0, rank_sigma_tol_deg=180.0, **mean)
    order = ranking(c, Search(**one_tier), ref)
    narrowest = {}
    for f in order:
        narrowest[f // K] = min(narrowest.get(f // K, np.inf), width[f])
    wide = np.array([width[f] > narrowest[f // K] + tol for f in order])
    assert wide.any() and (~wide).any()
    assert np.all(np.diff(wide.astype(int)) >= 0)  # every narrow chord before every wide one
    off = ranking(c, Search(rank_width_tol=1.0, **one_tier), ref)
    assert not np.array_equal(off, order) and sorted(off.tolist()) == sorted(order.tolist())
    best = ranking(c, Search(rank_width_tol=0.003, **mean), ref)[0]
    before = ranking(c, Search(rank_width_tol=1.0, **mean), ref)[0]
    assert abs(axis[best] @ ref.up) > 0.99 and width[best] < 0.052
    assert abs(axis[before] @ ref.up) < 0.95 and width[before] > 0.06
    default = ranking(c, Search(**mean), ref)[0]  # 10 mm: a tilt of 11 deg, a 55 mm chord
    assert abs(axis[default] @ ref.up) > 0.97 and width[default] < 0.058
    columns = reference(cloud)
    for rule in (Search(), Search(rank_width_tol=1.0)):
        b = ranking(c, rule, columns)[0]
        assert abs(axis[b] @ columns.up) > 0.99 and width[b] < 0.052
    with pytest.raises(InputError, match="rank_width_tol"):
        Search(rank_width_tol=-0.001)


def test_bad_plane_is_a_clear_error():
    p = np.random.default_rng(0).normal(size=(10, 3)) * 0.05 + [0, 0, 0.5]  # an object of about 10 cm
    n = np.tile([0.0, 0.0, -1.0], (10, 1))
    with pytest.raises(InputError, match="ObjectCloud.plane"):
        ObjectCloud.create(p, n, plane=[0.0, 0.0, 0.0, 1.0])
    with pytest.raises(InputError, match="ObjectCloud.plane"):
        ObjectCloud.create(p, n, plane=[0.0, 1.0])
    with pytest.raises(InputError, match="passes through the camera"):
        ObjectCloud.create(p, n, plane=[0.0, 0.0, 1.0, 0.0])
    c = ObjectCloud.create(p, n, plane=[0.0, 0.0, 2.0, -1.4])  # z = 0.7 beyond the points
    np.testing.assert_allclose(np.asarray(c.plane), [0, 0, -1, 0.7], atol=1e-6)  # oriented to the camera


def test_a_hand_raised_more_than_max_lift_is_hits_support():
    """``lift`` raises top-down candidates on the low box by 5-40 mm; with ``max_lift`` below
    that every one of them is ``hits_support``, and the kernel agrees with the reference."""
    cloud, info = _low_box()
    idx = _top_indices(cloud, info, k=4)
    g = Gripper(0.04, 0.06, 0.05)
    lifted = kernel.evaluate(cloud, g, Search(), indices=idx)
    need = np.asarray(lifted.lift)
    assert np.all(need > 0.005) and np.all(need <= Search().max_lift)
    tight = Search(max_lift=0.004)
    c = kernel.evaluate(cloud, g, tight, indices=idx)
    assert np.all(np.asarray(c.reason) == Reason.HITS_SUPPORT)
    r = reference.evaluate(cloud, g, tight, indices=idx)
    np.testing.assert_array_equal(np.asarray(c.reason), r.reason)


def test_centred_ranking_puts_oblique_approaches_after_aligned_ones():
    """With the table's up direction (:func:`jaxgrasp.select.reference`), within the first tier
    every approach whose elevation lies inside ``rank_oblique_deg`` comes after every other."""
    from jaxgrasp.select import Reference, reference

    cloud, info = synthetic.sphere(radius=0.035)
    c = kernel.evaluate(cloud, Gripper(0.04, 0.06, 0.05), Search(), indices=np.arange(0, cloud.num_points, 5))
    ref = reference(cloud)
    assert isinstance(ref, Reference) and ref.up is not None
    np.testing.assert_allclose(ref.up, np.asarray(cloud.plane)[:3])
    order = ranking(c, Search(rank_min_grasped=0.0, rank_sigma_tol_deg=180.0, rank_width_tol=1.0), ref)  # one tier
    G, M, K = c.shape
    elev = np.degrees(np.arcsin(np.asarray(c.normal, float)[(order % (M * K)) // K] @ ref.up))
    oblique = (elev > 15.0) & (elev < 65.0)
    assert oblique.any() and (~oblique).any()
    assert np.all(np.diff(oblique.astype(int)) >= 0)  # aligned first, then oblique


def test_a_hand_that_cannot_rise_clear_stays_at_first_contact():
    """Side points of the 3 cm box (horizontal normals: raising the hand along them does not
    lift it): the hand at first contact reaches into the table, so every such candidate is
    ``hits_support``, reported at its first contact (lift 0, a centre within reach), and the
    kernel agrees with the reference."""
    cloud, info = _low_box()
    m = np.asarray(info.table_plane[:3])
    side = np.nonzero(np.abs(cloud.valid_normals() @ m) < 0.05)[0][:6]
    g = Gripper(0.04, 0.06, 0.05)
    c = kernel.evaluate(cloud, g, Search(), indices=side)
    assert np.all(np.asarray(c.reason) == Reason.HITS_SUPPORT)
    lift = np.asarray(c.lift)
    assert np.all(lift[np.isfinite(lift)] == 0)
    z = np.asarray(c.z_c)
    assert np.all(np.abs(z[np.isfinite(z)]) <= 0.04 + 1e-6)  # first contact: within r1 of the grasp point
    r = reference.evaluate(cloud, g, Search(), indices=side)
    np.testing.assert_array_equal(np.asarray(c.reason), r.reason)
    np.testing.assert_allclose(z, r.z_c, rtol=1e-5, atol=1e-6)  # float32 kernel, float64 reference


def test_arm_capsules_are_mujocos():
    """:func:`jaxgrasp.reach.arm_capsules` at random joint configurations equals the MJCF arm's
    collision capsules as MuJoCo places them (the one definition: ``ur5.LINK_CAPSULES`` and the
    DH frames), within 1e-6 m (the MJCF writes 12 digits)."""
    import mujoco

    from jaxgrasp.reach import arm_capsules
    from jaxgrasp.sim import build_scene
    from jaxgrasp.sim.ur5 import JOINT_NAMES, LINK_CAPSULES
    from jaxgrasp.objects.base import TableScene

    from test_clutter_scene import CAN, GRIPPER

    scene = build_scene(TableScene(obj=CAN, object_pose=np.eye(4), camera_pose=None), GRIPPER)
    m = scene.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    links = [i + 1 for i, cap in enumerate(LINK_CAPSULES) if cap[3]]
    for _ in range(4):
        q = rng.uniform(-np.pi, np.pi, 6)
        for name, v in zip(JOINT_NAMES, q):
            d.qpos[m.jnt_qposadr[m.joint(name).id]] = v
        mujoco.mj_forward(m, d)
        p0, p1, rad = arm_capsules(q, scene.base_pose)
        assert p0.shape == p1.shape == (len(links), 3)
        for k, i in enumerate(links):
            g = m.geom(f"link{i}_col").id
            half = m.geom_size[g, 1] * d.geom_xmat[g].reshape(3, 3)[:, 2]
            a, b = d.geom_xpos[g] - half, d.geom_xpos[g] + half
            mine = np.stack([p0[k], p1[k]])
            assert (np.allclose(mine, [a, b], atol=1e-6) or np.allclose(mine, [b, a], atol=1e-6)), i
            assert rad[k] == pytest.approx(m.geom_size[g, 0])


def test_an_obstacle_in_the_arms_way_makes_a_grasp_hit_a_neighbour():
    """A reachable top-down grasp; a point on the forearm's capsule at the grasp turns it into
    ``hits_neighbour`` (the arm clear of it: no), one 40 cm above the forearm changes nothing; the
    point is more than 15 cm from the grasp centre, where the kernel's hand test does not look."""
    from jaxgrasp.reach import arm_capsules
    from jaxgrasp.sim.episode import plan_episodes
    import types as _types

    cloud, info = synthetic.cylinder(radius=0.03, length=0.12, standing=True)
    c = kernel.evaluate(cloud, Gripper(0.04, 0.06, 0.05), Search(), indices=np.arange(0, cloud.num_points, 40))
    order = ranking(c)
    Twc = np.linalg.inv(info.camera_from_world)
    arm = arm_for_cloud(Twc, [0.0, 0.0, 0.0])  # the cylinder stands at the world origin
    marked, ok = mark_unreachable(c, order[:8], arm)
    first = order[:8][ok][0]
    # the forearm (link 3) at the grasp knot of that candidate's plan
    G, M, K = c.shape
    z = np.asarray(c.normal, float)[(first % (M * K)) // K]
    ax = np.asarray(c.axis, float).reshape(-1, 3)[first]
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = ax, np.cross(z, ax), z, np.asarray(c.centre, float).reshape(-1, 3)[first]
    from jaxgrasp.reach import _hand

    scene = _types.SimpleNamespace(hand=_hand((0.04, 0.06, 0.05), arm.sim), base_pose=arm.base_pose, config=arm.sim)
    plan = plan_episodes(Twc @ T[None], scene, arm.episode)
    p0, p1, rad = arm_capsules(plan.q_grasp[0], arm.base_pose)
    on_forearm = 0.5 * (p0[1] + p1[1])  # the capsules of links 2..6: index 1 is the forearm
    to_cam = np.linalg.inv(Twc)
    point = to_cam[:3, :3] @ on_forearm + to_cam[:3, 3]
    assert np.linalg.norm(point - T[:3, 3]) > 0.15  # far from the hand: the kernel's test is blind to it
    hit, ok_hit = mark_unreachable(c, np.array([first]), arm.with_obstacles(point[None], 0.005))
    assert not ok_hit[0] and np.asarray(hit.reason).ravel()[first] == Reason.HITS_NEIGHBOUR
    assert not reachable(T[None], (0.04, 0.06, 0.05), arm.with_obstacles(point[None]))[0]
    side = on_forearm + np.array([0.0, 0.0, 0.4])  # 40 cm above the forearm
    far = to_cam[:3, :3] @ side + to_cam[:3, 3]
    clear, ok_clear = mark_unreachable(c, np.array([first]), arm.with_obstacles(far[None], 0.005))
    assert ok_clear[0] and np.asarray(clear.reason).ravel()[first] == Reason.OK
    assert arm.with_obstacles(np.zeros((0, 3))).obstacles is None
    with pytest.raises(InputError, match=r"Arm.clearance: must be in \[0, 0.05\] m"):
        arm.with_obstacles(point[None], 0.5)


def test_arm_hits_tests_the_path_between_knots():
    """Two knots that both clear a point, with the forearm sweeping through it on the straight
    joint-space segment between them: a hit with the default interior samples, none with
    ``between=0``; a prebuilt k-d tree gives the same answers; bad ``between`` refused."""
    from scipy.spatial import cKDTree

    from jaxgrasp.reach import BETWEEN, arm_capsules, arm_hits

    base = np.eye(4)
    q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    q1 = q0 + np.array([0.9, 0.0, 0.0, 0.0, 0.0, 0.0])  # the shoulder pans by 0.9 rad
    mid = q0 + (q1 - q0) / (BETWEEN + 1)  # the first configuration tested between the knots
    p0, p1, rad = arm_capsules(mid, base)
    point = 0.5 * (p0[1] + p1[1])  # the middle of the forearm's capsule there

    def gap(q):  # the point's distance to the surface of the nearest capsule at q
        a, b, r = arm_capsules(q, base)
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        return float(np.min(np.linalg.norm(point - (a + t[:, None] * ab), axis=1) - r))

    assert gap(q0) > 0.05 and gap(q1) > 0.05 and gap(mid) < 0  # both knots clear it by 5+ cm
    knots = np.stack([q0, q1])[None]
    assert arm_hits(knots, base, point[None], 0.005)[0]
    assert not arm_hits(knots, base, point[None], 0.005, between=0)[0]
    tree = cKDTree(point[None])
    assert arm_hits(knots, base, point[None], 0.005, tree=tree)[0]
    assert not arm_hits(knots, base, point[None] + [0, 0, 2.0], 0.005)[0]  # 2 m above: clear
    with pytest.raises(InputError, match="between: must be an integer >= 0"):
        arm_hits(knots, base, point[None], 0.005, between=-1)
