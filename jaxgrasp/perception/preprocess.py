"""Preprocessing (ALGORITHM.md section 1): raw camera-frame points -> the object's points and normals.

Steps, in order, each reported as a :class:`Step` with the number of points it kept:

1. ``input``: the points read.
2. ``voxel_down_sample``: one point per ``voxel_size`` cube (open3d, centroid of each voxel).
3. ``distance_filter``: keep points whose distance to the camera lies in ``[d_min, d_max]``
   (out of the arm's reach otherwise).
4. ``table_plane``: RANSAC plane fit (open3d ``segment_plane``); its inliers (within
   ``plane_distance``) are removed.
5. ``far_side``: points on the far side of the plane from the camera are removed.
6. ``largest_cluster``: DBSCAN (open3d ``cluster_dbscan``), keep the largest cluster.
7. ``normals``: normals from a hybrid radius/k-nearest neighbourhood, oriented towards the camera.

A step that leaves fewer than ``min_points`` points raises :class:`PerceptionError` naming the
step and the parameter to change; nothing is ever silently empty.

open3d is imported by the functions that use it, so that :class:`PreprocessConfig` loads
without it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Optional

import numpy as np

from ..errors import PerceptionError
from ..settings import check, fail, qualified, setting

__all__ = ["PreprocessConfig", "Step", "Preprocessed", "preprocess", "voxel_down_sample", "table_frame"]


@dataclasses.dataclass(frozen=True)
class PreprocessConfig:
    """Parameters of :func:`preprocess` (lengths in metres); the ``preprocess`` section of a
    configuration.

    Attributes:
      voxel_size: edge of the down-sampling voxel [m], in [0, 0.1] (0: no down-sampling).
      d_min: nearest kept point's distance from the camera [m], in [0, 10].
      d_max: farthest kept point's distance from the camera (the arm's reach) [m], in (0, 10],
        > d_min.
      remove_table: fit and remove the support plane (off for a cloud of the object alone).
      plane_distance: RANSAC inlier distance to the plane [m], in (0, 0.1]; points closer than
        this to the plane, or beyond it, are removed.
      plane_ransac_n: points per RANSAC hypothesis, in [3, 10].
      plane_iterations: RANSAC iterations, in [1, 1e6].
      plane_max_tilt_deg: when the camera pose is known, the largest angle between the plane's
        normal and world z accepted as a table [deg], in (0, 90].
      cluster_eps: DBSCAN neighbourhood radius [m], in (0, 0.2]: points closer than this join a
        cluster.
      cluster_min_points: DBSCAN core-point neighbour count, >= 1.
      normal_radius: radius of the normal-estimation neighbourhood [m], in (0, 0.2].
      normal_max_nn: at most this many neighbours per normal, in [3, 1000].
      min_points: fewest object points any step may leave (the search's need), >= 3.
      seed: seed of open3d's RANSAC (same seed, same plane), >= 0.
    """

    voxel_size: float = setting(0.002, "m", 0.0, 0.1, help="voxel down-sampling edge (0: off)")
    d_min: float = setting(0.1, "m", 0.0, 10.0, help="distance filter: nearest kept camera distance")
    d_max: float = setting(1.5, "m", 0.0, 10.0, lo_open=True,
                           help="distance filter: farthest kept camera distance (the arm's reach)")
    remove_table: bool = setting(True, kind=bool, help="fit and remove the support plane")
    plane_distance: float = setting(0.005, "m", 0.0, 0.1, lo_open=True, help="RANSAC table-plane inlier distance")
    plane_ransac_n: int = setting(3, "", 3, 10, kind=int, help="points per RANSAC hypothesis")
    plane_iterations: int = setting(200, "", 1, 1_000_000, kind=int, help="RANSAC iterations")
    plane_max_tilt_deg: float = setting(30.0, "deg", 0.0, 90.0, lo_open=True,
                                        help="plane normal vs world up, when the camera pose is known")
    cluster_eps: float = setting(0.01, "m", 0.0, 0.2, lo_open=True, help="Euclidean (DBSCAN) clustering distance")
    cluster_min_points: int = setting(10, lo=1, kind=int, help="DBSCAN core-point neighbour count")
    normal_radius: float = setting(0.01, "m", 0.0, 0.2, lo_open=True, help="normal estimation radius")
    normal_max_nn: int = setting(30, "", 3, 1000, kind=int, help="at most this many neighbours per normal")
    min_points: int = setting(50, lo=3, kind=int, help="fewest points a step may leave")
    seed: int = setting(0, lo=0, kind=int, help="RANSAC seed")

    def __post_init__(self):
        check(self)
        if not self.d_max > self.d_min:
            fail(self, "d_max", f"must be > {qualified(self, 'd_min')}, got d_min={self.d_min:g} m, "
                                f"d_max={self.d_max:g} m")


@dataclasses.dataclass(frozen=True)
class Step:
    """One preprocessing step's outcome: ``kept`` points after it, the ``parameter`` that
    governs it, and its wall time [s]."""

    name: str
    kept: int
    parameter: str
    seconds: float = 0.0


@dataclasses.dataclass(frozen=True)
class Preprocessed:
    """Output of :func:`preprocess` (camera frame, metres).

    Attributes:
      points: ``(n, 3)`` float64 object points.
      normals: ``(n, 3)`` float64 unit normals, ``n . (0 - p) >= 0`` (towards the camera).
      plane: ``(4,)`` support plane ``(a, b, c, d)``, ``a x + b y + c z + d = 0``, unit normal
        oriented towards the camera (``d > 0``), or None when ``remove_table`` is off.
      steps: the :class:`Step` reports, in order.
      stages: ``{step name: (m, 3) points after it}`` when asked for (``keep_stages``), else None.
    """

    points: np.ndarray
    normals: np.ndarray
    plane: Optional[np.ndarray]
    steps: tuple
    stages: Optional[dict] = None


def _pcd(points: np.ndarray) -> "o3d.geometry.PointCloud":
    import open3d as o3d

    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points, np.float64)))


def voxel_down_sample(points: np.ndarray, voxel: float) -> np.ndarray:
    """``(m, 3)`` centroids of the occupied ``voxel``-sized cubes of ``(n, 3)`` points."""
    if len(points) == 0:
        return np.zeros((0, 3))
    return np.asarray(_pcd(points).voxel_down_sample(float(voxel)).points)


def preprocess(points, config: PreprocessConfig = PreprocessConfig(), camera_pose=None,
               source: str = "cloud", keep_stages: bool = False) -> Preprocessed:
    """Run the preprocessing steps on ``(n, 3)`` camera-frame points [m].

    Args:
      points: the raw points (camera frame; camera centre at the origin).
      config: parameters.
      camera_pose: optional ``(4, 4)`` world-from-camera transform; when given, a plane tilted
        more than ``plane_max_tilt_deg`` from horizontal is not accepted as the table.
      source: name used in error messages (the file).
      keep_stages: also return the points after every step (``Preprocessed.stages``).

    Raises :class:`PerceptionError` when a step leaves fewer than ``config.min_points`` points.
    """
    import open3d as o3d

    c = config
    steps: list[Step] = []
    stages: dict = {}
    t0 = time.perf_counter()

    def record(name, pts, parameter, hint):
        nonlocal t0
        t = time.perf_counter()
        steps.append(Step(name, int(len(pts)), parameter, t - t0))
        if keep_stages:
            stages[name] = pts
        t0 = t
        if len(pts) < c.min_points:
            raise PerceptionError(
                f"{source}: step '{name}' left {len(pts)} point(s), fewer than min_points={c.min_points}; "
                f"{hint} (parameter {parameter})"
            )

    pts = np.asarray(points, np.float64)
    record("input", pts, "min_points", "the input holds too few points")

    if c.voxel_size > 0:
        pts = np.asarray(_pcd(pts).voxel_down_sample(c.voxel_size).points)
    record("voxel_down_sample", pts, "voxel_size", f"decrease voxel_size={c.voxel_size:g} m")

    dist = np.linalg.norm(pts, axis=1) if len(pts) else np.zeros(1)
    pts = pts[(dist >= c.d_min) & (dist <= c.d_max)]
    record("distance_filter", pts, "d_min/d_max",
           f"widen [d_min, d_max] = [{c.d_min:g}, {c.d_max:g}] m "
           f"(points lie at {dist.min():.3f} to {dist.max():.3f} m)")

    plane = None
    if c.remove_table:
        o3d.utility.random.seed(int(c.seed))
        model, inliers = _pcd(pts).segment_plane(c.plane_distance, c.plane_ransac_n, c.plane_iterations)
        plane = np.asarray(model, float).ravel()
        plane = plane / np.linalg.norm(plane[:3])
        if plane[3] < 0:  # orient the normal towards the camera (origin on the positive side)
            plane = -plane
        if camera_pose is not None:
            up = np.asarray(camera_pose, float)[:3, :3] @ plane[:3]
            tilt = math.degrees(math.acos(min(1.0, abs(up[2]))))
            if tilt > c.plane_max_tilt_deg:
                raise PerceptionError(
                    f"{source}: step 'table_plane' found a plane tilted {tilt:.1f} deg from horizontal, "
                    f"more than plane_max_tilt_deg={c.plane_max_tilt_deg:g}; no table found "
                    "(parameter plane_max_tilt_deg, or remove_table=false)"
                )
        signed = pts @ plane[:3] + plane[3]
        inlier = np.zeros(len(pts), bool)
        inlier[np.asarray(inliers, int)] = True
        inlier |= np.abs(signed) <= c.plane_distance
        pts_after_plane = pts[~inlier]
        record("table_plane", pts_after_plane, "plane_distance",
               f"decrease plane_distance={c.plane_distance:g} m")
        signed = signed[~inlier]
        pts = pts_after_plane[signed > 0]
        record("far_side", pts, "plane_distance",
               "the object must lie on the camera's side of the support plane")

    labels = np.asarray(_pcd(pts).cluster_dbscan(c.cluster_eps, c.cluster_min_points), int)
    if (labels >= 0).any():
        biggest = np.bincount(labels[labels >= 0]).argmax()
        pts = pts[labels == biggest]
    else:
        pts = pts[:0]
    record("largest_cluster", pts, "cluster_eps/cluster_min_points",
           f"increase cluster_eps={c.cluster_eps:g} m or decrease cluster_min_points={c.cluster_min_points}")

    pcd = _pcd(pts)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=c.normal_radius, max_nn=c.normal_max_nn))
    pcd.orient_normals_towards_camera_location(np.zeros(3))
    nrm = np.asarray(pcd.normals)
    length = np.linalg.norm(nrm, axis=1)
    ok = np.isfinite(length) & (length > 1e-9)
    pts, nrm = pts[ok], nrm[ok] / length[ok, None]
    flip = np.einsum("ij,ij->i", nrm, -pts) < 0
    nrm[flip] *= -1
    record("normals", pts, "normal_radius/normal_max_nn",
           f"increase normal_radius={c.normal_radius:g} m")
    return Preprocessed(pts, nrm, plane, tuple(steps), stages if keep_stages else None)


def table_frame(plane, points) -> np.ndarray:
    """The world frame a support plane defines: ``(4, 4)`` world-from-camera.

    z is the plane's unit normal on the camera's side (up); the origin is the foot, on the plane,
    of the centroid of ``points`` (the object's ``(n, 3)`` camera-frame points); x is the camera's
    viewing direction (its +z) projected onto the plane (the camera's +x when it looks straight
    down), y = z x x. The table top is then ``z = 0`` and the camera lies at negative world x.

    Args:
      plane: ``(4,)`` ``(a, b, c, d)`` with ``a x + b y + c z + d = 0`` in the camera frame
        (any scale or sign: it is oriented towards the camera here).
      points: ``(n >= 1, 3)`` object points, camera frame [m].

    Raises :class:`PerceptionError` for a degenerate plane or no points.
    """
    p = np.asarray(plane, float).ravel()
    pts = np.asarray(points, float).reshape(-1, 3)
    norm = np.linalg.norm(p[:3]) if p.shape == (4,) else 0.0
    if not (norm > 1e-12 and np.isfinite(p).all()) or len(pts) == 0:
        raise PerceptionError(f"table_frame: needs a plane (a, b, c, d) with a non-zero normal and object "
                              f"points, got plane {p.tolist()} and {len(pts)} point(s)")
    p = p / norm
    if p[3] < 0:  # the camera centre (origin) on the positive side
        p = -p
    z = p[:3]
    c = pts.mean(0)
    origin = c - (c @ z + p[3]) * z
    x = np.array([0.0, 0.0, 1.0]) - z[2] * z
    if np.linalg.norm(x) < 1e-6:  # looking straight down the normal
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T_cw = np.eye(4)  # camera-from-world
    T_cw[:3, :3] = np.stack([x, y, z], axis=1)
    T_cw[:3, 3] = origin
    T = np.eye(4)
    T[:3, :3] = T_cw[:3, :3].T
    T[:3, 3] = -T_cw[:3, :3].T @ origin
    return T
