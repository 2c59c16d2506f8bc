"""``jaxgrasp bench``: the batched kernel against the NumPy/SciPy reference, in one run.

Both evaluate the same candidates of one cloud (the synthetic bottle of
:func:`jaxgrasp.synthetic.default_scene`, rendered at a resolution that yields at least
``--points`` object points and subsampled to exactly that many, or ``--cloud``: a saved ``.npz``
cloud or another source of :func:`jaxgrasp.sources.load_object_cloud`):

* kernel: ``evaluate`` on every grasp point (or ``--normals``) x every axis angle x
  ``--grippers`` grippers; compile time (first call) and steady state (median of ``--repeats``
  calls) apart;
* reference: :func:`jaxgrasp.reference.evaluate_candidate` on a random subset of the same
  candidates (``--ref-candidates``), its median time per candidate; the reference is NumPy
  vectorised over the points of one candidate.

Printed: the device, the sizes, compile and steady-state times, candidates/s of each, and the
ratio kernel/reference (candidates per second). The kernel's results on the reference subset are
checked for equal reasons before any figure is printed. Needs jax, numpy and scipy only (runs on
a GPU machine without open3d).
"""

from __future__ import annotations

import math

import numpy as np
import statistics
import time

__all__ = ["add_arguments", "run", "bench_cloud"]


def add_arguments(p) -> None:
    """Options of the kernel benchmark."""
    p.add_argument("--cloud", metavar="SOURCE",
                   help="a saved ObjectCloud .npz (read without open3d), or any source of "
                        "jaxgrasp.sources.load_object_cloud (default: the synthetic bottle of --points)")
    p.add_argument("--points", type=int, default=8192, metavar="N",
                   help="object points of the synthetic cloud (default 8192)")
    from ..commands import add_normals_argument

    add_normals_argument(p, default="every point of the cloud; --quick, --quality: their own count")
    p.add_argument("--angle-step", type=float, default=10.0, metavar="DEG",
                   help="axis increment [deg] (default 10: K = 18)")
    p.add_argument("--grippers", type=int, default=1, metavar="G",
                   help="grippers evaluated as one batch axis (default 1; radii spread +-20 %%)")
    p.add_argument("--r1", type=float, default=0.04, metavar="M", help="inner radius [m] (default 0.04)")
    p.add_argument("--r2", type=float, default=0.055, metavar="M", help="outer radius [m] (default 0.055)")
    p.add_argument("--width", type=float, default=0.03, metavar="M", help="finger width w [m] (default 0.03)")
    p.add_argument("--slice-step", type=float, default=0.002, metavar="M", help="slice step ds [m] (default 0.002)")
    p.add_argument("--repeats", type=int, default=5, metavar="R", help="steady-state repeats (default 5)")
    p.add_argument("--ref-candidates", type=int, default=200, metavar="C",
                   help="candidates timed with the reference (default 200)")
    p.add_argument("--unseen-voxel", type=float, default=0.0, metavar="M",
                   help="voxel-down-sample the unseen points to this size [m] first (default 0: as given)")
    p.add_argument("--json", metavar="PATH", help="also write the results as JSON (atomically)")
    p.add_argument("--save-cloud", metavar="NPZ", help="write the benchmark cloud to NPZ and exit")


def bench_cloud(points: int, seed: int = 0):
    """The synthetic bottle with exactly ``points`` object points (subsampled from a rendering
    dense enough), its unseen points, camera frame [m]."""
    import numpy as np

    from .. import synthetic
    from ..types import ObjectCloud

    scale = 1.0
    while True:
        cam = synthetic.Camera(width=int(320 * scale), height=int(240 * scale))
        cloud, _ = synthetic.bottle(camera=cam)
        if cloud.num_points >= points or scale > 8:
            break
        scale *= math.sqrt(points / max(cloud.num_points, 1)) * 1.05
    rng = np.random.default_rng(seed)
    p, n, u = cloud.valid_points(), cloud.valid_normals(), cloud.valid_unseen()
    keep = np.sort(rng.choice(len(p), size=min(points, len(p)), replace=False))
    return ObjectCloud.create(p[keep], n[keep], u, np.asarray(cloud.camera), _plane(cloud))


def _plane(cloud):
    """The cloud's support plane for :meth:`ObjectCloud.create` (None without one)."""
    return np.asarray(cloud.plane) if cloud.has_plane else None


def workload(args):
    """``(cloud, gripper, search, idx)`` of the kernel benchmarks from their options: the cloud
    (``--cloud`` or the synthetic bottle, unseen points optionally re-voxelised), ``G`` grippers
    with radii spread +-20 %, the search, and ``(M,)`` grasp-point indices."""
    import numpy as np

    from ..sources import load_object_cloud
    from ..types import Gripper, ObjectCloud, Search

    cloud = load_object_cloud(args.cloud).cloud if args.cloud else bench_cloud(args.points)
    if getattr(args, "unseen_voxel", 0) > 0:
        from ..synthetic import voxel_downsample

        cloud = ObjectCloud.create(cloud.valid_points(), cloud.valid_normals(),
                                   voxel_downsample(cloud.valid_unseen(), args.unseen_voxel), np.asarray(cloud.camera),
                                   _plane(cloud))
    G = args.grippers
    spread = np.linspace(0.8, 1.2, G) if G > 1 else np.ones(1)
    grip = Gripper(args.r1 * spread, args.r1 * spread + (args.r2 - args.r1), args.width * np.ones(G))
    search = Search(angle_step=math.radians(args.angle_step), slice_step=args.slice_step)
    n = cloud.num_points
    M = n if args.normals is None else min(args.normals, n)
    idx = np.arange(n) if M == n else np.random.default_rng(1).choice(n, M, replace=False)
    return cloud, grip, search, idx


def time_call(fn, repeats: int):
    """``(first_s, median_s, first_result)``: the first call (compile included) and the median of
    ``repeats`` further calls; ``fn`` must block until its result is ready."""
    t0 = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t0
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times), out


def device_label() -> str:
    """``platform:device_kind xN`` of the first local device and the device count (benchmark
    headers)."""
    import jax

    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', '')} x{jax.device_count()}"


def run(args) -> int:
    import jax
    import numpy as np

    from .. import reference
    from ..files import save_json_atomic
    from ..kernel import evaluate
    cloud, grip, search, idx = workload(args)
    if args.save_cloud:
        cloud.save(args.save_cloud)
        print(f"wrote {args.save_cloud}: {cloud.num_points} points, {cloud.num_unseen} unseen")
        return 0
    G, M, K = grip.shape[0], idx.shape[0], search.num_angles
    n = cloud.num_points
    C = G * M * K

    def call():
        c = evaluate(cloud, grip, search, indices=idx)
        jax.block_until_ready(c.reason)
        return c

    compile_s, steady, cands = time_call(call, args.repeats)
    # Reference on a random subset of the same candidates.
    rng = np.random.default_rng(2)
    picks = rng.choice(C, size=min(args.ref_candidates, C), replace=False)
    P, Nr, U = cloud.valid_points(), cloud.valid_normals(), cloud.valid_unseen()
    reason = np.asarray(cands.reason)
    ref_times, mismatches = [], 0
    for f in picks:
        g, m, k = np.unravel_index(f, (G, M, K))
        r1, r2, w = (float(grip.r1[g]), float(grip.r2[g]), float(grip.w[g]))
        t0 = time.perf_counter()
        res = reference.evaluate_candidate(P, Nr, U, int(idx[m]), int(k), r1, r2, w, search, plane=_plane(cloud))
        ref_times.append(time.perf_counter() - t0)
        mismatches += int(res["reason"] != reason[g, m, k])
    ref_per = statistics.median(ref_times)
    kernel_rate = C / steady
    ref_rate = 1.0 / ref_per
    result = {
        "device": device_label(),
        "points": n,
        "unseen": cloud.num_unseen,
        "grasp_points": M,
        "angles": K,
        "grippers": G,
        "candidates": C,
        "kernel_compile_s": compile_s,
        "kernel_steady_s": steady,
        "kernel_candidates_per_s": kernel_rate,
        "reference_s_per_candidate": ref_per,
        "reference_candidates_per_s": ref_rate,
        "ratio": kernel_rate / ref_rate,
        "reference_checked": len(picks),
        "reason_mismatches": mismatches,
        "feasible": int((reason == 0).sum()),
    }
    print(f"device            {result['device']}")
    print(f"cloud             {n} points, {cloud.num_unseen} unseen; {M} grasp points x {K} angles x {G} gripper(s) = {C} candidates")
    print(f"kernel            compile {compile_s:.2f} s (first call, incl. run); steady {steady * 1e3:.1f} ms (median of {max(1, args.repeats)})")
    print(f"kernel            {kernel_rate:,.0f} candidates/s ({result['feasible']} feasible)")
    print(f"reference         {ref_per * 1e3:.3f} ms/candidate (median of {len(picks)}): {ref_rate:,.0f} candidates/s")
    print(f"ratio             kernel / reference = {result['ratio']:.1f}x (same candidates; reasons differ on {mismatches} of {len(picks)})")
    if args.json:
        save_json_atomic(args.json, result)
    return 0 if mismatches == 0 else 1
