"""``jaxgrasp plan CLOUD_OR_DEPTH [...]``: file -> ObjectCloud -> kernel -> best grasp.

The input is a point cloud (PLY, PCD, NPZ/NPY points), a depth image (16-bit PNG [mm] or float
NPY [m], intrinsics from its sidecar JSON or the preset's camera section), a saved ObjectCloud
``.npz`` (used as it is), ``object:NAME`` (a library object rendered by the preset's virtual
camera) or ``shape:NAME`` (a synthetic shape), all read by
:func:`jaxgrasp.sources.load_object_cloud`. Prints the points each perception step kept, the
candidates per rejection reason and the best grasp; writes the figures (PNG, and with
``--html`` an interactive HTML view), then the JSON record naming them. Several sources are
planned by one :class:`jaxgrasp.Planner` (compiled once); a source that fails is reported and
the others still run (exit 2 at the end).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from . import EXIT_NO_GRASP, add_normals_argument

UNITS = "Units: lengths in metres, angles in degrees. Frames: camera (OpenCV) and, when the camera pose is known, world."


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plan",
        help="plan a grasp on point clouds or depth images (perception + kernel + selection)",
        description="Read each cloud or depth image, run the perception pipeline (voxel, distance "
                    "filter, table plane, largest cluster, normals, unseen part), evaluate every "
                    "candidate grasp and pick the best (the ranking of search.rank, reachable by the arm). "
                    "Several sources are planned in one process (the kernel compiles once per cloud shape; "
                    "compiled programs are also cached on disk, see jaxgrasp --help). " + UNITS,
        epilog="Examples: jaxgrasp plan scan.ply --preset grippers/lacquey_fetch; "
               "jaxgrasp plan depth.png --set search.num_normals=1000; jaxgrasp plan object:spray_bottle; "
               "jaxgrasp plan a.ply b.ply c.ply --out results/ (one PREFIX per source in that folder)",
    )
    p.add_argument("sources", nargs="+", metavar="CLOUD_OR_DEPTH",
                   help="a .ply/.pcd/.npz/.npy cloud, a depth image (.png mm, .npy m), a saved "
                        "ObjectCloud .npz, object:NAME for a rendered library object, or shape:NAME "
                        "for a synthetic shape; several may be given")
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="preset(s) merged over configs/default.yaml in order, e.g. grippers/lacquey_fetch")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="dotted override, e.g. --set preprocess.voxel_size=0.003")
    add_normals_argument(p)
    p.add_argument("--out", default=None, metavar="PREFIX",
                   help="output prefix: writes PREFIX.json and PREFIX.png (default: jaxgrasp_out/plan/<name>); "
                        "with several sources a folder, holding <name>.json and <name>.png for each")
    p.add_argument("--no-png", action="store_true", help="write no figure")
    p.add_argument("--html", action="store_true",
                   help="also write PREFIX.html: an interactive 3-D view (self-contained, opens in a browser)")
    p.add_argument("--unseen-png", action="store_true",
                   help="also write PREFIX.unseen.png: seen, boundary and unseen points from two viewpoints")
    p.add_argument("--target", default="largest", metavar="largest|nearest|ID|X,Y,Z", type=parse_target,
                   help="which object of a scene to grasp: the largest cluster (default), the one nearest the "
                        "camera, an object id (0 = largest; the objects are listed in the output), or the object "
                        "nearest a point X,Y,Z [m] in the camera frame; every other object is an obstacle the "
                        "hand must not touch (hits_neighbour)")
    p.set_defaults(func=run)


def parse_target(text: str):
    """``--target``: ``"largest"``, ``"nearest"``, an object id (int >= 0) or a point
    ``X,Y,Z`` [m] (camera frame) as a ``(3,)`` float array."""
    import argparse

    import numpy as np

    t = str(text).strip().lower()
    if t in ("largest", "nearest"):
        return t
    if t.isdigit():
        return int(t)
    parts = t.split(",")
    if len(parts) == 3:
        try:
            xyz = np.array([float(v) for v in parts])
        except ValueError:
            xyz = None
        if xyz is not None and np.isfinite(xyz).all():
            return xyz
    raise argparse.ArgumentTypeError(
        f"expected largest, nearest, an object id (an integer >= 0) or a point X,Y,Z in metres (camera frame), "
        f"got {text!r}")


def plan(source: str, cfg, num_normals: int | None = None) -> dict:
    """Run the whole path on ``source`` with configuration ``cfg`` (one :class:`jaxgrasp.Planner`
    call); returns a record with the perception result, the candidates, the best grasp and
    timings (seconds)."""
    from ..planner import Planner

    return as_record(Planner(cfg, num_normals=num_normals).plan(source))


def as_record(r) -> dict:
    """The dict form of a :class:`jaxgrasp.planner.PlanResult` used by the commands."""
    return {
        "label": r.label, "perception": r.perception, "cloud": r.cloud, "scene": r.scene, "candidates": r.candidates,
        "grasp": r.grasp, "indices": r.indices, "arm": r.arm, "centre": r.centre, "result": r,
        "seconds": r.seconds,
    }


def record_dict(rec: dict, cfg) -> dict:
    """The JSON record of a :func:`plan` result."""
    return rec["result"].to_dict(cfg)


def _prefixes(args) -> list[Path]:
    """One output prefix per source: ``--out`` itself for one source, ``--out/<label>`` for
    several (labels made unique with ``-2``, ``-3``, ...); checked writable before any work."""
    from ..files import check_output_dir, check_output_prefix
    from ..sources import source_label

    labels, seen = [], {}
    for src in args.sources:
        name = source_label(src)
        seen[name] = seen.get(name, 0) + 1
        labels.append(name if seen[name] == 1 else f"{name}-{seen[name]}")
    if len(args.sources) == 1:
        prefix = Path(args.out) if args.out else Path("jaxgrasp_out/plan") / labels[0]
        return [check_output_prefix(prefix, "--out")]
    folder = check_output_dir(Path(args.out) if args.out else Path("jaxgrasp_out/plan"), "--out")
    return [folder / name for name in labels]


def _print(src: str, r, cfg) -> None:
    import numpy as np

    res, cands, grasp = r.perception, r.candidates, r.grasp
    print(f"jaxgrasp plan {src}")
    if res is not None:
        print(res.report())
        objects = getattr(res, "objects", ())
        if len(objects) > 1:
            print(f"objects: {len(objects)} (target id {res.target_id}; the others are obstacles, "
                  f"{0 if r.obstacles is None else r.obstacles.num_points} points with their unseen parts)")
            for o in objects:
                c = np.asarray(o.centroid)
                print(f"  id {o.id}: {o.count} points, centroid [m] (camera) {np.array2string(c, precision=3)}"
                      + ("  <- target" if o.id == res.target_id else "")
                      + (("  passed over (cut by the image border; an obstacle with its unseen part): " if o.cut_off
                         else "  background (seen points only): ") + o.background if getattr(o, "background", "") else ""))
    else:
        print(f"saved ObjectCloud: {r.cloud.num_points} points, {r.cloud.num_unseen} unseen")
    G, M, K = cands.shape
    print(f"candidates: {M} grasp points x {K} axis angles = {M * K}")
    for name, count in cands.counts().items():
        print(f"  {name:<18} {count:>8}")
    if grasp is None:
        print("best grasp: none (no collision-free, scored candidate)")
    else:
        c, a = grasp.centre, grasp.approach
        print(f"best grasp: sigma_s = {np.degrees(grasp.sigma):.3f} deg, point {grasp.point_index}, "
              f"axis angle {np.degrees(grasp.angle):.1f} deg, width {grasp.width * 1e3:.1f} mm, "
              f"{grasp.n_grasped} points grasped")
        print(f"  centre [m] (camera) {np.array2string(c, precision=4)}, approach {np.array2string(a, precision=3)}")
        if r.centre is not None:
            print(f"  {np.linalg.norm(c - np.asarray(r.centre.centre)) * 1e3:.1f} mm from the object's estimated centre "
                  f"of mass {np.array2string(np.asarray(r.centre.centre), precision=4)} (camera; search.rank_centre)")
            print(f"  grip {float(cfg.sim.grip_command(grasp.volume)):g} N for the object's estimated volume of "
                  f"{grasp.volume * 1e6:.0f} cm^3 (sim.grip_command)")
        if grasp.lift > 0:
            print(f"  raised {grasp.lift * 1e3:.1f} mm above first contact to clear the table: sink back with the "
                  f"fingertips while closing (ALGORITHM.md 6b)")
    sec = r.seconds
    print(f"time [s]: perception {sec['perception']:.3f}, kernel {sec['kernel']:.3f} (compile included on a "
          f"shape's first call), select {sec['select']:.3f}, total {sec['total']:.3f}")


def _write(r, prefix: Path, args, cfg) -> None:
    """The figures first, the JSON record last (naming them): a run that is killed leaves the
    previous record or the new one, never a record whose figures are missing."""
    from ..files import save_json_atomic

    record = r.to_dict(cfg)
    figures = {}
    if not args.no_png:
        from .. import viz

        fig = viz.cloud_figure(r.cloud, r.candidates, r.grasp, world_pose=r.world_pose, hand=cfg.sim)
        figures["png"] = str(viz.save_png(fig, prefix.with_name(prefix.name + ".png")))
    if getattr(args, "html", False):
        from .. import viz

        fig = viz.plotly_figure(r.cloud, r.candidates, r.grasp, world_pose=r.world_pose, title=r.label, hand=cfg.sim)
        figures["html"] = str(viz.save_html(fig, prefix.with_name(prefix.name + ".html")))
    if getattr(args, "unseen_png", False) and r.perception is not None:
        from ..perception.figures import unseen_figure

        path = prefix.with_name(prefix.name + ".unseen.png")
        unseen_figure(r.perception, path)
        figures["unseen_png"] = str(path)
    record["figures"] = figures
    from .. import programs

    record["programs"] = programs.stats()  # exported / loaded from disk / in memory / plain jitted calls
    if os.environ.get("JAXGRASP_STARTUP_S"):  # set under jaxgrasp bench --latency
        record["seconds"]["startup"] = float(os.environ["JAXGRASP_STARTUP_S"])
    json_path = save_json_atomic(prefix.with_name(prefix.name + ".json"), record)
    for what in figures.values():
        print(f"wrote {what}")
    print(f"wrote {json_path}")


def run(args: argparse.Namespace) -> int:
    import sys

    from ..config import load_config
    from ..errors import JaxgraspError
    from ..planner import Planner

    cfg = load_config(*args.preset, overrides=args.overrides)
    from . import progress_bar

    planner = Planner(cfg, num_normals=args.normals, progress=progress_bar("kernel"),  # shown on long calls only
                      target=args.target)
    prefixes = _prefixes(args)
    several = len(args.sources) > 1
    found, failed = 0, 0
    for src, prefix in zip(args.sources, prefixes):
        try:
            r = planner.plan(src)
        except JaxgraspError as exc:
            if not several:
                raise
            failed += 1
            print(f"jaxgrasp plan {src}: error: {exc}", file=sys.stderr)
            continue
        _print(src, r, cfg)
        _write(r, prefix, args, cfg)
        found += r.grasp is not None
    if several:
        print(f"planned {len(args.sources) - failed} of {len(args.sources)} sources: {found} with a grasp, "
              f"{len(args.sources) - failed - found} without, {failed} failed")
    if failed:
        return 2
    return 0 if found == len(args.sources) else EXIT_NO_GRASP
