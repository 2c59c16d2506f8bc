"""``jaxgrasp bench --quality --clutter``: grasp one object of a cluttered table without disturbing the others.

``--scenes`` seeded arrangements (:func:`jaxgrasp.objects.scene.make_clutter_scene`) of 3 to 6
development-set objects (:func:`jaxgrasp.objects.scene.clutter_names`; the first is the target,
at the world origin; the others 3-8 cm from their nearest neighbour, some touching), each seen
from ``--views`` seeded views (:func:`jaxgrasp.benchmarks.quality.make_views` of the target, the
benchmark's sensor model). For every view the whole path a user runs:

1. **render** the scene (every object) with the virtual depth camera;
2. **perception** keeps every cluster as an object; the target is the object nearest the point
   a user would click on the true target (:func:`jaxgrasp.sources.target_point`: the middle of
   its pixels in the image taken; ``target=`` a point, as ``jaxgrasp plan --target X,Y,Z``); the
   others, with their unseen parts, and the loose points above the table are obstacles;
3. **kernel** with the obstacles (``hits_neighbour``, ALGORITHM.md 6d), ranking and reachability;
4. **physics with every object present** (:func:`jaxgrasp.sim.verify_many` on the clutter
   scene): the top-1, top-5 and random feasible candidates (as ``--quality``).

**Success in clutter** = the target lifted and held (the ``--quality`` verdict,
:class:`jaxgrasp.sim.Outcome`) **and no other object disturbed** (``Outcome.disturbed``: its centre of mass moved
more than ``verify.knock_distance`` or it tilted more than ``verify.knock_tilt_deg`` between the
start and the end of the hold: the approach, the closing, the lift and the hold; the tugs after
it push the target, which a failed grasp left on the table, into its neighbours, and are not
the grasp's doing). Reported: top-1 success in clutter, top-1 lifts regardless of the neighbours,
the hand or arm touching a neighbour (``Outcome.touched_others``), neighbours disturbed among
the lifts, and the kernel's ``hits_neighbour`` counts. ``--clutter-blind`` runs every case a
second time with the obstacles left out of the kernel (the hand blind to the neighbours, as
before the obstacles existed) for comparison. ``--background wall`` puts a wall behind the table
in every view (:func:`jaxgrasp.benchmarks.quality.wall_of`), rendered and fixed in the physics,
as ``--quality --background wall`` does.
"""

from __future__ import annotations

import statistics
import time
import zlib

import numpy as np

from . import quality as q

__all__ = ["add_arguments", "measure", "run", "totals", "speed", "SCENES", "VIEWS", "COUNT", "SPEED_OBJECTS"]

SCENES = 20  #: default arrangements
VIEWS = 2  #: default views per arrangement
COUNT = (3, 6)  #: objects per arrangement (inclusive range)
SPEED_OBJECTS = 6  #: objects of the speed scene (:func:`speed`)


def add_arguments(p) -> None:
    """Options of the clutter benchmark (with ``--quality``)."""
    p.add_argument("--clutter", action="store_true",
                   help="--quality on seeded cluttered tables (3-6 objects): success = the target lifted and no "
                        "other object disturbed")
    p.add_argument("--scenes", type=int, default=None, metavar="N",
                   help=f"--clutter: arrangements (default {SCENES}; --quick: 2)")
    p.add_argument("--clutter-blind", action="store_true",
                   help="--clutter: also run every case with the obstacles left out of the kernel, for comparison")


def arrangements(count: int, seed: int, pool=None) -> list[tuple[list[str], int]]:
    """``count`` seeded ``(names, scene_seed)`` pairs: 3-6 objects each (the first the target),
    drawn from ``pool`` (object names; None: the development set)."""
    from ..objects.scene import clutter_names

    rng = np.random.default_rng([int(seed), 7])
    out = []
    for s in range(count):
        n = int(rng.integers(COUNT[0], COUNT[1] + 1))
        scene_seed = int(rng.integers(0, 2**31 - 1))
        out.append((list(clutter_names(n, scene_seed, pool)), scene_seed))
    return out


def _finish(case: dict) -> dict:
    """:func:`jaxgrasp.benchmarks.quality._finish_case` plus the clutter verdicts of the top-1."""
    case = q._finish_case(case)
    if case["status"] != "ok":
        case["top1_clutter_success"] = False
        return case
    eps = case["episodes"]
    first = eps[str(case["picks"]["top"][0])]
    case["top1_disturbed"] = bool(first.get("disturbed", False))
    case["top1_touched_others"] = bool(first.get("touched_others", False))
    case["top1_arm_touched_others"] = bool(first.get("arm_touched_others", False))
    case["top1_clutter_success"] = bool(first["success"]) and not case["top1_disturbed"]
    for sel, idx in case["picks"].items():
        outs = [eps[str(i)] for i in idx]
        case[sel]["clutter_success"] = sum(bool(o["success"]) and not o.get("disturbed", False) for o in outs)
    return case


def totals(cases: list[dict]) -> dict:
    """Clutter totals: ``top1`` (success in clutter: lifted and nothing disturbed), ``top1_lifted``
    (the target lifted, neighbours regardless), ``touched_others``, ``arm_touched_others`` (the
    UR5's links, not the hand) and ``disturbed`` (among the top-1 episodes),
    ``disturbed_in_lifts`` (neighbours disturbed among the top-1 lifts),
    ``top`` / ``random`` (episodes, success in clutter), each with a 95 % Wilson interval; and the
    kernel's ``hits_neighbour`` count."""
    planned = [c for c in cases if c["status"] == "ok"]
    n = len(cases)

    def rate(k, m):
        return {"success": int(k), "n": int(m), "rate": k / m if m else float("nan"), "ci95": q.wilson(int(k), int(m))}

    lifted = [c for c in planned if c.get("top1_success")]
    out = {
        "cases": n, "cases_planned": len(planned),
        "case_failures": {k: sum(c["status"] == k for c in cases) for k in q.CASE_FAILURES},
        "top1": rate(sum(bool(c.get("top1_clutter_success")) for c in cases), n),
        "top1_lifted": rate(len(lifted), n),
        "touched_others": rate(sum(bool(c.get("top1_touched_others")) for c in planned), len(planned)),
        "arm_touched_others": rate(sum(bool(c.get("top1_arm_touched_others")) for c in planned), len(planned)),
        "disturbed": rate(sum(bool(c.get("top1_disturbed")) for c in planned), len(planned)),
        "disturbed_in_lifts": rate(sum(bool(c.get("top1_disturbed")) for c in lifted), len(lifted)),
        "hits_neighbour": int(sum(c.get("reasons_kernel", {}).get("hits_neighbour", 0) for c in planned)),
        "objects_per_scene": float(statistics.mean(c["objects"] for c in cases)) if cases else float("nan"),
    }
    for sel in ("top", "random"):
        k = sum(c[sel]["clutter_success"] for c in planned)
        m = sum(c[sel]["n"] for c in planned)
        out[sel] = rate(k, m)
    return out


def measure(cfg, scenes: int = SCENES, views: int = VIEWS, normals=None, seed: int = 0, backend=None,
            obstacles: bool = True, pad=(256, 256), on_scene=None, pool=None, background: str = "none") -> dict:
    """Run the benchmark; returns the JSON-ready result (``cases``, ``totals``, ``timings``).
    ``obstacles=False``: the kernel blind to the neighbours. ``on_scene(index, names, cases)`` is
    called after each arrangement. ``pool``: the object names the tables are drawn from (None:
    the development set; e.g. :func:`jaxgrasp.objects.heldout.heldout_names`). ``background``:
    ``"wall"`` puts the view's wall behind the table (:func:`jaxgrasp.benchmarks.quality.wall_of`)."""
    from ..objects.scene import make_clutter_scene, with_wall
    from ..perception.camera import render
    from ..sources import target_point

    backend = backend or cfg.verify.backend
    timing = {"perception_s": 0.0, "reach_s": 0.0, "kernel_compiles": 0, "kernel_compile_s": 0.0, "kernel_steady_s": [],
              "physics_plan_s": 0.0, "physics_compile_s": 0.0, "physics_sim_s": 0.0, "physics_calls": 0,
              "episodes_simulated": 0, "steps_simulated": 0, "fallbacks": [], "physics_wall_s": 0.0}
    cases: list[dict] = []
    t_start = time.perf_counter()
    for s, (names, scene_seed) in enumerate(arrangements(scenes, seed, pool)):
        rng = np.random.default_rng([int(seed), zlib.crc32(names[0].encode()), s, 2])
        mine = []
        for j, view in enumerate(q.make_views(names[0], views, seed + 1000 * (s + 1), cfg.camera)):
            intr, v, noise = q.view_config(cfg, view)
            scene = make_clutter_scene(names, scene_seed, view=v, intrinsics=intr)
            if background == "wall":
                scene = with_wall(scene, *q.wall_of(view))
            t0 = time.perf_counter()
            image = render(scene, noise)  # once: the target is named in it, and perception reads it
            timing["perception_s"] += time.perf_counter() - t0  # (render + pipeline, as before)
            case = q.plan_scene(scene, view, noise, cfg, normals, rng, timing, pad,
                                target=target_point(scene, rendering=image), obstacles=obstacles, rendering=image)
            case.update(view_index=j, scene_index=s, scene_seed=scene_seed, names=list(names), objects=len(names))
            mine.append(case)
        t0 = time.perf_counter()
        q._simulate_object(mine, cfg, backend, timing)
        timing["physics_wall_s"] += time.perf_counter() - t0
        mine = [_finish(c) for c in mine]
        cases.extend(mine)
        if on_scene:
            on_scene(s, names, mine)
    steady = timing.pop("kernel_steady_s")
    timing["kernel_steady_total_s"] = float(sum(steady))
    timing["kernel_steady_median_s"] = float(statistics.median(steady)) if steady else float("nan")
    timing["kernel_calls"] = len(steady)
    timing["total_s"] = time.perf_counter() - t_start
    return {"cases": cases, "totals": totals(cases), "timings": timing, "backend": backend, "obstacles": bool(obstacles)}


def speed(cfg, normals, seed: int = 0, repeats: int = 3) -> dict:
    """Kernel time of every object of a :data:`SPEED_OBJECTS`-object table planned in ONE call
    (:func:`jaxgrasp.kernel.evaluate_objects`, each object against the others) against the single
    largest object alone (:func:`jaxgrasp.kernel.evaluate`, its obstacles too), same grasp points
    per object (``normals``, None: every point), each object padded to its own size bucket (as
    :func:`jaxgrasp.kernel.evaluate_objects` groups them): compile (first call minus steady) and
    steady state (median of ``repeats``) apart, and their ratio."""

    from ..kernel import evaluate, evaluate_objects
    from ..neighbours import Obstacles
    from ..objects.scene import clutter_names, make_clutter_scene
    from ..perception import cloud_from_scene
    from ..planner import coarse_padding
    from ..sources import grasp_indices
    from .sweep import _timed

    names = clutter_names(SPEED_OBJECTS, seed)
    intr, view, noise = cfg.camera.native()
    res = cloud_from_scene(make_clutter_scene(names, seed, view=view, intrinsics=intr), noise, cfg.preprocess,
                           cfg.unseen)
    clouds = res.object_clouds(cfg.preprocess.min_points)
    ids = list(clouds)
    obstacles = []
    for i in ids:
        pts, pid = res.obstacles_for(i)
        obstacles.append(Obstacles.create(pts, pid) if len(pts) else None)
    padded = [coarse_padding(clouds[i]) for i in ids]  # each object its own size (evaluate_objects groups them)
    indices = [grasp_indices(c, normals) for c in padded]
    g, search = cfg.gripper_value(), cfg.search_value()
    big = int(np.argmax([c.num_points for c in padded]))

    def timed(fn):
        first_s, steady, _ = _timed(fn, repeats)
        return max(0.0, first_s - steady), float(steady)

    one = timed(lambda: evaluate(padded[big], g, search, indices[big], obstacles=obstacles[big]).reason)
    every = timed(lambda: [c.reason for c in evaluate_objects(padded, g, search, indices, obstacles=obstacles)])
    m = [int(len(i)) if i is not None else c.num_points for i, c in zip(indices, padded)]
    return {"objects": len(ids), "names": list(names), "points": [c.num_points for c in padded],
            "padded": [[int(c.points.shape[0]), int(c.unseen.shape[0])] for c in padded], "grasp_points": m, "angles": search.num_angles,
            "largest": {"index": big, "compile_s": one[0], "steady_s": one[1]},
            "all": {"compile_s": every[0], "steady_s": every[1]}, "ratio": every[1] / one[1]}


def _pct(x) -> str:
    return "n/a" if not np.isfinite(x) else f"{100 * x:.1f} %"


def _line(label: str, s: dict, what: str = "") -> str:
    return (f"  {label:<26} {s['success']:>4}/{s['n']:<4} = {_pct(s['rate']):>7} "
            f"[{100 * s['ci95'][0]:.0f}-{100 * s['ci95'][1]:.0f} %] {what}")


def _print_totals(r: dict, title: str) -> None:
    t = r["totals"]
    print(f"{title}: {t['cases']} cases ({t['cases_planned']} planned; "
          + ", ".join(f"{k} {v}" for k, v in t["case_failures"].items()) + f"; {t['objects_per_scene']:.1f} objects "
          "per scene); 95 % Wilson intervals:")
    print(_line("top-1 success in clutter", t["top1"], "(target lifted and held, no neighbour disturbed)"))
    print(_line("top-1 target lifted", t["top1_lifted"], "(neighbours regardless)"))
    print(_line("top-1 touched a neighbour", t["touched_others"], "(of planned cases: hand or arm contact)"))
    print(_line("  of which the arm", t["arm_touched_others"], "(of planned cases: the UR5's links, not the hand)"))
    print(_line("top-1 disturbed a neighbour", t["disturbed"], "(of planned cases)"))
    print(_line("neighbours disturbed", t["disturbed_in_lifts"], "(of the top-1 lifts)"))
    print(_line(f"top-{q.TOP} success in clutter", t["top"], "(episodes)"))
    print(_line("random feas. in clutter", t["random"], "(episodes)"))
    print(f"  kernel: {t['hits_neighbour']} candidates rejected as hits_neighbour")


def _row(s: int, names: list, cases: list) -> str:
    cells = []
    for c in cases:
        if c["status"] != "ok":
            cells.append(q._SHORT.get(c["top1"], c["top1"]))
        else:
            tag = "OK" if c["top1_clutter_success"] else c["top1"]
            if c.get("top1_disturbed"):
                tag += "+disturbed"
            cells.append(tag)
    return f"{s:>3} {names[0]:<20} {len(names)} objects  " + "  ".join(f"{x:<24}" for x in cells)


def run(args) -> int:
    """``jaxgrasp bench --quality --clutter`` entry point."""
    from ..config import load_config
    from ..errors import InputError
    from ..files import save_json_atomic

    quick = bool(getattr(args, "quick", False))
    presets = list(getattr(args, "preset", None) or [])
    cfg = load_config(*presets, overrides=q._noise_overrides(presets) + list(getattr(args, "overrides", None) or []))
    scenes = getattr(args, "scenes", None)
    scenes = int(scenes if scenes is not None else (2 if quick else SCENES))
    views = getattr(args, "views", None)
    views = int(views if views is not None else (1 if quick else VIEWS))
    if scenes < 1:
        raise InputError(f"--scenes: must be >= 1, got {scenes}")
    if views < 1:
        raise InputError(f"--views: must be >= 1 with --clutter, got {views}")
    normals = getattr(args, "normals", None) or (q.QUICK_NORMALS if quick else cfg.search.num_normals)
    normals = None if normals is None else int(normals)
    backend = getattr(args, "verify_backend", None) or cfg.verify.backend
    seed = int(getattr(args, "seed", 0) or 0)
    pad = q.QUICK_PAD if quick else (256, 256)
    ep = cfg.verify.episode()
    pool = q.object_names_arg(args.objects) if getattr(args, "objects", None) else None
    if pool is not None:
        from ..objects.scene import clutter_names

        clutter_names(COUNT[1], 0, pool)  # unknown names or too few of them fail before any work
    print(f"clutter benchmark: {scenes} arrangements of {COUNT[0]}-{COUNT[1]} objects x {views} views = "
          f"{scenes * views} cases; grasp points per case: {normals or 'every point'}; seed {seed}; objects from "
          + ("the development set" if pool is None else f"{len(pool)} given ({pool[0]} ... {pool[-1]})"))
    background = getattr(args, "background", None) or "none"
    if background not in ("none", "wall"):
        raise InputError(f"--background: must be none or wall, got {background!r}")
    if background == "wall":
        print(f"background: a fixed wall 2 m wide behind the table in every view (rendered and in the physics), "
              f"{q.WALL_BEYOND[0]:g}-{q.WALL_BEYOND[1]:g} m behind the target, {q.WALL_TOP[0]:g}-{q.WALL_TOP[1]:g} m "
              "above the table (seeded per view)")
    print(f"device: {q._device(backend, cfg.verify.threads or None)}; physics backend {backend}; success = target "
          f"lifted and held and no other object moved > {ep.knock_distance * 100:g} cm or tilted > "
          f"{ep.knock_tilt_deg:g} deg")
    result = {}
    modes = [("with obstacles", True)] + ([("blind to the neighbours", False)] if getattr(args, "clutter_blind", False)
                                          else [])
    for title, use in modes:
        print(f"-- {title}")
        r = measure(cfg, scenes, views, normals, seed, backend, use, pad,
                    on_scene=lambda s, names, cases: print(_row(s, names, cases), flush=True), pool=pool,
                    background=background)
        _print_totals(r, f"totals ({title})")
        tm = r["timings"]
        print(f"time [s]: perception {tm['perception_s']:.1f}; kernel: {tm['kernel_compiles']} compile(s) "
              f"{tm['kernel_compile_s']:.1f}, steady {tm['kernel_steady_total_s']:.1f} over {tm['kernel_calls']} calls "
              f"(median {tm['kernel_steady_median_s'] * 1e3:.0f} ms); physics wall {tm['physics_wall_s']:.1f} "
              f"({tm['episodes_simulated']} episodes); total {tm['total_s']:.1f}")
        result["blind" if not use else "obstacles"] = r
    sp = speed(cfg, normals, seed)
    print(f"speed: a {sp['objects']}-object table ({', '.join(sp['names'])}; object points {sp['points']}, padded "
          f"(points, unseen) {[tuple(p) for p in sp['padded']]}; grasp points {sp['grasp_points']} x {sp['angles']} angles): "
          f"every object in one call {sp['all']['steady_s'] * 1e3:.0f} ms steady (compile {sp['all']['compile_s']:.1f} s), "
          f"the largest alone {sp['largest']['steady_s'] * 1e3:.0f} ms (compile {sp['largest']['compile_s']:.1f} s): "
          f"ratio {sp['ratio']:.2f} (target <= 2)")
    result["speed"] = sp
    result.update({"benchmark": "quality-clutter", "device": q._device(backend, cfg.verify.threads or None),
                   "config_sources": [str(s) for s in cfg.sources], "scenes": scenes, "views": views,
                   "normals": normals, "seed": seed, "git_commit": q._commit(), "pool": pool, "background": background,
                   "thresholds": {"knock_distance_m": ep.knock_distance, "knock_tilt_deg": ep.knock_tilt_deg}})
    out = getattr(args, "json", None)
    if out:
        print(f"wrote {save_json_atomic(out, result)}")
    return 0
