"""``jaxgrasp verify SOURCE``: plan a grasp, then check the top-k grasps in physics.

The source is anything ``jaxgrasp plan`` reads (``object:NAME`` for a library object through the
virtual camera, a cloud file, a depth image). A library object is simulated from its own
primitives; a bare cloud through a convex-hull proxy (marked approximate: its unseen back is a
guess) in the world frame of the perception's table estimate. Prints one row per grasp (rank,
sigma_s, success, reason, lift) and writes PREFIX.json and a PNG of the best verified grasp
(PREFIX.png: MuJoCo offscreen rendering, else a matplotlib drawing of the final poses).
The episode, backend, top-k and threads come from the configuration's ``verify`` section, the
physics and the hand from its ``sim`` section.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import override_help
from . import add_normals_argument

UNITS = "Units: lengths in metres (table in mm), angles in degrees."


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "verify",
        help="plan, then verify the top-k grasps on a simulated UR5 with an under-actuated gripper",
        description="Run the planner on SOURCE, take the top-k grasps (smallest sigma_s first) and "
                    "simulate each on a UR5 with the gripper the plan used (MuJoCo on CPU, or MJX): "
                    "approach, close, lift, hold and optional tugs. " + UNITS,
        epilog="Examples: jaxgrasp verify object:water_bottle --top-k 8; "
               "jaxgrasp verify object:spray_bottle --backend mjx --set verify.tugs=[[1,0,0]]",
    )
    p.add_argument("source", metavar="SOURCE", help="as for `jaxgrasp plan` (object:NAME, cloud, depth image)")
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="preset(s) merged over configs/default.yaml, e.g. grippers/lacquey_fetch")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help=override_help("verify.lift_height=0.15"))
    add_normals_argument(p)
    p.add_argument("--top-k", type=int, metavar="K", help="grasps verified (default: verify.top_k)")
    p.add_argument("--backend", choices=("cpu", "mjx"), help="physics backend (default: verify.backend)")
    p.add_argument("--out", default=None, metavar="PREFIX",
                   help="output prefix (default jaxgrasp_out/verify/<name>): PREFIX.json, PREFIX.png")
    p.add_argument("--no-png", action="store_true", help="write no picture")
    p.set_defaults(func=run)


def _sim_scene(rec, cfg, gripper):
    """The physics scene of a plan record (the configuration's ``sim`` section): the library
    object, or a proxy of the cloud."""
    import numpy as np

    from ..errors import SimulationError
    from ..sim import build_scene, proxy_object

    if rec["scene"] is not None:
        return build_scene(rec["scene"], gripper, cfg.sim), rec["scene"].camera_pose
    res = rec["perception"]
    pose = None if res is None else getattr(res, "camera_pose", None)
    if pose is None:
        raise SimulationError(
            "verify: the camera pose of this cloud is unknown (no table estimate), so the table "
            "and the arm cannot be placed; use object:NAME or a source the perception places"
        )
    pose = np.asarray(pose, float)
    cloud = rec["cloud"]
    pts = np.concatenate([cloud.valid_points(), cloud.valid_unseen()])
    world = pts @ pose[:3, :3].T + pose[:3, 3]
    obj, T_obj = proxy_object(world, table_z=0.0)
    return build_scene(obj=obj, object_pose=T_obj, gripper=gripper, config=cfg.sim, camera_pose=pose,
                       approximate=True), pose


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..config import load_config
    from ..errors import InputError
    from ..files import save_json_atomic
    from ..select import top_k
    from ..sim import Verifier
    from .plan import plan

    cfg = load_config(*args.preset, overrides=args.overrides)
    vc = cfg.verify
    k = args.top_k if args.top_k is not None else vc.top_k
    if k < 1:
        raise InputError(f"--top-k: must be >= 1, got {k}")
    backend = args.backend or vc.backend
    rec = plan(args.source, cfg, args.normals)
    grasps = top_k(rec["candidates"], k)
    print(f"jaxgrasp verify {args.source}: {len(grasps)} grasp(s) on backend {backend}")
    if not grasps:
        print("no feasible grasp to verify")
        return 1
    gripper = tuple(grasps[0].gripper)
    scene, cam = _sim_scene(rec, cfg, gripper)
    opts = vc.options()
    episode = opts["episode"]
    T = np.asarray(cam) @ np.stack([g.pose for g in grasps])
    v = Verifier(scene, episode, backend, batch=len(grasps), nthread=opts["nthread"])
    outcomes = v.run(T)
    tm = v.timings
    approx = " (object: convex proxy of the cloud, approximate)" if scene.approximate else ""
    print(f"gripper r1 {gripper[0] * 1e3:.1f} mm, r2 {gripper[1] * 1e3:.1f} mm, w {gripper[2] * 1e3:.1f} mm{approx}")
    print(f"{'rank':>4} {'sigma_deg':>9} {'success':>7} {'reason':<13} {'lift_mm':>7} {'flipped':>7}")
    for i, (g, o) in enumerate(zip(grasps, outcomes)):
        lift = "-" if not np.isfinite(o.lift) else f"{o.lift * 1e3:.1f}"
        print(f"{i + 1:>4} {np.degrees(g.sigma):>9.3f} {str(o.success):>7} {o.reason_name:<13} {lift:>7} {str(o.flipped):>7}")
    n_ok = sum(o.success for o in outcomes)
    print(f"success {n_ok}/{len(outcomes)}; time [s]: plan (IK) {tm['plan_s']:.2f}, compile {tm['compile_s']:.1f}, "
          f"simulation {tm['sim_s']:.2f} ({tm['episodes']} episodes x {v.phases.nstep} steps)")
    prefix = Path(args.out) if args.out else Path("jaxgrasp_out/verify") / rec["label"]
    best = next((i for i, o in enumerate(outcomes) if o.success), 0)
    record = {
        "source": rec["label"],
        "backend": backend,
        "gripper_m": {"r1": gripper[0], "r2": gripper[1], "w": gripper[2]},
        "approximate_object": scene.approximate,
        "grasps": [dict(g.to_dict(), pose_world=Ti.tolist(), outcome=o.to_dict())
                   for g, Ti, o in zip(grasps, T, outcomes)],
        "best_verified": best if outcomes[best].success else None,
        "seconds": tm,
    }
    json_path = save_json_atomic(prefix.with_name(prefix.name + ".json"), record)
    print(f"wrote {json_path}")
    if not args.no_png:
        from ..sim.render import save_png, snapshot

        d = snapshot(scene, T[best], episode, phase="hold")
        if d is None:
            print("no picture: the grasp is unreachable")
        else:
            o = outcomes[best]
            title = f"{rec['label']}: grasp {best + 1} {'lifted' if o.success else o.reason_name}"
            png = prefix.with_name(prefix.name + ".png")
            how = save_png(scene, d, png, title)
            print(f"wrote {png} ({how} rendering)")
    return 0
