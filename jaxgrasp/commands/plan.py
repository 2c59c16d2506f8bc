"""``jaxgrasp plan CLOUD_OR_DEPTH``: file -> ObjectCloud -> kernel -> best grasp.

The input is a point cloud (PLY, PCD, NPZ/NPY points), a depth image (16-bit PNG [mm] or float
NPY [m], intrinsics from its sidecar JSON or the preset's camera section), a saved ObjectCloud
``.npz`` (used as it is), ``object:NAME`` (a library object rendered by the preset's virtual
camera) or ``shape:NAME`` (a synthetic shape), all read by
:func:`jaxgrasp.sources.load_object_cloud`. Prints the points each perception step kept, the
candidates per rejection reason and the best grasp; writes a JSON record and a PNG figure.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from . import EXIT_NO_GRASP, add_normals_argument

UNITS = "Units: lengths in metres, angles in degrees. Frames: camera (OpenCV) and, when the camera pose is known, world."


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plan",
        help="plan a grasp on one point cloud or depth image (perception + kernel + selection)",
        description="Read a cloud or depth image, run the perception pipeline (voxel, distance "
                    "filter, table plane, largest cluster, normals, unseen part), evaluate every "
                    "candidate grasp and pick the best (the ranking of search.rank, reachable by the arm). " + UNITS,
        epilog="Examples: jaxgrasp plan scan.ply --preset grippers/lacquey_fetch; "
               "jaxgrasp plan depth.png --set search.num_normals=1000; jaxgrasp plan object:spray_bottle",
    )
    p.add_argument("source", metavar="CLOUD_OR_DEPTH",
                   help="a .ply/.pcd/.npz/.npy cloud, a depth image (.png mm, .npy m), a saved "
                        "ObjectCloud .npz, object:NAME for a rendered library object, or shape:NAME "
                        "for a synthetic shape")
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="preset(s) merged over configs/default.yaml in order, e.g. grippers/lacquey_fetch")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="dotted override, e.g. --set preprocess.voxel_size=0.003")
    add_normals_argument(p)
    p.add_argument("--out", default=None, metavar="PREFIX",
                   help="output prefix: writes PREFIX.json and PREFIX.png (default: jaxgrasp_out/plan/<name>)")
    p.add_argument("--no-png", action="store_true", help="write no figure")
    p.add_argument("--unseen-png", action="store_true",
                   help="also write PREFIX.unseen.png: seen, boundary and unseen points from two viewpoints")
    p.set_defaults(func=run)


def plan(source: str, cfg, num_normals: int | None = None) -> dict:
    """Run the whole path on ``source`` with configuration ``cfg``; returns a record with the
    perception result, the candidates, the best grasp and timings (seconds)."""
    import jax

    from ..kernel import evaluate
    from ..select import choose, reference
    from ..sources import grasp_indices, load_object_cloud
    from . import check_normals

    num_normals = check_normals(num_normals)
    t0 = time.perf_counter()
    got = load_object_cloud(source, cfg)
    res, cloud, label, scene = got.perception, got.cloud, got.label, got.scene
    t1 = time.perf_counter()
    gripper, search = cfg.gripper_value(), cfg.search_value()
    indices = grasp_indices(cloud, num_normals if num_normals is not None else cfg.search.num_normals)
    cands = evaluate(cloud, gripper, search, indices)
    jax.block_until_ready(cands.reason)
    t2 = time.perf_counter()
    arm = got.arm(cfg)
    chosen, cands = choose(cands, 1, arm, search, reference(cloud))  # counts() then include unreachable
    grasp = chosen[0] if chosen else None
    t3 = time.perf_counter()
    return {
        "label": label, "perception": res, "cloud": cloud, "scene": scene, "candidates": cands,
        "grasp": grasp, "indices": indices, "arm": arm, "centre": reference(cloud),
        "seconds": {"perception": t1 - t0, "kernel": t2 - t1, "select": t3 - t2, "total": t3 - t0},
    }


def record_dict(rec: dict, cfg) -> dict:
    """The JSON record of a :func:`plan` result."""
    import numpy as np

    res, cands, grasp = rec["perception"], rec["candidates"], rec["grasp"]
    g, s = cfg.gripper, cfg.search_value()
    out = {
        "source": rec["label"],
        "config_sources": [str(x) for x in cfg.sources],
        "gripper_m": dict(zip(("r1", "r2", "w"), g.values())),
        "search": {"angle_step_deg": s.angle_step_deg, "slice_step_m": s.slice_step,
                   "num_angles": int(cands.shape[2]), "num_grasp_points": int(cands.shape[1])},
        "cloud": {"points": rec["cloud"].num_points, "unseen": rec["cloud"].num_unseen},
        "perception": None if res is None else res.to_dict(),
        "reasons": cands.counts(),
        "grasp": None if grasp is None else grasp.to_dict(),
        "seconds": rec["seconds"],
    }
    pose = None if res is None else res.camera_pose
    if grasp is not None and pose is not None:
        out["grasp"]["pose_world"] = (np.asarray(pose) @ np.asarray(grasp.pose)).tolist()
    return out


def run(args: argparse.Namespace) -> int:
    from ..config import load_config
    from ..files import save_json_atomic

    cfg = load_config(*args.preset, overrides=args.overrides)
    rec = plan(args.source, cfg, args.normals)
    res, cands, grasp = rec["perception"], rec["candidates"], rec["grasp"]
    print(f"jaxgrasp plan {args.source}")
    if res is not None:
        print(res.report())
    else:
        print(f"saved ObjectCloud: {rec['cloud'].num_points} points, {rec['cloud'].num_unseen} unseen")
    G, M, K = cands.shape
    print(f"candidates: {M} grasp points x {K} axis angles = {M * K}")
    for name, count in cands.counts().items():
        print(f"  {name:<18} {count:>8}")
    if grasp is None:
        print("best grasp: none (no collision-free, scored candidate)")
    else:
        import numpy as np

        c, a = grasp.centre, grasp.approach
        print(f"best grasp: sigma_s = {np.degrees(grasp.sigma):.3f} deg, point {grasp.point_index}, "
              f"axis angle {np.degrees(grasp.angle):.1f} deg, width {grasp.width * 1e3:.1f} mm, "
              f"{grasp.n_grasped} points grasped")
        print(f"  centre [m] (camera) {np.array2string(c, precision=4)}, approach {np.array2string(a, precision=3)}")
    sec = rec["seconds"]
    print(f"time [s]: perception {sec['perception']:.3f}, kernel {sec['kernel']:.3f} (compile included), "
          f"select {sec['select']:.3f}, total {sec['total']:.3f}")
    prefix = Path(args.out) if args.out else Path("jaxgrasp_out/plan") / rec["label"]
    json_path = save_json_atomic(prefix.with_name(prefix.name + ".json"), record_dict(rec, cfg))
    print(f"wrote {json_path}")
    if not args.no_png:
        from .. import viz

        fig = viz.cloud_figure(rec["cloud"], cands, grasp)
        png = viz.save_png(fig, prefix.with_name(prefix.name + ".png"))
        print(f"wrote {png}")
    if getattr(args, "unseen_png", False) and res is not None:
        from ..perception.figures import unseen_figure

        path = prefix.with_name(prefix.name + ".unseen.png")
        unseen_figure(res, path)
        print(f"wrote {path}")
    return 0 if grasp is not None else EXIT_NO_GRASP
