"""A long-lived planner: configuration in, compiled once, ``plan(cloud_or_file)`` many times.

:class:`Planner` is what a robot loop or a notebook keeps: it reads its configuration once,
pads every cloud to coarse shape buckets (:func:`coarse_padding`, so clouds of 1 k to 20 k points
share a few compiled kernels), and runs the whole path of ``jaxgrasp plan`` on each source:
perception (for files and rendered objects), the kernel, and the selection of the best
reachable grasp (ALGORITHM.md 6b-6c). The kernel compiles on the first cloud of each shape
bucket; with :func:`jaxgrasp.programs.enable` the compiled programs also outlive the process.

    planner = jaxgrasp.Planner()                 # configs/default.yaml
    result = planner.plan("scan.ply")            # a PlanResult
    result.grasp.pose                            # (4, 4) camera-from-gripper [m]

``jaxgrasp plan A.ply B.ply C.ply`` uses one Planner for all its files.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Optional

import numpy as np

from .errors import InputError
from .types import COARSE_MINIMUM, coarse_padding  # re-exported: the planner pads clouds this way

__all__ = ["Planner", "PlanResult", "coarse_padding", "warm_cloud", "warm_shapes", "COARSE_MINIMUM", "WARM_POINTS",
           "WARM_UNSEEN_RATIOS"]

@dataclasses.dataclass(frozen=True)
class PlanResult:
    """What one :meth:`Planner.plan` call found.

    Attributes:
      label: a short name of the source (file stem, object or shape name).
      cloud: the padded :class:`~jaxgrasp.types.ObjectCloud` the kernel saw (camera frame, m).
      perception: the :class:`~jaxgrasp.perception.PerceptionResult` (None for a saved
        ObjectCloud or a synthetic shape).
      scene: the library object's scene for ``object:NAME`` (physics needs it), else None.
      candidates: :class:`~jaxgrasp.types.Candidates` ``(1, M, K)``, with ``unreachable``
        marked on those found so on the way.
      grasps: the ``top_k`` best reachable feasible :class:`~jaxgrasp.types.Grasp`, best first
        (empty: none is feasible).
      indices: ``(M,)`` the grasp points' indices into ``cloud.points``.
      arm: the :class:`jaxgrasp.reach.Arm` reachability was checked with (None: not checked).
      centre: the :class:`jaxgrasp.select.Reference` the ranking measured against.
      world_pose: ``(4, 4)`` world-from-camera (z up, table top at z = 0) when known, else None.
      seconds: wall times [s]: ``perception`` (reading and perception), ``kernel`` (compile
        included on a cloud shape's first call), ``select``, ``total``.
      obstacles: the other objects of the scene the kernel tested (``hits_neighbour``,
        :class:`jaxgrasp.neighbours.Obstacles`, camera frame [m]), or None when perception found
        no other object.
    """

    label: str
    cloud: Any
    perception: Any
    scene: Any
    candidates: Any
    grasps: list
    indices: Optional[np.ndarray]
    arm: Any
    centre: Any
    world_pose: Optional[np.ndarray]
    seconds: dict
    obstacles: Any = None

    @property
    def grasp(self):
        """The best grasp (:class:`~jaxgrasp.types.Grasp`), or None when none is feasible."""
        return self.grasps[0] if self.grasps else None

    def to_dict(self, cfg) -> dict:
        """The JSON record of ``jaxgrasp plan`` (``cfg``: the planner's configuration). Besides the
        grasp (camera frame, and ``pose_world`` where the camera pose is known) it carries
        ``object_centre``: the estimate of the object's centre of mass the centred ranking
        measured the grasps against (``camera_m`` and, where known, ``world_m`` ``(3,)`` [m];
        ``estimate``: ``Search.rank_centre``), and ``grip``: the object's estimated volume
        (``object_volume_m3``, :func:`jaxgrasp.select.object_volume`) and the grip force the hand
        is commanded for it (``force_n``, :meth:`jaxgrasp.sim.HandConfig.grip_command` of the
        ``sim`` section)."""
        res, cands, grasp = self.perception, self.candidates, self.grasp
        g, s = cfg.gripper, cfg.search_value()
        out = {
            "source": self.label,
            "config_sources": [str(x) for x in cfg.sources],
            "gripper_m": dict(zip(("r1", "r2", "w"), g.values())),
            "search": {"angle_step_deg": s.angle_step_deg, "slice_step_m": s.slice_step,
                       "num_angles": int(cands.shape[2]), "num_grasp_points": int(cands.shape[1])},
            "cloud": {"points": self.cloud.num_points, "unseen": self.cloud.num_unseen,
                      "obstacle_points": 0 if self.obstacles is None else self.obstacles.num_points},
            "perception": None if res is None else res.to_dict(),
            "reasons": cands.counts(),
            "grasp": None if grasp is None else grasp.to_dict(),
            "seconds": dict(self.seconds),
        }
        pose = None if res is None else res.camera_pose
        if grasp is not None and pose is not None:
            out["grasp"]["pose_world"] = (np.asarray(pose) @ np.asarray(grasp.pose)).tolist()
        if self.centre is not None:  # what the centred ranking measured the grasps against
            c = np.asarray(self.centre.centre, np.float64)
            out["object_centre"] = {"estimate": s.rank_centre, "camera_m": c.tolist()}
            if pose is not None:
                T = np.asarray(pose, np.float64)
                out["object_centre"]["world_m"] = (T[:3, :3] @ c + T[:3, 3]).tolist()
            vol = float(self.centre.volume)
            out["grip"] = {"object_volume_m3": vol, "force_n": float(cfg.sim.grip_command(vol))}
        return out


WARM_POINTS = (256, 512, 1024, 2048, 4096, 8192, 16384, 32768)
"""Padded object-point counts :meth:`Planner.warm_up` compiles by default (clouds of up to 32768
points, which covers the small objects' few hundred to the 1 k to 20 k points of a tabletop
object at the default voxel)."""

WARM_UNSEEN_RATIOS = (1 / 32, 1 / 16, 1 / 8, 1 / 4, 1 / 2, 1, 2)
"""Padded unseen counts per padded point count that :meth:`Planner.warm_up` compiles (each
padded count at least :data:`COARSE_MINIMUM`): on the 126 views of the development set
(``jaxgrasp bench --quality``, 2026-12-24) the unseen part holds 0.03-2.0 times the object points
(median 0.43, 10th-90th percentile 0.14-0.84: the depth cap and the mirrored profile keep it to
about the seen width), and their padded shapes have ratios from 1/32 to 2. (Until 2026-12-25 the
ratios were 0.5-4, from the unseen part before those caps: a soda can of 1458 points and 448
unseen, padded 2048 + 512, compiled in a fresh process after ``jaxgrasp cache --warm``.)"""


def warm_shapes(points=WARM_POINTS, ratios=WARM_UNSEEN_RATIOS) -> list[tuple[int, int]]:
    """The padded shapes ``(N, u)`` :meth:`Planner.warm_up` compiles, in order: for each ``N``
    in ``points``, ``u = max(COARSE_MINIMUM, N r)`` rounded up to a power of two for each ``r``
    in ``ratios``, without repeats."""
    shapes = []
    for n in points:
        for r in ratios:
            u = max(COARSE_MINIMUM, 1 << max(0, (int(math.ceil(n * r)) - 1).bit_length()))
            if (int(n), u) not in shapes:
                shapes.append((int(n), u))
    return shapes


def warm_cloud(points: int, unseen: int):
    """A synthetic :class:`~jaxgrasp.types.ObjectCloud` whose :func:`coarse_padding` shape is
    ``(points, unseen)`` (powers of two): a sphere of radius 3 cm on a table 0.6 m from the
    camera, with its hidden back as the unseen part. Used to compile a shape bucket ahead of
    time; its grasps mean nothing."""
    from .types import ObjectCloud

    def count(padded):  # the fewest real points that pad to ``padded``
        return max(COARSE_MINIMUM // 2 + 1, padded // 2 + 1) if padded > COARSE_MINIMUM else 3

    rng = np.random.default_rng(0)
    n, u = count(points), count(unseen)
    centre = np.array([0.0, 0.0, 0.6])
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = -np.abs(d[:, 2])  # the camera's side
    back = rng.normal(size=(u, 3))
    back /= np.linalg.norm(back, axis=1, keepdims=True)
    back[:, 2] = np.abs(back[:, 2])
    plane = np.array([0.0, -1.0, 0.0, 0.03])  # y = 0.03 below the sphere (camera y points down)
    return ObjectCloud.create(centre + 0.03 * d, d, centre + 0.03 * back, plane=plane, pad=False)


class Planner:
    """Plan grasps on many clouds with one configuration (compiled once per shape bucket).

    Args:
      config: a :class:`jaxgrasp.config.Config`; None: :func:`jaxgrasp.config.load_config` of
        ``presets`` and ``overrides``.
      presets, overrides: as ``jaxgrasp plan --preset`` / ``--set`` (only without ``config``).
      num_normals: grasp points per cloud (an evenly strided subsample; None:
        ``search.num_normals`` of the configuration).
      top_k: grasps returned per call (best first).
      devices: where the kernel runs (see :func:`jaxgrasp.kernel.evaluate`).
      progress: None, or ``progress(done, total, message)``: called while a long kernel call
        runs (above the warning bound of :data:`jaxgrasp.workload.LIMITS`: it then runs in
        chunks, :func:`jaxgrasp.kernel.evaluate`'s ``progress``); shorter calls do not call it.
      target: which object of a scene to grasp (where perception runs): ``"largest"``
        (default), ``"nearest"`` (to the camera), an object id or a point ``(3,)`` [m], camera
        frame (:func:`jaxgrasp.sources.load_object_cloud`); the other objects are obstacles
        (``hits_neighbour``, ALGORITHM.md 6d).

    Raises:
      InputError: a bad count or configuration (naming the option).
    """

    def __init__(self, config=None, *, presets=(), overrides=(), num_normals: int | None = None, top_k: int = 1,
                 devices=None, progress=None, target="largest"):
        from .commands import check_normals
        from .config import load_config

        if config is None:
            config = load_config(*presets, overrides=list(overrides))
        elif presets or overrides:
            raise InputError("Planner: give either config or presets/overrides, not both")
        if isinstance(top_k, bool) or not isinstance(top_k, (int, np.integer)) or top_k < 1:
            raise InputError(f"Planner top_k: must be an integer >= 1, got {top_k!r}")
        self.config = config
        n = check_normals(num_normals)
        self.num_normals = n if n is not None else config.search.num_normals
        self.top_k = int(top_k)
        self.devices = devices
        self.progress = progress
        self.target = target
        self.gripper = config.gripper_value()
        self.search = config.search_value()

    def warm_up(self, points=WARM_POINTS, ratios=WARM_UNSEEN_RATIOS, progress=None) -> list[tuple[int, int]]:
        """Compile the kernel for every padded shape ``(N, r N)``, ``N`` in ``points``, ``r`` in
        ``ratios`` (powers of two), so that later clouds of those shapes plan without
        compiling; with :func:`jaxgrasp.programs.enable` the programs outlive the process
        (``jaxgrasp cache --warm``). Returns the shapes compiled. ``progress(done, total,
        message)`` is called after each."""
        shapes = warm_shapes(points, ratios)
        if progress is not None:
            progress(0, len(shapes), "the arm's IK")
        self._warm_reach()
        for i, (n, u) in enumerate(shapes):
            self.plan(warm_cloud(n, u))
            if progress is not None:
                progress(i + 1, len(shapes), f"{n} + {u}")
        return shapes

    def _warm_reach(self) -> None:
        """Compile the arm's IK batches the reachability walk uses (its first batch and the
        later ones, :func:`jaxgrasp.select.reachable_ranking`)."""
        from .reach import arm_for_cloud, reachable
        from .select import FIRST_CHUNK

        camera = np.eye(4)
        camera[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]  # looking down from 0.6 m
        camera[2, 3] = 0.6
        arm = arm_for_cloud(camera, np.zeros(3), self.config.sim, self.config.verify.episode())
        grasp = np.eye(4)
        grasp[2, 3] = 0.55  # 5 cm above the table, approach straight down (camera frame)
        g = self.gripper
        sizes = tuple(float(np.asarray(getattr(g, k)).reshape(-1)[0]) for k in ("r1", "r2", "w"))
        for batch in (FIRST_CHUNK, 64):
            reachable(np.repeat(grasp[None], batch, axis=0), sizes, arm)

    def plan(self, source, top_k: int | None = None, target=None, obstacles=None) -> PlanResult:
        """Plan on ``source``: a file (``.ply``, ``.pcd``, ``.npz``/``.npy`` points, a depth
        image, a saved ObjectCloud), ``object:NAME``, ``shape:NAME``, or an
        :class:`~jaxgrasp.types.ObjectCloud` (camera frame, metres; used as it is). Returns a
        :class:`PlanResult` with the ``top_k`` (default: the planner's) best reachable grasps.
        ``target``: the object to grasp (default: the planner's; see :class:`Planner`);
        ``obstacles``: other objects' points ``(n, 3)`` [m] or
        :class:`~jaxgrasp.neighbours.Obstacles` (camera frame) to avoid, in place of those
        perception found."""
        import jax

        from .kernel import evaluate
        from .neighbours import Obstacles
        from .select import choose, reference
        from .sources import LoadedCloud, grasp_indices, load_object_cloud
        from .types import ObjectCloud

        k = self.top_k if top_k is None else top_k
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise InputError(f"top_k: must be an integer >= 1, got {k!r}")
        t0 = time.perf_counter()
        target = self.target if target is None else target
        got = (LoadedCloud(source, "cloud") if isinstance(source, ObjectCloud)
               else load_object_cloud(source, self.config, target))
        if obstacles is None:
            obstacles = got.obstacles
        elif not isinstance(obstacles, Obstacles):
            obstacles = Obstacles.create(obstacles)
        if obstacles is not None and obstacles.num_points == 0:
            obstacles = None
        t1 = time.perf_counter()
        cloud = coarse_padding(got.cloud)
        indices = grasp_indices(cloud, self.num_normals)
        progress = None
        if self.progress is not None:
            from .workload import LIMITS, candidates

            m = cloud.num_points if indices is None else indices.size
            kind = "cpu" if jax.default_backend() == "cpu" else "accelerator"
            if candidates(m, self.search.num_angles, self.gripper.batched().shape[0]) > LIMITS[kind][0]:
                progress = self.progress  # a long call: in chunks, with progress
                if indices is None:
                    indices = np.flatnonzero(np.asarray(cloud.mask)).astype(np.int32)
        cands = evaluate(cloud, self.gripper, self.search, indices, devices=self.devices, progress=progress,
                         obstacles=obstacles)
        jax.block_until_ready(cands.reason)
        t2 = time.perf_counter()
        arm, centre = got.arm(self.config), reference(cloud, self.search)
        if arm is not None and obstacles is not None:  # the arm's links clear of the other objects too
            arm = arm.with_obstacles(np.asarray(obstacles.valid_points()), self.search.neighbour_clearance)
        grasps, cands = choose(cands, int(k), arm, self.search, centre)  # counts() then include unreachable
        t3 = time.perf_counter()
        return PlanResult(
            label=got.label, cloud=cloud, perception=got.perception, scene=got.scene, candidates=cands,
            grasps=list(grasps), indices=indices, arm=arm, centre=centre, world_pose=got.world_pose,
            seconds={"perception": t1 - t0, "kernel": t2 - t1, "select": t3 - t2, "total": t3 - t0},
            obstacles=obstacles,
        )

    def plan_all(self, source, top_k: int | None = None) -> dict:
        """Plan on EVERY object of a scene in one kernel call (:func:`jaxgrasp.kernel.evaluate_objects`:
        the object is one more batch axis), each object's grasps tested against all the others
        (``hits_neighbour``). ``source``: as :meth:`Planner.plan` (a file or a rendered source that
        goes through perception). Returns ``{object id: PlanResult}`` by id (the PlanResults share
        one ``seconds``: ``perception``, ``kernel`` for all objects, ``select`` for all, ``total``).

        Raises:
          InputError: a source without perception (a saved ObjectCloud, a synthetic shape, an
            ObjectCloud): it holds one object."""
        import jax

        from .kernel import evaluate_objects
        from .neighbours import Obstacles
        from .select import choose, reference
        from .sources import grasp_indices, load_object_cloud

        k = self.top_k if top_k is None else top_k
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise InputError(f"top_k: must be an integer >= 1, got {k!r}")
        t0 = time.perf_counter()
        got = load_object_cloud(source, self.config)
        res = got.perception
        if res is None:
            raise InputError(f"plan_all: {got.label} is a single object cloud (no perception, no scene): use plan()")
        clouds = res.object_clouds(self.config.preprocess.min_points)
        ids = list(clouds)
        obstacles = []
        for i in ids:
            pts, pid = res.obstacles_for(i)
            obstacles.append(Obstacles.create(pts, pid) if len(pts) else None)
        padded = [coarse_padding(clouds[i]) for i in ids]
        indices = [grasp_indices(c, self.num_normals) for c in padded]
        t1 = time.perf_counter()
        cands = evaluate_objects(padded, self.gripper, self.search, indices, obstacles=obstacles)
        jax.block_until_ready(cands[-1].reason)
        t2 = time.perf_counter()
        arm = got.arm(self.config)
        chosen = []
        arms = []
        for c, cl, ob in zip(cands, padded, obstacles):
            centre = reference(cl, self.search)
            a = arm if arm is None or ob is None else arm.with_obstacles(np.asarray(ob.valid_points()),
                                                                          self.search.neighbour_clearance)
            grasps, marked = choose(c, int(k), a, self.search, centre)
            chosen.append((grasps, marked, centre))
            arms.append(a)
        t3 = time.perf_counter()
        seconds = {"perception": t1 - t0, "kernel": t2 - t1, "select": t3 - t2, "total": t3 - t0}
        return {i: PlanResult(label=f"{got.label}#{i}", cloud=cl, perception=res, scene=got.scene, candidates=marked,
                              grasps=list(grasps), indices=ix, arm=a, centre=centre, world_pose=got.world_pose,
                              seconds=seconds, obstacles=ob)
                for i, cl, ix, ob, a, (grasps, marked, centre) in zip(ids, padded, indices, obstacles, arms, chosen)}

