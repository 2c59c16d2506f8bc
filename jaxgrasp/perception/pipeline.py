"""The whole perception path: a file, an array or a rendered scene -> :class:`ObjectCloud`.

``read -> preprocess (voxel, distance, table plane, far side, clusters -> target, normals) ->
unseen part -> ObjectCloud.create`` (camera frame, camera centre at the origin), with the number of
points each step kept and its time.

Every cluster of at least ``preprocess.min_object_points`` points is an object
(:class:`~.preprocess.SceneObject`, ids by descending size); ``target`` picks the one planned on
(the largest by default). Each other object gets its unseen part the same way the target does,
and its seen and unseen points together are the obstacles (:attr:`PerceptionResult.obstacles`).

The world frame (z up, table top z = 0) is the camera pose given with the input when there is one,
else it is estimated from the RANSAC support plane (:func:`~.preprocess.table_frame`), so that
physics can place the table and the arm for any cloud with a table:
:attr:`PerceptionResult.world_pose` and :attr:`PerceptionResult.world_frame` say which.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Optional

import numpy as np

from ..objects.base import Intrinsics, TableScene
from ..types import ObjectCloud
from .camera import NO_NOISE, CameraNoise, Rendering, render
from .io import RawCloud, read_cloud
from ..errors import PerceptionError
from .preprocess import PreprocessConfig, Step, preprocess, table_frame
from .unseen import UnseenConfig, unseen_points

__all__ = ["PerceptionResult", "perceive", "cloud_from_file", "cloud_from_scene", "DEFAULT_STEP"]

#: unseen sample spacing and voxel [m] when neither the preset nor the voxel size gives one.
DEFAULT_STEP = 0.003


@dataclasses.dataclass(frozen=True)
class PerceptionResult:
    """An :class:`ObjectCloud` and how it was made (camera frame, metres).

    Attributes:
      cloud: the padded cloud for the kernel.
      points, normals: ``(n, 3)`` seen object points and unit normals (unpadded, float64).
      boundary: ``(B, 3)`` boundary points of the seen cloud.
      unseen: ``(U, 3)`` unseen points.
      plane: ``(4,)`` support plane (normal towards the camera) or None.
      steps: per-step :class:`Step` reports, including ``boundary`` and ``unseen``.
      camera_pose: ``(4, 4)`` world-from-camera if known (given with the input), else None.
      source: the input's name.
      seconds: wall time per stage [s]: ``read``, ``preprocess``, ``unseen``, ``cloud``,
        ``obstacles`` (the other objects' unseen parts), ``total``.
      rendering: the virtual camera's :class:`Rendering` when the input was a scene.
      table_frame: ``(4, 4)`` world-from-camera estimated from the support plane
        (:func:`~jaxgrasp.perception.preprocess.table_frame`: z up along the plane's normal,
        origin on the plane under the object's centroid, x along the camera's view projected on
        the plane), or None without a plane.
      depth_noise: depth-noise std estimated from the table [m]
        (:func:`~jaxgrasp.perception.preprocess.table_noise`), or None.
      plane_band: the table band removed [m], or None without a plane.
      objects: every :class:`~jaxgrasp.perception.preprocess.SceneObject` of the scene (the
        clusters of at least ``min_object_points`` points; camera frame, metres), the target
        included, by id (descending size).
      target_id: the id of the target (the object of ``cloud``, ``points``, ``unseen``).
      obstacles: ``(No, 3)`` float64 points [m], camera frame, of every other object: its seen
        points (preprocessed as the target's) and its unseen part (:func:`unseen_points` as for
        the target), by ascending id, each object's seen points first; then the :attr:`loose`
        points; empty for a lone object.
      obstacle_ids: ``(No,)`` int the object id of each obstacle point (the loose points:
        ``len(objects)``, an id of no object).
      loose: ``(l, 3)`` float64 points [m], camera frame, above the table in no object (too few
        to be one: a neighbour seen in fragments, a part left above the table band; see
        :attr:`~jaxgrasp.perception.preprocess.Preprocessed.loose_points`): obstacles of every
        object, their seen points only (too few for an unseen part).
      others: per other object, by ascending id, ``(id, points (n, 3), normals (n, 3), unseen
        (u, 3))`` [m], camera frame (its part of :attr:`obstacles`, split); see
        :meth:`object_clouds`.
    """

    cloud: ObjectCloud
    points: np.ndarray
    normals: np.ndarray
    boundary: np.ndarray
    unseen: np.ndarray
    plane: Optional[np.ndarray]
    steps: tuple
    camera_pose: Optional[np.ndarray]
    source: str
    seconds: dict
    rendering: Optional[Rendering] = None
    table_frame: Optional[np.ndarray] = None
    depth_noise: Optional[float] = None
    plane_band: Optional[float] = None
    objects: tuple = ()
    target_id: int = 0
    obstacles: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    obstacle_ids: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    others: tuple = ()
    loose: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))

    def object_clouds(self, min_points: int = 3) -> dict:
        """``{id: ObjectCloud}`` of every object of the scene (the target's is :attr:`cloud`; each
        other one built from its seen points, normals and unseen part, with the scene's plane),
        by id; an object with fewer than ``min_points`` points is left out."""
        out = {int(self.target_id): self.cloud}
        for i, pts, nrm, hidden in self.others:
            if len(pts) >= max(3, min_points):
                out[int(i)] = ObjectCloud.create(pts, nrm, hidden, np.zeros(3), self.plane, min_points=min_points)
        return dict(sorted(out.items()))

    def obstacles_for(self, object_id: int) -> tuple[np.ndarray, np.ndarray]:
        """``(points (No, 3) [m] camera frame, ids (No,) int)``: the obstacles of object
        ``object_id`` when it is the one grasped: every OTHER object's seen points and unseen
        part (the target's included when ``object_id`` is not the target), by ascending id, then
        the :attr:`loose` points (id ``len(objects)``). For the target this is :attr:`obstacles`
        / :attr:`obstacle_ids`; empty for a lone object with no loose points.

        Raises:
          InputError: ``object_id`` is not an object of the scene."""
        from ..errors import InputError

        parts = {int(self.target_id): np.concatenate([self.points, self.unseen])}
        for i, pts, _, hidden in self.others:
            parts[int(i)] = np.concatenate([pts, hidden])
        if isinstance(object_id, bool) or not isinstance(object_id, (int, np.integer)) or int(object_id) not in parts:
            raise InputError(f"object_id: must be one of the scene's object ids {sorted(parts)}, got {object_id!r}")
        rest = [j for j in sorted(parts) if j != int(object_id)]
        loose = np.asarray(self.loose, np.float64).reshape(-1, 3)
        if len(loose):
            parts[len(self.objects)] = loose
            rest.append(len(self.objects))
        if not rest:
            return np.zeros((0, 3)), np.zeros(0, int)
        return (np.concatenate([parts[j] for j in rest]).astype(np.float64),
                np.concatenate([np.full(len(parts[j]), j, int) for j in rest]))

    @property
    def world_pose(self) -> Optional[np.ndarray]:
        """World-from-camera ``(4, 4)``: the given :attr:`camera_pose`, else the
        :attr:`table_frame` estimate, else None."""
        return self.camera_pose if self.camera_pose is not None else self.table_frame

    @property
    def world_frame(self) -> Optional[str]:
        """Where :attr:`world_pose` comes from: ``"given"``, ``"table estimate"`` or None."""
        if self.camera_pose is not None:
            return "given"
        return None if self.table_frame is None else "table estimate"

    def counts(self) -> dict[str, int]:
        """Points kept by each step, by step name."""
        return {s.name: s.kept for s in self.steps}

    def report(self) -> str:
        """The per-step table: step, points kept, governing parameter, milliseconds."""
        lines = [f"{'step':<18} {'points':>8}  {'ms':>7}  parameter"]
        for s in self.steps:
            lines.append(f"{s.name:<18} {s.kept:>8}  {s.seconds * 1e3:7.1f}  {s.parameter}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready summary (counts, timings, plane; the objects with id, count, centroid and box
        [m, camera frame], the target's id and the number of obstacle points, not the points)."""
        return {
            "source": self.source,
            "steps": [dataclasses.asdict(s) for s in self.steps],
            "seconds": dict(self.seconds),
            "plane": None if self.plane is None else np.asarray(self.plane).tolist(),
            "camera_pose": None if self.camera_pose is None else np.asarray(self.camera_pose).tolist(),
            "table_frame": None if self.table_frame is None else np.asarray(self.table_frame).tolist(),
            "world_frame": self.world_frame,
            "depth_noise_m": self.depth_noise,
            "plane_band_m": self.plane_band,
            "objects": [o.to_dict() for o in self.objects],
            "target_id": self.target_id,
            "obstacle_points": int(len(self.obstacles)),
            "loose_points": int(len(self.loose)),
        }


def _obstacles(pre, unseen: UnseenConfig, voxel: float, source: str) -> tuple[np.ndarray, np.ndarray, tuple]:
    """``(obstacles (No, 3) [m] camera frame, obstacle_ids (No,) int, others)``: each other
    object's seen points (``pre.other_points``) and its unseen part, by ascending id, then the
    loose points (``pre.loose_points``, id ``len(pre.objects)``), and the same split per object
    (:attr:`PerceptionResult.others`, the loose points in none). An object whose boundary is too small for
    :func:`unseen_points` (a :class:`PerceptionError` for the target) keeps its seen points only: a
    neighbour never makes the target's perception fail; so does the background (an object with
    :attr:`~jaxgrasp.perception.preprocess.SceneObject.background`: a wall hides no solid behind it
    that the hand could reach), but not one passed over only for being cut by the image border
    (:attr:`~jaxgrasp.perception.preprocess.SceneObject.cut_off`: an object partly out of view)."""
    pts, ids, others = [np.zeros((0, 3))], [np.zeros(0, int)], []
    background = {o.id for o in pre.objects if getattr(o, "background", "") and not o.cut_off}
    for i in np.unique(pre.other_ids):
        sel = pre.other_ids == i
        seen = pre.other_points[sel]
        try:
            if int(i) in background:
                raise PerceptionError("background")
            hidden = unseen_points(seen, pre.other_normals[sel], pre.plane, unseen, voxel,
                                   f"{source} (object {int(i)})").points
        except PerceptionError:
            hidden = np.zeros((0, 3))
        pts += [seen, hidden]
        ids.append(np.full(len(seen) + len(hidden), int(i), int))
        others.append((int(i), seen, pre.other_normals[sel], hidden))
    loose = np.asarray(getattr(pre, "loose_points", np.zeros((0, 3))), np.float64).reshape(-1, 3)
    if len(loose):  # solid to the hand, in no object: seen points only, an id of no object
        pts.append(loose)
        ids.append(np.full(len(loose), len(pre.objects), int))
    return np.concatenate(pts), np.concatenate(ids), tuple(others)


def perceive(raw: RawCloud, config: PreprocessConfig = PreprocessConfig(),
             unseen: UnseenConfig = UnseenConfig(), *, read_seconds: float = 0.0,
             target="largest") -> PerceptionResult:
    """Preprocess ``raw`` and add its unseen part, and the obstacles (the other objects, seen and
    unseen); see :func:`cloud_from_file`. ``target``: the object planned on, see
    :func:`~jaxgrasp.perception.preprocess.preprocess` (``"largest"``, ``"nearest"``, an id or a
    ``(3,)`` point [m] in the camera frame)."""
    t0 = time.perf_counter()
    pre = preprocess(raw.points, config, raw.camera_pose, raw.source, intrinsics=raw.intrinsics, target=target)
    t1 = time.perf_counter()
    un = unseen_points(pre.points, pre.normals, pre.plane, unseen, config.voxel_size or DEFAULT_STEP, raw.source)
    t2 = time.perf_counter()
    cloud = ObjectCloud.create(pre.points, pre.normals, un.points, np.zeros(3), pre.plane, min_points=config.min_points)
    t3 = time.perf_counter()
    obstacles, obstacle_ids, others = _obstacles(pre, unseen, config.voxel_size or DEFAULT_STEP, raw.source)
    t4 = time.perf_counter()
    steps = pre.steps + (
        Step("boundary", len(un.boundary), "boundary_radius/boundary_angle_deg", t2 - t1),
        Step("unseen", len(un.points), "step/depth/voxel_size", 0.0),
    )
    seconds = {"read": read_seconds, "preprocess": t1 - t0, "unseen": t2 - t1, "cloud": t3 - t2,
               "obstacles": t4 - t3, "total": read_seconds + t4 - t0}
    frame = None if pre.plane is None else table_frame(pre.plane, pre.points)
    return PerceptionResult(cloud, pre.points, pre.normals, un.boundary, un.points, pre.plane, steps,
                            raw.camera_pose, raw.source, seconds, table_frame=frame,
                            depth_noise=pre.depth_noise, plane_band=pre.plane_band,
                            objects=pre.objects, target_id=pre.target_id,
                            obstacles=obstacles, obstacle_ids=obstacle_ids, others=others,
                            loose=np.asarray(pre.loose_points, np.float64).reshape(-1, 3))


def cloud_from_file(path, config: PreprocessConfig = PreprocessConfig(), unseen: UnseenConfig = UnseenConfig(),
                    intrinsics: Optional[Intrinsics] = None, camera_pose=None, *,
                    target="largest") -> PerceptionResult:
    """Read a point cloud or depth image (see :mod:`jaxgrasp.perception.io`) and run the pipeline.

    ``target``: the object planned on (``"largest"``, ``"nearest"``, an id or a ``(3,)`` point [m]
    in the camera frame; :func:`~jaxgrasp.perception.preprocess.preprocess`); the other objects
    are :attr:`PerceptionResult.obstacles`.

    Returns a :class:`PerceptionResult`; raises :class:`~jaxgrasp.errors.InputError` for a bad
    file or ``target`` and :class:`~jaxgrasp.errors.PerceptionError` for a step that leaves too
    few points.
    """
    t0 = time.perf_counter()
    raw = read_cloud(path, intrinsics, camera_pose)
    return perceive(raw, config, unseen, read_seconds=time.perf_counter() - t0, target=target)


def cloud_from_scene(scene: TableScene, noise: Optional[CameraNoise] = NO_NOISE,
                     config: PreprocessConfig = PreprocessConfig(), unseen: UnseenConfig = UnseenConfig(),
                     *, target="largest", rendering: Optional[Rendering] = None) -> PerceptionResult:
    """Render ``scene`` with the virtual camera and run the pipeline on the returns (``target``: as
    for :func:`cloud_from_file`). ``rendering``: the :class:`Rendering` of ``scene`` with
    ``noise`` already taken (e.g. to name the target in it, :func:`jaxgrasp.sources.target_point`),
    used instead of rendering again; None: render."""
    t0 = time.perf_counter()
    rendering = render(scene, noise) if rendering is None else rendering
    raw = RawCloud(rendering.points, np.asarray(scene.camera_pose, float), f"scene:{scene.obj.name}",
                   scene.intrinsics)
    res = perceive(raw, config, unseen, read_seconds=time.perf_counter() - t0, target=target)
    return dataclasses.replace(res, rendering=rendering)
