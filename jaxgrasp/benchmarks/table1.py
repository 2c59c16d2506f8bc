"""``jaxgrasp bench --table1``: the paper's Table I setting on the five library objects.

Lei & Wisse (ICMV 2016), Table I: points of each object's partial cloud and the seconds to search
**one** normal with all axis angles (1.19 to 2.07 s on the authors' 2016 machine). Here, per object:

1. the virtual camera (640x480, 525 px focal length, Kinect-like noise: ``sigma = 0.0015 z^2`` m,
   dropout beyond 80 deg incidence) renders the object on a table from the view in :data:`VIEWS`;
   the depth image is written as a 16-bit PNG with its sidecar JSON;
2. **pipeline from file**: read the PNG, preprocess (2 mm voxels), unseen part -> ObjectCloud;
3. **one normal**, all axis angles (K = 18 at 10 deg), and **1000 normals** (an evenly strided
   subsample) at 10 deg, with the preset's gripper (Lacquey Fetch by default).

Compile time (the first call of a new shape) is reported apart from the steady state, the median
of ``--repeats`` calls. Target: pipeline + 1000 normals under 1 s on a 2-core CPU.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from pathlib import Path

__all__ = ["VIEWS", "PAPER", "CAMERA", "measure_object", "run"]

#: Per object: (distance [m], elevation [deg], azimuth [deg]) of the Table I camera. Chosen so that
#: each object shows one connected surface and a point count near the paper's (the drill from the
#: side: seen from above its handle hides under the motor housing and the cloud splits in two).
VIEWS = {
    "spray_bottle": (0.6, 45.0, -60.0),
    "electric_drill": (0.9, 30.0, -90.0),
    "table_tennis_racket": (0.7, 45.0, -90.0),
    "toy_gun": (0.6, 35.0, -45.0),
    "water_bottle": (0.5, 30.0, -90.0),
}

#: The paper's Table I: object -> (points, seconds for one normal with all axis angles).
PAPER = {
    "spray_bottle": (8297, 2.068),
    "electric_drill": (7400, 1.515),
    "table_tennis_racket": (6274, 1.353),
    "toy_gun": (4183, 1.194),
    "water_bottle": (6874, 1.498),
}

#: Overrides of the Table I camera (a Kinect-v1-like sensor) and preprocessing.
CAMERA = [
    "camera.width=640", "camera.height=480", "camera.fx=525.0", "camera.fy=525.0",
    "camera.noise.sigma_b=0.0015", "camera.noise.dropout_start_deg=80.0", "camera.noise.dropout_end_deg=80.0",
    "preprocess.voxel_size=0.002",
]


def _timed(fn, repeats: int):
    """``(first_call_seconds, median_of_repeats_seconds, result)``."""
    t = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t
    times = []
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return first, statistics.median(times), out


def measure_object(name: str, cfg, folder: Path, repeats: int = 3, normals: int = 1000) -> dict:
    """Render, write, read back and plan on object ``name``; returns the measured row."""
    import dataclasses

    import jax

    from ..kernel import evaluate
    from ..objects import get_object, make_scene
    from ..perception import cloud_from_file, render, write_depth
    from ..sources import grasp_indices

    intr, view, noise = cfg.camera.native()
    pre, unseen = cfg.preprocess, cfg.unseen
    d, el, az = VIEWS.get(name, (view.distance, view.elevation_deg, view.azimuth_deg))
    view = dataclasses.replace(view, distance=d, elevation_deg=el, azimuth_deg=az)
    scene = make_scene(get_object(name), view, intr)
    rendering = render(scene, noise)
    path = write_depth(folder / f"{name}.png", rendering.depth, intr, scene.camera_pose)

    pipe_first, pipe, res = _timed(lambda: cloud_from_file(path, pre, unseen), repeats)
    cloud = res.cloud
    gripper = cfg.gripper_value()
    search = cfg.search_value(10.0)

    def run_kernel(idx):
        c = evaluate(cloud, gripper, search, idx)
        jax.block_until_ready(c.reason)
        return c

    one_idx = grasp_indices(cloud, 1)
    many_idx = grasp_indices(cloud, normals)
    one_first, one, _ = _timed(lambda: run_kernel(one_idx), repeats)
    many_first, many, cands = _timed(lambda: run_kernel(many_idx), repeats)
    counts = cands.counts()
    return {
        "object": name,
        "points": cloud.num_points,
        "unseen": cloud.num_unseen,
        "boundary": int(res.counts()["boundary"]),
        "num_angles": search.num_angles,
        "normals": int(len(many_idx)),
        "pipeline_s": pipe,
        "pipeline_first_s": pipe_first,
        "one_normal_s": one,
        "one_normal_compile_s": max(0.0, one_first - one),
        "many_normals_s": many,
        "many_normals_compile_s": max(0.0, many_first - many),
        "file_plus_many_s": pipe + many,
        "feasible": int(counts.get("ok", 0)),
        "paper_points": PAPER.get(name, (None, None))[0],
        "paper_one_normal_s": PAPER.get(name, (None, None))[1],
    }


def _device() -> str:
    import jax

    d = jax.devices()[0]
    return f"{d.platform} {getattr(d, 'device_kind', '')} ({jax.device_count()} device(s), jax {jax.__version__})"


def run(args) -> int:
    """Print (and optionally write as JSON) the Table I measurements; returns 0."""
    from ..config import load_config
    from ..files import save_json_atomic
    from ..objects import object_names

    presets = list(getattr(args, "preset", None) or [])
    overrides = CAMERA + list(getattr(args, "overrides", None) or [])
    cfg = load_config(*presets, overrides=overrides)
    repeats = int(getattr(args, "repeats", None) or 3)
    normals = int(getattr(args, "normals", None) or 1000)
    names = list(getattr(args, "objects", None) or object_names())
    g = cfg.gripper
    print("Table I (Lei & Wisse, ICMV 2016) on the virtual camera, pipeline from a depth PNG")
    print(f"device: {_device()}")
    print(f"gripper r1 {g.r1 * 1e3:.0f} mm, r2 {g.r2 * 1e3:.0f} mm, w {g.w * 1e3:.0f} mm; 10 deg axis increment "
          f"(K = 18); camera {cfg.camera.width}x{cfg.camera.height}; voxel {cfg.preprocess.voxel_size * 1e3:g} mm; "
          f"steady state = median of {repeats} repeats; compile = first call minus steady")
    head = (f"{'object':<20} {'points':>6} {'paper':>6} {'unseen':>6} | {'file->cloud':>11} | "
            f"{'1 normal':>8} {'compile':>7} {'paper':>6} | {'%d normals' % normals:>12} {'compile':>7} | "
            f"{'file+%d' % normals:>9} {'ok':>5}")
    print(head)
    print("-" * len(head))
    rows = []
    with tempfile.TemporaryDirectory(prefix="jaxgrasp_table1_") as tmp:
        for name in names:
            r = measure_object(name, cfg, Path(tmp), repeats, normals)
            rows.append(r)
            print(f"{r['object']:<20} {r['points']:>6} {r['paper_points'] or '':>6} {r['unseen']:>6} | "
                  f"{r['pipeline_s']:>10.3f}s | {r['one_normal_s']:>7.3f}s {r['one_normal_compile_s']:>6.2f}s "
                  f"{r['paper_one_normal_s'] or math.nan:>5.2f}s | {r['many_normals_s']:>11.3f}s "
                  f"{r['many_normals_compile_s']:>6.2f}s | {r['file_plus_many_s']:>8.3f}s {r['feasible']:>5}",
                  flush=True)
    worst = max(r["file_plus_many_s"] for r in rows)
    in_range = all(4000 <= r["points"] <= 9000 for r in rows)
    print(f"points in [4000, 9000] for every object: {'yes' if in_range else 'NO'}; "
          f"slowest file + {normals} normals: {worst:.3f} s (target < 1 s: {'met' if worst < 1 else 'NOT met'})")
    out = getattr(args, "json", None) or getattr(args, "out", None)
    if out:
        path = Path(out)
        if path.suffix != ".json":
            path = path / "table1.json"
        save_json_atomic(path, {"device": _device(), "repeats": repeats, "rows": rows,
                                "config_sources": [str(s) for s in cfg.sources]})
        print(f"wrote {path}")
    return 0
