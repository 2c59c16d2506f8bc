"""``jaxgrasp bench --perception``: does perception hold on noisy sensors, or say that it does not?

For every object of the development set (or ``--objects``), ``--views`` seeded views (those of
``--quality``, at the distance where the noise levels are stated, :data:`DISTANCE`) and every
noise level of ``--noise-levels`` (depth noise std along the rays at 0.6 m [mm], growing with the
square of the distance, with the artefacts of :data:`ARTEFACTS`: flying pixels at depth edges,
holes, grazing dropout), the scene is rendered and perceived twice on the same image:

* **current**: the configuration's ``preprocess`` (noise-aware table band, outlier removal, the
  cluster checks);
* **before** (:data:`BEFORE`): the pipeline as it was before them (a fixed 5 mm band, no outlier
  removal, no checks), the reference measured in the same run.

Per run: perceived or the error raised; the distance of every perceived object point to the true
object mesh (open3d ``compute_distance``): median, 95th percentile, the share within 5 mm; the
share of **table points**: points nearer the true table top than the object surface and more than
:data:`TABLE_TOL` from the object. A run is **good** when perceived with >= 95 % of its points
within 5 mm and < 1 % table points, a **clear error** when refused with a
:class:`~jaxgrasp.errors.PerceptionError`, and **silent** when it was perceived but is not good:
the failure this benchmark exists to catch. Target: up to 3 mm every run good; at 5 mm every run
good or a clear error; never silent (and above all never a silent *table cloud*: a perceived
cloud with >= 1 % table points, counted apart).

``--background wall`` puts a wall behind the table in every view (:func:`wall_of`,
:func:`jaxgrasp.objects.scene.with_wall`): the background of most real views, larger than the
object and crossing the table's plane beyond its edge; a third pipeline, ``no_background``, is
the current one with ``preprocess.background`` off (the wall's points taken for table noise, the
wall for the object).

Printed: the device, the sizes, one row per level and pipeline, the time per run (render and
perception apart). Written (``--json``, atomically): every run.
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import numpy as np

from .quality import WALL_BEYOND, WALL_TOP, wall_of  # the views' walls (shared with --quality)

__all__ = ["LEVELS", "ARTEFACTS", "BEFORE", "DISTANCE", "TABLE_TOL", "WALL_BEYOND", "WALL_TOP", "add_arguments", "measure",
           "pipelines", "run", "noise_at", "wall_of"]

LEVELS = (0.0, 1.0, 2.0, 3.0, 5.0)  #: [mm] depth noise std along the rays at 0.6 m
DISTANCE = 0.6  #: [m] camera distance of every view (where the levels are stated)
TABLE_TOL = 0.003  #: [m] a table point lies farther than this from the object surface
WITHIN = 0.005  #: [m] "on the surface" distance of the target
GOOD_SHARE, TABLE_SHARE = 0.95, 0.01  #: target: share within WITHIN, largest share of table points

#: the sensor artefacts of every level (fields of :class:`~jaxgrasp.perception.camera.CameraNoise`)
ARTEFACTS = {"direction": "ray", "dropout_start_deg": 75.0, "dropout_end_deg": 88.0, "flying_fraction": 0.5,
             "flying_edge": 0.02, "hole_fraction": 0.02, "hole_size": 8}

#: ``preprocess`` overrides that give the pipeline as it was before the noise-aware table band,
#: the outlier removal and the cluster checks
BEFORE = {"plane_sigmas": 0.0, "outlier_neighbors": 0, "max_table_fraction": 1.0, "max_object_size": 10.0,
          "border_px": 0, "max_depth_noise": 0.1, "smooth_neighbors": 0, "flying_neighbors": 0, "background": False}


def add_arguments(p) -> None:
    """Options of the perception benchmark (``--objects``, ``--views``, ``--seed``, ``--json``,
    ``--preset``, ``--set`` are shared with the other modes)."""
    p.add_argument("--perception", action="store_true",
                   help="perception under sensor noise: object points' distance to the true mesh, table points, "
                        "errors, per noise level (current pipeline and the one before, same images)")
    p.add_argument("--noise-levels", metavar="MM", default=",".join(f"{v:g}" for v in LEVELS),
                   help="comma-separated depth-noise std along the rays at 0.6 m [mm] (default 0,1,2,3,5)")
    p.add_argument("--background", choices=("none", "wall"), default="none",
                   help="wall: a wall behind the table in every view (seeded: WALL_BEYOND behind the object, "
                        "WALL_TOP above the table); --perception adds a third pipeline, the current one with "
                        "preprocess.background off; --quality (and --clutter) keeps the wall, fixed, in the physics (default: none)")


def noise_at(level_mm: float, seed: int):
    """The :class:`~jaxgrasp.perception.camera.CameraNoise` of a level: std ``level_mm`` [mm] at
    0.6 m along the rays, growing with the square of the distance, and :data:`ARTEFACTS`."""
    from ..perception.camera import CameraNoise

    return CameraNoise(sigma_a=0.0, sigma_b=level_mm * 1e-3 / DISTANCE**2, seed=int(seed), **ARTEFACTS)


def _distances(res, rendering, scene) -> dict:
    """Distances of the perceived points to the true object mesh and the table-point share."""
    import open3d as o3d

    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(np.ascontiguousarray(rendering.object_vertices, np.float32)),
                     o3d.core.Tensor(np.ascontiguousarray(rendering.object_faces, np.uint32)))
    pts = np.asarray(res.points, float)
    d_obj = rc.compute_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy().astype(float)
    T = np.asarray(scene.camera_pose, float)
    z_world = pts @ T[:3, :3].T[:, 2] + T[2, 3]
    d_table = np.abs(z_world - float(scene.table_z))
    table = (d_table < d_obj) & (d_obj > TABLE_TOL)
    return {"points": int(len(pts)), "median_mm": float(np.median(d_obj) * 1e3),
            "p95_mm": float(np.percentile(d_obj, 95) * 1e3), "within": float(np.mean(d_obj < WITHIN)),
            "table": float(np.mean(table))}


def _one(scene, noise, configs: dict, unseen) -> dict:
    """Render once, perceive with each named ``preprocess`` config; a dict per config."""
    from ..errors import JaxgraspError
    from ..perception.camera import render
    from ..perception.io import RawCloud
    from ..perception.pipeline import perceive

    t0 = time.perf_counter()
    rendering = render(scene, noise)
    t_render = time.perf_counter() - t0
    raw = RawCloud(rendering.points, np.asarray(scene.camera_pose, float), f"scene:{scene.obj.name}",
                   scene.intrinsics)
    out = {}
    for name, cfg in configs.items():
        t1 = time.perf_counter()
        rec: dict = {"render_s": t_render}
        try:
            res = perceive(raw, cfg, unseen)
        except (JaxgraspError, ValueError, RuntimeError) as exc:
            rec.update(status="error", error=f"{type(exc).__name__}: {exc}", perceive_s=time.perf_counter() - t1)
            out[name] = rec
            continue
        rec["perceive_s"] = time.perf_counter() - t1
        rec.update(_distances(res, rendering, scene))
        rec["depth_noise_mm"] = None if res.depth_noise is None else res.depth_noise * 1e3
        rec["band_mm"] = None if res.plane_band is None else res.plane_band * 1e3
        good = rec["within"] >= GOOD_SHARE and rec["table"] < TABLE_SHARE
        rec["status"] = "good" if good else "silent"
        out[name] = rec
    return out


def pipelines(background: str = "none") -> tuple:
    """The pipelines compared: ``current`` and ``before`` (:data:`BEFORE`), and with a
    ``background`` the current one without background recognition (``no_background``)."""
    return ("current", "before") + (("no_background",) if background != "none" else ())


def measure(names, views: int, seed: int, levels, cfg, background: str = "none") -> list[dict]:
    """Every run: dicts of ``object``, ``view``, ``level_mm`` (and with ``background="wall"``
    the wall's ``wall_beyond_m``, ``wall_top_m``) and, per pipeline (:func:`pipelines`), the
    record of :func:`_one`."""
    from ..objects import get_object, make_scene
    from ..objects.scene import with_wall
    from .quality import make_views

    intr, base_view, _ = cfg.camera.native()
    configs = {"current": cfg.preprocess, "before": dataclasses.replace(cfg.preprocess, **BEFORE)}
    if background != "none":
        configs["no_background"] = dataclasses.replace(cfg.preprocess, background=False)
    runs = []
    for name in names:
        obj = get_object(name)
        for j, view in enumerate(make_views(name, views, seed, cfg.camera)):
            v = dataclasses.replace(base_view, distance=DISTANCE, elevation_deg=view["elevation_deg"],
                                    azimuth_deg=view["azimuth_deg"], object_yaw_deg=0.0)
            scene = make_scene(obj, v, intr)
            extra = {}
            if background == "wall":
                beyond, top = wall_of(view)
                scene = with_wall(scene, beyond, top)
                extra = {"wall_beyond_m": beyond, "wall_top_m": top}
            for lvl in levels:
                rec = _one(scene, noise_at(lvl, view["noise_seed"]), configs, cfg.unseen)
                runs.append({"object": name, "view": j, "elevation_deg": view["elevation_deg"],
                             "azimuth_deg": view["azimuth_deg"], "level_mm": float(lvl), **extra, **rec})
    return runs


def summary(runs: list[dict], level: float, pipeline: str) -> dict:
    """Totals of one level and pipeline."""
    rs = [r[pipeline] for r in runs if r["level_mm"] == level]
    ok = [r for r in rs if r["status"] != "error"]
    errors: dict = {}
    for r in rs:
        if r["status"] == "error":
            msg = r["error"]
            kind = ("depth noise" if "depth noise estimated from the table" in msg else
                    "table in cluster" if "contains the table" in msg else
                    "image border" if "image's" in msg else
                    "too large" if "spans" in msg else "other")
            errors[kind] = errors.get(kind, 0) + 1
    med = lambda xs: statistics.median(xs) if xs else float("nan")  # noqa: E731
    return {
        "level_mm": level, "pipeline": pipeline, "runs": len(rs), "perceived": len(ok),
        "good": sum(r["status"] == "good" for r in rs), "silent": sum(r["status"] == "silent" for r in rs),
        "table_clouds": sum(r["status"] == "silent" and r["table"] >= TABLE_SHARE for r in rs),
        "errors": errors,
        "median_mm": med([r["median_mm"] for r in ok]), "p95_mm": med([r["p95_mm"] for r in ok]),
        "worst_p95_mm": max([r["p95_mm"] for r in ok], default=float("nan")),
        "worst_within": min([r["within"] for r in ok], default=float("nan")),
        "worst_table": max([r["table"] for r in ok], default=float("nan")),
    }


def run(args) -> int:
    """``jaxgrasp bench --perception`` entry point."""
    import platform

    from ..config import load_config
    from ..errors import InputError
    from ..files import save_json_atomic
    from ..objects import development_names, get_object

    cfg = load_config(*(getattr(args, "preset", None) or []), overrides=getattr(args, "overrides", None) or [])
    from .quality import object_names_arg

    names = object_names_arg(args.objects) if getattr(args, "objects", None) else development_names()
    for n in names:
        get_object(n)
    views = int(args.views if getattr(args, "views", None) is not None else 3)
    try:
        levels = [float(v) for v in str(args.noise_levels).split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--noise-levels: expected comma-separated millimetres, got {args.noise_levels!r}") from None
    if not levels or any(not 0 <= v <= 50 for v in levels) or views < 1:
        raise InputError(f"--noise-levels: each in [0, 50] mm, and --views >= 1; got {args.noise_levels!r}, "
                         f"views {views}")
    print(f"device: cpu ({platform.processor() or platform.machine()}; open3d ray casting and preprocessing)")
    print(f"sizes: {len(names)} objects x {views} views x {len(levels)} noise levels ({', '.join(f'{v:g}' for v in levels)} "
          f"mm along the rays at {DISTANCE:g} m, quadratic in distance) = {len(names) * views * len(levels)} images, "
          f"{cfg.camera.width}x{cfg.camera.height} px; artefacts: flying pixels {ARTEFACTS['flying_fraction']:g} at "
          f"{ARTEFACTS['flying_edge'] * 1e3:g} mm edges, holes {ARTEFACTS['hole_fraction']:.0%}, dropout "
          f"{ARTEFACTS['dropout_start_deg']:g}-{ARTEFACTS['dropout_end_deg']:g} deg")
    background = getattr(args, "background", "none") or "none"
    if background == "wall":
        print(f"background: a wall 2 m wide behind the table in every view, {WALL_BEYOND[0]:g}-{WALL_BEYOND[1]:g} m "
              f"behind the object (the table reaches {cfg.camera.table_half_extent:g} m), {WALL_TOP[0]:g}-{WALL_TOP[1]:g} "
              "m above the table (seeded per view)")
    t0 = time.perf_counter()
    runs = measure(names, views, int(getattr(args, "seed", 0) or 0), levels, cfg, background)
    wall = time.perf_counter() - t0
    rows = [summary(runs, lvl, p) for lvl in levels for p in pipelines(background)]
    print(f"{'level':>6} {'pipeline':<13} {'good':>9} {'silent':>6} {'(table)':>7} {'errors':<28} {'median':>7} "
          f"{'p95':>6} {'worst p95':>9} {'worst <5mm':>10} {'worst table':>11}")
    for r in rows:
        err = ", ".join(f"{k} {v}" for k, v in r["errors"].items()) or "-"
        print(f"{r['level_mm']:>4g}mm {r['pipeline']:<13} {r['good']:>4}/{r['runs']:<4} {r['silent']:>6} "
              f"{r['table_clouds']:>7} {err:<28} "
              f"{r['median_mm']:>5.2f}mm {r['p95_mm']:>4.1f}mm {r['worst_p95_mm']:>7.1f}mm {r['worst_within']:>10.1%} "
              f"{r['worst_table']:>11.2%}")
    cur = [r for r in rows if r["pipeline"] == "current"]
    low_ok = all(r["good"] == r["runs"] for r in cur if r["level_mm"] <= 3.0)
    never_silent = all(r["silent"] == 0 for r in cur)
    no_table = all(r["table_clouds"] == 0 for r in cur)
    print(f"target (current): up to 3 mm every run good: {'met' if low_ok else 'NOT met'}; never silent: "
          f"{'met' if never_silent else 'NOT met'}; never a silent table cloud (>= 1 % table points): "
          f"{'met' if no_table else 'NOT met'}")
    print("(silent: perceived but not good; (table): of those, with >= 1 % table points; good: >= 95 % of the "
          "points within 5 mm of the true surface and < 1 % table points)")
    ren = [r["current"]["render_s"] for r in runs]
    per = [r["current"]["perceive_s"] for r in runs]
    print(f"time [s]: {wall:.1f} total; per image median render {statistics.median(ren):.3f}, perception "
          f"(current) {statistics.median(per):.3f}")
    if getattr(args, "json", None):
        path = save_json_atomic(args.json, {"benchmark": "perception", "levels_mm": levels, "distance_m": DISTANCE,
                                            "background": background,
                                            "artefacts": ARTEFACTS, "before": BEFORE, "summary": rows, "runs": runs,
                                            "objects": names, "views_per_object": views,
                                            "targets": {"low_levels_good": low_ok, "never_silent": never_silent,
                                                        "no_silent_table_cloud": no_table}})
        print(f"wrote {path}")
    return 0 if (low_ok and never_silent) else 1
