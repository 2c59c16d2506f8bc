"""``jaxgrasp bench --devices all``: candidates/s per number of local devices.

The grasp-point axis is sharded over the first 1, 2, 4, ... local devices (``jax.sharding`` Mesh,
``shard_map``; see :func:`jaxgrasp.kernel.evaluate_sharded`); each count is compiled once, then
timed (median of ``--repeats``). Results are checked identical to the one-device run. Prints the
device kind, sizes, compile and steady-state time per count, candidates/s and the scaling
efficiency ``rate(n) / (n * rate(1))``. On a CPU, start with
``XLA_FLAGS=--xla_force_host_platform_device_count=N`` to split the host into N devices.
"""

from __future__ import annotations



def run(args) -> int:
    import jax
    import numpy as np

    from ..errors import InputError
    from ..files import save_json_atomic
    from ..kernel import evaluate
    from .kernel import device_label, time_call, workload

    if args.devices != "all":
        raise InputError(f"--devices: only 'all' is supported (every local device count), got {args.devices!r}")
    total = jax.local_device_count()
    counts = [1]
    while counts[-1] * 2 <= total:
        counts.append(counts[-1] * 2)
    if counts[-1] != total:
        counts.append(total)
    cloud, grip, search, idx = workload(args)
    n, M, G = cloud.num_points, idx.shape[0], grip.shape[0]
    C = G * M * search.num_angles
    print(f"device {device_label()}; cloud {n} points, {cloud.num_unseen} unseen; {M} grasp points x "
          f"{search.num_angles} angles x {G} gripper(s) = {C} candidates")
    rows, ref = [], None
    for d in counts:
        def call():
            c = evaluate(cloud, grip, search, indices=idx, devices=d)
            jax.block_until_ready(c.reason)
            return c

        comp, med, out = time_call(call, args.repeats)
        r = np.asarray(out.reason)
        ref = r if ref is None else ref
        same = bool(np.array_equal(r, ref))
        rate = C / med
        eff = rate / (d * rows[0]["candidates_per_s"]) if rows else 1.0
        rows.append({"devices": d, "compile_s": comp, "steady_s": med, "candidates_per_s": rate,
                     "efficiency": eff, "identical": same})
        print(f"  {d:>2} device(s): compile {comp:7.2f} s  steady {med * 1e3:9.1f} ms  "
              f"{rate:14,.0f} candidates/s  efficiency {eff:5.2f}  identical {same}", flush=True)
    if getattr(args, "json", None):
        save_json_atomic(args.json, {"device": device_label(), "candidates": C, "rows": rows})
    return 0 if all(r["identical"] for r in rows) else 1
