"""Physics verification: UR5 kinematics, the generated hand, episodes on CPU and MJX.

Fast tests: kinematics and model structure. ``slow`` tests: physics (C MuJoCo; the MJX tests
are in tests/test_mjx.py).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import mujoco  # a hard dependency: a missing install fails, it does not skip

from jaxgrasp.errors import InputError  # noqa: E402
from jaxgrasp.objects.base import ObjectModel, Primitive, TableScene  # noqa: E402
from jaxgrasp.sim import (  # noqa: E402
    EpisodeConfig, OutcomeReason, SimConfig, Verifier, build_scene, proxy_object, verify,
)
from jaxgrasp.sim import kinematics as K  # noqa: E402
from jaxgrasp.sim.gripper import HandGeometry  # noqa: E402
from jaxgrasp.sim.ur5 import HOME, JOINT_LIMITS  # noqa: E402

GRIPPER = (0.04, 0.05, 0.04)  # r1, r2, w [m]


def grasp_pose(axis, normal, centre) -> np.ndarray:
    """World grasp pose: x = axis, z = outward normal (approach -z), y = z x x."""
    x = np.asarray(axis, float)
    z = np.asarray(normal, float)
    T = np.eye(4)
    T[:3, 0], T[:3, 2], T[:3, 1], T[:3, 3] = x, z, np.cross(z, x), centre
    return T


def standing_capsule() -> ObjectModel:
    """A 16.6 cm tall bottle-like capsule (radius 3.3 cm), 0.3 kg, standing at the world origin."""
    return ObjectModel("capsule", (Primitive("capsule", (0.033, 0.05), pos=(0, 0, 0.083)),), mass=0.3)


def lying_box() -> ObjectModel:
    """A 16 x 5 x 5 cm box lying on the table (long side along world y), 0.25 kg."""
    return ObjectModel("box", (Primitive("box", (0.025, 0.08, 0.025), pos=(0, 0, 0.025)),), mass=0.25)


# short episodes keep the physics tests small: the default protocol's shape (lift, hold, five
# force tugs of one weight), shorter phases
SHORT = EpisodeConfig(settle=0.04, approach_distance=0.06, approach_time=0.3, close_time=0.25,
                      close_hold=0.1, lift_time=0.3, lift_height=0.08, hold_time=0.2, tug_time=0.08)

# the robot base stands at +x of the object (no camera given), so grasps approach along -x or -z;
# side grasps of the capsule where the kernel puts them: the palm's inner face (r1 from the axis)
# on the capsule (radius 33 mm)
def side(r1: float, normal=(1, 0, 0), height: float = 0.083) -> np.ndarray:
    """Horizontal side grasp of the standing capsule (vertical axis), palm on the capsule."""
    n = np.asarray(normal, float)
    return grasp_pose((0, 0, 1), n, (0.033 - r1) * n + [0.0, 0.0, height])


SIDE = side(GRIPPER[0])  # horizontal approach from +x, vertical axis
SIDE_Y = side(GRIPPER[0], (0, 1, 0), 0.07)  # horizontal approach from +y
TOP_BOX = grasp_pose((0, 1, 0), (0, 0, 1), (0, 0, 0.025))  # from above, axis along the box


# ---------------------------------------------------------------------------------------------
# kinematics


def _random_q(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-math.pi, math.pi, (n, 6))


def test_fk_ik_roundtrip_all_branches():
    """FK(IK(pose)) = pose to 1e-6 for every valid branch, and the generating q is a branch."""
    with jax.enable_x64(True):
        q = jnp.asarray(_random_q(300), jnp.float64)
        T = jax.vmap(K.fk)(q)
        qs, valid = jax.jit(jax.vmap(K.ik))(T)
        back = jax.vmap(jax.vmap(K.fk))(qs)
        err = np.abs(np.asarray(back) - np.asarray(T)[:, None]).max(axis=(2, 3))
        valid = np.asarray(valid)
        assert valid.any(axis=1).all(), "every pose made by FK is reachable"
        assert err[valid].max() < 1e-6, f"max FK(IK) error {err[valid].max():.3g}"
        dq = np.abs(np.angle(np.exp(1j * (np.asarray(qs) - np.asarray(q)[:, None])))).max(axis=2)
        assert (np.where(valid, dq, np.inf).min(axis=1) < 1e-6).all(), "the source q is among the branches"


def test_fk_matches_mujoco_flange_site():
    scene = build_scene(obj=standing_capsule(), object_pose=np.eye(4), gripper=GRIPPER)
    m = scene.model
    d = mujoco.MjData(m)
    base = scene.base_pose
    sid = m.site("flange").id
    with jax.enable_x64(True):
        for q in _random_q(20, seed=1):
            d.qpos[scene.arm_qadr] = q
            mujoco.mj_kinematics(m, d)
            T = base @ np.asarray(K.fk(jnp.asarray(q, jnp.float64)))
            np.testing.assert_allclose(T[:3, 3], d.site_xpos[sid], atol=1e-9)
            np.testing.assert_allclose(T[:3, :3], d.site_xmat[sid].reshape(3, 3), atol=1e-9)


def test_solve_nearest_home_and_unreachable():
    with jax.enable_x64(True):
        T = K.fk(jnp.asarray(HOME))
        q, ok, cost = K.solve(T, HOME, JOINT_LIMITS)
        assert bool(ok) and float(cost) < 1e-12
        np.testing.assert_allclose(np.asarray(q), HOME, atol=1e-9)
        far = np.eye(4)
        far[:3, 3] = [1.5, 0.0, 0.3]  # beyond the 0.85 m reach
        _, ok, cost = K.solve(jnp.asarray(far), HOME, JOINT_LIMITS)
        assert not bool(ok) and np.isinf(float(cost))


def test_unreachable_grasp_is_reported_not_simulated():
    scene = build_scene(obj=standing_capsule(), object_pose=np.eye(4), gripper=GRIPPER)
    far = SIDE.copy()
    far[:3, 3] = [-1.2, 0.0, 0.08]
    v = Verifier(scene, SHORT, "cpu")
    (out,) = v.run(far[None])
    assert out.reason == OutcomeReason.UNREACHABLE and not out.success and not out.reachable
    assert v.timings["steps"] == 0


# ---------------------------------------------------------------------------------------------
# models


def test_hand_geometry_validation_names_field():
    with pytest.raises(InputError, match="r2"):
        HandGeometry.from_gripper((0.05, 0.04, 0.02))
    with pytest.raises(InputError, match="grip_force"):
        HandGeometry.from_gripper((0.04, 0.05, 0.02), grip_force=-1.0)


def test_scene_collision_filter():
    """Only object-table, hand-table, arm-table and hand-object pairs can collide."""
    scene = build_scene(obj=standing_capsule(), object_pose=np.eye(4), gripper=GRIPPER)
    m = scene.model
    role = {}
    for k in ("table", "object", "arm", "hand"):
        for g in scene.groups[k]:
            role[int(g)] = k
    allowed = {frozenset(p) for p in (("object", "table"), ("hand", "table"), ("arm", "table"), ("hand", "object"))}
    for g1 in range(m.ngeom):
        for g2 in range(g1 + 1, m.ngeom):
            on = (m.geom_contype[g1] & m.geom_conaffinity[g2]) or (m.geom_contype[g2] & m.geom_conaffinity[g1])
            if on:
                pair = frozenset((role.get(g1, "?"), role.get(g2, "?")))
                assert pair in allowed, f"unexpected collision pair {pair}"
    assert not any(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER for g in range(m.ngeom))


def test_proxy_object_from_cloud():
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.03, -0.04, 0.01], [0.03, 0.04, 0.12], (400, 3)) + [0.1, 0.0, 0.0]
    obj, pose = proxy_object(pts, table_z=0.0)
    scene = build_scene(obj=obj, object_pose=pose, gripper=GRIPPER, approximate=True)
    assert scene.approximate
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    g = int(scene.groups["object"][0])
    # the mesh appears where the points are: its world AABB spans them (down to the table)
    mid = m.geom_dataid[g]
    v0, nv = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
    verts = m.mesh_vert[v0:v0 + nv] @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
    np.testing.assert_allclose(verts.min(0), [0.07, -0.04, 0.0], atol=0.01)
    np.testing.assert_allclose(verts.max(0), [0.13, 0.04, 0.12], atol=0.01)
    # mass: a household density (400 kg/m^3) times the hull's volume, unless given
    from scipy.spatial import ConvexHull

    vol = ConvexHull(np.asarray(obj.parts[0].vertices)).volume
    assert obj.mass == pytest.approx(400.0 * vol, rel=1e-6)
    assert m.body_mass[m.body("object").id] == pytest.approx(obj.mass, rel=1e-6)
    assert proxy_object(pts, table_z=0.0, mass=0.2)[0].mass == 0.2


def test_proxy_points_cap_the_unseen_curtain():
    """A standing can (radius 3.3 cm) seen from the side: its front half seen, the unseen part the
    rays from its silhouette going back 12 cm. seen_unseen keeps all of them (a hull far deeper
    than the can); depth_capped keeps the ones within the seen width behind its front."""
    from jaxgrasp.sim import PROXY_SHAPES, proxy_points

    r, cam = 0.033, np.array([-0.6, 0.0, 0.3])
    a = np.linspace(np.pi / 2, 3 * np.pi / 2, 41)  # the half facing the camera (x < 0)
    z = np.linspace(0.0, 0.1, 11)
    seen = np.stack([np.repeat(r * np.cos(a)[None], 11, 0), np.repeat(r * np.sin(a)[None], 11, 0),
                     np.repeat(z[:, None], 41, 1)], -1).reshape(-1, 3)
    edge = seen[np.isclose(np.abs(seen[:, 1]), r, atol=1e-9) | (seen[:, 2] == 0.1)]
    d = (edge - cam) / np.linalg.norm(edge - cam, axis=1, keepdims=True)
    unseen = (edge[:, None] + np.linspace(0.004, 0.12, 30)[None, :, None] * d[:, None]).reshape(-1, 3)
    unseen = unseen[unseen[:, 2] >= 0.0]
    full = proxy_points(seen, unseen, cam, "seen_unseen")
    capped = proxy_points(seen, unseen, cam, "depth_capped")
    assert len(full) == len(seen) + len(unseen) and len(seen) < len(capped) < len(full)
    assert np.ptp(full[:, 0]) > 0.14  # about 11 cm behind the silhouette
    assert 2 * r * 0.95 <= np.ptp(capped[:, 0]) <= 2 * r * 1.1  # about the can's diameter deep
    assert np.array_equal(proxy_points(seen, np.zeros((0, 3)), cam), seen)
    assert PROXY_SHAPES == ("depth_capped", "seen_unseen")
    with pytest.raises(InputError, match="shape: must be one of depth_capped, seen_unseen"):
        proxy_points(seen, unseen, cam, "mirror")


# ---------------------------------------------------------------------------------------------
# physics


# (closing on nothing: the hand closes past r1 to touching tips, tests/test_hand.py)


@pytest.mark.slow
def test_cpu_lifts_good_grasps():
    """Top grasp of a lying box under the full default protocol (lifted 10 cm, held 1 s, held
    through the five tugs, little motion in the hand) and side grasp of a standing capsule under
    the short protocol of the same shape. (Under the default 1 s hold the 0.3 kg capsule slides
    about 3 cm down the 20 N hand's fingers: judged ``slipped``.)"""
    ep = EpisodeConfig()
    assert len(ep.tugs) == 5 and ep.tug_force >= 1.0 and ep.hold_time >= 1.0 and ep.lift_height >= 0.1
    for obj, T, ep in ((lying_box(), TOP_BOX, ep), (standing_capsule(), SIDE, SHORT)):
        scene = build_scene(obj=obj, object_pose=np.eye(4), gripper=GRIPPER)
        (out,) = Verifier(scene, ep, "cpu").run(T[None])
        assert out.success, f"{obj.name}: {out.reason_name}, lift {out.lift:.3f} m"
        assert out.lift >= 0.8 * ep.lift_height and out.final_lift >= 0.8 * ep.lift_height and all(out.touching)
        assert out.shift <= ep.max_shift and out.rotation_deg <= ep.max_rotation_deg


def test_disturbance_profile_and_cpu_controls():
    """The tugs: one sin^2 pulse per direction after the hold, peak tug_force x m g, zero
    elsewhere; rollout's control vector carries them as xfrc_applied of the object body."""
    from jaxgrasp.sim.episode import disturbance
    from jaxgrasp.sim.verify import _cpu_controls, _force_profile, _object_body

    ep = EpisodeConfig()
    scene = build_scene(obj=lying_box(), object_pose=np.eye(4), gripper=GRIPPER)
    ph = ep.phases(scene.config.timestep)
    f = _force_profile(scene, ph, ep)
    b = ph.bounds
    assert f.shape == (ph.nstep, 3) and ph.nstep == b["tugs"] == b["hold"] + 5 * ph.tug
    assert not f[: b["hold"]].any()
    peak = np.linalg.norm(f, axis=1).max()
    assert peak == pytest.approx(ep.tug_force * 0.25 * 9.81, rel=1e-3)
    for k, d in enumerate(ep.tugs):
        seg = f[b["hold"] + k * ph.tug: b["hold"] + (k + 1) * ph.tug]
        np.testing.assert_allclose(np.cross(seg, d), 0.0, atol=1e-12)
        assert (seg @ np.asarray(d) >= 0).all() and np.linalg.norm(seg[[0, -1]], axis=1).max() < 0.05 * peak
    assert not disturbance(ph, EpisodeConfig(tug_force=0.0), 1.0).any()
    u = _cpu_controls(scene.model, np.zeros((2, ph.nstep, scene.nu)), f, _object_body(scene))
    body = _object_body(scene)
    np.testing.assert_array_equal(u[1, :, scene.nu + 6 * body: scene.nu + 6 * body + 3], f)
    assert u.shape[2] == scene.nu + 6 * scene.model.nbody


def test_in_hand_motion_shift_and_rotation():
    """A turn about the grasp centre is rotation without shift; a slide is shift without rotation."""
    from jaxgrasp.sim.episode import in_hand_motion

    hand_p = np.zeros((3, 3))
    hand_m = np.broadcast_to(np.eye(3), (3, 3, 3))
    a = math.radians(30)
    quat = np.array([[1, 0, 0, 0], [math.cos(a / 2), math.sin(a / 2), 0, 0], [1, 0, 0, 0]], float)
    c = np.array([0.0, 0.05, 0.0])  # object origin 5 cm from the grasp centre
    R = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    pos = np.stack([c, R @ c, c + [0.0, 0.0, 0.01]])
    shift, rot = in_hand_motion(pos, quat, hand_p, hand_m, 0)
    np.testing.assert_allclose(shift, [0.0, 0.0, 0.01], atol=1e-12)
    np.testing.assert_allclose(rot, [0.0, 30.0, 0.0], atol=1e-6)


@pytest.mark.slow
def test_grasp_5cm_off_fails_with_reason():
    """The side grasp shifted so its finger slab passes 5 cm above the capsule: missed."""
    scene = build_scene(obj=standing_capsule(), object_pose=np.eye(4), gripper=GRIPPER)
    off = SIDE.copy()
    off[2, 3] = 0.166 + 0.05 + GRIPPER[2] / 2  # top of the capsule + 5 cm + half the finger width
    good, bad = Verifier(scene, SHORT, "cpu").run(np.stack([SIDE, off]))
    assert good.success, good.reason_name
    assert not bad.success and bad.reason == OutcomeReason.MISSED, bad.reason_name
    assert abs(bad.lift) < 0.01


@pytest.mark.slow
def test_failure_reasons_table_and_knocked_over():
    """Fingers driven into the table on the approach: hit_table; a grasp 6 cm too deep along the
    approach shoves the bottle over with the palm: knocked_over."""
    scene = build_scene(obj=standing_capsule(), object_pose=np.eye(4), gripper=GRIPPER)
    low = grasp_pose((0, 1, 0), (0, 0, 1), (0.0, 0.15, 0.0))  # from above, centre on the table top
    push = SIDE.copy()
    push[0, 3] -= 0.06
    a, b = Verifier(scene, SHORT, "cpu").run(np.stack([low, push]))
    assert a.reason == OutcomeReason.HIT_TABLE, a.reason_name
    assert b.reason == OutcomeReason.KNOCKED_OVER, b.reason_name
    assert b.displacement > 0.03 or b.tilt_deg > 20


def _approach_track(scene, T, lead):
    """Hand-site positions over the default approach (C MuJoCo, no object contact: the grasp is
    1 m from the object) and the straight line they should follow: (positions (n, 3), start,
    end) [m]."""
    from jaxgrasp.sim.episode import controls, plan_episodes

    ep = EpisodeConfig()
    plan = plan_episodes(T[None], scene, ep)
    assert plan.ok[0]
    ph = ep.phases(scene.config.timestep)
    u = controls(plan, ph, scene.hand.close_command, lead=lead)[0]
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[scene.arm_qadr] = plan.q0[0]
    d.ctrl[:] = u[0]
    mujoco.mj_forward(m, d)
    start = d.site_xpos[scene.hand_site].copy()
    pos = []
    for k in range(ph.bounds["approach"] + ph.tick * 5):
        d.ctrl[:] = u[k]
        mujoco.mj_step(m, d)
        pos.append(d.site_xpos[scene.hand_site].copy())
    return np.asarray(pos), start, T[:3, 3]


@pytest.mark.slow
def test_arm_follows_the_straight_approach():
    """The arm controller (joint servos with velocity feed-forward, ``controls``) keeps the hand on
    the straight approach line of the default protocol (10 cm in 0.48 s): at most 2 mm off it and
    3 mm behind the planned point at any step, at the grasp pose within 1 mm once the approach
    ends. Without the feed-forward (``lead=0``) the servos' velocity term makes the hand lag its
    path by more than 4 mm. (Before, a passive joint damping above the torque limit capped the
    base joint at 0.5 rad/s: the hand fell 3-4 cm behind and off the line, knocking cans over.)"""
    scene = build_scene(obj=standing_capsule(), object_pose=np.eye(4), gripper=GRIPPER)
    # a horizontal side approach that turns the base joint (the slowest servo)
    T = grasp_pose((0, 0, 1), (0.6, -0.8, 0.0), (0.25, 0.05, 0.10))
    ep = EpisodeConfig()
    ph = ep.phases(scene.config.timestep)

    def track(lead):
        pos, a, b = _approach_track(scene, T, lead)
        line = (b - a) / np.linalg.norm(b - a)
        rel = pos - a
        along = rel @ line
        off = np.linalg.norm(rel - along[:, None] * line, axis=1)
        t = (np.arange(len(pos)) + 1) * ph.dt - ph.bounds["settle"] * ph.dt
        planned = np.clip(t / ep.approach_time, 0.0, 1.0) * np.linalg.norm(b - a)
        return off.max(), (planned - along).max(), np.linalg.norm(pos[-1] - b)

    off, lag, end = track(None)
    assert off < 0.002 and lag < 0.003 and end < 0.001, (off, lag, end)
    off0, lag0, _ = track(np.zeros(6))
    assert lag0 > 0.004, lag0


def edge_box() -> ObjectModel:
    """A 7 x 10 x 5 cm box lying on the table (long side along world y), 0.2 kg."""
    return ObjectModel("box", (Primitive("box", (0.035, 0.05, 0.025), pos=(0, 0, 0.025)),), mass=0.2)


@pytest.mark.slow
def test_edge_grasp_fails_the_disturbance_centred_passes():
    """Top grasps of a box raised in 1 mm steps until the fingers only catch the last mm of its
    top edges. Without the tugs the highest grasp that still lifts (the edge grasp) succeeds;
    with the default tugs it fails in the disturbance, while the centred grasp on the same box
    passes the full protocol: the disturbance is what separates them."""
    scene = build_scene(obj=edge_box(), object_pose=np.eye(4), gripper=GRIPPER)
    dz = np.round(np.arange(0.030, 0.0705, 0.001), 4)
    Ts = np.repeat(TOP_BOX[None], len(dz) + 1, axis=0)
    Ts[1:, 2, 3] += dz
    ep = EpisodeConfig(settle=0.04, approach_distance=0.06, approach_time=0.3, close_time=0.25,
                       close_hold=0.1, lift_time=0.3, hold_time=0.5)
    calm = Verifier(scene, dataclasses.replace(ep, tugs=()), "cpu").run(Ts)
    assert calm[0].success, calm[0].reason_name
    lifted = [i for i in range(1, len(Ts)) if calm[i].success]
    assert lifted and calm[-1].reason == OutcomeReason.MISSED, "the highest grasps miss the box"
    edge = max(lifted)
    centre, shaken = Verifier(scene, ep, "cpu").run(Ts[[0, edge]])
    assert centre.success, f"centred: {centre.reason_name}"
    assert shaken.reason in (OutcomeReason.DROPPED_IN_DISTURBANCE, OutcomeReason.ROTATED, OutcomeReason.MOVED), (
        f"edge grasp {dz[edge - 1] * 1000:.0f} mm up: {shaken.reason_name} (rotation {shaken.rotation_deg:.0f} deg, "
        f"shift {shaken.shift * 1000:.0f} mm)")


@pytest.mark.slow
def test_verify_from_camera_frame_grasps():
    """verify() maps camera-frame poses with TableScene.camera_to_world."""
    cam = np.eye(4)
    cam[:3, :3] = [[0, 0, -1], [1, 0, 0], [0, -1, 0]]  # looking along world -x
    cam[:3, 3] = [0.6, 0.0, 0.1]
    ts = TableScene(obj=standing_capsule(), object_pose=np.eye(4), camera_pose=cam)
    T_cam = np.linalg.inv(cam) @ SIDE
    (out,) = verify(T_cam[None], ts, GRIPPER, episode=SHORT)
    assert out.success, out.reason_name


# ---------------------------------------------------------------------------------------------
# MJX vs CPU


# ---------------------------------------------------------------------------------------------
# the command and the benchmark


@pytest.mark.slow
def test_verify_command_library_object_kernel_grasp(tmp_path, capsys):
    """`jaxgrasp verify object:water_bottle`: the kernel's top grasps on a library object run
    through the whole protocol on the CPU backend on the true object; the JSON record (one
    outcome per grasp with a known reason, the first success as ``best_verified``) and a PNG are
    written. (Whether the top grasp holds is measured by ``jaxgrasp bench --quality``: under the
    protocol with the 1 s hold and the tugs, today's top-1 on this bottle is dropped in the tugs.)"""
    import json

    from jaxgrasp.cli import main
    from jaxgrasp.sim import OutcomeReason

    prefix = tmp_path / "wb"
    assert main(["verify", "object:water_bottle", "--top-k", "2", "--out", str(prefix)]) == 0
    out = capsys.readouterr().out
    assert "rank" in out and "success" in out
    rec = json.loads((tmp_path / "wb.json").read_text())
    assert len(rec["grasps"]) == 2 and rec["approximate_object"] is False
    outcomes = [g["outcome"] for g in rec["grasps"]]
    for o in outcomes:
        assert o["reason"] in OutcomeReason.names() and o["success"] == (o["reason"] == "ok"), o
        assert o["reason"] != "unstable"
    first_ok = next((i for i, o in enumerate(outcomes) if o["success"]), None)
    assert rec["best_verified"] == first_ok
    assert (tmp_path / "wb.png").stat().st_size > 1000


def test_verify_benchmark_cpu_smoke():
    from jaxgrasp.benchmarks.verify import measure

    r = measure(backend="cpu", episodes=4, repeats=1)
    assert r["simulated_episodes"] == 4 and r["env_steps_per_s"] > 0
    assert sum(r["reasons"].values()) == 4
    assert len(r["outcomes"]) == 4 and r["wall_m"] is None


@pytest.mark.slow
def test_verify_benchmark_with_a_wall_behind_the_object():
    """``--wall``: the same grasps of the same scene with a wall 5 cm behind the soda can: the
    fingertips that reach past the can meet the wall (``hit_table``, the wall a fixed body in
    the table's role), without the wall none does; a bad distance names the option."""
    from jaxgrasp.benchmarks.verify import main, measure

    bare = measure(backend="cpu", episodes=16, repeats=1, object_name="soda_can")
    walled = measure(backend="cpu", episodes=16, repeats=1, object_name="soda_can", wall=0.05)
    assert walled["wall_m"] == 0.05 and walled["model"]["ngeom"] == bare["model"]["ngeom"] + 1
    assert "hit_table" not in bare["outcomes"]
    hit = [i for i, o in enumerate(walled["outcomes"]) if o == "hit_table"]
    assert 0 < len(hit) < 16
    assert main(["--wall", "0", "--episodes", "1"]) == 2


# ---------------------------------------------------------------------------------------------
# many grippers in one physics batch (a sweep's best grasps verified together)


@pytest.mark.slow
def test_verify_many_two_grippers_one_batch_equals_separate_calls(monkeypatch):
    """Grasps of two grippers in ONE verify_many call (one mujoco.rollout call with one MjModel
    per episode) give the outcomes of separate verify calls per gripper."""
    from mujoco import rollout as mj_rollout

    from jaxgrasp.sim import verify_many

    ts = TableScene(obj=standing_capsule(), object_pose=np.eye(4), camera_pose=None)
    g1, g2 = GRIPPER, (0.036, 0.046, 0.03)  # both r1 above the 33 mm capsule radius
    up = SIDE.copy()
    up[2, 3] = 0.166 + 0.05 + GRIPPER[2] / 2
    far = SIDE.copy()
    far[:3, 3] = [-1.2, 0.0, 0.08]
    T = np.stack([SIDE, side(g2[0], (0, 1, 0), 0.07), up, far, side(g2[0])])
    grips = [g1, g2, g1, g2, g2]
    calls = []
    orig = mj_rollout.Rollout.rollout

    def counting(self, model, *a, **k):
        calls.append(len(model) if isinstance(model, (list, tuple)) else 1)
        return orig(self, model, *a, **k)

    monkeypatch.setattr(mj_rollout.Rollout, "rollout", counting)
    stats = {}
    many = verify_many(T, ts, grips, episode=SHORT, frame="world", timings=stats)
    assert calls == [4], f"one rollout call over the 4 reachable episodes, got {calls}"
    assert stats["grippers"] == 2 and stats["physics_calls"] == 1 and stats["episodes"] == 4
    calls.clear()
    ref = [None] * len(T)
    for g in (g1, g2):
        idx = [i for i, gg in enumerate(grips) if gg == g]
        for i, o in zip(idx, verify(T[idx], build_scene(ts, g), episode=SHORT, frame="world")):
            ref[i] = o
    for i, (a, b) in enumerate(zip(many, ref)):
        assert a.index == i
        assert (a.success, a.reason) == (b.success, b.reason), f"grasp {i}: {a.reason_name} vs {b.reason_name}"
        if b.reachable:
            assert a.lift == pytest.approx(b.lift, abs=1e-9)
    assert many[0].success and many[1].success and many[4].success
    assert many[2].reason == OutcomeReason.MISSED and many[3].reason == OutcomeReason.UNREACHABLE


@pytest.mark.slow
def test_sweep_verify_is_one_physics_batch(monkeypatch):
    """sweep(verify=True) with sim_verifier: every row's best grasp (two grippers) goes to physics
    in ONE rollout call, and the success column is filled."""
    from mujoco import rollout as mj_rollout

    from jaxgrasp import synthetic
    from jaxgrasp.sweep import sim_verifier, sweep
    from jaxgrasp.types import Gripper, Search

    cloud, info = synthetic.cylinder(radius=0.03, length=0.15, standing=True,
                                     camera=synthetic.Camera(width=96, height=72), seed=2)
    obj = ObjectModel("cyl", (Primitive("capsule", (0.03, 0.045), pos=(0, 0, 0.075)),), mass=0.2)
    ts = TableScene(obj=obj, object_pose=np.eye(4), camera_pose=np.linalg.inv(info.camera_from_world))
    real = np.flatnonzero(np.asarray(cloud.mask))
    idx = real[:: max(1, real.size // 32)][:32].astype(np.int32)
    calls = []
    orig = mj_rollout.Rollout.rollout

    def counting(self, model, *a, **k):
        calls.append(len(model) if isinstance(model, (list, tuple)) else 1)
        return orig(self, model, *a, **k)

    monkeypatch.setattr(mj_rollout.Rollout, "rollout", counting)
    grippers = Gripper.grid([0.04, 0.05], [0.01], [0.03])
    res = sweep(cloud, grippers, (30.0,), Search(neighbour_capacity=4096, max_slices=32), indices=idx,
                verify=True, verifier=sim_verifier(ts, episode=SHORT))
    have = [i for i, g in enumerate(res.grasps) if g is not None]
    assert len(have) == 2, "both grippers find a grasp on the cylinder"
    assert len({tuple(float(v) for v in res.grasps[i].gripper) for i in have}) == 2
    assert len(calls) == 1, f"one physics batch for the sweep, got rollout calls {calls}"
    s = res.table["success"]
    assert np.isin(s[have], (0.0, 1.0)).all()
    assert all(res.table["verify_reason"][i] != "no_grasp" for i in have)
