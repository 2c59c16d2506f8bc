"""``jaxgrasp demo``: the main job on a built-in scene, start to finish.

Default: the spray bottle of the object library on a table, seen by the preset's virtual depth
camera (open3d ray casting), through the perception pipeline (table removal, clustering,
normals, unseen part), every candidate evaluated by the kernel, the best grasp chosen, a JSON
record and a PNG figure written. ``--synthetic`` uses the numpy-only synthetic bottle instead
(no open3d needed). ``--verify`` checks the top grasps in physics (MuJoCo, UR5 + under-actuated
gripper) with the preset's ``verify`` (backend, top_k, threads, episode) and ``sim`` sections,
and prints a success table. ``--clutter SEED`` plans on a seeded table of several objects
(``clutter:SEED``, :func:`jaxgrasp.sources.clutter_scene`): the arrangement's target is grasped,
the others are obstacles, and ``--verify`` simulates every object (success: the target lifted and
no neighbour disturbed).
"""

from __future__ import annotations

import argparse
import time

from ..config import override_help
from . import EXIT_NO_GRASP, add_normals_argument, check_normals

UNITS = "Units: lengths in metres, angles in degrees; poses in the camera frame (OpenCV)."


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo",
        help="plan (and optionally verify) a grasp on a built-in scene",
        description="Render a library object on a table with the virtual camera, run perception, "
                    "evaluate every candidate grasp, pick the best; optionally verify in physics. " + UNITS,
    )
    p.add_argument("--object", default="spray_bottle", metavar="NAME",
                   help="object: the paper's five (spray_bottle, electric_drill, table_tennis_racket, toy_gun, "
                        "water_bottle), a household development object (jaxgrasp.objects.household) or a held-out "
                        "one, heldout_0 ... heldout_9999 (jaxgrasp.objects.heldout), or a generated development one, "
                        "generated_0 ... generated_9999")
    p.add_argument("--synthetic", action="store_true",
                   help="use the numpy-only synthetic bottle (no open3d, no physics scene)")
    p.add_argument("--clutter", type=int, nargs="?", const=0, default=None, metavar="SEED",
                   help="a seeded table of several objects (default seed 0): grasp the arrangement's target "
                        "without touching the others")
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="preset(s) merged over configs/default.yaml, e.g. grippers/lacquey_fetch")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help=override_help("search.angle_step_deg=15"))
    add_normals_argument(p)
    p.add_argument("--verify", action="store_true",
                   help="verify the top-k grasps in physics (the preset's verify and sim sections)")
    p.add_argument("--top-k", type=int, metavar="K", help="grasps verified with --verify (default: verify.top_k)")
    p.add_argument("--backend", choices=("cpu", "mjx"), help="physics backend (default: verify.backend)")
    p.add_argument("--out", default="jaxgrasp_out/demo", metavar="DIR", help="output folder (default jaxgrasp_out/demo)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from .. import viz
    from ..config import load_config
    from ..errors import InputError
    from ..files import check_output_dir, save_json_atomic
    from ..planner import Planner

    out = check_output_dir(args.out, "--out")  # writable before any work
    if args.top_k is not None and args.top_k < 1:
        raise InputError(f"--top-k: must be >= 1, got {args.top_k}")
    cfg = load_config(*args.preset, overrides=args.overrides)
    vc = cfg.verify
    k = args.top_k if args.top_k is not None else vc.top_k
    backend = args.backend or vc.backend
    planner = Planner(cfg, num_normals=check_normals(args.normals), top_k=k if args.verify else 1)
    if args.clutter is not None:
        from ..sources import clutter_scene, target_point

        if args.synthetic:
            raise InputError("--clutter: not with --synthetic (the clutter table is rendered)")
        if args.clutter < 0:
            raise InputError(f"--clutter: the seed must be >= 0, got {args.clutter}")
        r = planner.plan(f"clutter:{args.clutter}",
                         target=target_point(clutter_scene(args.clutter, cfg), cfg.camera.native()[2]))
    else:
        r = planner.plan(None if args.synthetic else f"object:{args.object}")  # counts() include unreachable
    cloud, res, scene, cands, chosen, grasp = r.cloud, r.perception, r.scene, r.candidates, r.grasps, r.grasp
    label = "synthetic_bottle" if args.synthetic else r.label
    gripper = planner.gripper
    sec = r.seconds

    G, M, K = cands.shape
    print(f"jaxgrasp demo: {label}")
    if res is not None:
        print(res.report())
    if scene is not None and getattr(scene, "others", ()):
        names = [scene.obj.name] + [o.name for o, _ in scene.others]
        print(f"table: {', '.join(names)} (target {scene.obj.name}: perception's object {res.target_id} of "
              f"{len(res.objects)}; {0 if r.obstacles is None else r.obstacles.num_points} obstacle points)")
    print(f"cloud: {cloud.num_points} points, {cloud.num_unseen} unseen points")
    r1, r2, w = gripper.values()
    print(f"gripper: r1 = {r1:.4f} m, r2 = {r2:.4f} m, w = {w:.4f} m")
    counts = cands.counts()
    real = sum(counts.values())
    print(f"candidates evaluated: {real} ({M} grasp points x {K} axis angles)")
    for name, count in counts.items():
        print(f"  {name:<18} {count:>8}")
    if grasp is None:
        print("best grasp: none (no collision-free, scored candidate)")
    else:
        print(f"best grasp: sigma_s = {np.degrees(grasp.sigma):.3f} deg, width {grasp.width * 1e3:.1f} mm, "
              f"{grasp.n_grasped} points grasped, centre [m] {np.array2string(grasp.centre, precision=4)}, "
              f"approach {np.array2string(grasp.approach, precision=3)}")
    print(f"time [s]: scene + perception {sec['perception']:.3f}, kernel {sec['kernel']:.3f} (first call: compile "
          f"included), select {sec['select']:.4f}")
    record = {
        "scene": label,
        "cloud": {"points": cloud.num_points, "unseen": cloud.num_unseen},
        "gripper_m": {"r1": r1, "r2": r2, "w": w},
        "candidates": {"grasp_points": M, "angles": K, "evaluated": real, "reasons": counts},
        "grasp": None if grasp is None else grasp.to_dict(),
        "seconds": {k_: sec[k_] for k_ in ("perception", "kernel", "select")},
    }
    if args.verify and grasp is not None:
        if scene is None:
            print("verify: skipped: the synthetic scene has no physics model (drop --synthetic)")
            record["verify"] = None
        else:
            from ..sim import verify

            grasps = chosen
            t4 = time.perf_counter()
            outcomes = verify(grasps, scene, config=cfg.sim, **dict(vc.options(), backend=backend))
            t5 = time.perf_counter()
            grip = float(cfg.sim.grip_command(grasps[0].volume))
            print(f"verify: {len(grasps)} grasps on the {backend.upper()} backend in {t5 - t4:.2f} s (grip {grip:g} N "
                  f"for an object of {grasps[0].volume * 1e6:.0f} cm^3, sim.grip_command)")
            clutter = bool(getattr(scene, "others", ()))
            print(f"  {'rank':>4} {'sigma_deg':>9} {'success':>8}  reason" + ("  (neighbours)" if clutter else ""))
            for i, (g_, o) in enumerate(zip(grasps, outcomes)):
                extra = ""
                if clutter:
                    extra = (f"  disturbed {bool(o.disturbed)}, touched {bool(o.touched_others)}, moved "
                             f"{o.others_displacement * 1e3:.1f} mm")
                print(f"  {i:>4} {np.degrees(g_.sigma):>9.3f} {str(bool(o.success)):>8}  {o.reason_name}{extra}")
            record["verify"] = [
                {"rank": i, "sigma_deg": float(np.degrees(g_.sigma)), "success": bool(o.success),
                 "reason": o.reason_name,
                 **({"disturbed": bool(o.disturbed), "touched_others": bool(o.touched_others)} if clutter else {})}
                for i, (g_, o) in enumerate(zip(grasps, outcomes))
            ]
    # the figure first, the record (naming it) last: a killed run never leaves a record without its figure
    png = viz.save_png(viz.cloud_figure(cloud, cands, grasp, world_pose=r.world_pose, hand=cfg.sim),
                       out / f"{label}.png")
    record["figures"] = {"png": str(png)}
    json_path = save_json_atomic(out / f"{label}.json", record)
    print(f"wrote {png}\nwrote {json_path}")
    return 0 if grasp is not None else EXIT_NO_GRASP
