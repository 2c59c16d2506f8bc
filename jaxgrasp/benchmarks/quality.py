"""``jaxgrasp bench --quality``: grasp success on the development object set, the way the field measures it.

For every object of :func:`jaxgrasp.objects.development_names` (or ``--objects``) and ``--views``
seeded camera views of it, the whole path a user runs:

1. **render** the object on the table with the virtual depth camera, with the sensor model on
   (:data:`NOISE`: ``sigma(z) = 0.5 mm + 2.8 mm/m^2 z^2``, i.e. 1.5 mm at 0.6 m, returns
   dropping out from 75 deg incidence, all gone at 88 deg; its own noise seed per view; a preset
   with a ``camera.noise`` section, e.g. ``--preset camera/structured_light``, replaces it);
2. **perception** (voxel, distance filter, RANSAC table, clustering, normals, unseen part), the
   configuration's ``preprocess`` and ``unseen`` sections; the largest cluster is the object, any
   other cluster (a part of the object seen apart, e.g. a mug's handle behind its body) is an
   obstacle of the kernel (``hits_neighbour``), as ``jaxgrasp plan`` treats it;
3. **kernel** on ``--normals`` grasp points (evenly strided) x every axis angle, the
   configuration's gripper and search, then **selection** (feasible candidates ranked by sigma_s);
4. **physics on the true object**: the library :class:`~jaxgrasp.objects.base.ObjectModel` in its
   true pose (not the cloud's proxy), the configuration's ``verify`` episode and ``sim`` hand
   (pressing with the force commanded from the perceived cloud's volume, ``sim.grip_command``:
   the same for every candidate of a case, recorded as ``volume_m3`` and ``grip_force_n``), for
   the top-1, the top-5, ``RANDOM`` random feasible candidates (seeded, drawn without
   replacement from the feasible ones in index order: the same draw whatever the ranking rule)
   and the ``WORST`` feasible ones of largest sigma_s.

With ``--proxy-select K`` each case also gets the pick of the planner's own physics check: its
top ``K`` reachable candidates simulated on a convex proxy of what it perceived (the target's
seen points and unseen part as one convex body shaped by ``sim.proxy_shape``, each other object
likewise: no ground truth), the first that held there (else the top-1), verified on the true
object (``proxy_top1``); and how often the proxy's verdicts agree with the true object's
(``proxy_agreement``: the trust a user can put in ``jaxgrasp verify`` on a bare cloud), and
the check as a confidence (``proxy_confidence``: how often the pick lifted the object where
some of the top ``K`` held on the proxy, and how often the top-1 did where none held).

With ``--true-surface`` there is no camera and no perception: each case plans on the object's
true, complete, noise-free surface (:func:`jaxgrasp.perception.truth.true_cloud`, voxels of
:data:`TRUE_VOXEL`, the true table plane, no unseen part), the rest unchanged: what the hand and
the planner cannot do even with perfect perception, against what a single noisy view costs. The
views then give the same cloud (the object stands at yaw 0) and only seed the random picks.

With ``--background wall`` every view has a wall behind the table
(:func:`jaxgrasp.objects.scene.with_wall`, placed by :func:`wall_of`
from the view's noise seed): rendered, so perception must tell it from the object
(``preprocess.background``), and fixed in the physics (``TableScene.fixed``: a hand or arm that
touches it has hit the surroundings, ``hit_table``).

Views: the robot stands at ``sim.base_distance`` from the object in the direction of the
configuration's camera azimuth (``camera.azimuth_deg``, -60 deg by default: the convention of
``jaxgrasp verify``); view ``j`` of ``V`` has its azimuth drawn uniformly in the ``j``-th of ``V``
equal strata of +-``AZIMUTH_SPAN`` deg around that direction, elevation in ``ELEVATION`` deg and
distance in ``DISTANCE`` m, all from a generator seeded by ``--seed`` and the object's name. The
object stands at its canonical pose (yaw 0), so every view of one object shares one physics
scene, and all its episodes run in ONE :func:`jaxgrasp.sim.verify_many` call (one
``mujoco.rollout`` on the CPU backend, one MJX batch on ``mjx``); scenes of different objects
differ in topology, so that is one physics call per object (``verify_many`` takes one scene: one
MJX batch, and one MJX compile, per object; a single batch for the whole set needs a
``verify_many`` over several scenes with their object geoms padded to one shape).

Failures are never dropped: a view whose perception (or kernel) raises is a case with its stage
and error message; a view with no feasible candidate is ``no_grasp``. Both count as top-1
failures in the totals (which also give the rate over planned cases).

The kernel compiles once per cloud-size bucket (points and unseen points padded to powers of two,
grasp points to a multiple of the kernel's group): every later cloud of the same bucket reuses the
compiled program, the number of compiles is reported, and the compiling calls'
time is split into compile and steady state (each compiling call is repeated once).

Printed: the device, sizes, one row per object (top-1 outcome per view, top-5, random-feasible and
worst rates), the totals with the outcome reasons per selection, and the time of perception,
kernel (compile and steady apart) and physics (IK planning, compile, simulation). Written: JSON
(``--json``, atomically) with every case and episode, and a PNG (``--png``): objects x views
coloured by the top-1 outcome.
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import time
import zlib
from pathlib import Path

import numpy as np

__all__ = ["NOISE", "RANDOM", "WORST", "TOP", "QUICK_OBJECTS", "WALL_BEYOND", "WALL_TOP", "add_arguments", "make_views",
           "wall_of", "measure", "proxy_outcomes", "run", "totals", "figure", "wilson", "object_names_arg"]

#: The camera's sensor model in this benchmark (overrides of the ``camera.noise`` section).
NOISE = ["camera.noise.sigma_a=0.0005", "camera.noise.sigma_b=0.0028",
         "camera.noise.dropout_start_deg=75.0", "camera.noise.dropout_end_deg=88.0"]
TOP = 5  #: top-k verified
RANDOM = 10  #: random feasible candidates verified per case
WORST = 5  #: largest-sigma feasible candidates verified per case
AZIMUTH_SPAN = 60.0  #: [deg] views' azimuths within +- this of the robot's direction
ELEVATION = (25.0, 65.0)  #: [deg] range of the views' elevations
DISTANCE = (0.55, 0.70)  #: [m] range of the camera distances to the object's box centre
TRUE_VOXEL = 0.003  #: [m] voxel of the true-surface clouds of ``--true-surface`` (about the views' point spacing)
DEFAULT_NORMALS = None  #: grasp points per case: None is every point (the planner's default)
QUICK_OBJECTS = ["water_bottle", "soup_can", "sugar_box"]  #: ``--quick``: 3 objects x 1 view
QUICK_NORMALS = 48
#: ``--quick``: least padded (points, unseen): the quick objects' clouds share one kernel bucket
QUICK_PAD = (4096, 8192)

#: Top-1 outcomes that are not physics reasons (the case never reached physics).
NO_GRASP = "no_grasp"
PERCEPTION_FAILED = "perception_failed"
KERNEL_FAILED = "kernel_failed"
PHYSICS_FAILED = "physics_failed"
CASE_FAILURES = (PERCEPTION_FAILED, KERNEL_FAILED, NO_GRASP, PHYSICS_FAILED)


def add_arguments(p) -> None:
    """Options of the quality benchmark (``--normals``, ``--json``, ``--preset``, ``--set`` are
    shared with the other modes of ``jaxgrasp bench``)."""
    p.add_argument("--quality", action="store_true",
                   help="grasp success on the development set: render -> perception -> kernel -> "
                        "physics on the true object (top-1, top-5, random feasible, worst)")
    p.add_argument("--quick", action="store_true",
                   help=f"--quality on {len(QUICK_OBJECTS)} objects x 1 view, {QUICK_NORMALS} grasp points")
    p.add_argument("--objects", metavar="NAMES",
                   help="comma-separated object names (default: the development set); 'heldout' for the held-out "
                        "set of seeded random objects the planner was never tuned on (jaxgrasp.objects.heldout), "
                        "'heldout:N' for its first N; 'generated' / 'generated:N' for the development set drawn "
                        "from the same families with another seed; with --clutter, the objects the tables are drawn "
                        "from")
    p.add_argument("--views", type=int, default=None, metavar="N", help="camera views per object (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the views and random picks (default 0)")
    p.add_argument("--add-view", dest="add_views", action="append", default=[], metavar="NAME@D,EL,AZ",
                   help="an extra view of object NAME: distance [m], elevation and azimuth [deg] (repeatable)")
    p.add_argument("--png", metavar="PATH", help="--quality: write the objects x views figure (PNG)")
    p.add_argument("--proxy-select", dest="proxy_select", type=int, default=0, metavar="K",
                   help="--quality: also pick per case the first of the top K that holds in physics on a convex "
                        "proxy of the perceived cloud (no ground truth), and verify that pick (default 0: off)")
    p.add_argument("--true-surface", dest="true_surface", action="store_true",
                   help="--quality: plan on each object's true, complete, noise-free surface instead of a perceived "
                        "view (perfect perception: what the hand and the planner cannot do even then)")


# ----------------------------------------------------------------------------------- views


def make_views(name: str, count: int, seed: int, camera) -> list[dict]:
    """The ``count`` seeded views of object ``name``: dicts of ``distance`` [m],
    ``elevation_deg``, ``azimuth_deg``, ``noise_seed`` (see the module docstring); ``camera`` is
    the configuration's ``camera`` section (its azimuth is the robot's direction)."""
    rng = np.random.default_rng([int(seed), zlib.crc32(name.encode())])
    out = []
    for j in range(count):
        lo = -AZIMUTH_SPAN + 2 * AZIMUTH_SPAN * j / count
        hi = -AZIMUTH_SPAN + 2 * AZIMUTH_SPAN * (j + 1) / count
        out.append({
            "distance": float(rng.uniform(*DISTANCE)),
            "elevation_deg": float(rng.uniform(*ELEVATION)),
            "azimuth_deg": float(camera.azimuth_deg + rng.uniform(lo, hi)),
            "noise_seed": int(rng.integers(0, 2**31 - 1)),
        })
    return out


WALL_BEYOND = (0.42, 0.8)  #: [m] range of a view's wall's distance behind the object (the table reaches 0.4 m)
WALL_TOP = (0.2, 0.8)  #: [m] range of its height above the table


def wall_of(view: dict) -> tuple[float, float]:
    """``(beyond, top)`` [m] of a view's wall (:func:`jaxgrasp.objects.scene.with_wall`;
    ``--background wall`` of ``--quality`` and ``--perception``), seeded by its noise seed:
    uniform in :data:`WALL_BEYOND` and :data:`WALL_TOP`."""
    rng = np.random.default_rng([int(view["noise_seed"]), 11])
    return float(rng.uniform(*WALL_BEYOND)), float(rng.uniform(*WALL_TOP))


def _parse_add_view(text: str) -> tuple[str, dict]:
    from ..errors import InputError

    try:
        name, rest = text.split("@", 1)
        d, el, az = (float(v) for v in rest.split(","))
    except ValueError:
        raise InputError(f"--add-view: expected NAME@DISTANCE,ELEVATION,AZIMUTH, got {text!r}") from None
    return name.strip(), {"distance": d, "elevation_deg": el, "azimuth_deg": az, "noise_seed": 0, "added": True}


# ----------------------------------------------------------------------------------- one case


def _repad(cloud, unseen_minimum: int = 256, points_minimum: int = 256):
    """``cloud`` padded as :class:`jaxgrasp.Planner` pads it (:func:`jaxgrasp.planner.coarse_padding`:
    powers of two), with the minima given (the quick case pads more, to share one compile)."""
    from ..planner import coarse_padding

    return coarse_padding(cloud, points_minimum, unseen_minimum)


def view_config(cfg, view: dict):
    """``(intrinsics, ViewConfig, noise)`` of one view dict (:func:`make_views`), the object at
    yaw 0, the view's own noise seed."""
    intr, base_view, noise = cfg.camera.native()
    v = dataclasses.replace(base_view, distance=view["distance"], elevation_deg=view["elevation_deg"],
                            azimuth_deg=view["azimuth_deg"], object_yaw_deg=0.0)
    return intr, v, dataclasses.replace(noise, seed=view["noise_seed"])


def _plan_case(obj, view: dict, cfg, normals: int, rng, timing: dict, pad=(256, 256), proxy_k: int = 0,
               true_surface: bool = False, background: str = "none") -> dict:
    """Render, perceive, evaluate and select on one view of ``obj`` alone on the table (with
    ``background="wall"`` a fixed wall behind it, :func:`wall_of`,
    in the image and in the physics); see :func:`plan_scene`."""
    from ..objects import make_scene

    intr, v, noise = view_config(cfg, view)
    scene = make_scene(obj, v, intr)
    if background == "wall":
        from ..objects.scene import with_wall

        scene = with_wall(scene, *wall_of(view))
    return plan_scene(scene, view, noise, cfg, normals, rng, timing, pad, proxy_k=proxy_k,
                      true_surface=true_surface)


def plan_scene(scene, view: dict, noise, cfg, normals: int, rng, timing: dict, pad=(256, 256), target="largest",
               obstacles: bool = True, proxy_k: int = 0, true_surface: bool = False, rendering=None) -> dict:
    """Render ``scene`` with ``noise``, perceive (``target``: which object, see
    :func:`jaxgrasp.perception.preprocess.preprocess`), evaluate (with the other objects as
    obstacles unless ``obstacles`` is False: the hand blind to them) and select; returns the case
    record (without outcomes) with, under ``_poses`` and ``_scene``, the world poses to simulate
    (flat candidate index -> pose) and the scene (working fields, dropped by
    :func:`_finish_case`). ``proxy_k`` > 0: the proxy check of :func:`measure` (the picks
    ``proxy_ranked`` and ``proxy_pick``, the record's ``proxy_outcomes``). ``rendering``: the
    scene's image with ``noise`` already taken (perception reuses it), None: rendered here."""
    import jax

    from ..errors import JaxgraspError
    from ..kernel import evaluate
    from ..neighbours import Obstacles
    from ..perception import cloud_from_scene
    from ..select import reference, ranking, reachable_ranking, to_grasp
    from ..sources import grasp_indices
    from ..sweep import count_compiles

    obj = scene.obj
    case = {"object": obj.name, "view": dict(view), "status": "ok", "error": None, "stage": None}
    t0 = time.perf_counter()
    try:
        if true_surface:
            from types import SimpleNamespace

            from ..perception.truth import true_cloud

            res = SimpleNamespace(cloud=true_cloud(scene, TRUE_VOXEL), obstacles=np.zeros((0, 3)), objects=())
        else:
            res = cloud_from_scene(scene, noise, cfg.preprocess, cfg.unseen, target=target, rendering=rendering)
    except (JaxgraspError, ValueError, RuntimeError) as exc:
        timing["perception_s"] += time.perf_counter() - t0
        case.update(status=PERCEPTION_FAILED, stage="perception", error=f"{type(exc).__name__}: {exc}")
        return case
    timing["perception_s"] += time.perf_counter() - t0
    cloud = _repad(res.cloud, unseen_minimum=pad[1], points_minimum=pad[0])
    case["points"], case["unseen"] = cloud.num_points, cloud.num_unseen
    case["padded"] = [int(cloud.points.shape[0]), int(cloud.unseen.shape[0])]
    obs_pts = np.asarray(getattr(res, "obstacles", np.zeros((0, 3))))
    case["objects_seen"] = len(getattr(res, "objects", ())) or 1
    case["background_objects"] = sum(bool(getattr(o, "background", False)) for o in getattr(res, "objects", ()))
    case["obstacle_points"] = int(len(obs_pts))
    obs = Obstacles.create(obs_pts, getattr(res, "obstacle_ids", None)) if obstacles and len(obs_pts) else None
    gripper, search = cfg.gripper_value(), cfg.search_value()
    try:
        idx = grasp_indices(cloud, normals)

        def call():
            c = evaluate(cloud, gripper, search, idx, obstacles=obs)
            jax.block_until_ready(c.reason)
            return c

        t1 = time.perf_counter()
        with count_compiles() as n:
            cands = call()
        first = time.perf_counter() - t1
        if n.count:
            t2 = time.perf_counter()
            cands = call()
            steady = time.perf_counter() - t2
            timing["kernel_compiles"] += n.count
            timing["kernel_compile_s"] += max(0.0, first - steady)
            timing["kernel_steady_s"].append(steady)
        else:
            timing["kernel_steady_s"].append(first)
    except (JaxgraspError, ValueError, RuntimeError) as exc:
        case.update(status=KERNEL_FAILED, stage="kernel", error=f"{type(exc).__name__}: {exc}")
        return case
    G, M, K = cands.shape
    arm = _arm(cfg, scene)
    if obs is not None:  # the arm's links clear of the other objects too (jaxgrasp.reach)
        arm = arm.with_obstacles(np.asarray(obs.valid_points()), cfg.search.neighbour_clearance)
    ref = reference(cloud, search)
    centre = ref.centre
    case["volume_m3"] = float(ref.volume)  # the grip force every episode of the case is commanded from
    case["grip_force_n"] = float(cfg.sim.grip_command(ref.volume))
    feasible = ranking(cands, search, ref)
    # The arm's reachability (ALGORITHM.md 6b): each selection walks its own order (ranking,
    # random permutation, reversed ranking) through the IK until it has its reachable picks, so
    # top, random and worst are all drawn from the kernel-feasible, reachable candidates.
    t3 = time.perf_counter()
    top, cands = reachable_ranking(cands, arm, TOP, order=feasible)
    # random: a permutation of the feasible candidates in index order, not in ranked order, so
    # that the random baseline does not depend on the ranking rule being measured
    rand, cands = reachable_ranking(cands, arm, RANDOM, order=rng.permutation(np.sort(feasible)))
    worst, cands = reachable_ranking(cands, arm, WORST, order=feasible[::-1])
    timing["reach_s"] += time.perf_counter() - t3
    counts = cands.counts()
    case.update(grasp_points=int(M), angles=int(K), candidates=int(G * M * K), feasible=int(feasible.size),
                reasons_kernel={k: int(v) for k, v in counts.items()})
    if not top.size:
        case.update(status=NO_GRASP, stage="selection",
                    error="no feasible candidate" if not feasible.size else "no reachable feasible candidate")
        return case
    picks = {"top": [int(i) for i in top], "random": [int(i) for i in rand], "worst": [int(i) for i in worst]}
    if proxy_k:
        # the planner's own physics check (no ground truth): the top proxy_k reachable
        # candidates simulated on a convex proxy of the perceived objects; its pick is the first
        # that held there (the top-1 when none did)
        ptop, cands = reachable_ranking(cands, arm, int(proxy_k), order=feasible)
        picks["proxy_ranked"] = [int(i) for i in ptop]
        t4 = time.perf_counter()
        po = proxy_outcomes(res, scene, cfg, cands, ptop, ref.volume)
        timing["proxy_s"] = timing.get("proxy_s", 0.0) + time.perf_counter() - t4
        case["proxy_outcomes"] = po
        held = [i for i, o in zip(picks["proxy_ranked"], po) if o["success"]]
        picks["proxy_pick"] = [held[0] if held else picks["proxy_ranked"][0]]
    order = feasible
    rank = {int(f): r for r, f in enumerate(order)}
    uniq = list(dict.fromkeys(i for sel in picks.values() for i in sel))
    grasps = {i: to_grasp(cands, i) for i in uniq}
    case["candidates_verified"] = {
        str(i): {"rank": rank[i], "sigma_deg": float(np.degrees(grasps[i].sigma)), "width_m": float(grasps[i].width),
                 "n_grasped": int(grasps[i].n_grasped), "lift_m": float(np.asarray(cands.lift).ravel()[i]),
                 "centre_distance_m": float(np.linalg.norm(grasps[i].pose[:3, 3] - centre)),
                 "pose_world": np.round(scene.camera_to_world(grasps[i].pose), 6).tolist()} for i in uniq}
    case["picks"] = picks
    case["_poses"] = {i: scene.camera_to_world(grasps[i].pose) for i in uniq}
    case["_lifts"] = {i: (grasps[i].lift, grasps[i].width) for i in uniq}
    case["_scene"] = scene
    return case


# ----------------------------------------------------------------------------------- physics


def proxy_outcomes(res, scene, cfg, cands, idx, volume: float = 0.0) -> list[dict]:
    """Outcomes (``{"success", "reason", "lift_m", "final_lift_m", "shift_in_hand_m",
    "rotation_in_hand_deg"}`` of :class:`jaxgrasp.sim.Outcome`, one per index of ``idx`` into the flattened
    candidates ``cands``) of the episodes on a PROXY of the perceived scene: the target's seen and
    unseen points (``res``, a :class:`jaxgrasp.perception.PerceptionResult`) as one convex body
    (:func:`jaxgrasp.sim.cloud_proxy`: shaped by ``sim.proxy_shape``, ``sim.object_density``,
    ``sim.object_friction``), each other object's likewise, the arm where the benchmark's physics puts it, the hand
    pressing with the force commanded for the target's estimated ``volume`` [m^3] (the case's
    :attr:`jaxgrasp.select.Reference.volume`). Nothing of the true object is used but the camera pose and the table
    height."""
    from ..errors import SimulationError
    from ..objects.base import TableScene
    from ..select import to_grasp
    from ..sim import cloud_proxy, verify_many

    pose = np.asarray(scene.camera_pose, float)
    obj, T = cloud_proxy(res.cloud.valid_points(), res.cloud.valid_unseen(), pose, scene.table_z, cfg.sim)
    others = []
    for k, (_, p, _, u) in enumerate(getattr(res, "others", ()) or ()):
        if len(p) >= 4:  # the seen points are always kept: enough for a hull
            try:
                others.append(cloud_proxy(p, u, pose, scene.table_z, cfg.sim, name=f"proxy_other{k}"))
            except SimulationError:  # a flat sliver has no hull: it is left out of the proxy scene
                pass
    ps = TableScene(obj=obj, object_pose=T, camera_pose=pose, intrinsics=scene.intrinsics, table_z=scene.table_z,
                    others=tuple(others))
    g = cfg.gripper_value()
    gripper = tuple(float(np.asarray(v).reshape(-1)[0]) for v in (g.r1, g.r2, g.w))
    grasps = [to_grasp(cands, int(i)) for i in idx]
    poses = np.stack([scene.camera_to_world(gr.pose) for gr in grasps])
    outs = verify_many(poses, ps, gripper, config=_sim_config(cfg, scene), frame="world",
                       lift=[gr.lift for gr in grasps], width=[gr.width for gr in grasps],
                       volume=volume, **cfg.verify.options())
    return [{"success": bool(o.success), "reason": o.reason_name, "lift_m": float(o.lift),
             "final_lift_m": float(o.final_lift), "shift_in_hand_m": float(o.shift),
             "rotation_in_hand_deg": float(o.rotation_deg)} for o in outs]


def _sim_config(cfg, scene):
    """The ``sim`` settings of the benchmark's physics: the UR5 at ``sim.base_distance`` from
    the object along the default camera azimuth (the robot stays put while the views move)."""
    robot = math.radians(cfg.camera.azimuth_deg)
    xy = np.asarray(scene.object_pose)[:2, 3] + cfg.sim.base_distance * np.array([math.cos(robot), math.sin(robot)])
    return dataclasses.replace(cfg.sim, base_xy=(float(xy[0]), float(xy[1])))


def _arm(cfg, scene):
    """The planner's :class:`jaxgrasp.reach.Arm`: the physics scene's placement."""
    from ..reach import arm_for_cloud

    return arm_for_cloud(scene.camera_pose, np.asarray(scene.object_pose)[:3, 3], _sim_config(cfg, scene),
                         cfg.verify.episode(), scene.table_z)


def _simulate_object(cases: list[dict], cfg, backend: str, timing: dict) -> None:
    """All episodes of one object's cases in one :func:`jaxgrasp.sim.verify_many` call; fills
    each case's ``episodes`` (flat candidate index -> outcome dict) in place."""
    from ..errors import JaxgraspError
    from ..sim import verify_many

    todo = [c for c in cases if "_poses" in c]
    if not todo:
        return
    keys, poses, lifts, vols = [], [], [], []
    for ci, c in enumerate(todo):
        for i, T in c["_poses"].items():
            keys.append((ci, i))
            poses.append(T)
            lifts.append(c.get("_lifts", {}).get(i, (0.0, 0.0)))
            vols.append(c.get("volume_m3", 0.0))
    g = cfg.gripper_value()
    gripper = (float(np.asarray(g.r1).reshape(-1)[0]), float(np.asarray(g.r2).reshape(-1)[0]),
               float(np.asarray(g.w).reshape(-1)[0]))
    scene = todo[0]["_scene"]
    sim_cfg = _sim_config(cfg, scene)
    opts = cfg.verify.options()
    if backend:
        opts["backend"] = backend
    stats: dict = {}
    try:
        lift, width = np.asarray(lifts, float).reshape(-1, 2).T
        outs = verify_many(np.stack(poses), scene, gripper, config=sim_cfg, frame="world", timings=stats,
                           lift=lift, width=width, volume=np.asarray(vols, float), **opts)
    except (JaxgraspError, ValueError, RuntimeError) as exc:
        for c in todo:
            c.update(status=PHYSICS_FAILED, stage="physics", error=f"{type(exc).__name__}: {exc}")
        return
    finally:
        for k in ("plan_s", "compile_s", "sim_s"):
            timing[f"physics_{k}"] += float(stats.get(k, 0.0))
        timing["physics_calls"] += int(stats.get("physics_calls", 0))
        timing["episodes_simulated"] += int(stats.get("episodes", 0))
        timing["steps_simulated"] += int(stats.get("steps", 0))
        if stats.get("fallback"):
            timing["fallbacks"].append(stats["fallback"])
    for (ci, i), o in zip(keys, outs):
        d = o.to_dict()
        d.pop("q_grasp_rad", None)
        d.pop("index", None)
        todo[ci].setdefault("episodes", {})[str(i)] = d


def _finish_case(case: dict) -> dict:
    """Drop the working fields; add each selection's outcomes and rates."""
    case.pop("_poses", None)
    case.pop("_lifts", None)
    case.pop("_scene", None)
    eps = case.get("episodes")
    if case["status"] == "ok" and not eps:
        case.update(status=PHYSICS_FAILED, stage="physics", error="no episode came back")
    if case["status"] != "ok":
        case["top1"] = case["status"]
        return case
    for sel, idx in case["picks"].items():
        outs = [eps[str(i)] for i in idx]
        case[sel] = {"n": len(outs), "success": sum(o["success"] for o in outs),
                     "rate": sum(o["success"] for o in outs) / len(outs),
                     "reasons": [o["reason"] for o in outs]}
    first = eps[str(case["picks"]["top"][0])]
    case["top1"] = first["reason"]
    case["top1_success"] = bool(first["success"])
    return case


# ----------------------------------------------------------------------------------- totals


def wilson(k: int, n: int, z: float = 1.96) -> list:
    """Wilson score interval ``[lo, hi]`` of a success rate ``k / n`` (95 % for ``z = 1.96``);
    ``[0, 1]`` when ``n = 0``."""
    if n <= 0:
        return [0.0, 1.0]
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return [max(0.0, c - h), min(1.0, c + h)]


def _rates(ok: int, reasons: list, n_all: int, names) -> dict:
    """Success ``ok`` of ``n_all`` with its Wilson interval, the reasons counted, and the rate over
    the reachable episodes (an IK failure is the arm's, not the grasp's)."""
    from ..sim import OutcomeReason

    unreach = getattr(OutcomeReason, "UNREACHABLE", None)
    n_unreach = sum(r == unreach.name.lower() for r in reasons) if unreach is not None else 0
    reach = n_all - n_unreach
    return {"success": ok, "n": n_all, "rate": ok / n_all if n_all else float("nan"), "ci95": wilson(ok, n_all),
            "n_reachable": reach, "rate_reachable": ok / reach if reach else float("nan"),
            "reasons": _count(reasons, names)}


def totals(cases: list[dict]) -> dict:
    """Totals over the case records (see :func:`measure`): counts, rates in [0, 1] with 95 %
    Wilson intervals, and the outcome reasons of each selection. ``top1`` counts every case (a
    perception failure or no feasible grasp is a failure; ``rate_planned`` is over the planned
    cases); ``top``, ``random``, ``worst`` count episodes of the planned cases; ``top_any``: cases
    where at least one of the top-k lifted the object; ``any_verified``: cases where any simulated
    candidate (top, random or worst) lifted it, the ceiling a re-ranking of the sampled
    candidates could reach (an estimate from below of what the hand can grasp at all)."""
    from ..sim import OutcomeReason

    names = OutcomeReason.names()
    planned = [c for c in cases if c["status"] == "ok"]
    top1_ok = sum(bool(c.get("top1_success")) for c in planned)
    top1 = _rates(top1_ok, [c["top1"] for c in cases], len(cases), names)
    top1["rate_planned"] = top1_ok / len(planned) if planned else float("nan")
    out = {
        "cases": len(cases),
        "cases_planned": len(planned),
        "case_failures": {k: sum(c["status"] == k for c in cases) for k in CASE_FAILURES},
        "top1": top1,
    }
    for sel in ("top", "random", "worst"):
        reasons = [r for c in planned for r in c[sel]["reasons"]]
        out[sel] = _rates(sum(c[sel]["success"] for c in planned), reasons, len(reasons), names)
    any_ok = sum(c["top"]["success"] > 0 for c in planned)
    out["top_any"] = {"success": any_ok, "n": len(cases), "rate": any_ok / len(cases) if cases else float("nan"),
                      "ci95": wilson(any_ok, len(cases))}
    if any("proxy_pick" in c.get("picks", {}) for c in planned):
        pk = sum(c["proxy_pick"]["success"] for c in planned if "proxy_pick" in c)
        out["proxy_top1"] = {"success": pk, "n": len(cases), "rate": pk / len(cases), "ci95": wilson(pk, len(cases)),
                             "k": max(len(c["picks"]["proxy_ranked"]) for c in planned if "proxy_ranked" in c["picks"])}
        pairs = [(o["success"], c["episodes"][str(i)]["success"]) for c in planned if "proxy_ranked" in c["picks"]
                 for i, o in zip(c["picks"]["proxy_ranked"], c["proxy_outcomes"])]
        tp = sum(p and t for p, t in pairs)
        out["proxy_agreement"] = {
            "episodes": len(pairs), "agree": sum(p == t for p, t in pairs),
            "accuracy": sum(p == t for p, t in pairs) / len(pairs) if pairs else float("nan"),
            "proxy_held": sum(p for p, _ in pairs), "object_held": sum(t for _, t in pairs), "both_held": tp,
            "precision": tp / max(1, sum(p for p, _ in pairs)), "recall": tp / max(1, sum(t for _, t in pairs))}
        out["proxy_confidence"] = _proxy_confidence(planned)
    any_v = sum(any(e["success"] for e in c["episodes"].values()) for c in planned)
    out["any_verified"] = {"success": any_v, "n": len(cases), "rate": any_v / len(cases) if cases else float("nan"),
                           "ci95": wilson(any_v, len(cases))}
    return out


def _proxy_confidence(planned: list) -> dict:
    """The proxy check as a confidence: of the planned cases with a proxy pick, those where some
    of the top ``K`` held on the proxy (``held``: the pick is the first that held) and those where
    none did (``none``: the pick is the top-1), each ``{cases, success, rate, ci95}`` (success:
    the pick lifted the true object)."""
    out = {}
    for key, want in (("held", True), ("none", False)):
        sel = [c for c in planned if "proxy_pick" in c
               and any(o["success"] for o in c["proxy_outcomes"]) == want]
        ok = sum(c["proxy_pick"]["success"] for c in sel)
        out[key] = {"cases": len(sel), "success": ok, "rate": ok / len(sel) if sel else float("nan"),
                    "ci95": wilson(ok, len(sel))}
    return out


def _count(values, names) -> dict:
    """``{name: count}`` in the order of ``names`` (then any other value), zero counts kept for
    ``names``."""
    c = {n: 0 for n in names}
    for v in values:
        c[v] = c.get(v, 0) + 1
    return c


# ----------------------------------------------------------------------------------- figure


def figure(cases: list[dict], path, title: str = "") -> Path:
    """Objects x views, each cell coloured by its top-1 outcome (PNG at ``path``)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from ..files import atomic_write
    from ..sim import OutcomeReason

    objects = list(dict.fromkeys(c["object"] for c in cases))
    V = max(sum(c["object"] == o for c in cases) for o in objects)
    labels = OutcomeReason.names() + list(CASE_FAILURES)
    ok_name = OutcomeReason.OK.name.lower()
    # distinct colours for the failure reasons: tab10 without its green (success), then tab20's light ones
    palette = [c for i, c in enumerate(plt.get_cmap("tab10").colors) if i != 2]
    palette += [c for i, c in enumerate(plt.get_cmap("tab20").colors) if i % 2 and i != 5]
    fixed = {ok_name: (0.17, 0.63, 0.17), PERCEPTION_FAILED: (0.15, 0.15, 0.15), KERNEL_FAILED: (0.4, 0.4, 0.4),
             NO_GRASP: (0.85, 0.85, 0.85), PHYSICS_FAILED: (0.55, 0.0, 0.55)}
    colours, k = {}, 0
    for name in labels:
        if name in fixed:
            colours[name] = (*fixed[name], 1.0)
        else:
            colours[name] = (*palette[k % len(palette)][:3], 1.0)
            k += 1
    img = np.ones((len(objects), V, 4))
    fig, ax = plt.subplots(figsize=(2.2 + 1.1 * V, 0.8 + 0.24 * len(objects)))
    for r, o in enumerate(objects):
        row = [c for c in cases if c["object"] == o]
        for j, c in enumerate(row):
            img[r, j] = colours.get(c["top1"], (1.0, 0.0, 1.0, 1.0))
            if c["status"] == "ok":
                lum = 0.299 * img[r, j, 0] + 0.587 * img[r, j, 1] + 0.114 * img[r, j, 2]
                ax.text(j, r, f"{c['top']['success']}/{c['top']['n']}", ha="center", va="center", fontsize=6,
                        color="black" if lum > 0.5 else "white")
    ax.imshow(img, aspect="auto", interpolation="nearest")
    ax.set_yticks(range(len(objects)), objects, fontsize=7)
    ax.set_xticks(range(V), [f"view {j + 1}" for j in range(V)], fontsize=7)
    ax.set_xticks(np.arange(-0.5, V, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, len(objects), 1), minor=True)
    ax.grid(which="minor", color="white", linewidth=1)
    ax.tick_params(which="minor", length=0)
    used = list(dict.fromkeys(c["top1"] for c in cases))
    ax.legend(handles=[Patch(color=colours.get(n, (1, 0, 1, 1)), label=n) for n in labels if n in used],
              loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, title="top-1 outcome", title_fontsize=7)
    ax.set_title(title or "top-1 outcome per object and view (text: top-5 successes)", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"), suffix=".png")
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------------- the run


def _device(backend: str, nthread=None) -> str:
    import os

    import jax

    d = jax.devices()[0]
    kernel = f"{d.platform} {getattr(d, 'device_kind', '')} ({jax.device_count()} device(s), jax {jax.__version__})"
    if backend == "mjx":
        return f"kernel and physics: {kernel}, MJX"
    return f"kernel: {kernel}; physics: cpu ({nthread or os.cpu_count()} threads, C MuJoCo rollout)"


def measure(cfg, names: list[str], views: int = 3, normals: int | None = DEFAULT_NORMALS, seed: int = 0,
            backend: str | None = None, added: dict | None = None, progress=None, on_object=None,
            pad=(256, 256), proxy_k: int = 0, true_surface: bool = False, background: str = "none") -> dict:
    """Run the benchmark; returns the JSON-ready result (``cases``, ``per_object``, ``totals``,
    ``timings``, ``sizes``). ``added``: object name -> extra view dicts (:func:`make_views`
    keys); ``progress(done, total, name)`` and ``on_object(name, cases)`` are called after each
    object; ``pad``: least padded sizes (points, unseen) of the clouds (powers of two);
    ``proxy_k``: > 0 also picks, per case, the first of the top ``proxy_k`` that holds on a convex
    proxy of the perceived cloud (:func:`proxy_outcomes`) and verifies that pick (``proxy_top1``);
    ``true_surface``: plan on each object's true surface instead of a perceived view
    (:func:`plan_scene`; the views then only seed the random picks' order and name the cases);
    ``background``: ``"wall"`` puts a fixed wall behind the table in every view (:func:`_plan_case`)."""
    from ..objects import get_object

    backend = backend or cfg.verify.backend
    timing = {"perception_s": 0.0, "reach_s": 0.0, "kernel_compiles": 0, "kernel_compile_s": 0.0, "kernel_steady_s": [],
              "physics_plan_s": 0.0, "physics_compile_s": 0.0, "physics_sim_s": 0.0, "physics_calls": 0,
              "episodes_simulated": 0, "steps_simulated": 0, "fallbacks": []}
    cases: list[dict] = []
    t_start = time.perf_counter()
    for n_obj, name in enumerate(names):
        obj = get_object(name)
        rng = np.random.default_rng([int(seed), zlib.crc32(name.encode()), 1])
        vlist = make_views(name, views, seed, cfg.camera) + list((added or {}).get(name, []))
        mine = []
        for j, view in enumerate(vlist):
            case = _plan_case(obj, view, cfg, normals, rng, timing, pad, proxy_k, true_surface, background)
            case["view_index"] = j
            mine.append(case)
        t0 = time.perf_counter()
        _simulate_object(mine, cfg, backend, timing)
        timing.setdefault("physics_wall_s", 0.0)
        timing["physics_wall_s"] += time.perf_counter() - t0
        for c in mine:
            cases.append(_finish_case(c))
        if on_object:
            on_object(name, mine)
        if progress:
            progress(n_obj + 1, len(names), name)
    steady = timing.pop("kernel_steady_s")
    timing["kernel_steady_total_s"] = float(sum(steady))
    timing["kernel_steady_median_s"] = float(statistics.median(steady)) if steady else float("nan")
    timing["kernel_calls"] = len(steady)
    timing["total_s"] = time.perf_counter() - t_start
    per_object = {}
    for name in dict.fromkeys(c["object"] for c in cases):
        per_object[name] = totals([c for c in cases if c["object"] == name])
    return {"cases": cases, "per_object": per_object, "totals": totals(cases), "timings": timing,
            "backend": backend}


def _rate(t: dict) -> str:
    return "-" if not t["n"] else f"{t['success']}/{t['n']}"


_SHORT = {"ok": "OK", "perception_failed": "PERC-FAIL", "kernel_failed": "KERN-FAIL", "no_grasp": "no-grasp",
          "physics_failed": "PHYS-FAIL"}


_WIDTH = 22  #: characters of a view column (the longest outcome names)


def _head(V: int) -> str:
    head = (f"{'object':<20} " + " ".join(f"{'view %d' % (j + 1):<{_WIDTH}}" for j in range(V))
            + f" | {'top-5':>6} {'random':>7} {'worst':>6} | {'points':>6} {'feasible':>8}")
    return head + "\n" + "-" * len(head)


def _row(name: str, row: list, V: int) -> str:
    """One object's table row from its case records."""
    t = totals(row)
    cells = [_SHORT.get(c["top1"], c["top1"])[:_WIDTH] for c in row] + [""] * (V - len(row))
    pts = [c["points"] for c in row if "points" in c]
    feas = [c["feasible"] for c in row if "feasible" in c]
    return (f"{name:<20} " + " ".join(f"{x:<{_WIDTH}}" for x in cells)
            + f" | {_rate(t['top']):>6} {_rate(t['random']):>7} {_rate(t['worst']):>6} | "
            f"{int(np.mean(pts)) if pts else '-':>6} {int(np.mean(feas)) if feas else '-':>8}")


def _print_failures(r: dict) -> None:
    for c in r["cases"]:
        if c["status"] != "ok":
            v = c["view"]
            print(f"  {c['object']} view {c['view_index'] + 1} (d {v['distance']:.2f} m, el {v['elevation_deg']:.0f}, "
                  f"az {v['azimuth_deg']:.0f} deg): {c['status']} at {c['stage']}: {c['error']}")


def _print_totals(r: dict) -> None:
    t = r["totals"]

    def pct(x):
        return "n/a" if not np.isfinite(x) else f"{100 * x:.1f} %"

    def ci(s):
        return f"[{100 * s['ci95'][0]:.0f}-{100 * s['ci95'][1]:.0f} %]"

    def reasons(d):
        return ", ".join(f"{k} {v}" for k, v in d.items() if v)

    print(f"totals over {t['cases']} cases ({t['cases_planned']} planned; "
          + ", ".join(f"{k} {v}" for k, v in t["case_failures"].items()) + "); 95 % Wilson intervals:")
    s = t["top1"]
    print(f"  top-1 success   {s['success']:>4}/{s['n']:<4} = {pct(s['rate']):>7} {ci(s):<11} "
          f"({pct(s['rate_planned'])} of planned cases, {pct(s['rate_reachable'])} of reachable)  "
          f"reasons: {reasons(s['reasons'])}")
    for sel, label in (("top", f"top-{TOP}"), ("random", "random feas."), ("worst", f"worst-{WORST} sigma")):
        s = t[sel]
        print(f"  {label:<15} {s['success']:>4}/{s['n']:<4} = {pct(s['rate']):>7} {ci(s):<11} "
              f"({pct(s['rate_reachable'])} of reachable)  reasons: {reasons(s['reasons'])}")
    s = t["top_any"]
    print(f"  any of top-{TOP}    {s['success']:>4}/{s['n']:<4} = {pct(s['rate']):>7} {ci(s):<11} (cases)")
    s = t.get("proxy_top1")
    if s:
        print(f"  proxy-checked   {s['success']:>4}/{s['n']:<4} = {pct(s['rate']):>7} {ci(s):<11} (cases: the first of the "
              f"top-{s['k']} that held on a convex proxy of the perceived cloud, else the top-1)")
        a = t["proxy_agreement"]
        print(f"  proxy verdicts  {a['agree']:>4}/{a['episodes']:<4} = {pct(a['accuracy']):>7} agree with the object's "
              f"(held on the proxy {a['proxy_held']}, on the object {a['object_held']}, both {a['both_held']}: "
              f"precision {pct(a['precision'])}, recall {pct(a['recall'])})")
        h, n = t["proxy_confidence"]["held"], t["proxy_confidence"]["none"]
        print(f"  proxy confidence: some of the top-{s['k']} held on the proxy in {h['cases']} cases, its pick lifted "
              f"{h['success']} = {pct(h['rate'])} {ci(h)}; none held in {n['cases']}, the top-1 lifted "
              f"{n['success']} = {pct(n['rate'])} {ci(n)}")
    s = t["any_verified"]
    print(f"  any simulated    {s['success']:>4}/{s['n']:<4} = {pct(s['rate']):>7} {ci(s):<11} (cases where any of the "
          f"top, random and worst candidates lifted the object: the sampled ceiling of a re-ranking)")


def _print_timings(r: dict) -> None:
    tm = r["timings"]
    print(f"time [s]: perception {tm['perception_s']:.1f} (render + pipeline, {len(r['cases'])} views); "
          f"kernel: {tm['kernel_compiles']} compile(s) {tm['kernel_compile_s']:.1f}, steady "
          f"{tm['kernel_steady_total_s']:.1f} over {tm['kernel_calls']} calls (median "
          f"{tm['kernel_steady_median_s'] * 1e3:.0f} ms); physics: IK plan {tm['physics_plan_s']:.1f}, compile "
          f"{tm['physics_compile_s']:.1f}, simulation {tm['physics_sim_s']:.1f} ({tm['episodes_simulated']} episodes, "
          f"{tm['steps_simulated']} steps, {tm['physics_calls']} physics call(s)), physics wall "
          f"{tm.get('physics_wall_s', 0.0):.1f}"
          + (f"; proxy check {tm['proxy_s']:.1f} (the planner's physics on the perceived clouds)" if "proxy_s" in tm else "")
          + f"; total {tm['total_s']:.1f}")


def _commit():
    """The source tree's git commit (with ``+dirty`` if it has changes), or None."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        if rev.returncode:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=here.parent, capture_output=True,
                               text=True, timeout=10)
        return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def _noise_overrides(presets) -> list[str]:
    """:data:`NOISE`, unless a preset sets the camera's sensor model (e.g. ``--preset
    camera/structured_light``): then the preset's."""
    from ..config import load_yaml, resolve_preset

    for name in presets:
        if "noise" in (load_yaml(resolve_preset(name)).get("camera") or {}):
            return []
    return list(NOISE)


def object_names_arg(text: str) -> list[str]:
    """The object names of ``--objects``: comma-separated names, where ``heldout`` stands for the
    held-out set (:func:`jaxgrasp.objects.heldout.heldout_names`, :data:`~jaxgrasp.objects.heldout.HELDOUT_COUNT`
    objects) and ``heldout:N`` for its first ``N``, ``generated`` and ``generated:N`` likewise for
    the generated development set (:func:`~jaxgrasp.objects.heldout.generated_names`);
    duplicates dropped, order kept."""
    from ..errors import InputError
    from ..objects.heldout import GENERATED_COUNT, HELDOUT_COUNT, MAX_INDEX, generated_names, heldout_names

    sets = {"heldout": (heldout_names, HELDOUT_COUNT), "generated": (generated_names, GENERATED_COUNT)}
    out = []
    for token in (t.strip() for t in str(text).split(",")):
        if not token:
            continue
        head, sep, count = token.partition(":")
        if head in sets and not sep:
            out += sets[head][0](sets[head][1])
        elif head in sets:
            if not count.isdigit() or not 1 <= int(count) <= MAX_INDEX + 1:
                raise InputError(f"--objects: {token!r}: N of {head}:N must be an integer in [1, {MAX_INDEX + 1}]")
            out += sets[head][0](int(count))
        else:
            out.append(token)
    if not out:
        raise InputError(f"--objects: no object name in {text!r}")
    return list(dict.fromkeys(out))


def run(args) -> int:
    """``jaxgrasp bench --quality`` entry point."""
    from ..config import load_config
    from ..errors import InputError
    from ..files import save_json_atomic
    from ..objects import development_names, get_object

    quick = bool(getattr(args, "quick", False))
    presets = list(getattr(args, "preset", None) or [])
    overrides = _noise_overrides(presets) + list(getattr(args, "overrides", None) or [])
    cfg = load_config(*presets, overrides=overrides)
    if getattr(args, "objects", None):
        names = object_names_arg(args.objects)
    else:
        names = list(QUICK_OBJECTS) if quick else development_names()
    for n in names:
        get_object(n)  # unknown names fail before any work
    views = getattr(args, "views", None)
    views = int(views if views is not None else (1 if quick else 3))
    if views < 0 or not (views * len(names) or getattr(args, "add_views", None)):
        raise InputError(f"--views: must be >= 0 and leave at least one case, got {views}")
    proxy_k = int(getattr(args, "proxy_select", 0) or 0)
    if proxy_k < 0:
        raise InputError(f"--proxy-select: must be >= 0 (0: off), got {proxy_k}")
    normals = getattr(args, "normals", None) or (QUICK_NORMALS if quick else cfg.search.num_normals)
    normals = None if normals is None else int(normals)
    true_surface = bool(getattr(args, "true_surface", False))
    background = getattr(args, "background", None) or "none"
    if background not in ("none", "wall"):
        raise InputError(f"--background: must be none or wall, got {background!r}")
    added: dict = {}
    for text in getattr(args, "add_views", None) or []:
        name, view = _parse_add_view(text)
        get_object(name)
        if name not in names:
            names.append(name)
        added.setdefault(name, []).append(view)
    backend = getattr(args, "verify_backend", None) or cfg.verify.backend
    seed = int(getattr(args, "seed", 0) or 0)
    vc, g, nz = cfg.verify, cfg.gripper, cfg.camera.noise
    n_views = views * len(names) + sum(map(len, added.values()))
    print(f"grasp-success benchmark: {len(names)} objects x {views} views"
          + (f" + {n_views - views * len(names)} added view(s)" if added else "")
          + f" = {n_views} cases; grasp points per case: {normals or 'every point'}; seed {seed}")
    print(f"device: {_device(backend, vc.threads or None)}; physics backend {backend}")
    if true_surface:
        print(f"clouds: each object's TRUE surface (--true-surface: complete, noise-free, {TRUE_VOXEL * 1e3:g} mm voxels, "
              "the true table plane, no unseen part); the views below only seed the random picks")
    if background == "wall":
        print(f"background: a fixed wall 2 m wide behind the table in every view (rendered and in the physics), "
              f"{WALL_BEYOND[0]:g}-{WALL_BEYOND[1]:g} m behind the object, {WALL_TOP[0]:g}-{WALL_TOP[1]:g} m above the "
              "table (seeded per view)")
    print(f"camera {cfg.camera.width}x{cfg.camera.height} px, f {cfg.camera.fx:g} px; views: azimuth within "
          f"+-{AZIMUTH_SPAN:g} deg of the robot's ({cfg.camera.azimuth_deg:g} deg), elevation {ELEVATION[0]:g}-"
          f"{ELEVATION[1]:g} deg, distance {DISTANCE[0]:g}-{DISTANCE[1]:g} m; noise sigma = {nz.sigma_a * 1e3:g} mm + "
          f"{nz.sigma_b * 1e3:g} mm/m^2 z^2 ({nz.sigma(0.6) * 1e3:.2f} mm at 0.6 m), dropout "
          f"{nz.dropout_start_deg:g}-{nz.dropout_end_deg:g} deg")
    print(f"gripper r1 {g.r1 * 1e3:.0f} mm, r2 {g.r2 * 1e3:.0f} mm, w {g.w * 1e3:.0f} mm; "
          f"{cfg.search.num_angles} axis angles; per case verified: top-1 (of) top-{TOP}, {RANDOM} random feasible, "
          f"{WORST} worst sigma; physics on the true object")
    V = views + max((len(v) for v in added.values()), default=0)
    print(_head(V), flush=True)
    r = measure(cfg, names, views, normals, seed, backend, added,
                on_object=lambda name, row: print(_row(name, row, V), flush=True),
                pad=QUICK_PAD if quick else (256, 256), proxy_k=proxy_k, true_surface=true_surface,
                background=background)
    nstep = vc.episode().phases(cfg.sim.timestep).nstep

    def plain(section):
        try:
            return json.loads(json.dumps(dataclasses.asdict(section), default=str))
        except (TypeError, ValueError):
            return repr(section)
    r.update({
        "benchmark": "quality",
        "device": _device(backend, vc.threads or None),
        "config_sources": [str(s) for s in cfg.sources],
        "objects": names, "views_per_object": views, "added_views": added, "normals": normals, "seed": seed,
        "selection": {"top": TOP, "random": RANDOM, "worst": WORST, "proxy_select": proxy_k},
        "clouds": f"true surface ({TRUE_VOXEL * 1e3:g} mm voxels)" if true_surface else "perceived",
        "background": background,
        "view_sampling": {"azimuth_span_deg": AZIMUTH_SPAN, "robot_azimuth_deg": cfg.camera.azimuth_deg,
                          "elevation_deg": list(ELEVATION), "distance_m": list(DISTANCE)},
        "camera_noise": dataclasses.asdict(nz),
        "gripper_m": {"r1": float(g.r1), "r2": float(g.r2), "w": float(g.w)},
        "steps_per_episode": nstep,
        "git_commit": _commit(),
        "settings": {k: plain(getattr(cfg, k)) for k in ("camera", "preprocess", "unseen", "search", "verify", "sim")},
    })
    _print_failures(r)
    _print_totals(r)
    _print_timings(r)
    out = getattr(args, "json", None)
    if out:
        print(f"wrote {save_json_atomic(out, r)}")
    png = getattr(args, "png", None)
    if png:
        print(f"wrote {figure(r['cases'], png)}")
    return 0
