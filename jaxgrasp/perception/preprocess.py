"""Preprocessing (ALGORITHM.md section 1): raw camera-frame points -> the object's points and normals.

Steps, in order, each reported as a :class:`Step` with the number of points it kept:

1. ``input``: the points read; refused when they look like millimetres
   (:func:`jaxgrasp.cloudcheck.check_metres`) or are degenerate (all points coincide, or lie on
   a line: :func:`jaxgrasp.cloudcheck.check_not_degenerate`).
1b. ``flying_pixels``: with the image grid known (a depth image or a rendering), points with
   fewer than ``flying_neighbors`` of their 8 image neighbours within ``flying_tolerance`` in
   depth are removed (:func:`flying_pixels`: mixed pixels at depth edges lie between surfaces).
2. ``voxel_down_sample``: one point per ``voxel_size`` cube (open3d, centroid of each voxel).
3. ``distance_filter``: keep points whose distance to the camera lies in ``[d_min, d_max]``
   (out of the arm's reach otherwise).
4. ``table_plane``: RANSAC plane fit (:func:`ransac_plane`, seeded numpy: the same plane on every
   run; inlier distance ``plane_distance``), refined by least squares on its inliers. The depth noise is then
   estimated from the table itself: the points *below* the plane (within ``2 plane_distance_max``)
   are table noise only (nothing of the object lies below its support), so their median distance
   is ``0.674 sigma`` of a half-normal (:func:`table_noise`, from the table within 15 cm of the points
   above it: noise grows with range); the table band is
   ``clip(plane_sigmas * sigma, plane_distance, plane_distance_max)`` and every point within it
   (or below) is removed; a cloud whose noise along the rays exceeds ``max_depth_noise`` is
   refused. The estimate and the band are reported (:attr:`Preprocessed.depth_noise`,
   :attr:`Preprocessed.plane_band`, the step's parameter text).
5. ``far_side``: points on the far side of the plane from the camera are removed.
6. ``outliers``: statistical outlier removal (open3d ``remove_statistical_outlier``: a point
   whose mean distance to its ``outlier_neighbors`` nearest neighbours exceeds the cloud's mean
   by ``outlier_std`` standard deviations is removed): flying pixels and speckle. The
   background's points (in its footprints larger than any object or crossing the plane,
   ``preprocess.background``) and the rest are judged
   each by their own mean and spread (a wall's many evenly spaced points would move the
   objects' threshold).
7. ``largest_cluster``: DBSCAN (open3d ``cluster_dbscan``) labels every cluster; each cluster of at
   least ``min_object_points`` points is an object (:class:`SceneObject`), ids ``0, 1, 2, ...`` by
   descending size (ties: nearer centroid first), the smaller ones are dropped. The ``target``
   argument picks the object planned on: ``"largest"`` (the default: the largest cluster, id 0),
   ``"nearest"`` (centroid nearest the camera), an id, or a point near the object; the step is
   named ``largest_cluster`` for the default and ``target_cluster`` otherwise, and keeps the
   target's points. The other objects go on through the steps below, each on its own, and are
   returned apart (:attr:`Preprocessed.other_points`). The target
   is then checked (:func:`check_cluster`): a cluster that is table (all of it within the band
   plus two noise sigmas of the plane, or more than ``max_table_fraction`` of it at that height
   and away from its higher points),
   reaches the image border (when the intrinsics are known) or spans more than
   ``max_object_size`` is refused with a :class:`PerceptionError` that says what was seen.
8. ``smooth``: when the noise estimated from the table exceeds ``smooth_above``, each point is
   moved onto the least-squares plane of its ``smooth_neighbors`` nearest points within
   ``smooth_radius`` (:func:`smooth_surface`, a first-order moving least squares): the depth
   noise normal to the surface drops about fourfold, the normals follow.
9. ``normals``: normals from a hybrid radius/k-nearest neighbourhood, oriented towards the camera.

A step that leaves fewer than ``min_points`` points raises :class:`PerceptionError` naming the
step and the parameter to change, and what was seen where that is known: no table under the
object (the plane found cuts through it: the cloud reaches farther behind it than in front), or
nothing left above the table (no object on it); nothing is ever silently empty.

open3d is imported by the functions that use it, so that :class:`PreprocessConfig` loads
without it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Optional

import numpy as np

from ..cloudcheck import check_metres, check_not_degenerate
from ..errors import InputError, OutOfViewError, PerceptionError
from ..settings import check, fail, qualified, setting

__all__ = ["PreprocessConfig", "Step", "SceneObject", "Preprocessed", "preprocess", "ransac_plane", "voxel_down_sample",
           "table_frame", "table_noise", "check_cluster", "smooth_surface", "flying_pixels", "TARGET_RADIUS"]


@dataclasses.dataclass(frozen=True)
class PreprocessConfig:
    """Parameters of :func:`preprocess` (lengths in metres); the ``preprocess`` section of a
    configuration.

    Attributes:
      flying_neighbors: a point of a depth image (intrinsics known) with fewer than this many of
        its 8 image neighbours within ``flying_tolerance`` in depth is a flying pixel and removed
        (:func:`flying_pixels`), in [0, 8] (0: off).
      flying_tolerance: that depth difference [m], in (0, 0.1].
      voxel_size: edge of the down-sampling voxel [m], in [0, 0.1] (0: no down-sampling).
      d_min: nearest kept point's distance from the camera [m], in [0, 10].
      d_max: farthest kept point's distance from the camera (the arm's reach) [m], in (0, 10],
        > d_min.
      remove_table: fit and remove the support plane (off for a cloud of the object alone).
      plane_distance: RANSAC inlier distance to the plane [m], in (0, 0.1], and the smallest
        table band: points closer than the band to the plane, or beyond it, are removed.
      plane_sigmas: the table band in estimated depth-noise sigmas, in [0, 10] (0: the band is
        ``plane_distance``).
      plane_distance_max: the widest table band [m], in (0, 0.1], >= plane_distance.
      outlier_neighbors: neighbours of the statistical outlier removal, in [0, 200] (0: off).
      outlier_std: its threshold in standard deviations, in (0, 10].
      max_depth_noise: the largest depth-noise std along the rays, estimated from the table
        (:func:`table_noise`) [m], in (0, 0.1]: a noisier cloud is refused.
      max_table_fraction: the largest fraction of the object cluster allowed at table height
        (within the band plus two noise sigmas of the plane) and away (more than
        :data:`TABLE_FRINGE`) from its higher points, in (0, 1] (1: no check).
      max_object_size: the largest extent of the object cluster [m] (its 1-99 % bounding box
        diagonal), in (0, 10].
      smooth_neighbors: neighbours of the surface smoothing (:func:`smooth_surface`), in
        [0, 200] (0: off).
      smooth_radius: its neighbourhood radius [m], in (0, 0.1].
      smooth_above: the smoothing runs only when the depth noise estimated from the table (along
        the rays) exceeds this [m], in [0, 0.1] (it shrinks curved surfaces slightly, and on the
        grasp benchmark at 1.5 mm noise it cost top-1 success: 30 of 126 against 38 without).
      border_px: a cluster point projecting within this many pixels of the image edge touches
        the border (when the intrinsics are known), in [0, 100] (0: no check).
      max_border_fraction: the largest fraction of the cluster allowed at the border, in [0, 1].
      plane_ransac_n: points per RANSAC hypothesis, in [3, 10].
      plane_iterations: RANSAC iterations, in [1, 1e6].
      plane_max_tilt_deg: when the camera pose is known, the largest angle between the plane's
        normal and world z accepted as a table [deg], in (0, 90]; RANSAC scores only planes
        within it (a wall with more points than the table is not taken for it).
      background: recognise the background (bool): points of surfaces that cross the table plane
        (:func:`crossing_columns`) or of footprints larger than ``max_object_size`` or cut by
        the image border (:func:`background_footprints`) are neither table noise nor the
        object's foot, and the default targets (``"largest"``, ``"nearest"``) pass over clusters
        :func:`check_cluster` refuses for the next one (:attr:`SceneObject.background`). Off:
        every point below the plane within the noise window is table noise and the largest
        cluster is the target, whatever it is.
      cluster_eps: DBSCAN neighbourhood radius [m], in (0, 0.2]: points closer than this join a
        cluster.
      cluster_min_points: DBSCAN core-point neighbour count, >= 1.
      min_object_points: fewest points of a cluster kept as an object (:class:`SceneObject`: a
        target or an obstacle), >= 1; smaller clusters are dropped.
      normal_radius: radius of the normal-estimation neighbourhood [m], in (0, 0.2].
      normal_max_nn: at most this many neighbours per normal, in [3, 1000].
      min_points: fewest object points any step may leave (the search's need), >= 3.
      seed: seed of the RANSAC plane fit (:func:`ransac_plane`: same seed, same plane), >= 0.
    """

    flying_neighbors: int = setting(2, "", 0, 8, kind=int,
                                    help="flying-pixel filter: fewest image neighbours at the same depth (0: off)")
    flying_tolerance: float = setting(0.005, "m", 0.0, 0.1, lo_open=True,
                                      help="flying-pixel filter: depth difference of a neighbour at the same depth")
    voxel_size: float = setting(0.002, "m", 0.0, 0.1, help="voxel down-sampling edge (0: off)")
    d_min: float = setting(0.1, "m", 0.0, 10.0, help="distance filter: nearest kept camera distance")
    d_max: float = setting(1.5, "m", 0.0, 10.0, lo_open=True,
                           help="distance filter: farthest kept camera distance (the arm's reach)")
    remove_table: bool = setting(True, kind=bool, help="fit and remove the support plane")
    plane_distance: float = setting(0.005, "m", 0.0, 0.1, lo_open=True,
                                    help="RANSAC table-plane inlier distance and the narrowest table band")
    plane_sigmas: float = setting(3.5, "", 0.0, 10.0, help="table band in estimated depth-noise sigmas (0: plane_distance)")
    plane_distance_max: float = setting(0.02, "m", 0.0, 0.1, lo_open=True, help="widest table band")
    outlier_neighbors: int = setting(20, "", 0, 200, kind=int, help="statistical outlier removal neighbours (0: off)")
    outlier_std: float = setting(2.5, "", 0.0, 10.0, lo_open=True, help="statistical outlier removal threshold [std]")
    max_depth_noise: float = setting(0.0045, "m", 0.0, 0.1, lo_open=True,
                                     help="largest depth noise (estimated from the table, along the rays)")
    max_table_fraction: float = setting(0.2, "", 0.0, 1.0, lo_open=True,
                                        help="largest share of the object cluster lying at the table")
    max_object_size: float = setting(0.6, "m", 0.0, 10.0, lo_open=True, help="largest extent of the object cluster")
    smooth_neighbors: int = setting(16, "", 0, 200, kind=int, help="surface smoothing neighbours (0: off)")
    smooth_radius: float = setting(0.008, "m", 0.0, 0.1, lo_open=True, help="surface smoothing neighbourhood radius")
    smooth_above: float = setting(0.002, "m", 0.0, 0.1,
                                  help="smooth only when the depth noise estimated from the table exceeds this")
    border_px: int = setting(2, "px", 0, 100, kind=int, help="image-border margin of the cluster check (0: off)")
    max_border_fraction: float = setting(0.01, "", 0.0, 1.0, help="largest share of the cluster at the image border")
    background: bool = setting(True, kind=bool, help="recognise the background (a wall behind the table): not "
                                                      "table noise, passed over for the object on the table")
    plane_ransac_n: int = setting(3, "", 3, 10, kind=int, help="points per RANSAC hypothesis")
    plane_iterations: int = setting(200, "", 1, 1_000_000, kind=int, help="RANSAC iterations")
    plane_max_tilt_deg: float = setting(30.0, "deg", 0.0, 90.0, lo_open=True,
                                        help="plane normal vs world up, when the camera pose is known")
    cluster_eps: float = setting(0.01, "m", 0.0, 0.2, lo_open=True, help="Euclidean (DBSCAN) clustering distance")
    cluster_min_points: int = setting(10, lo=1, kind=int, help="DBSCAN core-point neighbour count")
    min_object_points: int = setting(30, lo=1, kind=int,
                                     help="fewest points of a cluster kept as an object (smaller ones are dropped)")
    normal_radius: float = setting(0.01, "m", 0.0, 0.2, lo_open=True, help="normal estimation radius")
    normal_max_nn: int = setting(30, "", 3, 1000, kind=int, help="at most this many neighbours per normal")
    min_points: int = setting(50, lo=3, kind=int, help="fewest points a step may leave")
    seed: int = setting(0, lo=0, kind=int, help="RANSAC seed")

    def __post_init__(self):
        check(self)
        if not self.d_max > self.d_min:
            fail(self, "d_max", f"must be > {qualified(self, 'd_min')}, got d_min={self.d_min:g} m, "
                                f"d_max={self.d_max:g} m")
        if not self.plane_distance_max >= self.plane_distance:
            fail(self, "plane_distance_max", f"must be >= {qualified(self, 'plane_distance')}, got "
                                             f"plane_distance={self.plane_distance:g} m, "
                                             f"plane_distance_max={self.plane_distance_max:g} m")


@dataclasses.dataclass(frozen=True)
class Step:
    """One preprocessing step's outcome: ``kept`` points after it, the ``parameter`` that
    governs it, and its wall time [s]."""

    name: str
    kept: int
    parameter: str
    seconds: float = 0.0


@dataclasses.dataclass(frozen=True, eq=False)
class SceneObject:
    """One object of the scene: a cluster of at least ``min_object_points`` points of the
    clustering step (:func:`preprocess` step 7), camera frame, metres.

    Attributes:
      id: its id, ``0, 1, 2, ...`` by descending ``count`` (ties: the nearer centroid first).
      count: its number of points as clustered (before smoothing and normals).
      centroid: ``(3,)`` float64 mean of those points [m], camera frame.
      bbox_min: ``(3,)`` float64 lower corner of their axis-aligned box [m], camera frame.
      bbox_max: ``(3,)`` float64 upper corner [m], camera frame.
      background: empty for an object on the table; else why the cluster is not one
        (:func:`check_cluster`'s refusal: larger than ``max_object_size``, at the image border,
        the table), when the default target (``"largest"``, ``"nearest"``) passed over it for the
        next cluster: a wall behind the table, a cabinet. It stays an obstacle: with its seen
        points only, unless it was passed over only for being cut by the image border
        (:attr:`cut_off`: an object partly out of view may hide solid behind it).
      cut_off: whether it was passed over for being cut by the image border (its refusal was an
        :class:`~jaxgrasp.errors.OutOfViewError`): an object partly out of view, or a surface.

    The arrays are read-only; two objects are equal when all fields are.
    """

    id: int
    count: int
    centroid: np.ndarray
    bbox_min: np.ndarray
    bbox_max: np.ndarray
    background: str = ""
    cut_off: bool = False

    def __post_init__(self):
        for name in ("centroid", "bbox_min", "bbox_max"):
            a = np.array(getattr(self, name), np.float64).reshape(3)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "id", int(self.id))
        object.__setattr__(self, "count", int(self.count))
        object.__setattr__(self, "cut_off", bool(self.cut_off))

    def __eq__(self, other):
        if not isinstance(other, SceneObject):
            return NotImplemented
        key = lambda o: (o.id, o.count, o.background, o.cut_off)  # noqa: E731
        return key(self) == key(other) and all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in ("centroid", "bbox_min", "bbox_max"))

    __hash__ = None

    @property
    def distance(self) -> float:
        """Distance of :attr:`centroid` from the camera centre (the origin) [m]."""
        return float(np.linalg.norm(self.centroid))

    def to_dict(self) -> dict:
        """JSON-ready: id, count, centroid, bbox_min, bbox_max (camera frame, metres), and
        ``background`` and ``cut_off`` when set."""
        out = {"id": self.id, "count": self.count, "centroid": self.centroid.tolist(),
               "bbox_min": self.bbox_min.tolist(), "bbox_max": self.bbox_max.tolist()}
        if self.background:
            out["background"] = self.background
        if self.cut_off:
            out["cut_off"] = True
        return out


def _empty_points() -> np.ndarray:
    return np.zeros((0, 3))


def _empty_ids() -> np.ndarray:
    return np.zeros(0, int)


@dataclasses.dataclass(frozen=True)
class Preprocessed:
    """Output of :func:`preprocess` (camera frame, metres).

    Attributes:
      points: ``(n, 3)`` float64 points of the target object.
      normals: ``(n, 3)`` float64 unit normals, ``n . (0 - p) >= 0`` (towards the camera).
      plane: ``(4,)`` support plane ``(a, b, c, d)``, ``a x + b y + c z + d = 0``, unit normal
        oriented towards the camera (``d > 0``), or None when ``remove_table`` is off.
      steps: the :class:`Step` reports, in order.
      stages: ``{step name: (m, 3) points after it}`` when asked for (``keep_stages``), else None.
      depth_noise: the depth noise std along the rays estimated from the table [m]
        (:func:`table_noise`), or None without a plane.
      plane_band: the table band used [m], or None without a plane.
      other_points: ``(k, 3)`` float64 points of every object but the target [m], camera frame,
        smoothed (when the target is) and with normals each on its own, by ascending id.
      other_normals: ``(k, 3)`` float64 their unit normals, towards the camera.
      other_ids: ``(k,)`` int the object id (:attr:`SceneObject.id`) of each of them.
      objects: every :class:`SceneObject` of the scene, the target included, by id.
      target_id: the target's id (an index of ``objects``).
      loose_points: ``(l, 3)`` float64 points [m], camera frame, above the table in a cluster too
        small for an object (at least ``cluster_min_points``, under ``min_object_points``:
        fragments of a neighbour seen in pieces, a thin part in the table band) that lies wholly
        farther than :data:`LOOSE_MARGIN` x ``cluster_eps`` from every object's points (a
        cluster nearer is that object's fringe, a piece of it seen apart): solid to the hand like any neighbour
        (:class:`~jaxgrasp.perception.PerceptionResult.loose`). Scattered points in no cluster
        (DBSCAN noise: flying pixels, table noise above the band) are dropped.
    """

    points: np.ndarray
    normals: np.ndarray
    plane: Optional[np.ndarray]
    steps: tuple
    stages: Optional[dict] = None
    depth_noise: Optional[float] = None
    plane_band: Optional[float] = None
    other_points: np.ndarray = dataclasses.field(default_factory=_empty_points)
    other_normals: np.ndarray = dataclasses.field(default_factory=_empty_points)
    other_ids: np.ndarray = dataclasses.field(default_factory=_empty_ids)
    objects: tuple = ()
    target_id: int = 0
    loose_points: np.ndarray = dataclasses.field(default_factory=_empty_points)


def _pcd(points: np.ndarray) -> "o3d.geometry.PointCloud":
    import open3d as o3d

    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points, np.float64)))


def voxel_down_sample(points: np.ndarray, voxel: float) -> np.ndarray:
    """``(m, 3)`` centroids of the occupied ``voxel``-sized cubes of ``(n, 3)`` points."""
    if len(points) == 0:
        return np.zeros((0, 3))
    return np.asarray(_pcd(points).voxel_down_sample(float(voxel)).points)


#: [m] radius (along the table) of the table patch around the object the noise is estimated on
NOISE_RADIUS = 0.15

#: [m] table-height points of a cluster farther than this (along the table) from its higher
#: points are table noise (:func:`check_cluster`)
TABLE_FRINGE = 0.02


_NO_TABLE = "no table (support plane) was found under the object: the plane RANSAC found is not a table"
_NO_TABLE_FIX = ("show the table around the object, or, for a cloud of the object alone, set "
                 "preprocess.remove_table=false")


def _not_a_table(signed: np.ndarray, margin: float, window: float) -> Optional[str]:
    """Why a plane is not a table under the object, or None.

    ``signed``: ``(n,)`` signed distances [m] of the points to the plane, positive towards the
    camera. A table has the object standing in front of it and only its noise behind it; a
    plane fitted through an object (no table in view) has the object's surface curving away
    behind it and nothing rising in front. Not a table: the cloud reaches farther behind the
    plane (the 1st percentile of the points within ``window`` [m] behind it or in front: a floor
    beyond the table's edge does not count) than it rises in front (the 99th percentile), and
    more than ``margin`` [m]."""
    if len(signed) == 0:
        return None
    near = signed[signed > -window]
    behind = float(-np.percentile(near, 1.0)) if len(near) else 0.0
    front = float(np.percentile(signed, 99.0))
    if not behind > max(front, margin):
        return None
    return (f"the points rise at most {max(front, 0.0) * 1e3:.1f} mm in front of it (towards the camera) while the "
            f"cloud reaches {behind * 1e3:.1f} mm behind it: nothing stands on it, it cuts through the object")


RANSAC_CHUNK = 32
"""Hypotheses scored together by :func:`ransac_plane` (bounds its memory: ``RANSAC_CHUNK x n``
float32 distances); the result does not depend on it."""


RANSAC_CONFIDENCE = 0.999999
""":func:`ransac_plane` stops once this sure that no better hypothesis was missed."""


def ransac_plane(points, distance: float, ransac_n: int = 3, iterations: int = 200,
                 seed: int = 0, up=None, max_tilt_deg: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC plane fit of ``(n, 3)`` points [m], deterministic for a given ``seed`` (numpy;
    open3d's multi-threaded ``segment_plane`` returns a different plane now and then under CPU
    load, even seeded). Each of ``iterations`` hypotheses is the least-squares plane through
    ``ransac_n`` distinct points drawn by ``numpy.random.default_rng(seed)``; the best has the
    most points within ``distance`` [m] (ties: the smaller sum of their distances, then the
    first drawn), drawn in chunks of :data:`RANSAC_CHUNK` until :data:`RANSAC_CONFIDENCE` (or all
    ``iterations``). Returns ``(plane (4,), inlier indices (k,))``: the best hypothesis refit by
    least squares on its inliers (unit normal, ``plane . (x, y, z, 1) = 0``) and those inliers.
    Degenerate hypotheses (collinear points) are skipped; with none left the plane is all zero
    and there are no inliers. With ``up`` ``(3,)`` (the world's up direction in the points'
    frame, e.g. from a known camera pose) and ``max_tilt_deg``, hypotheses whose normal is tilted
    more than that from ``up`` are skipped too: a wall or a box face with more points than the
    table is not taken for it."""
    P = np.asarray(points, np.float64).reshape(-1, 3)
    n = len(P)
    best = np.zeros(4)
    if n < ransac_n:
        return best, np.zeros(0, np.int64)
    rng = np.random.default_rng(int(seed))
    idx = rng.integers(0, n, size=(int(iterations), int(ransac_n)))
    for r in np.nonzero([len(set(row)) < ransac_n for row in idx.tolist()])[0]:
        idx[r] = rng.choice(n, int(ransac_n), replace=False)  # distinct points in every hypothesis
    origin = P.mean(0)  # float32 distances about the cloud's mean: precise to about 0.1 um at 1 m
    Q = (P - origin).astype(np.float32)
    key = (-1, 0.0)
    level = None
    if up is not None and max_tilt_deg is not None:
        u = np.asarray(up, np.float64).reshape(3)
        level = (u / np.linalg.norm(u), math.cos(math.radians(float(max_tilt_deg))))
    for a in range(0, len(idx), RANSAC_CHUNK):
        S = P[idx[a:a + RANSAC_CHUNK]] - origin  # (h, ransac_n, 3)
        c = S.mean(1)
        _, sv, vt = np.linalg.svd(S - c[:, None], full_matrices=False)
        normal = vt[:, 2]
        ok = sv[:, 1] > 1e-9  # two directions span the sample: not collinear
        if level is not None:
            ok &= np.abs(normal @ level[0]) >= level[1]
        d = -np.einsum("hd,hd->h", normal, c)
        dist = np.abs(normal.astype(np.float32) @ Q.T + d.astype(np.float32)[:, None])  # (h, n)
        inl = dist <= distance
        count = inl.sum(1)
        err = np.where(inl, dist, 0.0).sum(1, dtype=np.float64)
        for h in np.nonzero(ok)[0]:
            k = (int(count[h]), -float(err[h]))
            if k > key:
                key, best = k, np.concatenate([normal[h], [d[h]]])
        # enough hypotheses: the chance that all of them missed a better plane is below
        # 1 - RANSAC_CONFIDENCE, with the best inlier share as the estimate (a fixed rule on the
        # fixed draw: still deterministic)
        good = max(key[0], 0) / n
        p = good ** ransac_n  # a hypothesis of inliers only
        need = 0.0 if p >= 1.0 else (math.log(1.0 - RANSAC_CONFIDENCE) / math.log1p(-p) if p > 0 else math.inf)
        if a + RANSAC_CHUNK >= need:
            break
    if key[0] < 0:
        return np.zeros(4), np.zeros(0, np.int64)
    inliers = np.nonzero(np.abs((P - origin) @ best[:3] + best[3]) <= distance)[0]
    plane = _refine_plane(P[inliers] - origin, best)
    plane[3] -= plane[:3] @ origin  # back from the mean-centred frame
    return plane, inliers


def _refine_plane(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Least-squares plane (unit normal oriented like ``plane``) through ``(n >= 3, 3)`` points."""
    if len(points) < 3:
        return plane
    c = points.mean(0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[2]
    if n @ plane[:3] < 0:
        n = -n
    return np.concatenate([n, [-(n @ c)]])


#: [m] side of the square columns of the table plane :func:`crossing_columns` looks in
CROSSING_CELL = 0.02


def _plane_axes(plane) -> np.ndarray:
    """``(2, 3)`` two orthonormal directions along ``plane``."""
    n = np.asarray(plane[:3], np.float64)
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(n, e1)])


def _cells(points, plane, cell: float = CROSSING_CELL) -> np.ndarray:
    """``(n, 2)`` int64: the ``cell``-sized square along ``plane`` each point's foot lies in."""
    return np.floor(np.asarray(points, np.float64).reshape(-1, 3) @ _plane_axes(plane).T / cell).astype(np.int64)


def _in_cells(points, plane, cells: np.ndarray, cell: float = CROSSING_CELL) -> np.ndarray:
    """``(n,)`` bool: the points whose square (:func:`_cells`) is one of ``cells`` ``(k, 2)`` or
    one of their 8 neighbours."""
    key = _cells(points, plane, cell)
    if len(cells) == 0 or len(key) == 0:
        return np.zeros(len(key), bool)
    cells = np.asarray(cells, np.int64).reshape(-1, 2)
    lo = np.minimum(key.min(0), cells.min(0) - 1)
    span = np.maximum(key.max(0), cells.max(0) + 1) - lo + 1
    if int(span[0]) * int(span[1]) <= _DENSE_CELLS:  # a grid of the squares: linear time
        grid = np.zeros((int(span[0]) + 2, int(span[1]) + 2), bool)
        c = cells - lo + 1
        for i in (-1, 0, 1):
            for j in (-1, 0, 1):
                grid[c[:, 0] + i, c[:, 1] + j] = True
        k = key - lo + 1
        return grid[k[:, 0], k[:, 1]]
    near = np.unique((cells[:, None, :] + np.array([[i, j] for i in (-1, 0, 1) for j in (-1, 0, 1)])[None])
                     .reshape(-1, 2), axis=0)
    code = lambda k: (k[:, 0] - lo[0]) * span[1] + (k[:, 1] - lo[1])  # noqa: E731
    return np.isin(code(key), code(near))


_DENSE_CELLS = 1 << 24
"""Most squares a cloud's footprint may span for the cell tests to use a dense grid (16 M
booleans, 16 MiB: a footprint 80 m across in the 2 cm squares of :data:`CROSSING_CELL`); larger
ones sort."""


#: slices of the depth below the table plane that :func:`crossing_columns` asks a surface to fill
CROSSING_SLICES = 4


def crossing_columns(points: np.ndarray, plane: np.ndarray, depth: float, cell: float = CROSSING_CELL,
                     slices: int = CROSSING_SLICES) -> np.ndarray:
    """``(n,)`` bool: the points of ``(n, 3)`` [m] that stand in a column of the ``plane`` (a
    square of side ``cell`` [m] along it, or one of its 8 neighbours) through which a surface
    runs below the plane: the column holds points in each of ``slices`` equal slices of the
    depth from the plane down to ``depth`` [m] below it (the side away from the camera).

    Nothing on a table continues below its top, and the table's noise fills only the slices
    nearest it, so such a column holds a surface that crosses the plane: a wall behind the
    table, the table's own edge. Its points just below the plane are not table noise
    (:func:`table_noise`), and its points above the plane are not on the table (the foot of what
    stands on it). Returns under an object that the table hides, or the floor far below, fill
    no such run and do not count."""
    P = np.asarray(points, np.float64).reshape(-1, 3)
    h = P @ np.asarray(plane[:3], np.float64) + float(plane[3])
    run = (h < 0) & (h >= -depth)
    if not run.any():
        return np.zeros(len(P), bool)
    key = _cells(P[run], plane, cell)
    level = np.minimum((-h[run] / (depth / slices)).astype(np.int64), slices - 1)
    lo = key.min(0)
    width = int(key[:, 1].max() - lo[1]) + 1
    code = (key[:, 0] - lo[0]) * width + (key[:, 1] - lo[1])  # one int64 per square
    occupied = np.unique(code * slices + level)  # (square, slice) pairs that hold a point
    cols, count = np.unique(occupied // slices, return_counts=True)
    full = cols[count == slices]
    return _in_cells(P, plane, np.stack([full // width + lo[0], full % width + lo[1]], axis=1), cell)


def background_footprints(points: np.ndarray, plane: np.ndarray, size: float, border=None,
                          max_border_fraction: float = 1.0, crossing=None, cell: float = CROSSING_CELL,
                          split: bool = False):
    """``(n,)`` bool: the points of ``(n, 3)`` [m] (those above the table) that belong to the
    background: the ``cell``-sized squares along ``plane`` occupied by the points (each point's
    foot), joined when they touch (8-connected), make footprints; a footprint is background when
    its points span more than ``size`` [m] (``max_object_size``: their 1-99 % bounding-box
    diagonal), or more than ``max_border_fraction`` of them are at the image border (``border``
    ``(n,)`` bool, :func:`_at_border`; None: no border test), or one of them stands in a column
    that crosses the plane (``crossing`` ``(n,)`` bool, :func:`crossing_columns`; None: no such
    test). A wall behind the table (also where the table hides its foot: it continues to where
    it crosses the plane), a cabinet, the back of a chair: not what stands on the table; its
    points near the plane are not table noise either. ``split``: return ``(background, solid)``,
    ``solid`` the points of the footprints that are background by their span or a crossing
    column alone (not only for the border), from the same footprints."""
    from scipy import ndimage

    P = np.asarray(points, np.float64).reshape(-1, 3)
    none = np.zeros(len(P), bool)
    if len(P) == 0:
        return (none, none.copy()) if split else none
    key = _cells(P, plane, cell)
    k = key - key.min(0)
    shape = tuple(int(v) + 1 for v in k.max(0))
    if shape[0] * shape[1] > 4_000_000:  # a cloud kilometres wide: no footprint test
        return (none, none.copy()) if split else none
    grid = np.zeros(shape, bool)
    grid[k[:, 0], k[:, 1]] = True
    labels, count = ndimage.label(grid, structure=np.ones((3, 3), bool))
    lab = labels[k[:, 0], k[:, 1]]
    big = np.zeros(count + 1, bool)
    solid = np.zeros(count + 1, bool)
    order = np.argsort(lab, kind="stable")
    starts = np.searchsorted(lab[order], np.arange(1, count + 2))
    for i in range(1, count + 1):
        member = order[starts[i - 1]:starts[i]]
        lo, hi = np.percentile(P[member], [1.0, 99.0], axis=0)
        wide = float(np.linalg.norm(hi - lo)) > size
        cut = border is not None and float(np.mean(np.asarray(border)[member])) > max_border_fraction
        solid[i] = wide or (crossing is not None and bool(np.asarray(crossing)[member].any()))
        big[i] = solid[i] or cut
    return (big[lab], solid[lab]) if split else big[lab]


def table_noise(points: np.ndarray, plane: np.ndarray, window: float,
                around: Optional[np.ndarray] = None,
                exclude: Optional[np.ndarray] = None) -> tuple[Optional[float], Optional[float]]:
    """Depth-noise std from the table: ``(sigma_normal, sigma_ray)`` [m], or ``(None, None)``
    with fewer than 20 points below the plane.

    The points ``(n, 3)`` [m] (camera frame) lying below the support ``plane`` (unit normal towards
    the camera) by less than ``window`` are table noise only (nothing of the object lies below its
    support), so the median of their distances is ``0.6745 sigma_normal`` (a half-normal's
    median). A sensor's noise is along its rays: a ray meeting the table at incidence ``i`` moves
    a point ``cos i`` as far along the normal, so ``sigma_ray`` is the same median over the
    distances divided by ``cos i``. Noise grows with the range, so with ``around`` ``(3,)`` [m]
    (a point on the table under the object) only the table points within
    :data:`NOISE_RADIUS` of it along the table are used when at least 20 are (else all);
    ``exclude`` ``(n,)`` bool: points left out (:func:`crossing_columns`: surfaces that continue
    below the table). The table band uses ``sigma_normal``; the noise check and the reports use
    ``sigma_ray``."""
    signed = points @ plane[:3] + plane[3]
    sel = (signed < 0) & (signed > -window)
    if exclude is not None:
        sel &= ~np.asarray(exclude, bool)
    if around is not None:
        flat = points - np.outer(signed, plane[:3])
        local = sel & (np.linalg.norm(flat - np.asarray(around, float), axis=1) <= NOISE_RADIUS)
        if int(local.sum()) >= 20:
            sel = local
    if int(sel.sum()) < 20:
        return None, None
    below = -signed[sel]
    p = points[sel]
    cos = np.abs(p @ plane[:3]) / np.maximum(np.linalg.norm(p, axis=1), 1e-12)
    k = 0.6744897501960817
    return float(np.median(below) / k), float(np.median(below / np.maximum(cos, 0.05)) / k)


def flying_pixels(points: np.ndarray, intrinsics, tolerance: float, min_close: int) -> np.ndarray:
    """``(n,)`` bool: which of the ``(n, 3)`` camera-frame points [m] of a depth image
    (``intrinsics``: the image they were read from) are flying pixels, i.e. have fewer than
    ``min_close`` of their 8 image neighbours within ``tolerance`` [m] in depth. A mixed pixel at
    a depth edge lies between the two surfaces, away from both; a point on a surface has most of
    its neighbours at its depth (on a silhouette, those on its own side)."""
    pts = np.asarray(points, float)
    n = len(pts)
    out = np.zeros(n, bool)
    if n == 0 or intrinsics is None or min_close <= 0:
        return out
    z = pts[:, 2]
    ok = z > 1e-9
    u = np.full(n, -1, int)
    v = np.full(n, -1, int)
    u[ok] = np.rint(intrinsics.fx * pts[ok, 0] / z[ok] + intrinsics.cx).astype(int)
    v[ok] = np.rint(intrinsics.fy * pts[ok, 1] / z[ok] + intrinsics.cy).astype(int)
    W, H = int(intrinsics.width), int(intrinsics.height)
    inside = ok & (u >= 0) & (u < W) & (v >= 0) & (v < H)
    depth = np.full((H + 2, W + 2), np.nan)
    depth[v[inside] + 1, u[inside] + 1] = z[inside]
    close = np.zeros(n, int)
    zi = z[inside]
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            if dv or du:
                nb = depth[v[inside] + 1 + dv, u[inside] + 1 + du]
                with np.errstate(invalid="ignore"):
                    close[inside] += np.abs(nb - zi) <= tolerance
    out[inside] = close[inside] < min_close
    return out


def smooth_surface(points: np.ndarray, k: int, radius: float) -> np.ndarray:
    """Each point moved onto the plane through its neighbourhood: the centroid and least-squares
    normal of its ``k`` nearest points within ``radius`` [m] (itself included; fewer than 6:
    left as it is). ``(n, 3)`` -> ``(n, 3)`` [m]. A first-order moving-least-squares projection:
    the noise along the surface normal drops by about the square root of the neighbour count; on
    a surface of curvature radius ``R`` the projection moves points inwards by about
    ``radius^2 / (4 R)`` (1 mm for 8 mm on a golf ball)."""
    from scipy.spatial import cKDTree

    pts = np.asarray(points, float)
    if len(pts) == 0:
        return pts.copy()
    k = int(min(k, len(pts)))
    d, idx = cKDTree(pts).query(pts, k=k, distance_upper_bound=radius)
    d, idx = d.reshape(len(pts), k), idx.reshape(len(pts), k)
    ok = np.isfinite(d)
    idx = np.where(ok, idx, np.arange(len(pts))[:, None])
    w = ok.astype(float)
    cnt = w.sum(1)
    nb = pts[idx]
    c = (nb * w[..., None]).sum(1) / cnt[:, None]
    X = (nb - c[:, None]) * w[..., None]
    cov = np.einsum("nki,nkj->nij", X, X) / cnt[:, None, None]
    n = np.linalg.eigh(cov)[1][:, :, 0]
    off = np.einsum("ni,ni->n", pts - c, n)
    return pts - np.where(cnt >= 6, off, 0.0)[:, None] * n


#: [m] a target point (``preprocess(target=(x, y, z))``) farther than this from every object point
#: selects nothing and is refused
TARGET_RADIUS = 0.05

_TARGET_CHOICES = ("valid: 'largest' (the default), 'nearest' (the object nearest the camera), an object id "
                   "(int, 0 <= id < number of objects) or a point (x, y, z) [m] in the camera frame within "
                   f"{TARGET_RADIUS:g} m of the object")


def _parse_target(target):
    """``"largest"``, ``"nearest"``, an int id or a ``(3,)`` float64 point [m], camera frame, from
    the ``target`` argument of :func:`preprocess`; :class:`InputError` naming ``target`` otherwise.
    The id's range is checked once the objects are known (:func:`_select_target`)."""
    if isinstance(target, str):
        if target in ("largest", "nearest"):
            return target
        raise InputError(f"target: {target!r} is not valid; {_TARGET_CHOICES}")
    if isinstance(target, (bool, np.bool_)):
        raise InputError(f"target: {target!r} is not valid (a bool, not an id); {_TARGET_CHOICES}")
    if isinstance(target, (int, np.integer)):
        return int(target)
    try:
        a = np.asarray(target)
        if a.ndim == 0 and np.issubdtype(a.dtype, np.integer):
            return int(a)
        a = a.astype(np.float64)
    except (TypeError, ValueError):
        raise InputError(f"target: {target!r} is not valid; {_TARGET_CHOICES}") from None
    if a.ndim == 0:
        raise InputError(f"target: {target!r} is not valid (an id must be an int); {_TARGET_CHOICES}")
    if a.shape != (3,):
        raise InputError(f"target: a point must have 3 coordinates (x, y, z) [m] in the camera frame, got shape "
                         f"{a.shape}; {_TARGET_CHOICES}")
    if not np.isfinite(a).all():
        raise InputError(f"target: the point {a.tolist()} must be finite; {_TARGET_CHOICES}")
    return a


def _ids_text(n: int) -> str:
    return "no objects" if n == 0 else "1 object (id 0)" if n == 1 else f"{n} objects (ids 0-{n - 1})"


def _scene_objects(pts: np.ndarray, labels: np.ndarray, min_object_points: int):
    """The clusters of DBSCAN ``labels`` ``(n,)`` (-1: noise) of ``pts`` ``(n, 3)`` [m] ranked by
    descending size, ties by ascending centroid distance to the origin (then label): ``(ranked
    labels, objects, oid)`` with ``objects`` the :class:`SceneObject` of the clusters of at least
    ``min_object_points`` points (ids: their ranks) and ``oid`` ``(n,)`` int the object id of each
    point (-1: noise or a dropped cluster)."""
    oid = np.full(len(pts), -1, int)
    good = labels >= 0
    if not good.any():
        return [], (), oid
    lab = labels[good]
    sizes = np.bincount(lab)
    present = np.flatnonzero(sizes)
    cent = np.stack([np.bincount(lab, weights=pts[good, j], minlength=len(sizes)) for j in range(3)], axis=1)
    cent = cent[present] / sizes[present, None]
    order = np.lexsort((present, np.linalg.norm(cent, axis=1), -sizes[present]))
    ranked = [int(present[i]) for i in order]
    objects = []
    for rank, (i, label) in enumerate(zip(order, ranked)):
        if sizes[label] < min_object_points:
            break  # ranked by size: all later ones are smaller
        member = labels == label
        q = pts[member]
        oid[member] = rank
        objects.append(SceneObject(rank, int(sizes[label]), cent[i], q.min(0), q.max(0)))
    return ranked, tuple(objects), oid


#: a small cluster with a point nearer than this many ``cluster_eps`` to an object's points is
#: that object's fringe, not loose obstacle points of its own (:attr:`Preprocessed.loose_points`)
LOOSE_MARGIN = 2.0


def _loose(pts: np.ndarray, oid: np.ndarray, labels: np.ndarray, margin: float) -> np.ndarray:
    """``(l, 3)`` the points of ``pts`` in DBSCAN clusters (``labels >= 0``: at least
    ``cluster_min_points`` dense points; scattered noise is dropped) that are no object
    (``oid < 0``) and lie wholly farther than ``margin`` [m] from every object point (a cluster
    with a point nearer is that object's fringe, a piece of it seen apart)."""
    small = (oid < 0) & (labels >= 0)
    if not small.any():
        return np.zeros((0, 3))
    if np.any(oid >= 0):
        from scipy.spatial import cKDTree

        d, _ = cKDTree(pts[oid >= 0]).query(pts[small], distance_upper_bound=margin)
        fringe = np.unique(labels[small][np.isfinite(d)])
        small &= ~np.isin(labels, fringe)
    return np.asarray(pts[small], np.float64).reshape(-1, 3)


def _first_object(objects: tuple, target: str, pts: np.ndarray, oid: np.ndarray, plane, band, noise,
                  config: "PreprocessConfig", intrinsics, source: str, back_cells=None) -> tuple[tuple, int]:
    """``(objects, id)``: for ``target`` ``"largest"`` (by id) or ``"nearest"`` (by centroid
    distance), the first of ``objects`` whose points (``pts[oid == id]``) :func:`check_cluster`
    accepts and that does not stand, with most of its points, in the background's footprint
    (``back_cells`` ``(k, 2)``: the squares of the footprints :func:`background_footprints`
    finds larger than any object or crossing the plane, and their neighbours: a piece of a wall
    that the noise split off it; not those only cut by the image border: on a crowded table
    the objects' footprints join, and one cut by the border would make its neighbours
    background), and ``objects`` with those
    before it marked :attr:`SceneObject.background` (the reason). None accepted: the first
    one's refusal is raised (as when it alone was checked). No objects: ``(objects, 0)``."""
    if not objects:
        return objects, 0
    order = sorted(objects, key=lambda o: (o.id,) if target == "largest" else (o.distance, o.id))
    refused = _background_pieces(objects, pts, oid, plane, back_cells, config, source)
    for o in order:
        if o.id in refused:
            continue
        q = pts[oid == o.id]
        try:
            check_cluster(q, plane, band, noise, config, intrinsics, source)
        except PerceptionError as exc:
            refused[o.id] = exc
            continue
        return _marked(objects, refused), o.id
    raise refused[order[0].id]


def _background_pieces(objects: tuple, pts: np.ndarray, oid: np.ndarray, plane, back_cells, config: "PreprocessConfig",
                       source: str) -> dict:
    """``{id: PerceptionError}``: the objects that stand with more than half of their points
    (``pts[oid == id]``) in ``back_cells`` ``(k, 2)`` (see :func:`_first_object`): the background
    itself, or a piece of it; why, as the error."""
    refused: dict = {}
    if back_cells is None or not len(back_cells) or plane is None:
        return refused
    for o in objects:
        if np.mean(_in_cells(pts[oid == o.id], plane, back_cells)) > 0.5:
            refused[o.id] = PerceptionError(
                f"{source}: the cluster stands in the footprint of the background (a surface larger than "
                f"preprocess.max_object_size={config.max_object_size:g} m or crossing the table plane: a wall "
                "behind the table), a piece of it; it is not an object on the table")
    return refused


def _marked(objects: tuple, refused: dict) -> tuple:
    """``objects`` with those in ``refused`` (``{id: error}``) marked :attr:`SceneObject.background`
    (the error's reason)."""
    return tuple(dataclasses.replace(b, background=str(refused[b.id]).split(": ", 1)[-1],
                                     cut_off=isinstance(refused[b.id], OutOfViewError)) if b.id in refused
                 else b for b in objects)


def _select_target(target, objects: tuple, pts: np.ndarray, oid: np.ndarray):
    """The id of the object ``target`` (parsed by :func:`_parse_target`, not ``"largest"``) names
    among ``objects`` (none: None); :class:`InputError` naming ``target`` for an id out of range or
    a point farther than :data:`TARGET_RADIUS` from every object point of ``pts`` ``(n, 3)``
    (object ids ``oid`` ``(n,)``)."""
    n = len(objects)
    if n == 0:
        return None
    if isinstance(target, str):  # "nearest": centroid nearest the camera centre, not the background
        fore = [o for o in objects if not o.background] or list(objects)
        return min(fore, key=lambda o: (o.distance, o.id)).id
    if isinstance(target, int):
        if not 0 <= target < n:
            raise InputError(f"target: id {target} out of range: the scene has {_ids_text(n)}")
        return target
    member = oid >= 0
    d = np.linalg.norm(pts[member] - target, axis=1)
    j = int(np.argmin(d))
    tid = int(oid[member][j])
    if d[j] > TARGET_RADIUS:
        where = ", ".join(f"{o.id} ({', '.join(f'{x:.3f}' for x in o.centroid)})" for o in objects[:10])
        raise InputError(
            f"target: the point ({', '.join(f'{x:.3f}' for x in target)}) m lies {d[j]:.3f} m from the nearest "
            f"object point (object {tid}), farther than {TARGET_RADIUS:g} m: it names no object; the scene has "
            f"{_ids_text(n)}, centroids [m, camera frame]: {where}{' ...' if n > 10 else ''}")
    return tid


def _with_normals(pts: np.ndarray, config: "PreprocessConfig") -> tuple[np.ndarray, np.ndarray]:
    """``(points, normals)``: ``(m, 3)`` points [m] (camera frame) with unit normals from a hybrid
    radius/k-nearest neighbourhood, oriented towards the camera; points without a normal dropped."""
    import open3d as o3d

    c = config
    pcd = _pcd(pts)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=c.normal_radius, max_nn=c.normal_max_nn))
    pcd.orient_normals_towards_camera_location(np.zeros(3))
    nrm = np.asarray(pcd.normals)
    length = np.linalg.norm(nrm, axis=1)
    ok = np.isfinite(length) & (length > 1e-9)
    pts, nrm = pts[ok], nrm[ok] / length[ok, None]
    flip = np.einsum("ij,ij->i", nrm, -pts) < 0
    nrm[flip] *= -1
    return pts, nrm


def _border_edges(pts: np.ndarray, intrinsics, border_px: int) -> dict:
    """``{"left", "right", "top", "bottom": (n,) bool}``: the points of ``(n, 3)`` [m] (camera
    frame) that project within ``border_px`` pixels of that image edge."""
    z = np.where(pts[:, 2] > 1e-9, pts[:, 2], np.nan)
    u = intrinsics.fx * pts[:, 0] / z + intrinsics.cx
    v = intrinsics.fy * pts[:, 1] / z + intrinsics.cy
    b = border_px
    return {"left": u < b - 0.5, "right": u > intrinsics.width - 0.5 - b,
            "top": v < b - 0.5, "bottom": v > intrinsics.height - 0.5 - b}


def _at_border(pts: np.ndarray, intrinsics, border_px: int) -> Optional[np.ndarray]:
    """``(n,)`` bool: the points within ``border_px`` of any image edge (None without
    intrinsics or with ``border_px`` 0)."""
    if intrinsics is None or border_px <= 0:
        return None
    e = _border_edges(np.asarray(pts, np.float64).reshape(-1, 3), intrinsics, border_px)
    return e["left"] | e["right"] | e["top"] | e["bottom"]


def check_cluster(pts: np.ndarray, plane: Optional[np.ndarray], band: Optional[float], noise: Optional[float],
                  config: "PreprocessConfig", intrinsics=None, source: str = "cloud") -> None:
    """Refuse an object cluster ``(n, 3)`` [m] (camera frame) that is not an object on the table,
    with a :class:`PerceptionError` that says what was seen: table (all of it within
    ``band + 2 noise`` of ``plane``, or more than ``max_table_fraction`` of it at that height and
    farther than :data:`TABLE_FRINGE` along the table from every higher point), at the image border
    (``intrinsics`` given), or larger than ``max_object_size``."""
    c = config
    if len(pts) == 0:
        return
    sig = noise or 0.0  # along the rays: an upper bound of the noise normal to the table
    if plane is not None and band is not None and c.max_table_fraction < 1.0:
        near = band + 2.0 * sig
        h = pts @ plane[:3] + plane[3]
        low = h < near
        high = ~low
        if not high.any():
            raise PerceptionError(
                f"{source}: the object cluster is planar and lies in the table plane: all of its {len(pts)} points "
                f"lie within {near * 1e3:.1f} mm of the plane; depth noise estimated at {sig * 1e3:.1f} mm (table "
                f"band {band * 1e3:.1f} mm). It is table noise, or an object too flat to see at this noise; the "
                "cloud is not planned on"
            )
        # table noise left above the band lies around the object, away from anything higher;
        # the low points of a real object (its foot, a flat part) lie under or beside its higher ones
        from scipy.spatial import cKDTree

        flat = pts - np.outer(h, plane[:3])  # projected onto the plane
        d, _ = cKDTree(flat[high]).query(flat[low], k=1)
        frac = float(np.sum(d > TABLE_FRINGE) / len(pts))
        if frac > c.max_table_fraction:
            raise PerceptionError(
                f"{source}: the object cluster contains the table: {frac:.0%} of its {len(pts)} points lie within "
                f"{near * 1e3:.1f} mm of the plane and more than {TABLE_FRINGE * 1e2:g} cm from anything higher; "
                f"depth noise estimated at {sig * 1e3:.1f} mm (table band {band * 1e3:.1f} mm). Widen the band "
                f"(preprocess.plane_sigmas={c.plane_sigmas:g}, plane_distance_max={c.plane_distance_max:g} m) or use "
                "a less noisy sensor; the cloud is not planned on"
            )
    lo, hi = np.percentile(pts, [1.0, 99.0], axis=0)
    size = float(np.linalg.norm(hi - lo))
    if size > c.max_object_size:
        raise PerceptionError(
            f"{source}: the object cluster spans {size:.2f} m (1-99 % bounding-box diagonal), more than "
            f"preprocess.max_object_size={c.max_object_size:g} m: it is not one object on the table (a background "
            "surface, the table or several objects joined); raise max_object_size if the object is that large"
        )
    if intrinsics is not None and c.border_px > 0 and c.max_border_fraction < 1.0:
        frac = {k: float(np.mean(m)) for k, m in _border_edges(pts, intrinsics, c.border_px).items()}
        b = c.border_px
        worst = max(frac, key=frac.get)
        if frac[worst] > c.max_border_fraction:
            raise OutOfViewError(
                f"{source}: the object cluster reaches the image's {worst} edge ({frac[worst]:.1%} of its {len(pts)} "
                f"points within {b} px of it, more than preprocess.max_border_fraction={c.max_border_fraction:g}): "
                "it continues out of view (the table or a background surface, or an object cut off by the image); "
                "frame the object fully in view"
            )


def preprocess(points, config: PreprocessConfig = PreprocessConfig(), camera_pose=None,
               source: str = "cloud", keep_stages: bool = False, intrinsics=None,
               target="largest") -> Preprocessed:
    """Run the preprocessing steps on ``(n, 3)`` camera-frame points [m].

    Args:
      points: the raw points (camera frame; camera centre at the origin).
      config: parameters.
      camera_pose: optional ``(4, 4)`` world-from-camera transform; when given, a plane tilted
        more than ``plane_max_tilt_deg`` from horizontal is not accepted as the table.
      source: name used in error messages (the file).
      keep_stages: also return the points after every step (``Preprocessed.stages``).
      intrinsics: the camera's :class:`~jaxgrasp.objects.base.Intrinsics` when known (a depth
        image or a rendering): enables the flying-pixel filter (on the image grid) and the
        image-border check of the cluster.
      target: the object planned on, among the clusters of at least ``min_object_points``
        points (:class:`SceneObject`, ids by descending size): ``"largest"`` (id 0, the
        default), ``"nearest"`` (centroid nearest the camera centre, the origin), an int id
        ``0 <= id < len(objects)``, or a ``(3,)`` point [m] in the camera frame (the object with
        the point nearest to it, within :data:`TARGET_RADIUS`). The other objects are returned
        in :attr:`Preprocessed.other_points`.

    Raises :class:`PerceptionError` when a step leaves fewer than ``config.min_points`` points,
    or the input is degenerate (all points coincide, or lie on a line:
    :func:`jaxgrasp.cloudcheck.check_not_degenerate`); :class:`~jaxgrasp.errors.InputError` when
    it looks like millimetres (:func:`jaxgrasp.cloudcheck.check_metres`) or ``target`` is not
    valid (not one of the choices, an id out of range, a point near no object).
    """
    import open3d as o3d

    c = config
    target = _parse_target(target)  # before any work: a bad value is refused at once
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
    raw = pts  # the depth noise is estimated on the returns as read (before any filter)
    record("input", pts, "min_points", "the input holds too few points")
    check_metres(pts, source)  # InputError: the cloud looks like millimetres
    check_not_degenerate(pts, source, PerceptionError)  # all points coincide, or on a line

    if intrinsics is not None and c.flying_neighbors > 0:
        pts = pts[~flying_pixels(pts, intrinsics, c.flying_tolerance, c.flying_neighbors)]
        what = "flying_neighbors/flying_tolerance"
    else:
        what = "flying_neighbors/flying_tolerance (off: no image grid)" if intrinsics is None else \
            "flying_neighbors/flying_tolerance (off)"
    record("flying_pixels", pts, what, "set flying_neighbors=0")

    if c.voxel_size > 0:
        pts = np.asarray(_pcd(pts).voxel_down_sample(c.voxel_size).points)
    record("voxel_down_sample", pts, "voxel_size", f"decrease voxel_size={c.voxel_size:g} m")

    dist = np.linalg.norm(pts, axis=1) if len(pts) else np.zeros(1)
    pts = pts[(dist >= c.d_min) & (dist <= c.d_max)]
    record("distance_filter", pts, "d_min/d_max",
           f"widen [d_min, d_max] = [{c.d_min:g}, {c.d_max:g}] m "
           f"(points lie at {dist.min():.3f} to {dist.max():.3f} m)")

    plane = None
    noise = band = None
    back_cells = None  # the background's footprint on the plane (squares of background_footprints)
    solid_cells = None  # those of its footprints larger than any object or crossing the plane
    if c.remove_table:
        # with the camera pose known, only planes within plane_max_tilt_deg of horizontal are
        # candidates for the table (a wall behind it may hold more points)
        up = None if camera_pose is None else np.asarray(camera_pose, float)[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        model, inliers = ransac_plane(pts, c.plane_distance, c.plane_ransac_n, c.plane_iterations, c.seed,
                                      up=up, max_tilt_deg=None if up is None else c.plane_max_tilt_deg)
        if not len(inliers):
            level = "" if up is None else f" within plane_max_tilt_deg={c.plane_max_tilt_deg:g} deg of horizontal"
            raise PerceptionError(f"{source}: step 'table_plane' found no plane{level} through {len(pts)} points; "
                                  "no table found (parameter plane_distance, or remove_table=false)")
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
        inlier = np.zeros(len(pts), bool)
        inlier[np.asarray(inliers, int)] = True
        plane = _refine_plane(pts[inlier], plane)
        window = 2.0 * c.plane_distance_max
        for _ in range(3):  # re-centre the inlier window on the refined plane (no truncation bias)
            crossing = crossing_columns(pts, plane, window) if c.background else np.zeros(len(pts), bool)
            sigma_n, _ = table_noise(pts, plane, window, exclude=crossing)
            if sigma_n is None:
                break
            win = ~crossing & (np.abs(pts @ plane[:3] + plane[3]) <= min(max(c.plane_distance, 3.0 * sigma_n),
                                                                         c.plane_distance_max))
            if win.sum() < 3:
                break
            plane = _refine_plane(pts[win], plane)
        if plane[3] < 0:
            plane = -plane
        signed = pts @ plane[:3] + plane[3]
        # surely not table: what stands on it (the object, clutter), not a surface that crosses
        # the plane (crossing_columns) nor the background (background_footprints: larger than any
        # object, cut by the image border, or joined to a crossing column: a wall behind the table)
        high = signed > c.plane_distance_max
        above = high.copy()
        off = np.zeros(len(raw), bool)
        back_cells = solid_cells = np.zeros((0, 2), np.int64)
        if c.background and high.any():
            cross = crossing_columns(pts, plane, window)
            above &= ~cross
            back, solid = background_footprints(pts[high], plane, c.max_object_size,
                                                _at_border(pts[high], intrinsics, c.border_px), c.max_border_fraction,
                                                cross[high], split=True)
            if back.any():
                back_cells = np.unique(_cells(pts[high][back], plane), axis=0)
                off = _in_cells(raw, plane, back_cells)
                solid_cells = np.unique(_cells(pts[high][solid], plane), axis=0)
                # (nothing but the background higher than the band's widest: no foot, the whole
                # table's noise, as without the background)
                above[np.flatnonzero(high)[back]] = False
        foot = None
        if above.any():  # the foot of the points above the table, on the plane
            foot = np.median(pts[above] - np.outer(signed[above], plane[:3]), axis=0)
        # table noise: not the points below the plane of a surface crossing it or of the background
        if c.background:
            off |= crossing_columns(raw, plane, window)
        normal_noise, noise = table_noise(raw, plane, window, foot, exclude=off)
        band = c.plane_distance
        if normal_noise is not None and c.plane_sigmas > 0:
            band = float(np.clip(c.plane_sigmas * normal_noise, c.plane_distance, c.plane_distance_max))
        no_table = _not_a_table(signed, c.plane_distance, 2.0 * c.plane_distance_max)
        if noise is not None and noise > c.max_depth_noise and no_table:
            raise PerceptionError(f"{source}: step 'table_plane': {_NO_TABLE}: {no_table}; {_NO_TABLE_FIX}")
        if noise is not None and noise > c.max_depth_noise:
            raise PerceptionError(
                f"{source}: step 'table_plane': the depth noise estimated from the table is {noise * 1e3:.1f} mm "
                f"along the rays, more than preprocess.max_depth_noise={c.max_depth_noise * 1e3:g} mm: one object point "
                f"in twenty would lie more than {2 * noise * 1e3:.0f} mm off the surface. Use a less noisy sensor or a "
                "nearer view (or raise max_depth_noise); the cloud is not planned on"
            )
        remove = inlier | (np.abs(signed) <= band)
        pts_after_plane, kept_signed = pts[~remove], signed[~remove]
        noise_text = "not estimated" if noise is None else f"{noise * 1e3:.2f} mm along the rays"
        no_table = _not_a_table(signed, band, 2.0 * c.plane_distance_max)
        nothing_above = (f"nothing is left above the table: the cloud shows no object on it ({int(remove.sum())} "
                         f"of its {len(pts)} points lie in the table plane's band of {band * 1e3:.1f} mm, "
                         f"{int(np.sum(signed[~remove] > 0))} above it); for a very flat object decrease "
                         f"plane_distance={c.plane_distance:g} m or plane_sigmas={c.plane_sigmas:g}")
        record("table_plane", pts_after_plane,
               f"plane_distance/plane_sigmas (depth noise {noise_text}, band {band * 1e3:.1f} mm)",
               f"{_NO_TABLE}: {no_table}; {_NO_TABLE_FIX}" if no_table else nothing_above)
        pts = pts_after_plane[kept_signed > 0]
        record("far_side", pts, "plane_distance/plane_sigmas",
               f"{_NO_TABLE}: {no_table}; {_NO_TABLE_FIX}" if no_table else nothing_above)

    if c.outlier_neighbors > 0 and len(pts) > c.outlier_neighbors:
        # the background's points (in its footprints larger than any object or crossing the plane)
        # and the rest each on their own statistics: a wall's many evenly spaced points would
        # shift the mean and std the objects' are judged by
        back = (_in_cells(pts, plane, solid_cells) if solid_cells is not None and len(solid_cells) and plane is not None
                else np.zeros(len(pts), bool))
        keep = np.zeros(len(pts), bool)
        for part in (np.flatnonzero(~back), np.flatnonzero(back)):
            if len(part) > c.outlier_neighbors:
                _, keep_idx = _pcd(pts[part]).remove_statistical_outlier(int(c.outlier_neighbors), float(c.outlier_std))
                keep[part[np.asarray(keep_idx, int)]] = True
            else:
                keep[part] = True
        pts = pts[keep]
    record("outliers", pts, "outlier_neighbors/outlier_std",
           f"raise outlier_std={c.outlier_std:g} or set outlier_neighbors=0")

    labels = np.asarray(_pcd(pts).cluster_dbscan(c.cluster_eps, c.cluster_min_points), int)
    ranked, objects, oid = _scene_objects(pts, labels, c.min_object_points)
    clustered = pts
    loose = _loose(clustered, oid, labels, LOOSE_MARGIN * c.cluster_eps)
    if isinstance(target, str) and c.background:
        # "largest" / "nearest": the first cluster in that order that is an object on the table;
        # those passed over (a wall behind the table, a cut-off cabinet) are marked background
        objects, tid = _first_object(objects, target, clustered, oid, plane, band, noise, c, intrinsics, source,
                                     solid_cells)
    else:
        tid = 0
    if isinstance(target, str) and target == "largest":
        pts = pts[labels == ranked[tid]] if ranked else pts[:0]
        skipped = sum(bool(o.background) for o in objects)
        record("largest_cluster", pts, "cluster_eps/cluster_min_points" + (
            f" (passed over {skipped} larger background cluster(s): SceneObject.background)" if skipped else ""),
               f"increase cluster_eps={c.cluster_eps:g} m or decrease cluster_min_points={c.cluster_min_points}")
        if not objects:  # only when min_object_points > min_points
            raise PerceptionError(
                f"{source}: step 'largest_cluster': the largest cluster has {len(pts)} points, fewer than "
                f"min_object_points={c.min_object_points}: no object is left; decrease min_object_points "
                "(parameter min_object_points)")
    else:
        tid = _select_target(target, objects, clustered, oid)
        if c.background and not isinstance(target, str):  # given by id or point: mark the pieces all the same
            # ("nearest" had them marked by _first_object)
            pieces = _background_pieces(objects, clustered, oid, plane, solid_cells, c, source)
            objects = _marked(objects, {i: e for i, e in pieces.items() if i != tid})
        pts = clustered[oid == tid] if tid is not None else clustered[:0]
        how = "nearest the camera" if isinstance(target, str) else f"id {target}" if isinstance(target, int) else \
            "at (" + ", ".join(f"{x:.3f}" for x in target) + ") m"
        which = "none" if tid is None else f"object {tid} of {len(objects)}"
        record("target_cluster", pts, f"cluster_eps/cluster_min_points/min_object_points (target {how}: {which})",
               f"no cluster of at least min_object_points={c.min_object_points} points: increase "
               f"cluster_eps={c.cluster_eps:g} m or decrease cluster_min_points={c.cluster_min_points} or "
               "min_object_points")
    check_cluster(pts, plane, band, noise, c, intrinsics, source)

    smooth = c.smooth_neighbors > 0 and noise is not None and noise > c.smooth_above
    if smooth:
        pts = smooth_surface(pts, c.smooth_neighbors, c.smooth_radius)
    record("smooth", pts, "smooth_neighbors/smooth_radius/smooth_above" + ("" if smooth else " (not needed)"),
           "set smooth_neighbors=0")

    pts, nrm = _with_normals(pts, c)
    record("normals", pts, "normal_radius/normal_max_nn",
           f"increase normal_radius={c.normal_radius:g} m")

    # the other objects: the same steps after the clustering, each on its own
    other_p, other_n, other_i = [_empty_points()], [_empty_points()], [_empty_ids()]
    for o in objects:
        if o.id == tid:
            continue
        q = clustered[oid == o.id]
        if smooth:
            q = smooth_surface(q, c.smooth_neighbors, c.smooth_radius)
        q, qn = _with_normals(q, c)
        other_p.append(q)
        other_n.append(qn)
        other_i.append(np.full(len(q), o.id, int))
    return Preprocessed(pts, nrm, plane, tuple(steps), stages if keep_stages else None, noise, band,
                        np.concatenate(other_p), np.concatenate(other_n), np.concatenate(other_i), objects, tid,
                        loose)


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
