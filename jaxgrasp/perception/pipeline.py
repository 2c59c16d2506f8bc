"""The whole perception path: a file, an array or a rendered scene -> :class:`ObjectCloud`.

``read -> preprocess (voxel, distance, table plane, far side, largest cluster, normals) ->
unseen part -> ObjectCloud.create`` (camera frame, camera centre at the origin), with the number of
points each step kept and its time.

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
      seconds: wall time per stage [s]: ``read``, ``preprocess``, ``unseen``, ``cloud``, ``total``.
      rendering: the virtual camera's :class:`Rendering` when the input was a scene.
      table_frame: ``(4, 4)`` world-from-camera estimated from the support plane
        (:func:`~jaxgrasp.perception.preprocess.table_frame`: z up along the plane's normal,
        origin on the plane under the object's centroid, x along the camera's view projected on
        the plane), or None without a plane.
      depth_noise: depth-noise std estimated from the table [m]
        (:func:`~jaxgrasp.perception.preprocess.table_noise`), or None.
      plane_band: the table band removed [m], or None without a plane.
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
        """JSON-ready summary (counts, timings, plane)."""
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
        }


def perceive(raw: RawCloud, config: PreprocessConfig = PreprocessConfig(),
             unseen: UnseenConfig = UnseenConfig(), *, read_seconds: float = 0.0) -> PerceptionResult:
    """Preprocess ``raw`` and add its unseen part; see :func:`cloud_from_file`."""
    t0 = time.perf_counter()
    pre = preprocess(raw.points, config, raw.camera_pose, raw.source, intrinsics=raw.intrinsics)
    t1 = time.perf_counter()
    un = unseen_points(pre.points, pre.normals, pre.plane, unseen, config.voxel_size or DEFAULT_STEP, raw.source)
    t2 = time.perf_counter()
    cloud = ObjectCloud.create(pre.points, pre.normals, un.points, np.zeros(3), pre.plane, min_points=config.min_points)
    t3 = time.perf_counter()
    steps = pre.steps + (
        Step("boundary", len(un.boundary), "boundary_radius/boundary_angle_deg", t2 - t1),
        Step("unseen", len(un.points), "step/depth/voxel_size", 0.0),
    )
    seconds = {"read": read_seconds, "preprocess": t1 - t0, "unseen": t2 - t1, "cloud": t3 - t2,
               "total": read_seconds + t3 - t0}
    frame = None if pre.plane is None else table_frame(pre.plane, pre.points)
    return PerceptionResult(cloud, pre.points, pre.normals, un.boundary, un.points, pre.plane, steps,
                            raw.camera_pose, raw.source, seconds, table_frame=frame,
                            depth_noise=pre.depth_noise, plane_band=pre.plane_band)


def cloud_from_file(path, config: PreprocessConfig = PreprocessConfig(), unseen: UnseenConfig = UnseenConfig(),
                    intrinsics: Optional[Intrinsics] = None, camera_pose=None) -> PerceptionResult:
    """Read a point cloud or depth image (see :mod:`jaxgrasp.perception.io`) and run the pipeline.

    Returns a :class:`PerceptionResult`; raises :class:`~jaxgrasp.errors.InputError` for a bad
    file and :class:`~jaxgrasp.errors.PerceptionError` for a step that leaves too few points.
    """
    t0 = time.perf_counter()
    raw = read_cloud(path, intrinsics, camera_pose)
    return perceive(raw, config, unseen, read_seconds=time.perf_counter() - t0)


def cloud_from_scene(scene: TableScene, noise: Optional[CameraNoise] = NO_NOISE,
                     config: PreprocessConfig = PreprocessConfig(), unseen: UnseenConfig = UnseenConfig(),
                     ) -> PerceptionResult:
    """Render ``scene`` with the virtual camera and run the pipeline on the returns."""
    t0 = time.perf_counter()
    rendering = render(scene, noise)
    raw = RawCloud(rendering.points, np.asarray(scene.camera_pose, float), f"scene:{scene.obj.name}",
                   scene.intrinsics)
    res = perceive(raw, config, unseen, read_seconds=time.perf_counter() - t0)
    return dataclasses.replace(res, rendering=rendering)
