"""``jaxgrasp sweep``: gripper radii x widths x axis increments on one cloud, as one batch.

The sweep comes from presets (``--preset sweeps/radii``) and ``--set section.field=value``
overrides, and flags override both. Writes ``sweep.csv``, ``sweep.npz``, ``sweep.json`` (summary:
configuration, best sweep point, timings) and PNG heat maps / figures to ``--out``.
"""

from __future__ import annotations

import argparse
import sys
import time

from . import add_normals_argument, progress_bar

UNITS = (
    "Units: lengths in metres (r1, r2 - r1, w), angle increments in degrees. Lists are comma "
    "separated: --r1 0.03,0.04,0.05."
)


def _floats(text: str) -> list[float]:
    try:
        vals = [float(t) for t in text.replace(" ", "").split(",") if t]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not vals:
        raise argparse.ArgumentTypeError("expected at least one number")
    return vals


def add_cloud_arguments(p: argparse.ArgumentParser) -> None:
    """``--cloud`` / ``--object`` / ``--shape``: where the point cloud comes from."""
    src = p.add_mutually_exclusive_group()
    src.add_argument("--cloud", metavar="PATH",
                     help="a cloud file: .npz ObjectCloud (points, normals, unseen, camera [m]), or "
                          "PLY/PCD/depth image run through the perception pipeline")
    src.add_argument("--object", metavar="NAME",
                     help="a library object (the paper's five: spray_bottle, electric_drill, table_tennis_racket, "
                          "toy_gun, water_bottle; a household or heldout_<i> object) rendered by the virtual "
                          "camera of the preset's camera section")
    src.add_argument("--shape", metavar="NAME",
                     help="a synthetic shape (cylinder, box, cone, sphere, bottle; numpy only); the "
                          "default is the demo's bottle")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="sweep gripper radii/widths and axis increments on one cloud (one kernel batch)",
        description="Evaluate every candidate of one cloud for a grid (or list) of grippers and "
                    "several axis-angle increments; the grippers are one batch axis of the kernel "
                    "(one compile). " + UNITS,
        epilog="Example: jaxgrasp sweep --object spray_bottle --r1 0.02,0.03,0.04 --w 0.02,0.04 "
               "--angle-steps 10,30 --out sweep_out",
    )
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="preset(s) merged over configs/default.yaml in order, e.g. sweeps/radii, "
                        "grippers/lacquey_fetch, search/fast")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="dotted override, e.g. --set search.angle_step_deg=10 --set sweep.w=[0.02,0.04]")
    add_cloud_arguments(p)
    p.add_argument("--r1", type=_floats, metavar="M,...", help="inner radii r1 [m]")
    p.add_argument("--r2-minus-r1", type=_floats, metavar="M,...", help="finger thickness r2 - r1 [m]")
    p.add_argument("--w", type=_floats, metavar="M,...", help="finger widths w along the axis [m]")
    p.add_argument("--layout", choices=("grid", "list"),
                   help="grid: every r1 x (r2 - r1) x w; list: the i-th of each (length-1 lists broadcast)")
    p.add_argument("--angle-steps", type=_floats, metavar="DEG,...", help="axis increments [deg], in (0, 180]")
    add_normals_argument(p)
    p.add_argument("--strategy", choices=("auto", "group", "subsample"), default="auto",
                   help="increments: auto = evaluate the finest and take sub-grids of its multiples, "
                        "others grouped by K; group = one evaluation per increment")
    p.add_argument("--gripper-batch", type=int, metavar="G",
                   help="at most G grippers per kernel call (memory); default all at once")
    p.add_argument("--verify", action="store_true",
                   help="verify each sweep point's best grasp in physics (one batch; needs a --object)")
    p.add_argument("--out", default="jaxgrasp_out/sweep", metavar="DIR",
                   help="output folder (CSV, NPZ, JSON, PNG); default jaxgrasp_out/sweep")
    p.add_argument("--no-png", action="store_true", help="write no figures")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def flag_overrides(args) -> list[str]:
    """The sweep flags as dotted overrides (applied after --preset and --set)."""
    out = list(args.overrides)
    for flag, key in (("r1", "r1"), ("r2_minus_r1", "r2_minus_r1"), ("w", "w"), ("angle_steps", "angle_steps_deg")):
        v = getattr(args, flag, None)
        if v is not None:
            out.append(f"sweep.{key}=[{', '.join(repr(x) for x in v)}]")
    if getattr(args, "layout", None):
        out.append(f"sweep.layout={args.layout}")
    if getattr(args, "normals", None) is not None:
        out.append(f"search.num_normals={args.normals}")
    if getattr(args, "verify", False):
        out.append("sweep.verify=true")
    return out


def cloud_source(args) -> str | None:
    """The :func:`jaxgrasp.sources.load_object_cloud` source of ``--cloud`` / ``--object`` /
    ``--shape`` (None: the synthetic default bottle)."""
    if getattr(args, "cloud", None):
        return args.cloud
    if getattr(args, "object", None):
        return f"object:{args.object}"
    if getattr(args, "shape", None):
        return f"shape:{args.shape}"
    return None


def run(args) -> int:
    from .. import config as C
    from ..files import check_output_dir
    from ..sources import load_object_cloud
    from ..sweep import sweep_config

    check_output_dir(args.out, "--out")  # writable before any work
    t0 = time.perf_counter()
    cfg = C.load_config(*args.preset, overrides=flag_overrides(args))
    got = load_object_cloud(cloud_source(args), cfg)
    cloud, label, scene = got.cloud, got.label, got.scene
    G = int(cfg.sweep.arrays()[0].size)
    print(f"cloud {label}: {cloud.num_points} points, {cloud.num_unseen} unseen; "
          f"{G} grippers x {len(cfg.sweep.angle_steps_deg)} increments "
          f"({', '.join(f'{s:g}' for s in cfg.sweep.angle_steps_deg)} deg)")
    kw = {}
    if cfg.sweep.verify:
        if scene is None:
            from ..errors import InputError

            raise InputError("--verify: physics needs the object's model: use --object NAME")
        from ..sweep import sim_verifier

        kw["verifier"] = sim_verifier(scene, progress=progress_bar("verify", enabled=not args.quiet))
    res = sweep_config(cloud, cfg, strategy=args.strategy, gripper_batch=args.gripper_batch,
                       label=label, progress=progress_bar("sweep", enabled=not args.quiet), **kw)
    out = _write_outputs(res, cfg, cloud, args, time.perf_counter() - t0)
    _print_summary(res)
    print(f"wrote {', '.join(str(p) for p in out)}")
    return 0


def _write_outputs(res, cfg, cloud, args, seconds):
    from pathlib import Path

    from ..files import save_json_atomic

    d = Path(args.out)
    files = [res.to_csv(d / "sweep.csv"), res.to_npz(d / "sweep.npz")]
    i = res.best_row()
    summary = {
        "rows": len(res), "groups": [dict(base_deg=g.base_deg, members=[list(m) for m in g.members]) for g in res.groups],
        "best_row": None if i < 0 else res.row(i), "best_grasp": None if i < 0 else res.grasps[i].to_dict(),
        "config": cfg.to_dict(), "sources": list(cfg.sources), "seconds_total": seconds,
    }
    files.append(save_json_atomic(d / "sweep.json", summary))
    if not args.no_png:
        from .. import viz

        t = res.table
        steps = sorted(set(t["angle_step_deg"].tolist()))
        files.append(viz.save_png(viz.sweep_heatmaps(t, x="w", y="r1", where={"angle_step_deg": steps[0]}),
                                  d / "heatmap_r1_w.png"))
        if len(steps) > 1 or len(set(t["r1"].tolist())) > 1:
            files.append(viz.save_png(viz.sweep_heatmaps(t, x="angle_step_deg", y="r1"), d / "heatmap_increment_r1.png"))
        files.append(viz.save_png(viz.reason_bar_figure(t, title="candidates by reason, all sweep points"),
                                  d / "reasons.png"))
        if i >= 0:
            files.append(viz.save_png(viz.cloud_figure(cloud, grasp=res.grasps[i]), d / "best.png"))
    return files


def _print_summary(res, limit: int = 12) -> None:
    t = res.table
    head = f"{'r1 mm':>6} {'r2 mm':>6} {'w mm':>5} {'da deg':>6} {'feasible':>9} {'best sigma deg':>15} {'success':>8}"
    print(head)
    order = sorted(range(len(res)), key=lambda i: (t["best_sigma"][i] if t["best_sigma"][i] == t["best_sigma"][i] else 1e9))
    for i in order[:limit]:
        s = t["success"][i]
        print(f"{t['r1'][i] * 1e3:6.1f} {t['r2'][i] * 1e3:6.1f} {t['w'][i] * 1e3:5.1f} {t['angle_step_deg'][i]:6g} "
              f"{t['n_ok'][i]:9d} {t['best_sigma_deg'][i]:15.3f} {'-' if s != s else int(s):>8}")
    if len(res) > limit:
        print(f"... {len(res) - limit} more rows (sorted by best sigma) in sweep.csv")
    sys.stdout.flush()
