"""``jaxgrasp bench --latency``: time to first grasp, as a robot or a new user meets it.

Two depth-camera scans of library objects (rendered by the configuration's virtual camera with
its noise, written as PLY files with their camera pose) are planned with ``--normals N``
(default 1000) x the configuration's axis angles:

1. **cold**: a fresh ``jaxgrasp plan A.ply`` process with an empty program cache;
2. **warm, same cloud**: a fresh process again, the cache now filled by run 1 (three of them:
   the median by wall time);
3. **warm, never-seen cloud**: a fresh process planning scan B (another object, not planned
   before): it reuses the cache where B's padded shape (:func:`jaxgrasp.planner.coarse_padding`)
   matches a shape planned before, and compiles otherwise (reported as hit or miss);
4. **warm, with the figure**: run 2 with the PNG figure (the command's default output);
5. **after ``jaxgrasp cache --warm``, never-seen cloud**: a fresh cache warmed for every padded
   shape up to ``--warm-points`` object points (:meth:`jaxgrasp.Planner.warm_up`; its time is
   reported), then scan B in a fresh process;
6. **Planner.plan steady state**: a :class:`jaxgrasp.Planner` in this process planning scan A
   ``--repeats`` times (the kernel benchmark's option) after a first call (medians).

Each run is split into start-up (process start to the command's first line of work: the
interpreter, jax, jaxgrasp), perception (reading the file and the perception pipeline), kernel
(compile included on a shape's first call; compile = that minus the steady kernel time),
select (ranking and reachability) and writing (the record and figures, and the process exit).
Targets on the 2-core development CPU (issue 15): warm-cache fresh process <= 3 s from command
to JSON; ``Planner.plan`` from a file <= 0.5 s. The fresh processes run with ``--no-png`` (the
JSON record is what a robot reads) except run 4.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["add_arguments", "measure", "run", "SCANS", "TARGET_FRESH_S", "TARGET_PLANNER_S", "SPAWN_ENV"]

SCANS = ("mug", "soda_can")
"""Scan A (planned first) and scan B (the never-seen cloud)."""

TARGET_FRESH_S = 3.0  #: [s] warm-cache fresh process, command to JSON
TARGET_PLANNER_S = 0.5  #: [s] Planner.plan from a file, steady state

SPAWN_ENV = "JAXGRASP_SPAWN_TIME"
"""Environment variable: the wall-clock time (``time.time()``) a benchmark started the
process; ``jaxgrasp plan`` then records ``seconds.startup`` (to its first line of work)."""


def add_arguments(p) -> None:
    p.add_argument("--latency", action="store_true",
                   help="time to first grasp: fresh processes with an empty and a warm program cache, and "
                        "Planner.plan steady state, split into start-up, perception, compile, kernel, select")
    p.add_argument("--warm-points", type=int, default=4096, metavar="N",
                   help="--latency: before the last run, `jaxgrasp cache --warm --max-points N` in a fresh cache, "
                        "then scan B in a fresh process (0: leave that run out; default 4096)")
    p.add_argument("--scans", metavar="A,B", default=None,
                   help="--latency: two files to plan instead of the rendered scans (any source plan reads, e.g. "
                        "saved ObjectCloud .npz files where open3d is missing); B is the never-seen one")


def _scans(folder: Path, cfg) -> list[Path]:
    from ..objects import get_object, make_scene
    from ..perception.camera import render
    from ..perception.io import write_point_cloud

    intr, view, noise = cfg.camera.native()
    out = []
    for name in SCANS:
        scene = make_scene(get_object(name), view, intr)
        r = render(scene, noise)
        out.append(write_point_cloud(folder / f"{name}.ply", r.points, camera_pose=scene.camera_pose))
    return out


def _fresh(source: Path, cache: Path, out: Path, normals: int, argv: list[str], png: bool = False) -> dict:
    """One ``jaxgrasp plan`` process; its wall time [s], exit code and the record's seconds."""
    cmd = [sys.executable, "-m", "jaxgrasp.cli", "--cache-dir", str(cache), "plan", str(source),
           "--normals", str(normals), "--out", str(out), *argv, *([] if png else ["--no-png"])]
    env = dict(os.environ)
    env.pop("JAXGRASP_CACHE", None)
    env[SPAWN_ENV] = repr(time.time())
    t0 = time.perf_counter()
    res = _spawn(cmd, env, f"jaxgrasp plan {source}")
    wall = time.perf_counter() - t0
    if res.returncode not in (0, 3):
        raise RuntimeError(f"jaxgrasp plan {source} exited with {res.returncode}: {res.stderr[-2000:]}")
    rec = json.loads(out.with_name(out.name + ".json").read_text())
    sec = rec["seconds"]
    row = {"wall_s": wall, "exit": res.returncode, "startup_s": sec.get("startup", float("nan")),
           "perception_s": sec["perception"], "kernel_s": sec["kernel"], "select_s": sec["select"],
           "programs": rec.get("programs", {})}
    row["write_s"] = wall - row["startup_s"] - sec["total"]
    return row


FRESH_TIMEOUT_S = 900.0
"""[s] Longest a process the benchmark starts may run: one that takes longer (a machine that
stalls) ends the benchmark with a message instead of waiting for ever."""


def _spawn(cmd: list[str], env: dict, what: str):
    """``subprocess.run(cmd)`` with output captured, at most :data:`FRESH_TIMEOUT_S`, in ``env``
    less :data:`PREALLOCATE` (a fresh process as a user starts it)."""
    env = {k: v for k, v in env.items() if k != PREALLOCATE}
    try:
        return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=FRESH_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"{what} ran longer than {FRESH_TIMEOUT_S:g} s; stopped") from None


WARM_REPEATS = 3
"""Fresh warm-cache processes of run 2 (the target's run): the median by wall time is reported
(start-up alone varies by 0.4 s between processes on the development machine)."""


def _median_run(rows: list[dict]) -> dict:
    """The run of median wall time among ``rows``, with every wall time under ``walls_s``."""
    order = sorted(rows, key=lambda r: r["wall_s"])
    out = dict(order[len(order) // 2])
    out["walls_s"] = [r["wall_s"] for r in rows]
    return out


def measure(cfg, normals: int = 1000, repeats: int = 5, argv: list[str] | None = None, scans=None,
            warm_points: int = 4096, progress=None) -> dict:
    """Run the measurements of the module docstring; returns a JSON-ready dict. ``scans``: two
    source paths to use instead of the rendered scans; ``warm_points``: the warm-up's largest
    padded point count (0: no warm-up run); ``progress(name, row)``: called as each run ends
    (the rows of the result's ``fresh``, and ``"warm_up"`` with ``{"wall_s": ...}``). On a GPU
    the calling process must not hold the card's memory (:data:`PREALLOCATE`, which :func:`run`
    sets)."""
    import jax

    from ..planner import Planner

    argv = list(argv or [])
    with tempfile.TemporaryDirectory(prefix="jaxgrasp-latency-") as tmp:
        tmp = Path(tmp)
        a, b = _scans(tmp, cfg) if scans is None else (Path(scans[0]), Path(scans[1]))
        cache = tmp / "cache"
        runs: dict = {}

        def done(name, row):
            runs[name] = row
            if progress is not None:
                progress(name, row)

        done("cold", _fresh(a, cache, tmp / "cold", normals, argv))
        done("warm_same", _median_run([_fresh(a, cache, tmp / "warm", normals, argv) for _ in range(WARM_REPEATS)]))
        done("warm_unseen", _fresh(b, cache, tmp / "unseen", normals, argv))
        try:  # matplotlib may be missing (a bare GPU machine): then the row is left out
            done("warm_png", _fresh(a, cache, tmp / "png", normals, argv, png=True))
        except RuntimeError as exc:
            print(f"(no run with the PNG: {str(exc).splitlines()[-1] if str(exc) else exc})")
        if warm_points:
            warmed = tmp / "warmed"
            cmd = [sys.executable, "-m", "jaxgrasp.cli", "--cache-dir", str(warmed), "cache", "--warm", "--quiet",
                   "--max-points", str(warm_points), "--normals", str(normals), *argv]
            t0 = time.perf_counter()
            res = _spawn(cmd, dict(os.environ), "jaxgrasp cache --warm")
            if res.returncode != 0:
                raise RuntimeError(f"jaxgrasp cache --warm exited with {res.returncode}: {res.stderr[-2000:]}")
            warm_s = time.perf_counter() - t0
            if progress is not None:
                progress("warm_up", {"wall_s": warm_s})
            row = _fresh(b, warmed, tmp / "warmed_b", normals, argv)
            row["warm_up_s"] = warm_s
            done("warmed_unseen", row)
        planner = Planner(cfg, num_normals=normals)
        t0 = time.perf_counter()
        first = planner.plan(a)
        first_s = time.perf_counter() - t0
        steady = []
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            r = planner.plan(a)
            steady.append(dict(r.seconds, wall=time.perf_counter() - t0))
    med = {k: float(np.median([s[k] for s in steady])) for k in steady[0]}
    for row in runs.values():
        row["compile_s"] = max(0.0, row["kernel_s"] - med["kernel"])
    d = jax.devices()[0]
    cands = first.candidates
    return {
        "device": f"{d.platform} {getattr(d, 'device_kind', '')} ({jax.device_count()} device(s), "
                  f"{os.cpu_count()} cores, jax {jax.__version__})",
        "scans": list(SCANS) if scans is None else [str(x) for x in scans],
        "sizes": {"points": int(first.cloud.num_points), "padded": [int(first.cloud.points.shape[0]),
                                                                     int(first.cloud.unseen.shape[0])],
                  "grasp_points": int(cands.shape[1]), "angles": int(cands.shape[2])},
        "fresh": runs,
        "planner": {"first_s": first_s, "steady_median_s": med, "repeats": len(steady)},
        "targets": {"fresh_warm_s": TARGET_FRESH_S, "planner_s": TARGET_PLANNER_S,
                    "fresh_warm_met": runs["warm_same"]["wall_s"] <= TARGET_FRESH_S,
                    "planner_met": med["wall"] <= TARGET_PLANNER_S},
    }


PREALLOCATE = "XLA_PYTHON_CLIENT_PREALLOCATE"
"""On a GPU, JAX takes 75 % of the card's memory when a process first uses it (the
configuration's gripper arrays do): the benchmark's own process must not, or the fresh
processes it starts run out of memory (seen on one H100). :func:`run` sets this variable to
``false`` before its first JAX call, unless it is set; the fresh processes keep the default."""


def run(args) -> int:
    """Print the latency table (and write ``--json``); returns 0, or 1 when a target is missed.
    This process allocates GPU memory as it needs it (:data:`PREALLOCATE`)."""
    os.environ.setdefault(PREALLOCATE, "false")
    from ..commands import check_normals
    from ..config import load_config
    from ..files import save_json_atomic

    cfg = load_config(*args.preset, overrides=args.overrides)
    normals = check_normals(args.normals) or 1000
    repeats = getattr(args, "repeats", None) or 5
    if repeats < 1:
        from ..errors import InputError

        raise InputError(f"--repeats: must be >= 1, got {repeats}")
    argv = [x for o in args.preset for x in ("--preset", o)] + [x for o in args.overrides for x in ("--set", o)]
    scans = None
    if getattr(args, "scans", None):
        from ..errors import InputError

        scans = [x.strip() for x in args.scans.split(",")]
        if len(scans) != 2 or not all(scans):
            raise InputError(f"--scans: expected two files A,B, got {args.scans!r}")
        for x in scans:
            if not Path(x).exists():
                raise InputError(f"--scans: {x}: file does not exist")
    if args.warm_points < 0:
        from ..errors import InputError

        raise InputError(f"--warm-points: must be >= 0, got {args.warm_points}")
    def progress(name, row):  # each run as it ends, so that a stopped benchmark still shows some
        print(f"  ({name}: {row['wall_s']:.2f} s)", file=sys.stderr, flush=True)

    r = measure(cfg, normals, repeats, argv, scans, args.warm_points, progress=progress)
    s = r["sizes"]
    print(f"jaxgrasp bench --latency on {r['device']}")
    print(f"scan A {r['scans'][0]} ({s['points']} object points, padded {s['padded'][0]} + {s['padded'][1]} unseen), "
          f"scan B {r['scans'][1]}; {s['grasp_points']} grasp points x {s['angles']} angles")
    print(f"{'run':<34} {'wall':>6} {'start-up':>8} {'percept.':>8} {'compile':>7} {'kernel':>6} {'select':>6} "
          f"{'write':>6}  programs")
    names = {"cold": "fresh process, empty cache", "warm_same": "fresh process, warm cache",
             "warm_unseen": "fresh, warm cache, never-seen cloud", "warm_png": "fresh, warm cache, with the PNG",
             "warmed_unseen": "fresh, after cache --warm, never-seen"}
    for key, row in r["fresh"].items():
        if "warm_up_s" in row:
            print(f"(jaxgrasp cache --warm up to {args.warm_points} points took {row['warm_up_s']:.0f} s, once)")
        p = row["programs"]
        prog = ", ".join(f"{k} {v}" for k, v in p.items() if v) or "-"
        print(f"{names[key]:<34} {row['wall_s']:6.2f} {row['startup_s']:8.2f} {row['perception_s']:8.2f} "
              f"{row['compile_s']:7.2f} {row['kernel_s'] - row['compile_s']:6.2f} {row['select_s']:6.3f} "
              f"{row['write_s']:6.2f}  {prog}")
    m = r["planner"]["steady_median_s"]
    print(f"{'Planner.plan steady (median of ' + str(r['planner']['repeats']) + ')':<34} {m['wall']:6.2f} {'-':>8} "
          f"{m['perception']:8.2f} {'-':>7} {m['kernel']:6.2f} {m['select']:6.3f} {'-':>6}  "
          f"(first call in process {r['planner']['first_s']:.2f} s)")
    t = r["targets"]
    print(f"targets: warm-cache fresh process <= {t['fresh_warm_s']:g} s: "
          f"{'met' if t['fresh_warm_met'] else 'MISSED'} ({r['fresh']['warm_same']['wall_s']:.2f} s); "
          f"Planner.plan <= {t['planner_s']:g} s: {'met' if t['planner_met'] else 'MISSED'} ({m['wall']:.2f} s); "
          f"cold / warm fresh process: {r['fresh']['cold']['wall_s'] / r['fresh']['warm_same']['wall_s']:.1f}x")
    if getattr(args, "json", None):
        print(f"wrote {save_json_atomic(args.json, r)}")
    return 0 if t["fresh_warm_met"] and t["planner_met"] else 1
