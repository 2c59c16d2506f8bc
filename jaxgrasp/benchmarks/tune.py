"""Plan tuning: times :func:`jaxgrasp.kernel.evaluate_planned` under several static plans
(group size, groups per chunk, angle loop, scoring batch, the fused kernels' tile and warps) on
one cloud and checks that every plan gives identical results. ``python -m jaxgrasp.benchmarks.tune --cloud X.npz``.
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

    from .. import kernel as K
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
    ap.add_argument("--dynamic", default="", help="dynamic tile loops: 0 or 1 (default: the plan's own)")
    ap.add_argument("--scatter", default="0")
    ap.add_argument("--fused", default="", help="points per step of the fused passes, 0: XLA passes (default: the plan's own)")
    ap.add_argument("--warps", default="2", help="warps per program of the fused passes")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ablate", action="store_true",
                    help="also time the kernel with parts removed (profiling aid; results then differ)")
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
    for group, gpc, B, tile, dy, sc, fu in itertools.product(
        ints(a.groups), ints(a.gpcs), ints(a.batches), ints(a.tiles), dyn,
        [bool(x) for x in ints(a.scatter)], fused,
    ):
        base = _base_plan(cloud, g, s, idx, group)
        plan = _variant(base, gpc=gpc, B=B, tile=tile, dynamic=dy, scatter=sc, fused=fu)
        ii, mm = K._pad_to(idx, np.ones(n, bool), plan.chunk)
        plan = plan._replace(num_grasp_points=ii.shape[0])
        ii, mm = jnp.asarray(ii), jnp.asarray(mm)
        f = lambda: K.evaluate_planned(cloud, g, ii, mm, s, plan)[0]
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
        rows.append((group, gpc, B, plan.tile, plan.dynamic_tiles, sc, (plan.fused_tile, plan.fused_warps),
                     plan.capacity, comp, med, C / med, same))
        print(f"group {group:3d} gpc {gpc:4d} B {B:4d} tile {plan.tile:5d} dynamic {int(plan.dynamic_tiles)} scatter {int(sc)} "
              f"fused {plan.fused_tile}/{plan.fused_warps} "
              f"P {plan.capacity:5d} Pk {plan.angle_caps()} C {plan.score_capacity}  compile {comp:6.2f} s  "
              f"steady {med * 1e3:8.2f} ms  {C / med / 1e6:7.2f} M cand/s  same {same}", flush=True)
    best = max(rows, key=lambda r: r[10])
    print("best", best)
    if a.ablate:
        _ablate(cloud, g, s, idx, best, a.repeats)
    return 0


def _base_plan(cloud, g, s, idx, group):
    """The plan :func:`jaxgrasp.kernel.evaluate` would settle on for groups of ``group``: sized
    from the counts, then (per-angle lists, survivors) from what a first call needed."""
    import jax.numpy as jnp
    import numpy as np

    from .. import kernel as K

    n = idx.shape[0]
    cnt = K._both_counts(cloud, g, s, idx, np.ones(n, bool), group).max(axis=0)
    plan = K.plan_sizes(cloud, g, s, K._round_up(n, group), int(cnt[0]), group, max_inner=int(cnt[1]))
    ii, mm = K._pad_to(idx, np.ones(n, bool), plan.chunk)
    need = [int(x) for x in np.asarray(K.evaluate_planned(cloud, g, jnp.asarray(ii), jnp.asarray(mm), s, plan)[1])]
    head = lambda x: int(math.ceil(x * K._HEADROOM))
    return K.plan_sizes(cloud, g, s, K._round_up(n, group), head(need[0]), group, max_inner=head(need[1]),
                        max_angle=(head(need[2]), head(need[3])), max_survivors=head(need[4]))


def _variant(base, *, gpc, B, tile, dynamic, scatter, fused=(None, None)):
    """``base`` with other step sizes (a tile of 0 keeps the plan's own; capacities are rounded
    up to multiples of the tile, the survivor capacity to a multiple of the batch; ``fused``:
    ``(points per step, warps)`` of the fused passes, None: the plan's own)."""
    from .. import kernel as K

    tile = tile or base.tile
    ft = base.fused_tile if fused[0] is None else fused[0]
    fw = base.fused_warps if fused[1] is None else fused[1]
    step = max(tile, base.moment_tile, ft)
    cap = K._round_up(base.capacity, step)
    cap_in = min(K._round_up(base.inner_capacity, step), cap)
    Pk, Pk_in = base.angle_caps()
    Pk = min(K._round_up(Pk, step), cap)
    Pk_in = min(K._round_up(Pk_in, step), Pk, cap_in)
    dyn = base.dynamic_tiles if dynamic is None else dynamic
    # Survivors: a static capacity where the base plan has one (GPU), else a loop (CPU).
    C = K._round_up(base.score_capacity, B) if base.score_capacity else 0
    return base._replace(groups_per_chunk=gpc, score_batch=B, tile=tile, capacity=cap, inner_capacity=cap_in,
                         dynamic_tiles=dyn, scatter_slices=scatter, angle_capacity=Pk,
                         angle_inner_capacity=Pk_in, score_capacity=C, fused_tile=ft, fused_warps=fw)


def _ablate(cloud, g, s, idx, best, repeats):
    """Time the best plan with the scoring pass, then the collision pass, then the centre pass
    replaced by stubs (the differences are what each pass costs)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from .. import kernel as K

    from .. import fused

    group, gpc, B, tile, dy, sc, fu = best[:7]
    n = idx.shape[0]
    plan = _variant(_base_plan(cloud, g, s, idx, group), gpc=gpc, B=B, tile=tile, dynamic=dy, scatter=sc, fused=fu)
    ii, mm = K._pad_to(idx, np.ones(n, bool), plan.chunk)
    plan = plan._replace(num_grasp_points=ii.shape[0])
    ii, mm = jnp.asarray(ii), jnp.asarray(mm)
    orig = K._score, K._collision_part, K._centre_part, fused.passes, K._first_axis

    def timed(label):
        # A new function each time: jit's cache is keyed on the function, and the stubs are
        # only seen when it is traced again.
        f = jax.jit(lambda c, gr, i, m: K._evaluate_body(c, gr, i, m, s, plan))
        jax.block_until_ready(f(cloud, g, ii, mm)[0].reason)
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(f(cloud, g, ii, mm)[0].reason)
            ts.append(time.perf_counter() - t0)
        print(f"ablate {label:<40} {statistics.median(ts) * 1e3:8.2f} ms", flush=True)

    try:
        timed("full")
        K._score = lambda to_score, z, *rest, **kw: (z, to_score, to_score.astype(jnp.int32), z, jnp.int32(0))
        timed("no scoring")
        if plan.fused_tile:
            def stub(kb, counts, px, py, pz, flags, frame, *rest, **kw):
                z = frame[:, :, :, 0] + px[0] + kb[0, 0, 0] + counts[0, 0, 0]
                return z, z.astype(jnp.int32)

            fused.passes = stub
            timed("no scoring, no fused passes")
        else:
            K._collision_part = lambda x, v, q, n, u, *rest: (x[0, 0] * u[0]).astype(jnp.int32)
            timed("no scoring, no collision pass")
            K._centre_part = lambda x, inc, q, n, u, *rest: x[0, 0] * u[0]
            timed("gather, first axis, angle lists only")
        K._first_axis = lambda moments, n: jnp.roll(n, 1) * (1 + 0 * moments[0])
        timed("... and no eigh (first axis)")
    finally:
        K._score, K._collision_part, K._centre_part, fused.passes, K._first_axis = orig


if __name__ == "__main__":
    raise SystemExit(main())
