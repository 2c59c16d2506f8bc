"""``jaxgrasp verify SOURCE``: plan a grasp, then check the top-k grasps in physics.

The source is anything ``jaxgrasp plan`` reads (``object:NAME`` for a library object through the
virtual camera, a cloud file, a depth image). What is simulated:

* ``object:NAME``: the library object, from its own primitives (exact);
* ``--mesh FILE --mesh-pose POSE.json``: a known object where it stands (exact: the ground-truth
  check of a scanned object): the mesh in its file's coordinates (times ``--mesh-scale``), split
  into convex parts (:func:`jaxgrasp.objects.meshfile.load_mesh`, cached per mesh), placed by the
  4x4 pose of POSE.json (``{"pose": [[...], [...], [...], [0, 0, 0, 1]], "frame": "camera"}``:
  mesh-to-camera by default, ``"frame": "world"`` for mesh-to-world), its lowest point snapped
  onto the table when within ``TABLE_SNAP`` of it;
* else a bare cloud: a convex proxy of the cloud and its unseen part (approximate: its unseen
  back is a guess; the output says so).

The world frame (table z = 0, z up) is the camera pose given with the source (library objects,
depth images with a sidecar, ``.npz`` points with a pose), else the perception's estimate from the
RANSAC table plane (:func:`jaxgrasp.perception.preprocess.table_frame`). Sources that cannot give
one (a saved ObjectCloud, ``shape:NAME``, a cloud without a pose while ``preprocess.remove_table``
is off) are refused before planning.

Prints one row per grasp (rank, sigma_s, success, reason, lift) and writes PREFIX.json (its
``object`` field: ``kind`` (library, mesh, cloud proxy), ``approximate``, ``world_frame`` (given,
table estimate), ``world_from_camera``, and for a mesh its decomposition, mass and table snap;
``approximate_object`` as before) and a PNG
of the best verified grasp (PREFIX.png: MuJoCo offscreen rendering, else a matplotlib drawing of
the final poses). The episode, backend, top-k and threads come from the configuration's
``verify`` section, the physics and the hand from its ``sim`` section.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from ..config import override_help
from . import add_normals_argument

UNITS = "Units: lengths in metres (table in mm), angles in degrees."
#: the mesh's lowest point may lie this far [m] above or below the table and is snapped onto it
TABLE_SNAP = 0.02
#: values of --mesh-decompose (jaxgrasp.objects.meshfile.DECOMPOSE_MODES)
DECOMPOSE_MODES = ("auto", "coacd", "hull")
POSE_FRAMES = ("camera", "world")
#: the folder of the outputs without --out (PREFIX = DEFAULT_OUT/<name>)
DEFAULT_OUT = "jaxgrasp_out/verify"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "verify",
        help="plan, then verify the top-k grasps on a simulated UR5 with an under-actuated gripper",
        description="Run the planner on SOURCE, take the top-k grasps (smallest sigma_s first) and "
                    "simulate each on a UR5 with the gripper the plan used (MuJoCo on CPU, or MJX): "
                    "approach, close, lift, hold, force tugs on the object (the verify section; five directions by default). " + UNITS,
        epilog="Examples: jaxgrasp verify object:water_bottle --top-k 8; "
               "jaxgrasp verify object:spray_bottle --backend mjx --set verify.tugs=[[1,0,0]]; "
               "jaxgrasp verify scan.ply --top-k 4 (any cloud that shows the table: a convex proxy, "
               "approximate); jaxgrasp verify scan.ply --mesh object.obj --mesh-scale 0.001 "
               "--mesh-pose pose.json (the known object where it stands, exact)",
    )
    p.add_argument("source", metavar="SOURCE", help="as for `jaxgrasp plan` (object:NAME, cloud, depth image)")
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="preset(s) merged over configs/default.yaml, e.g. grippers/lacquey_fetch")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help=override_help("verify.lift_height=0.15"))
    add_normals_argument(p)
    p.add_argument("--top-k", type=int, metavar="K", help="grasps verified (default: verify.top_k)")
    p.add_argument("--backend", choices=("cpu", "mjx"), help="physics backend (default: verify.backend)")
    p.add_argument("--mesh", metavar="FILE",
                   help="simulate this mesh (.obj, .stl, .ply) as the object, placed by --mesh-pose "
                        "(convex decomposition, cached per mesh)")
    p.add_argument("--mesh-pose", metavar="POSE.json",
                   help='the mesh\'s 4x4 pose: {"pose": [[4 rows]], "frame": "camera" (default; '
                        'mesh-to-camera) or "world"}')
    p.add_argument("--mesh-scale", type=float, default=1.0, metavar="S",
                   help="mesh file units to metres, > 0 (0.001 for millimetres; default 1)")
    p.add_argument("--mesh-mass", type=float, default=None, metavar="KG",
                   help="the mesh object's mass [kg], > 0 (default: --mesh-density times its volume)")
    p.add_argument("--mesh-density", type=float, default=None, metavar="KG_M3",
                   help="density [kg/m^3], > 0 (default: sim.object_density, else 500)")
    p.add_argument("--mesh-decompose", default="auto", metavar="MODE",
                   help=f"convex decomposition: {', '.join(DECOMPOSE_MODES)} (default auto: one hull "
                        "when the mesh is convex, else CoACD)")
    p.add_argument("--out", default=None, metavar="PREFIX",
                   help="output prefix (default jaxgrasp_out/verify/<name>): PREFIX.json, PREFIX.png")
    p.add_argument("--no-png", action="store_true", help="write no picture")
    p.set_defaults(func=run)


def read_mesh_pose(path):
    """``(4, 4)`` pose and its frame (``"camera"`` or ``"world"``) from POSE.json: an object
    ``{"pose": 4x4 rows, "frame": "camera"}`` (``frame`` optional) or a bare 4x4 array.
    :class:`~jaxgrasp.errors.InputError` naming ``--mesh-pose``, the file and the field."""
    import json

    import numpy as np

    from ..errors import InputError

    path = Path(path)
    where = f"--mesh-pose {path}"
    if not path.exists():
        raise InputError(f"{where}: file does not exist")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{where}: not valid JSON ({exc})") from None
    if isinstance(data, list):
        data = {"pose": data}
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected an object with field 'pose' (a 4x4 array), got {type(data).__name__}")
    unknown = sorted(set(data) - {"pose", "frame"})
    if unknown:
        raise InputError(f"{where}: unknown field(s) {unknown}; valid: pose, frame")
    if "pose" not in data:
        raise InputError(f"{where}: missing field 'pose' (a 4x4 array of numbers, rows)")
    frame = data.get("frame", "camera")
    if frame not in POSE_FRAMES:
        raise InputError(f"{where}: field 'frame': must be one of {', '.join(POSE_FRAMES)}, got {frame!r}")
    rows = data["pose"]
    ok = (isinstance(rows, list) and len(rows) == 4
          and all(isinstance(r, list) and len(r) == 4 for r in rows)
          and all(isinstance(x, (int, float)) and not isinstance(x, bool) for r in rows for x in r))
    if not ok:
        raise InputError(f"{where}: field 'pose': expected a 4x4 array of numbers (4 rows of 4), got {rows!r:.120}")
    T = np.asarray(rows, float)
    if not np.isfinite(T).all():
        raise InputError(f"{where}: field 'pose': all values must be finite")
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9):
        raise InputError(f"{where}: field 'pose': the last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    if not (np.allclose(R.T @ R, np.eye(3), atol=1e-4) and np.linalg.det(R) > 0):
        raise InputError(f"{where}: field 'pose': the upper-left 3x3 must be a rotation (orthonormal, det +1)")
    return T, frame


def _check_source(source: str, cfg, world_pose_needed: bool = False) -> None:
    """Refuse, before planning, a source whose world frame (table, arm) cannot be known, or that
    gives no camera pose when ``world_pose_needed`` (a ``--mesh-pose`` in the world frame)."""
    from ..errors import InputError
    from ..files import is_object_cloud_file

    text = str(source)
    if text.startswith("object:"):
        return
    if text.startswith("shape:"):
        raise InputError(f"verify SOURCE: {text!r} is a synthetic cloud without a table, so the physics "
                         "scene cannot be placed; valid sources: object:NAME, a point cloud (.ply, .pcd, "
                         ".npz, .npy) or depth image (.png, .npy) that shows the table")
    path = Path(text)
    if not path.exists():
        raise InputError(f"{path}: file does not exist")
    if is_object_cloud_file(path):
        raise InputError(f"verify SOURCE: {path} is a saved ObjectCloud (object points only, no table, no "
                         "camera pose), so the physics scene cannot be placed; give the raw point cloud "
                         "or depth image it came from")
    if not cfg.preprocess.remove_table or world_pose_needed:
        from ..perception.io import read_cloud, sidecar_path

        intr = None
        if path.suffix.lower() in (".png", ".npy") and not sidecar_path(path).exists():
            intr = cfg.camera.intrinsics()
        if read_cloud(path, intr).camera_pose is not None:
            return
        if world_pose_needed:
            raise InputError("--mesh-pose: field 'frame': 'world' needs a source with a given camera pose; "
                             f"{path} carries none (its world frame is estimated from its table plane), so "
                             "give the pose in the camera frame (\"frame\": \"camera\")")
        raise InputError(f"verify SOURCE: {path} carries no camera pose and preprocess.remove_table is "
                         "false, so no table plane gives the world frame; set preprocess.remove_table=true "
                         "(--set preprocess.remove_table=true) or give a cloud with its camera pose")


def _mesh_options(args):
    """The ``--mesh-*`` options checked and ``--mesh-pose`` read: ``(pose, frame)``, or None
    without ``--mesh``."""
    import math

    from ..errors import InputError

    if (args.mesh is None) != (args.mesh_pose is None):
        raise InputError("--mesh and --mesh-pose go together: the mesh FILE and its 4x4 pose POSE.json")
    if args.mesh is None:
        return None
    mesh = Path(args.mesh)
    if not mesh.exists():
        raise InputError(f"--mesh: {mesh}: file does not exist")
    if mesh.suffix.lower() not in (".obj", ".stl", ".ply"):
        raise InputError(f"--mesh: {mesh}: unknown mesh format {mesh.suffix!r}; valid: .obj, .stl, .ply")
    if args.mesh_decompose not in DECOMPOSE_MODES:
        raise InputError(f"--mesh-decompose: must be one of {', '.join(DECOMPOSE_MODES)}, got {args.mesh_decompose!r}")
    for name, value in (("--mesh-scale", args.mesh_scale), ("--mesh-mass", args.mesh_mass),
                        ("--mesh-density", args.mesh_density)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise InputError(f"{name}: must be a number > 0, got {value!r}")
    return read_mesh_pose(args.mesh_pose)


def _load_mesh_object(args, cfg, pose, frame):
    """The ``--mesh`` object (file coordinates, convex parts), with its pose and frame."""
    from ..errors import InputError
    from ..objects.meshfile import load_mesh

    density = args.mesh_density or float(getattr(cfg.sim, "object_density", None) or 500.0)
    friction = getattr(cfg.sim, "object_friction", None) or 0.5
    try:
        loaded = load_mesh(args.mesh, scale=args.mesh_scale, mass=args.mesh_mass, density=density,
                           friction=friction, origin="file", decompose=args.mesh_decompose)
    except InputError as exc:
        raise InputError(f"--mesh: {exc}") from None
    return loaded, pose, frame


def _sim_scene(rec, cfg, gripper, mesh=None):
    """The physics scene of a plan record (the configuration's ``sim`` section): the library
    object, the ``--mesh`` object where its pose puts it, or a proxy of the cloud. Returns
    ``(scene, world-from-camera, object report)``."""
    import numpy as np

    from ..errors import InputError, SimulationError
    from ..sim import build_scene, cloud_proxy

    res = rec["perception"]
    lib = rec["scene"]
    if lib is not None:
        pose, table_z, frame = np.asarray(lib.camera_pose, float), float(lib.table_z), "given"
    else:
        pose = None if res is None else res.world_pose
        table_z, frame = 0.0, None if res is None else res.world_frame
    if pose is None:
        raise SimulationError(
            "verify: the world frame of this cloud is unknown (no camera pose, no table plane), so the "
            "table and the arm cannot be placed; use object:NAME or a cloud that shows the table"
        )
    pose = np.asarray(pose, float)
    report = {"world_frame": frame, "world_from_camera": pose.tolist()}
    if mesh is not None:
        loaded, T_mesh, mesh_frame = mesh
        if mesh_frame == "world" and frame != "given":
            raise InputError("--mesh-pose: field 'frame': 'world' needs a source with a given camera pose; "
                             "this cloud's world frame is estimated from its table plane, so give the pose "
                             "in the camera frame (\"frame\": \"camera\")")
        T = T_mesh if mesh_frame == "world" else pose @ T_mesh
        v = loaded.obj.mesh_vertices @ T[:3, :3].T + T[:3, 3]
        gap = float(v[:, 2].min() - table_z)
        if abs(gap) > TABLE_SNAP:
            side = "above" if gap > 0 else "below"
            raise InputError(
                f"--mesh-pose: the mesh's lowest point lies {abs(gap) * 1e3:.1f} mm {side} the table "
                f"({frame or 'world'} frame), more than {TABLE_SNAP * 1e3:.0f} mm; is the pose in the "
                f"{mesh_frame} frame of this source, and is --mesh-scale right?")
        T = T.copy()
        T[2, 3] -= gap
        report.update(kind="mesh", approximate=False, mesh_pose_frame=mesh_frame, table_snap_m=-gap,
                      mesh=loaded.to_dict())
        scene = build_scene(obj=loaded.obj, object_pose=T, table_z=table_z, gripper=gripper, config=cfg.sim,
                            camera_pose=pose, approximate=False)
        return scene, pose, report
    if lib is not None:
        report.update(kind="library", approximate=False, name=lib.obj.name)
        return build_scene(lib, gripper, cfg.sim), pose, report
    cloud = rec["cloud"]
    shape = cfg.sim.proxy_shape
    obj, T_obj = cloud_proxy(cloud.valid_points(), cloud.valid_unseen(), pose, table_z, cfg.sim)
    report.update(kind="cloud proxy", approximate=True, proxy_shape=shape, mass_kg=float(obj.mass),
                  note=f"convex hull of the seen points and the unseen part ({shape}, sim.proxy_shape): "
                       "the unseen back is a guess")
    return build_scene(obj=obj, object_pose=T_obj, gripper=gripper, config=cfg.sim, camera_pose=pose,
                       approximate=True), pose, report


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..config import load_config
    from ..errors import InputError
    from ..files import check_output_dir, check_output_prefix, save_json_atomic
    from ..select import top_k
    from ..sim import BACKENDS, Verifier
    from .plan import plan

    # the output must be writable before anything is planned or simulated
    if args.out:
        check_output_prefix(args.out, "--out")
    else:
        check_output_dir(DEFAULT_OUT, "--out (default)")
    cfg = load_config(*args.preset, overrides=args.overrides)
    vc = cfg.verify
    k = args.top_k if args.top_k is not None else vc.top_k
    if k < 1:
        raise InputError(f"--top-k: must be >= 1, got {k}")
    backend = args.backend or vc.backend
    if backend not in BACKENDS:
        raise InputError(f"verify.backend: must be one of {', '.join(BACKENDS)}, got {backend!r}")
    mesh_pose = _mesh_options(args)
    _check_source(args.source, cfg, world_pose_needed=mesh_pose is not None and mesh_pose[1] == "world")
    mesh = None if mesh_pose is None else _load_mesh_object(args, cfg, *mesh_pose)
    if mesh is not None:
        d = mesh[0].decomposition
        print(f"mesh {args.mesh}: {len(d.parts)} convex part(s) ({d.method}"
              f"{', cached' if d.cached else ''}, {d.seconds:.2f} s), mass {mesh[0].obj.mass:.3f} kg")
    rec = plan(args.source, cfg, args.normals)
    grasps = top_k(rec["candidates"], k, rec["arm"], cfg.search_value(), rec["centre"])
    print(f"jaxgrasp verify {args.source}: {len(grasps)} grasp(s) on backend {backend}")
    if not grasps:
        print("no feasible grasp to verify")
        return 1
    gripper = tuple(grasps[0].gripper)
    # the hand presses as the planner commands for this object (sim.grip_command of its volume)
    grip = float(cfg.sim.grip_command(grasps[0].volume))
    cfg = dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, grip_force=grip))
    scene, cam, obj_report = _sim_scene(rec, cfg, gripper, mesh)
    opts = vc.options()
    episode = opts["episode"]
    T = np.asarray(cam) @ np.stack([g.pose for g in grasps])
    v = Verifier(scene, episode, backend, batch=len(grasps), nthread=opts["nthread"])
    lifts = {"lift": [g.lift for g in grasps], "width": [g.width for g in grasps]}
    outcomes = v.run(T, **lifts)
    tm = v.timings
    approx = (" (object: convex proxy of the cloud, approximate)" if scene.approximate
              else f" (object: {obj_report['kind']}, exact)")
    print(f"gripper r1 {gripper[0] * 1e3:.1f} mm, r2 {gripper[1] * 1e3:.1f} mm, w {gripper[2] * 1e3:.1f} mm, grip "
          f"{grip:g} N (object volume {grasps[0].volume * 1e6:.0f} cm^3){approx}")
    print(f"{'rank':>4} {'sigma_deg':>9} {'success':>7} {'reason':<13} {'lift_mm':>7} {'flipped':>7}")
    for i, (g, o) in enumerate(zip(grasps, outcomes)):
        lift = "-" if not np.isfinite(o.lift) else f"{o.lift * 1e3:.1f}"
        print(f"{i + 1:>4} {np.degrees(g.sigma):>9.3f} {str(o.success):>7} {o.reason_name:<13} {lift:>7} {str(o.flipped):>7}")
    n_ok = sum(o.success for o in outcomes)
    print(f"success {n_ok}/{len(outcomes)}; time [s]: plan (IK) {tm['plan_s']:.2f}, compile {tm['compile_s']:.1f}, "
          f"simulation {tm['sim_s']:.2f} ({tm['episodes']} episodes x {v.phases.nstep} steps)")
    prefix = Path(args.out) if args.out else Path(DEFAULT_OUT) / rec["label"]
    best = next((i for i, o in enumerate(outcomes) if o.success), 0)
    record = {
        "source": rec["label"],
        "backend": backend,
        "gripper_m": {"r1": gripper[0], "r2": gripper[1], "w": gripper[2]},
        "grip_force_n": grip,
        "approximate_object": scene.approximate,
        "object": obj_report,
        "grasps": [dict(g.to_dict(), pose_world=Ti.tolist(), outcome=o.to_dict())
                   for g, Ti, o in zip(grasps, T, outcomes)],
        "best_verified": best if outcomes[best].success else None,
        "seconds": tm,
    }
    json_path = save_json_atomic(prefix.with_name(prefix.name + ".json"), record)
    print(f"wrote {json_path}")
    if not args.no_png:
        from ..sim.render import save_png, snapshot

        sink = v.sink(1, lifts["lift"][best], lifts["width"][best])  # the sink its episode ran with
        d = snapshot(scene, T[best], episode, phase="hold", sink=float(sink[0]))
        if d is None:
            print("no picture: the grasp is unreachable")
        else:
            o = outcomes[best]
            title = f"{rec['label']}: grasp {best + 1} {'lifted' if o.success else o.reason_name}"
            png = prefix.with_name(prefix.name + ".png")
            how = save_png(scene, d, png, title)
            print(f"wrote {png} ({how} rendering)")
    return 0
