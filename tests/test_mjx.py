"""Physics on MJX (the GPU backend, here on the CPU) against C MuJoCo: the mixed-outcome
agreement batch and two grippers in one jitted vmap. Apart from tests/test_sim.py so that these
two, the suite's longest (MJX compiles for minutes on a 2-core CPU), start first and in
different pytest-xdist workers (tests/conftest.py orders the files)."""

from __future__ import annotations

import numpy as np
import pytest

from jaxgrasp.objects.base import TableScene
from jaxgrasp.sim import EpisodeConfig, SimConfig, Verifier, build_scene
from test_sim import GRIPPER, SHORT, SIDE, TOP_BOX, edge_box, grasp_pose, side, standing_capsule


# the agreement test's protocol: the default's shape (pre-grasp, approach, close, lift 10 cm, hold,
# five tugs of one weight) with shorter phases: 540 steps instead of 1780, because MJX on a 2-core
# CPU runs this model at a few hundred env-steps/s
AGREE = EpisodeConfig(settle=0.02, approach_distance=0.04, approach_time=0.12, close_time=0.16, close_hold=0.04,
                      lift_time=0.2, hold_time=0.1, tug_time=0.1, tick=10)


AGREE_EPISODES = 24


def _mixed_batch():
    """24 grasps of :func:`edge_box` with mixed outcomes (3 of each of 8 kinds), each kind clear
    of a verdict's threshold: centred top grasps (jittered), top grasps 30-36 mm up (the fingers
    on its upper half), far above it, into the table, off along its length (it turns in the
    hand), and horizontal ones reaching 10 cm past it (the hand pushes
    the box over: tilted 30-45 deg before closing; reaching 7 cm past, it was pushed about 3 cm,
    the knock distance itself, and the backends split). (Grasps on a threshold, such as a catch
    of the last mm of an edge, flip between backends as between two float precisions.)"""
    rng = np.random.default_rng(3)
    out = []
    for i in range(AGREE_EPISODES):
        k = i % 8
        T = TOP_BOX.copy()
        if k in (0, 1, 2):  # centred, jittered
            T[:3, 3] += [rng.uniform(-0.004, 0.004), rng.uniform(-0.01, 0.01), rng.uniform(-0.005, 0.02)]
        elif k == 3:  # the fingers on the box's upper half
            T[2, 3] += rng.uniform(0.030, 0.036)
        elif k == 4:  # far too high
            T[2, 3] += rng.uniform(0.08, 0.12)
        elif k == 5:  # into the table
            T[2, 3] -= rng.uniform(0.02, 0.04)
        elif k == 6:  # off along the box
            T[1, 3] += rng.choice([-1, 1]) * rng.uniform(0.035, 0.06)
        else:  # horizontal, vertical axis, centre far past the box: pushes it over
            T = grasp_pose((0, 0, 1), (1, 0, 0), (rng.uniform(-0.145, -0.135), rng.uniform(-0.02, 0.02), 0.05))
        out.append(T)
    return np.stack(out)


@pytest.fixture(scope="session")
def mjx_agreement():
    """The mixed episodes on MJX, compiled and run once per session (one capsule pad per
    phalanx: the smallest hand model, 38 contacts)."""
    scene = build_scene(obj=edge_box(), object_pose=np.eye(4), gripper=GRIPPER, config=SimConfig(pads=1))
    T = _mixed_batch()
    v = Verifier(scene, AGREE, "mjx", batch=len(T))
    return scene, T, v.run(T), dict(v.timings)


@pytest.mark.slow
def test_mjx_and_cpu_agree_on_mixed_outcomes(mjx_agreement):
    """The same 24 episodes (successes and several failure reasons) on MJX and on C MuJoCo: the
    outcome (its reason) agrees on at least 95 % of them, i.e. on all but one (measured 24 of 24:
    ok 12, missed, hit_table, slipped and knocked_over 3 each; they are the first 24 of the 40
    run until 2026-12-22, of which 39 agreed: one jittered centred grasp was hit_table on MJX)."""
    from collections import Counter

    scene, T, mj, timings = mjx_agreement
    cpu = Verifier(scene, AGREE, "cpu").run(T)
    kinds = Counter(o.reason_name for o in cpu)
    assert kinds["ok"] >= 6 and len(kinds) >= 4, f"not a mixed batch: {dict(kinds)}"
    dis = [f"grasp {i}: mjx {a.reason_name} vs cpu {b.reason_name}"
           for i, (a, b) in enumerate(zip(mj, cpu)) if a.reason != b.reason]
    agree = 1 - len(dis) / len(T)
    assert agree >= 0.95, f"MJX/CPU outcome agreement {agree:.0%} ({dict(kinds)}); " + "; ".join(dis)
    assert timings["sim_s"] > 0 and timings["episodes"] == len(T)


@pytest.mark.slow
def test_verify_many_mjx_two_grippers_one_jit_agrees_with_cpu():
    """MJX: two grippers' stacked models in one jitted vmap (about 30 s of compile on a 2-core
    CPU) agree with the CPU backend on success."""
    from jaxgrasp.sim import verify_many

    ts = TableScene(obj=standing_capsule(), object_pose=np.eye(4), camera_pose=None)
    up = SIDE.copy()
    up[2, 3] = 0.166 + 0.05 + GRIPPER[2] / 2
    T = np.stack([SIDE, up, side(0.036, (0, 1, 0), 0.07)])
    grips = [GRIPPER, GRIPPER, (0.036, 0.046, 0.03)]
    cfg = SimConfig(pads=2)
    stats = {}
    mj = verify_many(T, ts, grips, backend="mjx", episode=SHORT, config=cfg, frame="world", timings=stats)
    assert stats["physics_calls"] == 1 and "fallback" not in stats and stats["mjx_batched_leaves"] > 0
    cpu = verify_many(T, ts, grips, episode=SHORT, config=cfg, frame="world")
    dis = [f"grasp {i}: mjx {a.reason_name} vs cpu {b.reason_name}"
           for i, (a, b) in enumerate(zip(mj, cpu)) if a.success != b.success]
    assert len(dis) <= len(T) * 0.1, "; ".join(dis)
