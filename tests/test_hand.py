"""The generated hand: the open pose in the kernel's free region, closing to touching, the limited
grip force, and the hand's solids in the grasp frame.

Everything is measured on the compiled MuJoCo model (geom poses after ``mj_forward`` or
``mj_step``), not from the hand's own formulas. ``slow`` tests run physics (C MuJoCo, a few
seconds each).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import mujoco  # a hard dependency: a missing install fails, it does not skip

from jaxgrasp.errors import InputError  # noqa: E402
from jaxgrasp.objects.base import ObjectModel, Primitive, TableScene  # noqa: E402
from jaxgrasp.sim import EpisodeConfig, HandConfig, HandGeometry, SimConfig, build_scene, plan_episodes, verify  # noqa: E402
from jaxgrasp.sim.episode import controls  # noqa: E402
from jaxgrasp.sim.ur5 import HOME  # noqa: E402

GRIPPERS = [(0.04, 0.06, 0.05), (0.04, 0.05, 0.04), (0.025, 0.033, 0.02)]  # r1, r2, w [m]
FETCH = GRIPPERS[0]  # the Lacquey Fetch-like sizes of configs/grippers/lacquey_fetch.yaml
G = 9.81

# a short episode without disturbance: the hand is under test here, not the protocol
QUICK = EpisodeConfig(settle=0.04, approach_distance=0.06, approach_time=0.3, close_time=0.3,
                      close_hold=0.14, lift_time=0.3, lift_height=0.08, hold_time=0.4, tugs=())


def grasp_pose(axis, normal, centre) -> np.ndarray:
    """World grasp pose: x = axis, z = outward normal (approach -z), y = z x x."""
    x, z = np.asarray(axis, float), np.asarray(normal, float)
    T = np.eye(4)
    T[:3, 0], T[:3, 2], T[:3, 1], T[:3, 3] = x, z, np.cross(z, x), centre
    return T


def standing_capsule(radius, mass=0.2, height=0.16) -> ObjectModel:
    return ObjectModel("capsule", (Primitive("capsule", (radius, height / 2 - radius), pos=(0, 0, height / 2)),),
                       mass=mass)


def standing_box(half, mass, height=0.16) -> ObjectModel:
    return ObjectModel("box", (Primitive("box", (half, half, height / 2), pos=(0, 0, height / 2)),), mass=mass)


def side_grasp(half_width, r1, height=0.08, box=False) -> np.ndarray:
    """Side grasp from +x (the robot's side) of an object standing at the origin, its axis
    vertical; the centre where the kernel puts it (first contact of the inner arc): a round
    object touches the arc's apex (the palm's centre row, z = r1), a square box's flat face its
    edges at ``|y| = half_width``, so the face lies ``sqrt(r1^2 - half_width^2)`` from the centre
    (the palm's arc rows then clear it)."""
    depth = math.sqrt(r1 * r1 - half_width * half_width) if box else r1
    return grasp_pose((0, 0, 1), (1, 0, 0), (half_width - depth, 0, height))


def hand_frame(m, d, scene) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = d.site_xmat[scene.hand_site].reshape(3, 3)
    T[:3, 3] = d.site_xpos[scene.hand_site]
    return T


def capsule_points(m, d, geoms, T_hand, n=21) -> np.ndarray:
    """``(len(geoms), n, 3)`` points along the capsule axes of ``geoms``, in the hand frame."""
    out = []
    for g in geoms:
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
        ax = d.geom_xmat[g].reshape(3, 3)[:, 2] * m.geom_size[g, 1]
        s = np.linspace(-1, 1, n)[:, None]
        out.append(d.geom_xpos[g] + s * ax)
    P = np.asarray(out)
    return (P - T_hand[:3, 3]) @ T_hand[:3, :3]


def finger_geoms(scene) -> np.ndarray:
    return np.concatenate([scene.groups["left"], scene.groups["right"]])


def tip_points(m, d, scene, T_hand):
    """Fingertip centres (the last distal pad of L and of R), hand frame: ``(2, 3)``."""
    last = scene.hand.pads - 1
    ids = [m.geom(f"{side}2_pad{last}").id for side in ("L", "R")]
    return (d.geom_xpos[ids] - T_hand[:3, 3]) @ T_hand[:3, :3]


def close_in_air(scene, steps=500, ctrl=1.3):
    """Close the hand at the UR5 home pose (nothing to grasp); returns (m, d, q history)."""
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[scene.arm_qadr] = HOME
    d.ctrl[:6] = HOME
    qs = []
    for i in range(steps):
        d.ctrl[6] = min(ctrl, ctrl * i / 175)
        mujoco.mj_step(m, d)
        qs.append(d.qpos[scene.finger_qadr].copy())
    return m, d, np.asarray(qs)


def run_episode(scene, T, episode=QUICK):
    """One episode stepped here (C MuJoCo), with per-step measurements: the normal force of each
    finger and of the palm on the object (sum of ``mj_contactForce`` normals) [N], the grip
    tension [N], the smallest distance of any finger pad surface from the grasp axis [m] and the
    object height [m]. Returns (dict of arrays, phases)."""
    plan = plan_episodes(T[None], scene, episode)
    assert plan.ok[0], "the test grasp must be reachable"
    ph = episode.phases(scene.config.timestep)
    u = controls(plan, ph, scene.hand.close_command)[0]
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[scene.arm_qadr] = plan.q0[0]
    d.ctrl[:] = u[0]
    mujoco.mj_forward(m, d)
    role = np.zeros(m.ngeom, int)
    role[scene.groups["object"]] = 1
    role[scene.groups["left"]] = 2
    role[scene.groups["right"]] = 3
    role[scene.groups["palm"]] = 4
    fingers = finger_geoms(scene)
    rad = scene.hand.pad_radius
    f6 = np.zeros(6)
    rec = {k: [] for k in ("left", "right", "palm", "tension", "inner", "obj_z")}
    grip = m.actuator("grip").id
    for k in range(ph.nstep):
        d.ctrl[:] = u[k]
        mujoco.mj_step(m, d)
        fs = np.zeros(5)
        for i in range(d.ncon):
            c = d.contact[i]
            r1, r2 = role[c.geom[0]], role[c.geom[1]]
            if 1 in (r1, r2) and max(r1, r2) > 1:
                mujoco.mj_contactForce(m, d, i, f6)
                fs[max(r1, r2)] += f6[0]
        Th = hand_frame(m, d, scene)
        P = capsule_points(m, d, fingers, Th, n=11)
        rec["left"].append(fs[2])
        rec["right"].append(fs[3])
        rec["palm"].append(fs[4])
        rec["tension"].append(d.actuator_force[grip])
        rec["inner"].append(float(np.hypot(P[..., 1], P[..., 2]).min() - rad))
        rec["obj_z"].append(d.qpos[scene.obj_qadr + 2])
    return {k: np.asarray(v) for k, v in rec.items()}, ph


# ---------------------------------------------------------------------------------------------
# geometry and model (fast)


def test_options_validated_and_yaml_fields():
    with pytest.raises(InputError, match="grip_force"):
        HandConfig(grip_force=0.0)
    with pytest.raises(InputError, match="finger_thickness"):
        HandGeometry.from_gripper(FETCH, finger_thickness=1.5)
    assert SimConfig().grip_force == HandConfig().grip_force == 20.0
    assert HandGeometry.from_gripper(FETCH, SimConfig(grip_force=7.0)).grip_force == 7.0


@pytest.mark.parametrize("gripper", GRIPPERS)
def test_open_fingers_in_the_kernels_free_region(gripper):
    """Open (qpos 0, compiled model after mj_forward): every finger pad lies outside r1 and
    outside the shadow, within |y| <= r2 above the axis (the approach corridor) and within
    rho <= r2 below it (the annulus)."""
    r1, r2, _ = gripper
    scene = build_scene(obj=standing_capsule(0.02), object_pose=np.eye(4), gripper=gripper)
    m, d = scene.model, mujoco.MjData(scene.model)
    d.qpos[scene.arm_qadr] = HOME
    mujoco.mj_forward(m, d)
    rad = scene.hand.pad_radius
    P = capsule_points(m, d, finger_geoms(scene), hand_frame(m, d, scene))
    y, z = np.abs(P[..., 1]), P[..., 2]
    rho = np.hypot(y, z)
    assert (y - rad > r1).all(), f"inner face at |y| {(y - rad).min():.4f} m <= r1"
    assert (y + rad <= r2 + 1e-9).all(), f"outer face at |y| {(y + rad).max():.4f} m > r2"
    below = z < 0
    assert below.any(), "the open fingers reach below the axis"
    assert (rho[below] + rad <= r2 + 1e-9).all(), f"open fingertip at rho {(rho[below] + rad).max():.4f} m > r2"
    # the palm (arc, default): the rows between the finger bases have their inner face on the
    # kernel's inner arc rho = r1 (inside the annulus it keeps free, rho <= r1 + t <= r2), the
    # centre row at the arc's apex z = r1, the end rows at the finger bases
    palm = scene.groups["palm"][[m.geom(g).name.startswith("palm_pad") for g in scene.groups["palm"]]]
    assert len(palm) == 2 * scene.hand.pads - 1
    Pp = capsule_points(m, d, palm, hand_frame(m, d, scene))
    py, pz = Pp[..., 1], Pp[..., 2]
    ends = np.abs(py[:, 0]) > scene.hand.base_y - 1e-9
    assert ends.sum() == 2
    np.testing.assert_allclose(pz[ends] - rad, r1, atol=1e-9)
    np.testing.assert_allclose(np.hypot(py[~ends], pz[~ends]) - rad, r1, atol=1e-9)
    assert (np.hypot(py[~ends], pz[~ends]) + rad <= r2 + 1e-9).all()
    assert np.isclose(pz[~ends] - rad, r1, atol=1e-9).any(), "a row at the apex"
    assert (pz[~ends] - rad < r1 - 1e-3).any(), "rows below the plane z = r1: a pocket"
    # the flat palm: every inner face in the plane z = r1
    flat = build_scene(obj=standing_capsule(0.02), object_pose=np.eye(4), gripper=gripper,
                       config=SimConfig(palm="flat"))
    mf, df = flat.model, mujoco.MjData(flat.model)
    df.qpos[flat.arm_qadr] = HOME
    mujoco.mj_forward(mf, df)
    pf = flat.groups["palm"][[mf.geom(g).name.startswith("palm_pad") for g in flat.groups["palm"]]]
    np.testing.assert_allclose(capsule_points(mf, df, pf, hand_frame(mf, df, flat))[..., 2] - rad, r1, atol=1e-9)


def test_grip_force_limit_in_the_model_and_in_mjx():
    """The grip actuator is force-limited (MuJoCo forcerange) at the hand's tendon force, and MJX
    receives the same limit."""
    scene = build_scene(obj=standing_capsule(0.02), object_pose=np.eye(4), gripper=FETCH,
                        config=SimConfig(grip_force=12.0))
    m = scene.model
    a = m.actuator("grip").id
    T = scene.hand.tendon_force
    assert m.actuator_forcelimited[a] and np.allclose(m.actuator_forcerange[a], [-T, T])
    # the conversion: pressing with a phalanx middle at 12 N balances that joint's tendon torque
    # (plus its spring); the other phalanx presses no harder there
    from jaxgrasp.sim.gripper import PULLEY

    arms = np.array([PULLEY, scene.hand.distal_ratio * PULLEY])
    press = T * arms / (np.asarray(scene.hand.phalanx_lengths) / 2)  # [N] at the middles, springs ignored
    assert 12.0 < press.max() < 12.0 * 1.3, press
    from mujoco import mjx
    mx = mjx.put_model(m)
    assert bool(np.asarray(mx.actuator_forcelimited)[a])
    np.testing.assert_allclose(np.asarray(mx.actuator_forcerange)[a], [-T, T])


@pytest.mark.parametrize("gripper", GRIPPERS)
def test_shapes_in_the_grasp_frame(gripper):
    """The solids the planner can test: open phalanx boxes inside the free region, closed ones
    reach the axis; the palm, mount and wrist lie behind the grasp (+z) up to and past the
    flange."""
    hand = HandGeometry.from_gripper(gripper)
    r1, r2, _ = gripper
    names = [s.name for s in hand.shapes("open")]
    assert names == ["palm", "mount", "wrist", "L1", "L2", "R1", "R2"]
    for s in hand.phalanx_shapes("open"):
        R = s.rotation
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        seg = s.segment()
        assert (np.abs(seg[:, 1]) - s.size[1] >= r1 - 1e-9).all()
        assert (np.abs(seg[:, 1]) + s.size[1] <= r2 + 1e-9).all()
        assert s.size[0] == pytest.approx(hand.w / 2)
    tips = [s.segment()[1] for s in hand.phalanx_shapes("closed") if s.name.endswith("2")]
    assert all(abs(t[1]) < 0.006 and t[2] < 0 for t in tips)
    palm, mount, wrist = hand.behind_shapes()
    # the palm box holds every palm pad (the arc's dip below z = r1 included) up to r1 + t
    yz, rad = hand.pad_params()[0], hand.pad_radius
    assert palm.centre[2] - palm.size[2] == pytest.approx(yz[:, 1].min() - rad) and yz[:, 1].min() - rad < r1
    assert palm.centre[2] + palm.size[2] == pytest.approx(r1 + hand.thickness)
    assert (np.abs(yz[:, 0]) + rad <= palm.size[1] + 1e-12).all()
    flat = HandGeometry.from_gripper(gripper, palm="flat").behind_shapes()[0]
    assert flat.centre[2] - flat.size[2] == pytest.approx(r1)
    assert mount.segment()[:, 2].min() >= palm.centre[2] + palm.size[2]
    assert mount.segment()[:, 2].max() + mount.size[0] == pytest.approx(hand.palm_offset)
    assert wrist.segment()[:, 2].min() > hand.palm_offset and wrist.size[0] == pytest.approx(0.038)


# ---------------------------------------------------------------------------------------------
# physics


@pytest.mark.slow
@pytest.mark.parametrize("gripper", GRIPPERS)
def test_closing_on_nothing_tips_meet_below_the_axis_proximal_first(gripper):
    """Closed on nothing the fingertips end nearly touching (surfaces < 4 mm apart) below the
    grasp axis; the proximal joints close first and the distal ones curl after them."""
    r1 = gripper[0]
    scene = build_scene(obj=standing_capsule(0.02), object_pose=np.eye(4), gripper=gripper)
    m, d, qs = close_in_air(scene)
    tips = tip_points(m, d, scene, hand_frame(m, d, scene))
    gap = np.linalg.norm(tips[0] - tips[1]) - 2 * scene.hand.pad_radius
    assert gap < 0.004, f"fingertips {gap * 1000:.1f} mm apart"
    assert (tips[:, 2] < 0).all(), f"fingertips at z {tips[:, 2]} m, not below the axis"
    # the fingers closed far past r1: the pads come within r1/2 of the axis
    P = capsule_points(m, d, finger_geoms(scene), hand_frame(m, d, scene))
    assert np.hypot(P[..., 1], P[..., 2]).min() - scene.hand.pad_radius < 0.5 * r1
    # under-actuation: when the distal joints have moved 20 % of their range, the proximal ones
    # have closed at least 80 % of theirs
    a1, a2 = scene.hand.closed_angles
    np.testing.assert_allclose(qs[-1], [a1, a2, a1, a2], atol=math.radians(1.0))
    i = int(np.argmax(qs[:, 1] > 0.2 * a2))
    assert qs[i, 0] >= 0.8 * a1, f"distal moved at proximal {math.degrees(qs[i, 0]):.1f} deg"


@pytest.mark.slow
@pytest.mark.parametrize("gripper", GRIPPERS[:2])
def test_cylinder_of_radius_r1_over_2_is_grasped_and_lifted(gripper):
    """A standing capsule of radius r1/2, side grasp where the kernel puts it (palm on the
    object): verify() lifts it, and the fingers closed past r1 to hold it."""
    r1 = gripper[0]
    ro = r1 / 2
    ts = TableScene(obj=standing_capsule(ro, mass=0.2), object_pose=np.eye(4), camera_pose=None)
    T = side_grasp(ro, r1)
    (out,) = verify(T[None], ts, gripper, episode=QUICK, frame="world")
    assert out.success, f"{out.reason_name}, lift {out.lift:.3f} m"
    rec, ph = run_episode(build_scene(ts, gripper), T)
    i = ph.bounds["close_hold"] - 1
    assert rec["inner"][i] < r1 - 0.005, f"closest pad {rec['inner'][i]:.4f} m from the axis"
    assert rec["left"][i] > 0.5 and rec["right"][i] > 0.5, "both fingers press the object"


@pytest.mark.slow
def test_force_limit_decides_whether_a_heavy_box_slips():
    """The same 2 kg box at low friction (0.3) slips from a 5 N grip and is held by a 100 N one;
    a light (0.2 kg) box is held at the defaults (20 N, the scene's friction)."""
    r1 = FETCH[0]
    half = 0.025
    T = side_grasp(half, r1, box=True)
    low_mu = dict(object_friction=0.3)
    heavy = TableScene(obj=standing_box(half, 2.0), object_pose=np.eye(4), camera_pose=None)
    light = TableScene(obj=standing_box(half, 0.2), object_pose=np.eye(4), camera_pose=None)
    (weak,) = verify(T[None], heavy, FETCH, episode=QUICK, config=SimConfig(grip_force=5.0, **low_mu), frame="world")
    (strong,) = verify(T[None], heavy, FETCH, episode=QUICK, config=SimConfig(grip_force=100.0, **low_mu),
                       frame="world")
    (default,) = verify(T[None], light, FETCH, episode=QUICK, frame="world")
    assert not weak.success and weak.reason_name in ("slipped", "dropped_in_disturbance"), weak.reason_name
    assert weak.lift < 0.5 * QUICK.lift_height
    assert strong.success, f"100 N: {strong.reason_name}, lift {strong.lift:.3f} m"
    assert default.success, f"default: {default.reason_name}, lift {default.lift:.3f} m"


@pytest.mark.slow
@pytest.mark.parametrize("obj, half, box", [(standing_capsule(0.028, mass=0.143), 0.028, False),
                                            (standing_box(0.025, 0.3), 0.025, True)])
def test_measured_normal_force_within_the_limit(obj, half, box):
    """Holding after the lift, the normal force of each finger on the object (sum over its pads'
    contacts, mj_contactForce, averaged over 20 ms as a force sensor would: single steps carry
    the impulses of contacts that chatter) stays within grip_force plus the object's weight,
    and the grip tension never exceeds its limit. (A 58 mm bottle of 1.4 N: 102 N per finger
    before the limit existed.)"""
    gf = 20.0
    scene = build_scene(obj=obj, object_pose=np.eye(4), gripper=FETCH, config=SimConfig(grip_force=gf))
    rec, ph = run_episode(scene, side_grasp(half, FETCH[0], box=box))
    b = ph.bounds
    hold = slice(b["lift"], b["hold"])
    weight = obj.mass * G
    assert rec["obj_z"][b["hold"] - 1] > 0.8 * QUICK.lift_height, "the object is held"
    assert np.abs(rec["tension"]).max() <= scene.hand.tendon_force * (1 + 1e-9)
    for side in ("left", "right"):
        f = np.convolve(rec[side], np.ones(10) / 10, mode="same")[hold]
        assert f.mean() > 1.0, f"{side} finger barely touches ({f.mean():.2f} N)"
        assert f.max() <= gf + weight, f"{side} finger pressed {f.max():.1f} N > {gf} N + weight {weight:.2f} N"


def test_closed_pose_for_thick_and_thin_annuli():
    """Every gripper gets a hand: where the open fingers are long enough the tips meet below the
    axis and the closed fingers squeeze objects down to under r1/2 held against the palm; an
    annulus too thin for its r1 (r2 - r1 = 5 mm at r1 = 40 mm) closes with the tips meeting
    above the axis, and says so."""
    for g in GRIPPERS:
        hand = HandGeometry.from_gripper(g)
        assert hand.tips_below_axis and hand.closed_radius < 0.5 * g[0], (g, hand.closed_radius)
    thin = HandGeometry.from_gripper((0.04, 0.045, 0.04))
    assert not thin.tips_below_axis
    tip = thin.finger_pose(*thin.closed_angles)[2]
    assert tip[0] == pytest.approx(thin.pad_radius + thin.tip_gap / 2, abs=1e-6)


def test_equal_pulleys_rate_both_phalanges():
    """The default distal pulley equals the proximal one (``distal_ratio`` 1): the tension limit
    then rates both phalanges: each presses ``grip_force`` at its middle or at least 0.8 of it
    (springs included; within 2 % on the default hand; the larger distal preload of a hand with a
    wide proximal range takes more), where with 0.6 the distal pressed at most about half of it at
    the same limit. The distal preload starts the curl at :attr:`HandGeometry.distal_start`
    whatever the pulley."""
    from jaxgrasp.sim.gripper import _K_DIST, _K_PROX, _REF_PROX, PULLEY

    def middles(h):
        (a1, a2), (L1, L2), T = h.closed_angles, h.phalanx_lengths, h.tendon_force
        f1 = (T * PULLEY - _K_PROX * (a1 / 2 - _REF_PROX)) / (L1 / 2)
        f2 = (T * h.distal_ratio * PULLEY - _K_DIST * (a2 / 2 - h.distal_springref)) / (L2 / 2)
        return np.array([f1, f2])

    for g in GRIPPERS:
        h = HandGeometry.from_gripper(g)
        assert h.distal_ratio == 1.0 and h.palm == "arc"
        f = middles(h)
        assert f.max() == pytest.approx(h.grip_force, rel=1e-9) and f.min() > 0.8 * h.grip_force, (g, f)
        if g == FETCH:
            assert f.min() > 0.98 * h.grip_force, f
        old = middles(HandGeometry.from_gripper(g, distal_ratio=0.6))
        assert old[1] < 0.6 * h.grip_force, (g, old)
        for r in (0.6, 1.0):
            hr = HandGeometry.from_gripper(g, distal_ratio=r)
            # the preload torque balances the tension distal_start on the distal pulley
            assert -_K_DIST * hr.distal_springref == pytest.approx(hr.distal_start * r * PULLEY)
    assert HandGeometry.from_gripper(FETCH).distal_start == pytest.approx(5.0)


@pytest.mark.slow
@pytest.mark.parametrize("half", [0.025, 0.03])
def test_equal_pulleys_pinch_a_box_narrower_than_the_palm_harder(half):
    """A box narrower than the palm (5 and 6 cm) grasped from the side where the kernel puts it:
    the straight fingers meet it with their distal phalanges. At the same tension limit (within
    2 %) the equal pulleys press each finger on it at least 1.4x as hard as ``distal_ratio`` 0.6,
    and never more than ``grip_force`` plus the box's weight (measured: 15.2 against 9.8 N on
    the 5 cm box, 11.0 against 6.4 N on the 6 cm one)."""
    box = standing_box(half, 0.3)
    press = {}
    for r in (0.6, 1.0):
        scene = build_scene(obj=box, object_pose=np.eye(4), gripper=FETCH, config=SimConfig(distal_ratio=r))
        rec, ph = run_episode(scene, side_grasp(half, FETCH[0], box=True))
        b = ph.bounds
        hold = slice(b["lift"], b["hold"])
        assert rec["obj_z"][b["hold"] - 1] > 0.8 * QUICK.lift_height, (r, "the box is held")
        f = np.array([np.convolve(rec[s], np.ones(10) / 10, mode="same")[hold] for s in ("left", "right")])
        assert f.max() <= scene.hand.grip_force + box.mass * G
        press[r] = (f.mean(), scene.hand.tendon_force)
    assert press[1.0][1] == pytest.approx(press[0.6][1], rel=0.02)
    assert press[1.0][0] > 1.4 * press[0.6][0], press


@pytest.mark.slow
def test_the_arc_palm_keeps_a_small_ball_pressed_into_it():
    """Balls 3.8-4.7 cm across lying on the table, grasped from above as the kernel raises the
    hand (its open tips 5 mm over the table), centred and 3 mm off. Measured with the exact
    friction (``sim.impratio`` 10).

    With the tips closing at their open height (``verify.tip_drop`` 0), they pinch each ball
    below its equator and squeeze it up into the palm:

    * the 4.1-4.7 cm balls are held on both palms (12 of 12);
    * the 3.8 cm ball rolls up past one fingertip into the palm on both. The arc palm (default),
      a pocket on the kernel's inner arc, keeps it against the other finger to the end, at both
      offsets (judged ``slipped``: one finger, 2.5-2.7 cm in the hand). The flat palm lets the
      3 mm offset one roll out (2 cm above the table at the end).

    With the default tip drop (3 mm), the tips pinch the balls lower and none reaches the palm:
    both palms hold 7 of 8 (the 3.8 cm ball 3 mm off is judged ``slipped``, still in the hand).

    (With MuJoCo's creeping friction, ``impratio`` 1, the balls slid along the pads instead of
    rolling: the arc palm held all eight, the flat one dropped two 4.1 cm balls.)"""
    from test_sink import top_down

    need = EpisodeConfig().success_fraction * EpisodeConfig().lift_height
    for episode in (EpisodeConfig(tip_drop=0.0), EpisodeConfig()):
        out = {"arc": [], "flat": []}
        final = {"arc": [], "flat": []}
        for r in (0.019, 0.0205, 0.022, 0.0235):
            ts = TableScene(obj=ObjectModel("ball", (Primitive("sphere", (r,), pos=(0, 0, r)),), mass=0.05),
                            object_pose=np.eye(4), camera_pose=None)
            for palm in out:
                cfg = SimConfig(palm=palm)
                T, lift = top_down(2 * r, build_scene(ts, FETCH, cfg).hand, gap=0.005)
                for dy in (0.0, 0.003):
                    Ty = T.copy()
                    Ty[1, 3] += dy
                    (o,) = verify(Ty[None], ts, FETCH, episode=episode, config=cfg, frame="world", lift=lift,
                                  width=2 * r)
                    out[palm].append(o.reason_name)
                    final[palm].append(o.final_lift)
        if episode.tip_drop == 0.0:
            for palm in out:
                assert all(x == "ok" for x in out[palm][2:]), out  # the 4.1-4.7 cm balls
            assert min(final["arc"]) > need, final  # the arc palm keeps even the 3.8 cm ball in the hand
            assert min(final["flat"][:2]) < need, final  # the flat one loses it
        else:
            assert out["arc"].count("ok") >= 7 and min(final["arc"]) > need, (out, final)
