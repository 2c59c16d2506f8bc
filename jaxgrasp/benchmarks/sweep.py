"""``jaxgrasp bench --sweep``: a 64-gripper sweep against 64 times one gripper, in one run.

Measured on one cloud (a library object through the virtual camera and the perception
pipeline), at one increment, on the same grasp points:

* **sweep**: ``evaluate`` with the 64 grippers of ``configs/sweeps/bench64.yaml`` as the G axis;
  compile (first call) and steady state (median of ``repeats`` calls) apart.
* **one gripper**: ``evaluate`` with one gripper (the sweep's Lacquey Fetch-sized member);
  compile and steady-state median apart. ``64 x`` its median is the cost of looping.
* **loop**: the 64 grippers one call each, as a user's loop would run them (second pass, so
  compiled; the first pass's compile count is reported: single calls of different sizes may
  compile more than once).

Reported: device, sizes (points, unseen, grasp points, K, candidates), medians, candidates/s, and
the ratio ``sweep / (64 x one)`` (target: <= 1; below 1 means the batch axis is cheaper per
gripper than separate calls).
"""

from __future__ import annotations

import statistics
import time

__all__ = ["add_arguments", "run", "measure"]


def add_arguments(p) -> None:
    """Options of the sweep benchmark (for ``jaxgrasp bench``)."""
    p.add_argument("--sweep-object", default="spray_bottle", metavar="NAME",
                   help="library object for the sweep benchmark (default spray_bottle)")
    p.add_argument("--sweep-normals", type=int, default=32, metavar="N",
                   help="grasp points of the sweep benchmark (default 32)")
    p.add_argument("--sweep-angle-step", type=float, default=10.0, metavar="DEG",
                   help="axis increment [deg] of the sweep benchmark (default 10)")
    p.add_argument("--sweep-repeats", type=int, default=3, metavar="R",
                   help="steady-state repeats (median reported; default 3)")
    p.add_argument("--sweep-json", metavar="PATH", help="also write the results as JSON")


def _timed(fn, repeats: int):
    import jax

    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times), times


def measure(object_name: str = "spray_bottle", normals: int = 32, angle_step_deg: float = 10.0,
            repeats: int = 3, progress=None) -> dict:
    """Run the benchmark; returns a JSON-ready dict (seconds)."""
    import jax
    import numpy as np

    from ..config import load_config
    from ..kernel import evaluate
    from ..sources import grasp_indices, load_object_cloud
    from ..sweep import count_compiles

    got = load_object_cloud(f"object:{object_name}", load_config())
    cloud, label = got.cloud, got.label
    cfg = load_config("sweeps/bench64")
    grippers = cfg.sweep.grippers()
    G = grippers.shape[0]
    search = cfg.search_value(angle_step_deg)
    idx = grasp_indices(cloud, normals)
    r1 = np.asarray(grippers.r1)
    one = int(np.argmin(np.abs(r1 - 0.04) + np.abs(np.asarray(grippers.w) - 0.05)))
    single = grippers[one]

    step = 0
    total = 4

    def tick(msg):
        nonlocal step
        step += 1
        if progress:
            progress(step, total, msg)

    with count_compiles() as c_sweep:
        s_first, s_med, s_all = _timed(lambda: evaluate(cloud, grippers, search, idx), repeats)
    tick(f"sweep of {G}: {s_med:.3f} s")
    with count_compiles() as c_one:
        o_first, o_med, o_all = _timed(lambda: evaluate(cloud, single, search, idx), repeats)
    tick(f"one gripper: {o_med:.3f} s")
    with count_compiles() as c_loop:
        t0 = time.perf_counter()
        for g in range(G):
            jax.block_until_ready(evaluate(cloud, grippers[g], search, idx).reason)
        loop_first = time.perf_counter() - t0
    tick(f"loop, first pass: {loop_first:.2f} s, {c_loop.count} compiles")
    t0 = time.perf_counter()
    for g in range(G):
        jax.block_until_ready(evaluate(cloud, grippers[g], search, idx).reason)
    loop_steady = time.perf_counter() - t0
    tick(f"loop, steady: {loop_steady:.2f} s")

    K = search.num_angles
    M = int(idx.size)
    dev = jax.devices()[0]
    return {
        "device": f"{dev.platform} ({getattr(dev, 'device_kind', '')})", "jax": jax.__version__,
        "object": label, "points": cloud.num_points, "unseen": cloud.num_unseen,
        "grasp_points": M, "num_angles": K, "grippers": G,
        "candidates_sweep": G * M * K, "candidates_one": M * K,
        "one_gripper_m": [float(np.asarray(getattr(single, k))) for k in ("r1", "r2", "w")],
        "sweep_compile_s": s_first - s_med, "sweep_first_call_s": s_first, "sweep_median_s": s_med,
        "sweep_compiles": c_sweep.count,
        "one_compile_s": o_first - o_med, "one_first_call_s": o_first, "one_median_s": o_med,
        "one_compiles": c_one.count,
        "64x_one_s": G * o_med,
        "loop_first_pass_s": loop_first, "loop_first_pass_compiles": c_loop.count,
        "loop_steady_s": loop_steady,
        "ratio_sweep_over_64x_one": s_med / (G * o_med),
        "ratio_sweep_over_loop": s_med / loop_steady,
        "sweep_candidates_per_s": G * M * K / s_med, "one_candidates_per_s": M * K / o_med,
        "repeats": repeats,
    }


def run(args) -> int:
    """Print the benchmark table (and write JSON with ``--sweep-json``)."""
    from ..commands import progress_bar

    r = measure(getattr(args, "sweep_object", "spray_bottle"), getattr(args, "sweep_normals", 32),
                getattr(args, "sweep_angle_step", 10.0), getattr(args, "sweep_repeats", 3),
                progress=progress_bar("bench --sweep", enabled=not getattr(args, "quiet", False)))
    print(f"sweep benchmark on {r['device']}, jax {r['jax']}")
    print(f"  cloud: {r['object']}, {r['points']} points, {r['unseen']} unseen; {r['grasp_points']} grasp "
          f"points x K={r['num_angles']} axes")
    print(f"  {'':<26}{'compile s':>10}{'median s':>10}{'candidates/s':>14}")
    print(f"  {'sweep of %d grippers' % r['grippers']:<26}{r['sweep_compile_s']:>10.2f}{r['sweep_median_s']:>10.3f}"
          f"{r['sweep_candidates_per_s']:>14.3g}   ({r['sweep_compiles']} compile)")
    print(f"  {'one gripper':<26}{r['one_compile_s']:>10.2f}{r['one_median_s']:>10.3f}{r['one_candidates_per_s']:>14.3g}")
    print(f"  {'64 x one gripper':<26}{'':>10}{r['64x_one_s']:>10.3f}")
    print(f"  {'loop of 64 calls':<26}{'':>10}{r['loop_steady_s']:>10.3f}   (first pass "
          f"{r['loop_first_pass_s']:.2f} s, {r['loop_first_pass_compiles']} compiles)")
    print(f"  ratio sweep / (64 x one) = {r['ratio_sweep_over_64x_one']:.3f}; sweep / loop = "
          f"{r['ratio_sweep_over_loop']:.3f}  (target <= 1)")
    path = getattr(args, "sweep_json", None)
    if path:
        from ..files import save_json_atomic

        save_json_atomic(path, r)
        print(f"  wrote {path}")
    return 0
