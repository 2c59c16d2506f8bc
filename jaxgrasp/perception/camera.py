"""Virtual depth camera: ray-cast a :class:`TableScene` (object + table) with open3d.

One ray per pixel centre from the camera origin, direction ``((u - cx)/fx, (v - cy)/fy, 1)`` in
the camera frame (OpenCV: x right, y down, z forward), so the hit distance along the ray is the
depth ``z``. Optional sensor model (:class:`CameraNoise`): Gaussian depth noise with standard
deviation ``sigma(z) = sigma_a + sigma_b z^2`` (structured-light / stereo sensors) and dropout of
returns at grazing angles. Deterministic for a given ``CameraNoise.seed``.

:class:`CameraConfig` is a configuration's virtual camera (viewpoint, pinhole, sensor model).
open3d is imported by :func:`render`, so that the settings load without it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..objects.base import Intrinsics, TableScene
from ..objects.mesh import scene_meshes, transform_points
from ..objects.scene import ViewConfig
from ..settings import check, fail, setting

__all__ = ["CameraNoise", "NO_NOISE", "CameraConfig", "Rendering", "render", "pixel_rays"]

OBJECT_LABEL = 0  #: ``Rendering.labels`` value of object pixels
TABLE_LABEL = 1  #: ``Rendering.labels`` value of table pixels
NO_RETURN = -1  #: ``Rendering.labels`` value of pixels without a return


@dataclasses.dataclass(frozen=True)
class CameraNoise:
    """Depth-sensor model of the virtual camera.

    Attributes:
      sigma_a: constant part of the depth noise's standard deviation [m], in [0, 0.05].
      sigma_b: quadratic part [1/m], in [0, 0.05]: ``sigma(z) = sigma_a + sigma_b * z**2`` [m]
        (so ``sigma_b`` is the std at 1 m beyond ``sigma_a``).
      dropout_start_deg: incidence angle (between the viewing ray and the surface normal) [deg]
        from which returns start to drop out, in [0, 90].
      dropout_end_deg: angle at and beyond which every return drops out [deg], in
        [dropout_start_deg, 90]; the drop probability rises linearly in between (equal angles:
        a hard threshold).
      seed: seed of the noise and dropout draws (same seed, same image), >= 0.
    """

    sigma_a: float = setting(0.0005, "m", 0.0, 0.05, help="depth noise std, constant part")
    sigma_b: float = setting(0.0015, "1/m", 0.0, 0.05,
                             help="depth noise std, quadratic part: sigma = sigma_a + sigma_b z^2")
    dropout_start_deg: float = setting(75.0, "deg", 0.0, 90.0, help="incidence angle where returns start to drop")
    dropout_end_deg: float = setting(88.0, "deg", 0.0, 90.0,
                                     help="incidence angle beyond which every return drops (90: none)")
    seed: int = setting(0, lo=0, kind=int, help="seed of the noise and dropout draws")

    def __post_init__(self):
        check(self)
        if not self.dropout_start_deg <= self.dropout_end_deg:
            fail(self, "dropout_end_deg",
                 f"must lie in [dropout_start_deg={self.dropout_start_deg:g}, 90] deg, got {self.dropout_end_deg!r}")

    def sigma(self, z) -> np.ndarray:
        """Depth noise standard deviation [m] at depth ``z`` [m]."""
        z = np.asarray(z, float)
        return self.sigma_a + self.sigma_b * z * z


#: an ideal sensor: no noise, no dropout.
NO_NOISE = CameraNoise(0.0, 0.0, 90.0, 90.0, 0)


@dataclasses.dataclass(frozen=True)
class CameraConfig(ViewConfig):
    """The virtual depth camera of a configuration (its ``camera`` section): the viewpoint (the
    fields of :class:`~jaxgrasp.objects.scene.ViewConfig`), the pinhole and the sensor model.

    Attributes:
      distance, elevation_deg, azimuth_deg, object_yaw_deg, table_z, table_half_extent: the
        viewpoint, see :class:`~jaxgrasp.objects.scene.ViewConfig`.
      width, height: image size [px], in [8, 4096].
      fx, fy: focal lengths [px], in (0, 1e5].
      cx, cy: principal point [px], or None for the image centre ``((width-1)/2, (height-1)/2)``.
      noise: the sensor model (:class:`CameraNoise`); by default no depth noise and returns
        dropped beyond 88 deg incidence.
    """

    width: int = setting(320, "px", 8, 4096, kind=int, help="image width")
    height: int = setting(240, "px", 8, 4096, kind=int, help="image height")
    fx: float = setting(262.5, "px", 0.0, 1e5, lo_open=True, help="focal length along x (525 px at 640x480, halved)")
    fy: float = setting(262.5, "px", 0.0, 1e5, lo_open=True, help="focal length along y")
    cx: float | None = setting(None, "px", 0.0, 1e5, nullable=True, help="principal point x (null: image centre)")
    cy: float | None = setting(None, "px", 0.0, 1e5, nullable=True, help="principal point y (null: image centre)")
    noise: CameraNoise = setting(CameraNoise(0.0, 0.0, 88.0, 88.0, 0), kind=CameraNoise,
                                 help="sensor model")

    def principal_point(self) -> tuple[float, float]:
        """``(cx, cy)`` [px], the image centre where None."""
        cx = (self.width - 1) / 2 if self.cx is None else self.cx
        cy = (self.height - 1) / 2 if self.cy is None else self.cy
        return cx, cy

    def intrinsics(self) -> Intrinsics:
        """The pinhole :class:`~jaxgrasp.objects.base.Intrinsics`."""
        cx, cy = self.principal_point()
        return Intrinsics(fx=self.fx, fy=self.fy, cx=cx, cy=cy, width=self.width, height=self.height)

    def view(self) -> ViewConfig:
        """The viewpoint as a plain :class:`~jaxgrasp.objects.scene.ViewConfig`."""
        return ViewConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(ViewConfig)})

    def native(self) -> tuple[Intrinsics, ViewConfig, CameraNoise]:
        """``(intrinsics, view, noise)``: what :func:`~jaxgrasp.objects.make_scene` and
        :func:`render` take."""
        return self.intrinsics(), self.view(), self.noise


@dataclasses.dataclass(frozen=True)
class Rendering:
    """What the virtual camera saw.

    Attributes:
      depth: ``(H, W)`` float32 depth [m] along the camera's z; 0 where there is no return.
      labels: ``(H, W)`` int8: 0 object, 1 table, -1 no return.
      points: ``(n, 3)`` float64 returns [m], camera frame, row-major pixel order (``depth > 0``).
      point_labels: ``(n,)`` int8 label of each point.
      intrinsics: the camera's :class:`Intrinsics`.
      camera_pose: ``(4, 4)`` world-from-camera [m].
      object_vertices, object_faces: ``(V, 3)`` [m] / ``(F, 3)`` object mesh in the camera frame
        (for tests and figures).
    """

    depth: np.ndarray
    labels: np.ndarray
    points: np.ndarray
    point_labels: np.ndarray
    intrinsics: Intrinsics
    camera_pose: np.ndarray
    object_vertices: np.ndarray
    object_faces: np.ndarray

    @property
    def object_points(self) -> np.ndarray:
        """``(n_obj, 3)`` returns that hit the object [m], camera frame."""
        return self.points[self.point_labels == OBJECT_LABEL]


def pixel_rays(intrinsics: Intrinsics) -> np.ndarray:
    """``(H, W, 3)`` ray directions through pixel centres, camera frame, with unit z component."""
    u, v = np.meshgrid(np.arange(intrinsics.width), np.arange(intrinsics.height))
    return np.stack(
        [(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones(u.shape)], -1
    )


def _add(scene: "o3d.t.geometry.RaycastingScene", v: np.ndarray, f: np.ndarray) -> int:
    import open3d as o3d

    return scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(v, np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(f, np.uint32)),
    )


def render(scene: TableScene, noise: CameraNoise | None = NO_NOISE, resolution: int = 48) -> Rendering:
    """Ray-cast ``scene`` from its camera.

    Args:
      scene: object on a table and a camera (world-from-camera pose, intrinsics).
      noise: sensor model; ``None`` or :data:`NO_NOISE` for exact depths.
      resolution: segments around round primitives in the object's mesh.

    Returns a :class:`Rendering` (camera frame, metres).
    """
    import open3d as o3d

    intr = scene.intrinsics
    cam_from_world = np.linalg.inv(np.asarray(scene.camera_pose, float))
    (ov, of), (tv, tf) = scene_meshes(scene, resolution)
    ov_c, tv_c = transform_points(cam_from_world, ov), transform_points(cam_from_world, tv)
    rc = o3d.t.geometry.RaycastingScene()
    obj_id = _add(rc, ov_c, of)
    table_id = _add(rc, tv_c, tf)
    dirs = pixel_rays(intr)
    rays = np.concatenate([np.zeros_like(dirs), dirs], -1).astype(np.float32)
    hit = rc.cast_rays(o3d.core.Tensor(rays))
    t = hit["t_hit"].numpy().astype(np.float64)
    gid = hit["geometry_ids"].numpy()
    nrm = hit["primitive_normals"].numpy().astype(np.float64)
    valid = np.isfinite(t)
    labels = np.full(t.shape, NO_RETURN, np.int8)
    labels[valid & (gid == obj_id)] = OBJECT_LABEL
    labels[valid & (gid == table_id)] = TABLE_LABEL
    depth = np.where(valid, t, 0.0)
    if noise is not None and noise != NO_NOISE:
        rng = np.random.default_rng(noise.seed)
        gauss = rng.standard_normal(t.shape)
        drop_u = rng.random(t.shape)
        d_unit = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
        cos_inc = np.abs(np.sum(nrm * d_unit, -1))
        angle = np.degrees(np.arccos(np.clip(cos_inc, 0.0, 1.0)))
        lo, hi = noise.dropout_start_deg, noise.dropout_end_deg
        if hi > lo:
            p_drop = np.clip((angle - lo) / (hi - lo), 0.0, 1.0)
        else:
            p_drop = (angle >= hi).astype(float)
        keep = valid & (drop_u >= p_drop)
        depth = np.where(keep, depth + noise.sigma(depth) * gauss, 0.0)
        depth = np.where(depth > 0, depth, 0.0)
        labels = np.where(depth > 0, labels, NO_RETURN).astype(np.int8)
    depth = depth.astype(np.float32)
    on = depth > 0
    pts = dirs[on] * depth[on][:, None].astype(np.float64)
    return Rendering(
        depth=depth,
        labels=labels,
        points=pts,
        point_labels=labels[on],
        intrinsics=intr,
        camera_pose=np.asarray(scene.camera_pose, float),
        object_vertices=ov_c,
        object_faces=of,
    )
