"""The hand's sink while it closes (ALGORITHM.md 6b, ``verify.sink``): a hand that the plan raised
above its first contact so that its open fingertips clear the table sinks back along its approach
while the tips close, so that they close along the table instead of swinging up over a low object.

The tip kinematics are checked against the compiled MuJoCo hand; the sink against the episode's
IK path and against physics on a low box (``slow``: C MuJoCo episodes).
"""

from __future__ import annotations

import numpy as np
import pytest

import mujoco  # a hard dependency: a missing install fails, it does not skip

from jaxgrasp.errors import InputError
from jaxgrasp.objects.base import ObjectModel, Primitive, TableScene
from jaxgrasp.sim import EpisodeConfig, HandGeometry, build_scene, plan_episodes, verify
from jaxgrasp.sim.episode import FINGER_LAG, SINK_KNOTS, TIP_DROP_SHARE, close_sink, planned_sink
from jaxgrasp.sim.kinematics import fk
from jaxgrasp.sim.ur5 import HOME

from test_hand import FETCH, GRIPPERS, QUICK, hand_frame, standing_capsule, tip_points


def lying_box(half_y, height, half_x=0.05, mass=0.05) -> ObjectModel:
    """A box lying on the table: ``2 half_x`` long (world x), ``2 half_y`` wide, ``height`` tall [m]."""
    return ObjectModel("low_box", (Primitive("box", (half_x, half_y, height / 2), pos=(0, 0, height / 2)),),
                       mass=mass)


def top_down(height, hand: HandGeometry, gap=0.003) -> tuple[np.ndarray, float]:
    """A top-down grasp of a low object ``height`` tall at the origin, axis along world x, raised
    as the kernel raises it (``lift``): the palm's inner arc would touch the top at ``z = height -
    r1``; the hand is lifted until its open fingertips are ``gap`` above the table."""
    first = height - hand.r1
    tips = -(hand.finger_length - hand.base_z) - hand.pad_radius  # lowest open tip point, hand frame z
    centre = gap - tips
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = (1, 0, 0), (0, 1, 0), (0, 0, 1)
    T[:3, 3] = (0.0, 0.0, centre)
    return T, centre - first


def test_tip_rise_and_contact_rise_shape():
    """The free close's tip rise is 0 open, grows monotonically to the closed pose's (where the
    tips meet below the axis); the rise at contact falls with the half-width, 0 for a part as wide
    as the open hand."""
    for g in GRIPPERS:
        h = HandGeometry.from_gripper(g)
        u = np.linspace(0, 1, 101)
        r = h.tip_rise(u)
        assert r[0] == 0.0 and np.all(np.diff(r) >= -1e-12)
        tip_open = h.finger_pose(0.0, 0.0)[2][1]
        tip_closed = h.finger_pose(*h.closed_angles)[2][1]
        assert r[-1] == pytest.approx(tip_closed - tip_open, abs=1e-9)
        hw = np.linspace(0.0, h.base_y, 50)
        c = h.contact_rise(hw)
        assert np.all(np.diff(c) <= 1e-12) and c[-1] == 0.0 and 0 < c[0] <= r[-1] + 1e-12
        # where the rise is c, the tip's inner surface (finger_pose: the tip centre less the pad
        # radius) has just reached |y| = hw
        u = np.linspace(0, 1, 2001)
        poses = [h.finger_pose(a, b)[2] for a, b in zip(*h.free_close(u))]
        inner = np.array([p[0] for p in poses]) - h.pad_radius
        rise = np.array([p[1] for p in poses]) - tip_open
        for x in np.linspace(inner.min() + 1e-4, inner[0] - 1e-4, 7):
            j = int(np.argmax(inner <= x))
            assert float(h.contact_rise(x)) == pytest.approx(rise[j], abs=3e-4), (g, x)


@pytest.mark.slow
@pytest.mark.parametrize("gripper", GRIPPERS[:2])
def test_tip_rise_follows_the_simulated_fingers(gripper):
    """Closing on nothing with the episode's grip ramp, the simulated fingertips' rise (hand
    frame z) follows :meth:`HandGeometry.tip_rise` of the command ``FINGER_LAG`` earlier within
    2 mm at every step (the sink relies on it to keep the tips at their height)."""
    scene = build_scene(obj=standing_capsule(0.02), object_pose=np.eye(4), gripper=gripper)
    m, d, h = scene.model, mujoco.MjData(scene.model), scene.hand
    d.qpos[scene.arm_qadr] = HOME
    d.ctrl[:6] = HOME
    mujoco.mj_forward(m, d)
    n = EpisodeConfig().phases(scene.config.timestep).close
    z0 = tip_points(m, d, scene, hand_frame(m, d, scene))[:, 2]
    err = []
    for i in range(n + 50):
        d.ctrl[6] = h.close_command * min(1.0, i / n)
        mujoco.mj_step(m, d)
        z = tip_points(m, d, scene, hand_frame(m, d, scene))[:, 2] - z0
        t = (i + 1) * scene.config.timestep
        want = h.tip_rise(h.close_command * np.clip((t - FINGER_LAG) / (n * scene.config.timestep), 0, 1))
        err.append(np.abs(z - want).max())
    assert max(err) < 0.002, f"tips {max(err) * 1000:.1f} mm off the model"


def test_sink_is_capped_by_lift_and_contact():
    """``planned_sink`` = min(lift, contact rise at half the width + ``sink_past_contact``); 0
    with ``sink: stay``; the knots rise to it and never exceed it; a bad value is a clear error."""
    h = HandGeometry.from_gripper(FETCH)
    lift = np.array([0.0, 0.005, 0.03, 0.03])
    width = np.array([0.01, 0.01, 0.01, 0.07])
    past, drop = EpisodeConfig().sink_past_contact, EpisodeConfig().tip_drop
    assert past == 0.005  # the planner's table clearance (search.support_clearance)
    assert drop == 0.003  # 2 mm less: the tips just above the perceived plane
    s = planned_sink(h, EpisodeConfig(), lift, width)
    np.testing.assert_allclose(s, [0.0, 0.005, min(0.03, float(h.contact_rise(0.005)) + past + drop),
                                   float(h.contact_rise(0.035)) + past + drop])
    assert s[2] > 0.02 and s[3] < 0.012
    s0 = planned_sink(h, EpisodeConfig(sink_past_contact=0.0, tip_drop=0.0), lift, width)
    np.testing.assert_allclose(s0, [0.0, 0.005, float(h.contact_rise(0.005)), float(h.contact_rise(0.035))])
    np.testing.assert_array_equal(planned_sink(h, EpisodeConfig(sink="stay"), lift, width), 0.0)
    k = close_sink(h, EpisodeConfig(), 0.002, s)
    assert k.shape == (4, SINK_KNOTS)
    assert np.all(np.diff(k, axis=1) >= 0) and np.allclose(k[:, -1], s) and np.all(k <= s[:, None] + 1e-15)
    # the drop: at the first knot (1/6 of the close, inside TIP_DROP_SHARE) the tips are lowered by
    # tip_drop * (1/6) / TIP_DROP_SHARE more than they rose; from the second knot on by all of it
    k0 = close_sink(h, EpisodeConfig(tip_drop=0.0), 0.002, np.full(4, 0.5))
    k5 = close_sink(h, EpisodeConfig(), 0.002, np.full(4, 0.5))
    np.testing.assert_allclose(k5[:, 0] - k0[:, 0], drop * (1 / SINK_KNOTS) / TIP_DROP_SHARE)
    np.testing.assert_allclose(k5[:, 2:] - k0[:, 2:], drop)
    with pytest.raises(InputError, match="sink"):
        EpisodeConfig(sink="down")
    for bad in (-0.001, 0.06, float("nan")):
        with pytest.raises(InputError, match="sink_past_contact"):
            EpisodeConfig(sink_past_contact=bad)
        with pytest.raises(InputError, match="tip_drop"):
            EpisodeConfig(tip_drop=bad)


def test_sink_moves_the_hand_along_its_approach():
    """With a sink the episode's joint knots put the hand ``sink`` lower along its approach at the
    end of the close, the lift starts there, and the knots before the close are those of the plan
    without a sink; with sink 0 the plan is the one without."""
    ts = TableScene(obj=lying_box(0.008, 0.016), object_pose=np.eye(4), camera_pose=None)
    scene = build_scene(ts, FETCH)
    T, lift = top_down(0.016, scene.hand)
    s = 0.012
    p0 = plan_episodes(T[None], scene, QUICK)
    p1 = plan_episodes(T[None], scene, QUICK, sink=[s])
    pz = plan_episodes(T[None], scene, QUICK, sink=[0.0])
    assert p0.ok[0] and p1.ok[0]
    np.testing.assert_array_equal(pz.knots, p0.knots)
    np.testing.assert_array_equal(pz.times, p0.times)
    W = QUICK.waypoints
    np.testing.assert_allclose(p1.knots[:, :W + 2], p0.knots[:, :W + 2], atol=1e-9)  # settle, approach
    inv_hand = scene.hand.flange_from_hand()

    def hand_at(q):
        return scene.base_pose @ np.asarray(fk(np.asarray(q)), float) @ inv_hand

    start = W + 2  # the knots after the approach's end
    end_close = hand_at(p1.knots[0, start + SINK_KNOTS - 1])
    np.testing.assert_allclose(end_close[:3, 3], T[:3, 3] - s * T[:3, 2], atol=2e-4)
    np.testing.assert_allclose(end_close[:3, :3], T[:3, :3], atol=2e-3)
    top = hand_at(p1.knots[0, -1])
    np.testing.assert_allclose(top[:3, 3], T[:3, 3] - s * T[:3, 2] + [0, 0, QUICK.lift_height], atol=2e-4)
    grip = p1.grip[start:start + SINK_KNOTS]
    np.testing.assert_allclose(grip, np.arange(1, SINK_KNOTS + 1) / SINK_KNOTS)
    with pytest.raises(InputError, match="sink"):
        plan_episodes(T[None], scene, QUICK, sink=[-0.01])
    with pytest.raises(InputError, match="lift"):
        verify(T[None], ts, FETCH, episode=QUICK, frame="world", lift=[0.01, 0.02])


@pytest.mark.slow
def test_a_raised_hand_closing_over_low_boxes_lifts_them_only_when_it_sinks():
    """Boxes 1.2 cm tall and 1.6, 2.0 and 2.4 cm wide lying on the table, grasped from above where
    the kernel puts the hand (raised until the open tips clear the table by 5 mm, the planner's
    clearance). Measured with the default hand and the exact friction:

    * closing where it stands (``sink: stay``), the tips swing up over the boxes: none is held;
    * sinking with the tips at their open height (``tip_drop`` 0), the 2.0 and 2.4 cm boxes are
      lifted, and the 1.6 cm one slips out of tips that meet it 5 mm up its 12 mm side;
    * lowering the tips towards the table plane first (the default ``tip_drop``, 3 mm: 2 mm
      above it), all three are lifted (and at 5 mm).

    Boxes 1.6 cm tall: stay none, either sink all three. At 2 cm, stay lifts the two wider ones.
    A marker (1.8 cm, 12-sided) centred the same way is lifted at ``tip_drop`` 0 and slips at
    3 and 5 mm: the drop is a trade, chosen on the quality benchmark (BENCHMARKS.md).
    (With the creeping friction of ``impratio`` 1, stay held 2 of the 2 cm boxes and the sink
    all three.)"""
    out = {"stay": [], "open height": [], "default": []}
    episodes = {"stay": EpisodeConfig(sink="stay"), "open height": EpisodeConfig(tip_drop=0.0),
                "default": EpisodeConfig()}
    for half_y in (0.008, 0.010, 0.012):
        ts = TableScene(obj=lying_box(half_y, 0.012), object_pose=np.eye(4), camera_pose=None)
        hand = build_scene(ts, FETCH).hand
        T, lift = top_down(0.012, hand, gap=0.005)
        assert lift > 0.03
        for name, ep in episodes.items():
            (o,) = verify(T[None], ts, FETCH, episode=ep, frame="world", lift=lift, width=2 * half_y)
            out[name].append(o.success)
    assert out["default"] == [True, True, True], out
    assert sum(out["open height"]) < 3 and out["open height"][1:] == [True, True], out
    assert not any(out["stay"]), out


@pytest.mark.slow
def test_flat_plates_are_lifted_only_when_the_sink_goes_past_the_contact():
    """Plates 6 and 6.5 cm wide, 8 and 10 mm tall, grasped from above as the kernel raises the
    hand (its open tips 5 mm over the table, the planner's default clearance). Measured with the
    default hand and the exact friction:

    * tips kept at their open height and followed only until they reach the plate's sides
      (``tip_drop`` 0, ``sink_past_contact`` 0): they go on curling and ride up over the thin
      edges, and no plate is held (2 missed, 1 slipped, 1 dropped);
    * followed 5 mm further (``sink_past_contact``, the default): they slide down the edges to
      the table and lift three (the 6 cm x 8 mm plate is dropped in the tugs);
    * lowered towards the table plane first (``tip_drop``, 3 mm, the default) and followed 5 mm
      further (the default): all four; without the 5 mm further, three (the 6 cm x 8 mm plate
      slips).

    (With the hand before the equal pulleys and the arc palm, the 5 mm further lifted all four.
    A 12 mm plate was lifted either way, a 5 cm one neither.)"""
    runs = {"at": EpisodeConfig(sink_past_contact=0.0, tip_drop=0.0), "past": EpisodeConfig(tip_drop=0.0),
            "dropped": EpisodeConfig(sink_past_contact=0.0), "default": EpisodeConfig()}
    out = {k: [] for k in runs}
    for half_y in (0.030, 0.0325):
        for height in (0.008, 0.010):
            ts = TableScene(obj=lying_box(half_y, height), object_pose=np.eye(4), camera_pose=None)
            hand = build_scene(ts, FETCH).hand
            T, lift = top_down(height, hand, gap=0.005)
            for name, cfg in runs.items():
                (o,) = verify(T[None], ts, FETCH, episode=cfg, frame="world", lift=lift, width=2 * half_y)
                out[name].append(o.reason_name)
    assert "ok" not in out["at"], out
    assert out["past"].count("ok") >= 3, out
    assert out["dropped"].count("ok") >= 3, out
    assert out["default"] == ["ok"] * 4, out
