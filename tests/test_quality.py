"""``jaxgrasp bench --quick`` (the grasp-success benchmark's small subset) end to end through the
CLI: JSON and PNG written, totals consistent with the per-case records, and a view that sees
nothing reported as a perception failure, not dropped."""

from __future__ import annotations

import json
import math

import pytest

from jaxgrasp.cli import main


@pytest.mark.slow
def test_quick_quality_benchmark(tmp_path, capsys):
    from jaxgrasp.sim import OutcomeReason

    js, png = tmp_path / "q.json", tmp_path / "q.png"
    # soup_can from 3 m: beyond preprocess.d_max, so the distance filter leaves nothing
    rc = main(["bench", "--quick", "--add-view", "soup_can@3.0,45,-60", "--json", str(js), "--png", str(png),
               "--proxy-select", "2"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "top-1 success" in out and "perception_failed" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = json.loads(js.read_text())
    cases, t = r["cases"], r["totals"]
    names = set(OutcomeReason.names())
    ok_name = OutcomeReason.OK.name.lower()

    # every object x view is a case; the forced one failed in perception, with its error
    assert len(cases) == len(r["objects"]) * r["views_per_object"] + 1 == t["cases"]
    failed = [c for c in cases if c["status"] != "ok"]
    forced = [c for c in failed if c["view"].get("added")]
    assert len(forced) == 1 and forced[0]["status"] == "perception_failed" and forced[0]["stage"] == "perception"
    assert forced[0]["error"] and forced[0]["object"] == "soup_can"
    assert t["case_failures"]["perception_failed"] >= 1
    assert sum(t["case_failures"].values()) + t["cases_planned"] == t["cases"]
    assert t["cases_planned"] >= 1

    # per case: every verified candidate has one episode with a known reason; picks as specified
    planned = [c for c in cases if c["status"] == "ok"]
    for c in planned:
        assert set(c["episodes"]) == set(c["candidates_verified"])
        for e in c["episodes"].values():
            assert e["reason"] in names and e["success"] == (e["reason"] == ok_name)
        p = c["picks"]
        n_top = len(p["top"])  # a planned case verifies at least its top-1
        assert n_top >= 1 and n_top <= r["selection"]["top"] and len(p["random"]) <= r["selection"]["random"]
        assert len(set(p["random"])) == len(p["random"]) and len(p["worst"]) <= r["selection"]["worst"]
        ranks = [c["candidates_verified"][str(i)]["rank"] for i in p["top"]]
        # the top picks follow the ranking, skipping only the ones the arm cannot reach
        assert ranks == sorted(set(ranks))
        assert ranks[-1] - (len(ranks) - 1) <= c["reasons_kernel"]["unreachable"]
        assert c["top1"] == c["episodes"][str(p["top"][0])]["reason"]
        # the proxy check: the top-2 reachable, simulated on the cloud's proxy; its pick is the
        # first that held there, else the top-1; every one of them verified on the true object
        assert p["proxy_ranked"] == p["top"][:2] and len(c["proxy_outcomes"]) == len(p["proxy_ranked"])
        held = [i for i, o in zip(p["proxy_ranked"], c["proxy_outcomes"]) if o["success"]]
        assert all(o["reason"] in names and o["success"] == (o["reason"] == ok_name) for o in c["proxy_outcomes"])
        assert all(math.isfinite(o[k]) for o in c["proxy_outcomes"]
                   for k in ("lift_m", "final_lift_m", "shift_in_hand_m", "rotation_in_hand_deg"))
        assert p["proxy_pick"] == [held[0] if held else p["top"][0]]
        assert c["proxy_pick"]["success"] == c["episodes"][str(p["proxy_pick"][0])]["success"]
        for sel in ("top", "random", "worst"):
            assert c[sel]["n"] == len(p[sel]) == len(c[sel]["reasons"])
            assert c[sel]["success"] == sum(x == ok_name for x in c[sel]["reasons"])

    # totals add up from the cases
    assert t["top1"]["n"] == len(cases)
    assert t["top1"]["success"] == sum(bool(c.get("top1_success")) for c in cases)
    assert sum(t["top1"]["reasons"].values()) == len(cases)
    for sel in ("top", "random", "worst"):
        s = t[sel]
        assert s["n"] == sum(c[sel]["n"] for c in planned) == sum(s["reasons"].values())
        assert s["success"] == sum(c[sel]["success"] for c in planned) == s["reasons"][ok_name]
        assert 0.0 <= s["rate"] <= 1.0 and math.isclose(s["rate"], s["success"] / s["n"])
        assert 0.0 <= s["ci95"][0] <= s["rate"] <= s["ci95"][1] <= 1.0
        assert s["n_reachable"] <= s["n"] and s["success"] <= s["n_reachable"]
    assert 0.0 <= t["top1"]["rate"] <= t["top1"]["rate_planned"] <= 1.0
    assert t["top_any"]["success"] == sum(c["top"]["success"] > 0 for c in planned) >= t["top1"]["success"]
    assert t["any_verified"]["success"] == sum(any(e["success"] for e in c["episodes"].values()) for c in planned)
    assert t["any_verified"]["success"] >= t["top_any"]["success"]
    assert t["proxy_top1"]["n"] == len(cases) and t["proxy_top1"]["k"] == 2
    assert t["proxy_top1"]["success"] == sum(c["proxy_pick"]["success"] for c in planned)
    assert "proxy-checked" in out and "proxy check" in out and "proxy verdicts" in out
    a = t["proxy_agreement"]
    pairs = [(o["success"], c["episodes"][str(i)]["success"]) for c in planned
             for i, o in zip(c["picks"]["proxy_ranked"], c["proxy_outcomes"])]
    assert a["episodes"] == len(pairs) and a["agree"] == sum(p == q for p, q in pairs)
    assert a["both_held"] <= min(a["proxy_held"], a["object_held"]) and 0.0 <= a["accuracy"] <= 1.0
    conf = t["proxy_confidence"]
    assert conf["held"]["cases"] + conf["none"]["cases"] == len(planned)
    assert conf["held"]["cases"] == sum(any(o["success"] for o in c["proxy_outcomes"]) for c in planned)
    assert conf["held"]["success"] + conf["none"]["success"] == t["proxy_top1"]["success"]
    assert conf["none"]["success"] == sum(c["top1_success"] for c in planned
                                          if not any(o["success"] for o in c["proxy_outcomes"]))
    assert "proxy confidence" in out
    per = r["per_object"]
    assert set(per) == {c["object"] for c in cases}
    assert sum(o["cases"] for o in per.values()) == t["cases"]
    assert sum(o["top"]["n"] for o in per.values()) == t["top"]["n"]

    # the run reports its sizes and timings apart
    tm = r["timings"]
    assert tm["kernel_compiles"] >= 1
    assert tm["kernel_calls"] == t["cases_planned"] + t["case_failures"]["no_grasp"]
    assert tm["episodes_simulated"] <= sum(len(c["episodes"]) for c in planned)
    assert tm["physics_calls"] <= len(per) and r["steps_per_episode"] > 0


def test_wilson_and_views():
    from jaxgrasp.benchmarks.quality import AZIMUTH_SPAN, DISTANCE, ELEVATION, make_views, wilson
    from jaxgrasp.perception import CameraConfig

    lo, hi = wilson(5, 10)
    assert math.isclose(lo, 0.2366, abs_tol=1e-3) and math.isclose(hi, 0.7634, abs_tol=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0 and wilson(0, 0) == [0.0, 1.0]
    cam = CameraConfig()
    a, b = make_views("mug", 3, 0, cam), make_views("mug", 3, 0, cam)
    assert a == b and a != make_views("mug", 3, 1, cam) and a != make_views("bowl", 3, 0, cam)
    az = [v["azimuth_deg"] - cam.azimuth_deg for v in a]
    assert az == sorted(az) and all(-AZIMUTH_SPAN <= x <= AZIMUTH_SPAN for x in az)  # one per stratum
    assert all(ELEVATION[0] <= v["elevation_deg"] <= ELEVATION[1] and DISTANCE[0] <= v["distance"] <= DISTANCE[1]
               for v in a)
    assert len({v["noise_seed"] for v in a}) == 3


def test_get_object_knows_the_development_set():
    from jaxgrasp.errors import InputError
    from jaxgrasp.objects import development_names, get_object, object_names

    assert object_names() == development_names()[:5]  # the paper's five, Table I order
    for name in development_names():
        obj = get_object(name)
        assert obj.name == name
        for part in obj.parts:
            if part.kind == "mesh" and name not in object_names():  # MJX's cap: <= 20 vertices a face
                assert len(part.vertices) <= 40, name
    with pytest.raises(InputError, match="mug"):
        get_object("no_such_object")


def test_proxy_select_must_not_be_negative(capsys):
    assert main(["bench", "--quick", "--proxy-select", "-1"]) == 2
    assert "--proxy-select: must be >= 0" in capsys.readouterr().err


@pytest.mark.slow
def test_quick_clutter_benchmark(tmp_path, capsys):
    """``jaxgrasp bench --quick --clutter --scenes 1``: a seeded table of 3-6 objects, the physics
    with every object present; totals add up from the cases (success in clutter = lifted and no
    neighbour disturbed; the arm's touches a part of all touches), and the speed of all objects
    in one call against the largest alone is reported."""
    js = tmp_path / "c.json"
    assert main(["bench", "--quick", "--clutter", "--scenes", "1", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    for line in ("top-1 success in clutter", "top-1 touched a neighbour", "of which the arm", "neighbours disturbed",
                 "hits_neighbour", "every object in one call"):
        assert line in out, line
    r = json.loads(js.read_text())
    o = r["obstacles"]
    cases, t = o["cases"], o["totals"]
    assert len(cases) == t["cases"] == r["scenes"] * r["views"] == 1
    planned = [c for c in cases if c["status"] == "ok"]
    assert t["cases_planned"] == len(planned)
    for c in planned:
        assert 3 <= c["objects"] <= 6 and len(c["names"]) == c["objects"] and c["names"][0] == c["object"]
        first = c["episodes"][str(c["picks"]["top"][0])]
        assert c["top1_clutter_success"] == (first["success"] and not first["disturbed"])
        assert c["top1_arm_touched_others"] == first["arm_touched_others"]
        assert not first["arm_touched_others"] or first["touched_others"]
    assert t["top1"]["success"] == sum(c["top1_clutter_success"] for c in planned)
    assert t["touched_others"]["success"] == sum(c["top1_touched_others"] for c in planned)
    assert t["arm_touched_others"]["success"] == sum(c["top1_arm_touched_others"] for c in planned)
    assert t["arm_touched_others"]["success"] <= t["touched_others"]["success"]
    assert t["top1"]["success"] <= t["top1_lifted"]["success"]
    sp = r["speed"]
    assert sp["objects"] >= 2 and sp["all"]["steady_s"] > 0 and sp["largest"]["steady_s"] > 0
    assert math.isclose(sp["ratio"], sp["all"]["steady_s"] / sp["largest"]["steady_s"], rel_tol=1e-6)
