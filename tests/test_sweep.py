"""Sweeps: the gripper batch axis equals single calls and compiles once; increment sub-grids
equal direct evaluation; tables save and load; verification fills the success column."""

from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest

from jaxgrasp import synthetic
from jaxgrasp.errors import InputError, SimulationError
from jaxgrasp.kernel import evaluate
from jaxgrasp.sweep import (
    concat_tables, count_compiles, gripper_list, load_table, plan_increments, subsample_angles, sweep,
)
from jaxgrasp.types import Gripper, Reason, Search

# A search setting used only in this file (eps), with fixed static sizes so that every single
# gripper call shares one compiled kernel; M = 48 grasp points keep it quick.
SEARCH = Search(eps=1.5e-6, neighbour_capacity=4096, max_slices=32)
STEPS = (10.0, 30.0)
GRIPPERS = Gripper.grid([0.025, 0.035, 0.045, 0.055], [0.015, 0.025], [0.02, 0.04])  # G = 16


@pytest.fixture(scope="module")
def cloud():
    c, _ = synthetic.cylinder(radius=0.03, length=0.15, camera=synthetic.Camera(width=96, height=72),
                              noise=0.0005, seed=1)
    return c


@pytest.fixture(scope="module")
def indices(cloud):
    real = np.flatnonzero(np.asarray(cloud.mask))
    return real[:: max(1, real.size // 48)][:48].astype(np.int32)


@pytest.fixture(scope="module")
def swept(cloud, indices):
    with count_compiles() as n:
        res = sweep(cloud, GRIPPERS, STEPS, SEARCH, indices=indices, keep_candidates=True, label="cyl")
    return res, n.count


@pytest.fixture(scope="module")
def singles(cloud, indices):
    """``{step: (list of 16 Candidates, compiles)}``: at 10 deg one call per gripper; at 30 deg
    one direct evaluation of all 16 (K = 6, no sub-grid) split per gripper."""
    s10 = dataclasses.replace(SEARCH, angle_step=math.radians(10.0))
    with count_compiles() as n:
        ten = [evaluate(cloud, GRIPPERS[g], s10, indices) for g in range(16)]
    s30 = dataclasses.replace(SEARCH, angle_step=math.radians(30.0))
    direct = evaluate(cloud, GRIPPERS, s30, indices)
    return {10.0: (ten, n.count), 30.0: ([direct[g] for g in range(16)], 1)}


def test_sweep_of_16_grippers_compiles_once(swept):
    res, compiles = swept
    assert compiles == 1, "16 grippers x 2 increments (30 = 3 x 10 deg) must be one kernel compile"
    assert len(res) == 32 and [g.base_deg for g in res.groups] == [10.0]


def test_single_gripper_calls_share_one_compile(singles):
    _, compiles = singles[10.0]
    assert compiles == 1, f"16 single grippers (same static sizes) compiled {compiles} times"


def test_sweep_equals_16_single_calls(swept, singles, cloud):
    from jaxgrasp.select import best, reference

    centre = reference(cloud)
    res, _ = swept
    t = res.table
    n_feasible = 0
    for step in STEPS:
        cands, _ = singles[step]
        rows = np.flatnonzero(t["angle_step_deg"] == step)
        assert rows.size == 16
        for g, row in enumerate(rows):
            one = cands[g]
            r = np.asarray(one.reason)[0]
            assert t["gripper"][row] == g
            assert np.isclose(t["r1"][row], float(GRIPPERS.r1[g]), atol=1e-7)
            assert t["n_ok"][row] == np.sum(r == Reason.OK)
            for reason in (Reason.NO_BAND_POINTS, Reason.FINGERS_COLLIDE, Reason.CORRIDOR_COLLIDES,
                           Reason.TOO_FEW_SLICES):
                assert t[f"n_{reason.name.lower()}"][row] == np.sum(r == reason), (step, g, reason)
            ok = r == Reason.OK
            n_feasible += int(ok.sum())
            if ok.any():
                sig = np.asarray(one.sigma)[0]
                _, m, k = best(one, search=SEARCH, centre=centre).index  # the ranking a single call uses
                assert t["best_sigma"][row] == pytest.approx(float(sig[m, k]), abs=1e-5)
                assert t["best_point_index"][row] == int(np.asarray(one.point_index)[m])
                assert t["best_angle_deg"][row] == pytest.approx(math.degrees(float(one.angles[k])), abs=1e-4)
                np.testing.assert_allclose(t["best_pose"][row], np.asarray(one.pose)[0, m, k], atol=1e-5)
                assert res.grasps[row].index[0] == g
            else:
                assert np.isnan(t["best_sigma"][row]) and t["best_point_index"][row] == -1
                assert res.grasps[row] is None
    assert n_feasible > 0, "the test cloud must have feasible grasps for some gripper"


def test_subgrid_equals_direct_evaluation(swept, singles):
    res, _ = swept
    fine = res.candidates[10.0]
    sub = subsample_angles(fine, 3)
    assert sub.shape == (16, fine.shape[1], 6)
    direct = np.stack([np.asarray(c.reason)[0] for c in singles[30.0][0]])
    np.testing.assert_array_equal(np.asarray(sub.reason), direct)
    sig_d = np.stack([np.asarray(c.sigma)[0] for c in singles[30.0][0]])
    sig_s = np.asarray(sub.sigma)
    both = np.isfinite(sig_d) & np.isfinite(sig_s)
    assert both.any()
    np.testing.assert_allclose(sig_s[both], sig_d[both], atol=1e-5)
    np.testing.assert_allclose(np.asarray(sub.angles), np.radians(np.arange(6) * 30.0), atol=1e-6)


def test_plan_increments():
    g = plan_increments([5, 10, 15, 30])
    assert len(g) == 1 and g[0].base_deg == 5 and g[0].members == ((5, 1), (10, 2), (15, 3), (30, 6))
    g = plan_increments([10, 15])
    assert [x.base_deg for x in g] == [10, 15]
    assert [x.base_deg for x in plan_increments([30, 10], strategy="group")] == [30, 10]
    assert plan_increments([30, 10, 10])[0].members == ((30, 3), (10, 1))
    with pytest.raises(InputError, match="not an integer multiple"):
        plan_increments([10, 15], strategy="subsample")
    with pytest.raises(InputError, match=r"angle_steps_deg.*\(0, 180\]"):
        plan_increments([0])
    with pytest.raises(InputError, match="strategy"):
        plan_increments([10], strategy="fastest")


def test_gripper_list_forms():
    g = gripper_list([(0.03, 0.05, 0.02), Gripper(0.04, 0.06, 0.03)])
    assert g.shape == (2,)
    np.testing.assert_allclose(np.asarray(g.r2), [0.05, 0.06])
    with pytest.raises(InputError, match=r"grippers\[0\]"):
        gripper_list([(0.03, 0.05)])
    with pytest.raises(InputError, match="Gripper.r2"):
        gripper_list([(0.05, 0.03, 0.02)])


def test_table_csv_npz_and_pandas(swept, tmp_path):
    res, _ = swept
    p_csv = res.to_csv(tmp_path / "out" / "s.csv")
    p_npz = res.to_npz(tmp_path / "out" / "s.npz")
    assert sorted(x.name for x in (tmp_path / "out").iterdir()) == ["s.csv", "s.npz"]  # no temp files
    with open(p_csv) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(res) == 32
    assert {"r1", "w", "angle_step_deg", "n_ok", "best_sigma", "best_centre_x", "best_pose_23", "time_s"} <= set(rows[0])
    assert [int(r["n_ok"]) for r in rows] == res.table["n_ok"].tolist()
    assert rows[0]["object"] == "cyl"
    back = load_table(p_npz)
    assert set(back) == set(res.table)
    for k, v in res.table.items():
        if v.dtype.kind == "f":
            np.testing.assert_array_equal(back[k], v)
        else:
            assert back[k].tolist() == v.tolist()
    both = concat_tables([res, res.table])
    assert len(both["n_ok"]) == 64
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(InputError, match="pandas is not installed"):
            res.to_pandas()
    else:
        df = res.to_pandas()
        assert df.shape[0] == 32 and "best_centre_x" in df.columns


def test_time_columns(swept):
    t = swept[0].table
    assert np.all(t["group_time_s"] > 0)
    np.testing.assert_allclose(t["time_s"], t["group_time_s"] / 32)


def test_verify_sends_all_best_grasps_in_one_batch(swept, cloud, indices):
    res, _ = swept
    calls = []

    def fake(cloud_, grasps, options):
        calls.append(list(grasps))
        return [{"success": g.gripper[0] > 0.04, "reason": "ok" if g.gripper[0] > 0.04 else "slipped"} for g in grasps]

    from jaxgrasp.sweep import _verify_rows, SweepResult

    r2 = SweepResult(dict(res.table), list(res.grasps), res.groups)
    _verify_rows(r2, cloud, fake, None)
    have = [g for g in res.grasps if g is not None]
    assert len(calls) == 1 and len(calls[0]) == len(have) > 0
    s = r2.table["success"]
    for i, g in enumerate(res.grasps):
        if g is None:
            assert np.isnan(s[i]) and r2.table["verify_reason"][i] == "no_grasp"
        else:
            assert s[i] == (1.0 if g.gripper[0] > 0.04 else 0.0)
            assert r2.table["verify_reason"][i] in ("ok", "slipped")


def test_verify_without_a_scene_says_what_is_needed(swept, cloud):
    from jaxgrasp.sweep import _verify_rows, SweepResult

    res, _ = swept
    r2 = SweepResult(dict(res.table), list(res.grasps), res.groups)
    with pytest.raises(SimulationError, match="sim_verifier"):
        _verify_rows(r2, cloud, None, None)


def test_bad_arguments(cloud):
    with pytest.raises(InputError, match="cloud"):
        sweep("not a cloud", GRIPPERS)
    with pytest.raises(InputError, match="gripper_batch"):
        sweep(cloud, GRIPPERS, [10], SEARCH, gripper_batch=0)
