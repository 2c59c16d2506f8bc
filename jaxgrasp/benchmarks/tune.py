"""Plan tuning: times :func:`jaxgrasp.kernel.evaluate_planned` under several static plans
(group size, groups per chunk, angle loop, scoring batch, tiles, the fused kernels' tile and
warps) on one cloud and checks that every plan gives identical reason codes.
``python -m jaxgrasp.benchmarks.tune --cloud X.npz``.

Each group size starts from the plan :func:`jaxgrasp.kernel.plan_for` settles on (what
:func:`jaxgrasp.evaluate` would use); the other steps are set with
:func:`jaxgrasp.plans.override`. Times are medians of ``--repeats`` steady-state calls, compile
apart.
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import time


def main(argv=None) -> int:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from .. import kernel, plans
    from ..types import Gripper, ObjectCloud, Search
    from .kernel import bench_cloud

    ap = argparse.ArgumentParser()
    ap.add_argument("--cloud")
    ap.add_argument("--points", type=int, default=8192)
    ap.add_argument("--grippers", type=int, default=1)
    ap.add_argument("--groups", default="16,32")
    ap.add_argument("--gpcs", default="16,64,256")
    ap.add_argument("--batches", default="16,256", help="candidates per scoring batch")
    ap.add_argument("--tiles", default="0", help="points per pass step (0: the plan's own)")
    ap.add_argument("--moment-tiles", default="0", help="points per first-axis and scoring step (0: the plan's own)")
    ap.add_argument("--dynamic", default="", help="dynamic tile loops: 0 or 1 (default: the plan's own)")
    ap.add_argument("--scatter", default="0")
    ap.add_argument("--fused", default="", help="points per step of the fused passes, 0: XLA passes (default: the plan's own)")
    ap.add_argument("--warps", default=str(plans.FUSED_WARPS), help="warps per program of the fused passes")
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    cloud = ObjectCloud.load(a.cloud) if a.cloud else bench_cloud(a.points)
    G = a.grippers
    sp = np.linspace(0.8, 1.2, G) if G > 1 else np.ones(1)
    g = Gripper(0.04 * sp, 0.04 * sp + 0.015, 0.03 * np.ones(G))
    s = Search(angle_step=math.radians(10.0), slice_step=0.002)
    n = cloud.num_points
    idx = np.arange(n, dtype=np.int32)  # the kernel sorts them into groups itself
    print(f"device {jax.devices()[0]}  points {n} unseen {cloud.num_unseen}  G {G} K {s.num_angles}")
    ref = None
    rows = []
    dyn = [bool(int(x)) for x in a.dynamic.split(",")] if a.dynamic else [None]
    ints = lambda v: [int(x) for x in v.split(",")]
    warps = ints(a.warps)
    fused = [(f, w) for f in ints(a.fused) for w in (warps if f else warps[:1])] if a.fused else [(None, None)]
    base = {}
    for group, gpc, B, tile, mtile, dy, sc, (ft, fw) in itertools.product(
        ints(a.groups), ints(a.gpcs), ints(a.batches), ints(a.tiles), ints(a.moment_tiles), dyn,
        [bool(x) for x in ints(a.scatter)], fused,
    ):
        if group not in base:
            base[group] = kernel.plan_for(cloud, g, s, idx, group=group)
        plan = plans.override(base[group], num_grasp_points=n, groups_per_chunk=gpc, score_batch=B,
                              tile=tile or None, moment_tile=mtile or None, dynamic_tiles=dy, scatter_slices=sc,
                              fused_tile=ft, fused_warps=fw)
        M = plan.num_grasp_points
        ii = jnp.asarray(np.concatenate([idx, np.zeros(M - n, np.int32)]))
        mm = jnp.asarray(np.arange(M) < n)
        f = lambda: kernel.evaluate_planned(cloud, g, ii, mm, s, plan)[0]
        t0 = time.perf_counter()
        out = f()
        jax.block_until_ready(out.reason)
        comp = time.perf_counter() - t0
        ts = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(f().reason)
            ts.append(time.perf_counter() - t0)
        med = statistics.median(ts)
        r = np.asarray(out.reason)[:, :n]
        if ref is None:
            ref = r
        same = bool(np.array_equal(r, ref))
        C = G * n * s.num_angles
        rows.append((group, gpc, B, plan.tile, plan.moment_tile, plan.dynamic_tiles, sc,
                     (plan.fused_tile, plan.fused_warps), plan.capacity, comp, med, C / med, same))
        print(f"group {group:3d} gpc {gpc:4d} B {B:4d} tile {plan.tile:5d} moment {plan.moment_tile:5d} "
              f"dynamic {int(plan.dynamic_tiles)} scatter {int(sc)} fused {plan.fused_tile}/{plan.fused_warps} "
              f"P {plan.capacity:5d} Pk {plan.angle_caps()} C {plan.score_capacity}  compile {comp:6.2f} s  "
              f"steady {med * 1e3:8.2f} ms  {C / med / 1e6:7.2f} M cand/s  same {same}", flush=True)
    best = max(rows, key=lambda r: r[11])
    print("best", best)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
