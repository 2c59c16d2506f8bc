"""Virtual depth camera: ray-cast a :class:`TableScene` (object, its neighbours, table) with open3d.

One ray per pixel centre from the camera origin, direction ``((u - cx)/fx, (v - cy)/fy, 1)`` in
the camera frame (OpenCV: x right, y down, z forward), so the hit distance along the ray is the
depth ``z``. Optional sensor model (:class:`CameraNoise`), every artefact seeded (the same seed
gives the same image):

* depth noise of standard deviation ``sigma(z) = sigma_a + sigma_b z^2`` along the viewing ray
  (the real model of structured-light, stereo and time-of-flight sensors: they measure depth per
  pixel) or isotropic in 3D (``direction = "isotropic"``);
* dropout of returns at grazing incidence;
* flying pixels: at a depth discontinuity (the 3x3 neighbourhood spans more than
  ``flying_edge``) a pixel returns, with probability ``flying_fraction``, a depth mixed between
  the foreground and the background (``a z_near + (1 - a) z_far``, ``a`` uniform): the
  mixed-pixel effect of time-of-flight sensors and the edge interpolation of stereo matchers;
* holes: blobs of about ``hole_size`` pixels without a return covering ``hole_fraction`` of the
  image (dark, specular or textureless regions);
* depth quantisation to steps of ``quantization z^2`` (disparity-based sensors resolve disparity,
  not depth).

Several objects (``TableScene.others``): every object is cast; the target's pixels keep
:data:`OBJECT_LABEL`, the ``i``-th other object's (``scene.others[i]``) get
``OTHER_LABEL + i`` (:func:`other_label`), and ``Rendering.object_index`` gives each pixel's
object (0 the target, ``1 + i`` other ``i``, -1 table, flying pixel or no return). The point
cloud holds every return, all objects included (perception separates them by clustering).

Named sensor profiles (:data:`SENSOR_PROFILES`, also ``configs/camera/*.yaml``): a structured-light,
a stereo and a time-of-flight camera, with the figures they are based on.

:class:`CameraConfig` is a configuration's virtual camera (viewpoint, pinhole, sensor model).
open3d is imported by :func:`render`, so that the settings load without it.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from ..objects.base import Intrinsics, TableScene
from ..objects.mesh import object_mesh, scene_meshes, transform_points
from ..objects.scene import ViewConfig
from ..settings import check, fail, setting

__all__ = ["CameraNoise", "NO_NOISE", "SENSOR_PROFILES", "sensor_profile", "CameraConfig", "Rendering", "render",
           "pixel_rays", "other_label", "OTHER_LABEL"]

OBJECT_LABEL = 0  #: ``Rendering.labels`` value of object pixels
TABLE_LABEL = 1  #: ``Rendering.labels`` value of table pixels
FLYING_LABEL = 2  #: ``Rendering.labels`` value of flying pixels (a depth mixed between two surfaces)
NO_RETURN = -1  #: ``Rendering.labels`` value of pixels without a return
#: ``Rendering.labels`` value of the first other object's pixels (``scene.others[0]``); other
#: ``i`` is ``OTHER_LABEL + i`` (:func:`other_label`).
OTHER_LABEL = 3


def other_label(i: int) -> int:
    """``Rendering.labels`` value of the pixels of ``scene.others[i]`` (``OTHER_LABEL + i``)."""
    return OTHER_LABEL + int(i)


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
      direction: ``"ray"`` (noise along the viewing ray: the depth is what is noisy) or
        ``"isotropic"`` (3D Gaussian of the same std per point).
      flying_fraction: probability that a pixel at a depth discontinuity returns a mixed depth,
        in [0, 1] (labelled :data:`FLYING_LABEL`).
      flying_edge: a pixel is at a discontinuity when the depths of its 3x3 neighbourhood span
        more than this [m], in (0, 1].
      hole_fraction: fraction of the image lost in holes, in [0, 0.5].
      hole_size: typical hole diameter [px], in [1, 512].
      quantization: depth step ``quantization * z^2`` [m] (``z`` in m) of a disparity-based
        sensor, in [0, 0.05] 1/m (0: no quantisation).
    """

    sigma_a: float = setting(0.0005, "m", 0.0, 0.05, help="depth noise std, constant part")
    sigma_b: float = setting(0.0015, "1/m", 0.0, 0.05,
                             help="depth noise std, quadratic part: sigma = sigma_a + sigma_b z^2")
    dropout_start_deg: float = setting(75.0, "deg", 0.0, 90.0, help="incidence angle where returns start to drop")
    dropout_end_deg: float = setting(88.0, "deg", 0.0, 90.0,
                                     help="incidence angle beyond which every return drops (90: none)")
    seed: int = setting(0, lo=0, kind=int, help="seed of the noise and dropout draws")
    direction: str = setting("ray", kind=str, choices=("ray", "isotropic"),
                             help="depth noise along the viewing ray (real sensors) or isotropic in 3D")
    flying_fraction: float = setting(0.0, "", 0.0, 1.0, help="probability of a flying pixel at a depth discontinuity")
    flying_edge: float = setting(0.02, "m", 0.0, 1.0, lo_open=True,
                                 help="depth span of a 3x3 neighbourhood that makes a discontinuity")
    hole_fraction: float = setting(0.0, "", 0.0, 0.5, help="fraction of the image lost in holes")
    hole_size: int = setting(8, "px", 1, 512, kind=int, help="typical hole diameter")
    quantization: float = setting(0.0, "1/m", 0.0, 0.05,
                                  help="depth step = quantization z^2 (disparity sensors; 0: off)")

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

#: Named sensor models (``camera.noise`` of ``configs/camera/<name>.yaml`` as well). The figures
#: are from memory of the cited sources, not re-checked here; they are typical, not worst, cases.
#:
#: * ``structured_light`` (Kinect v1 / PrimeSense class): random depth error growing with the
#:   square of the distance, about 1.5 mm at 1 m and 4 cm at 5 m, and a depth resolution of about
#:   2.9 mm at 1 m (7 cm at 5 m) from the disparity quantisation (Khoshelham and Elberink,
#:   "Accuracy and resolution of Kinect depth data for indoor mapping applications", Sensors
#:   12(2), 2012); holes where the pattern is not seen; few mixed pixels.
#: * ``stereo`` (RealSense D435 class): RMS error ``z^2 * subpixel / (f * baseline)`` with a
#:   subpixel accuracy of 0.08 px, 50 mm baseline and about 640 px focal length: 2.5 mm at 1 m
#:   (Intel's depth-camera tuning guide); holes in textureless regions; the matcher interpolates
#:   across edges (flying pixels).
#: * ``tof`` (Kinect v2 / Azure Kinect class): a nearly constant random error of 1-2 mm at short
#:   range (Sarbolandi, Lefloch and Kolb, "Kinect range sensing: structured-light versus
#:   time-of-flight Kinect", CVIU 139, 2015) and strong mixed pixels at depth edges.
SENSOR_PROFILES = {
    "structured_light": CameraNoise(sigma_a=0.0, sigma_b=0.0015, dropout_start_deg=70.0, dropout_end_deg=85.0,
                                    flying_fraction=0.1, hole_fraction=0.01, hole_size=6, quantization=0.0029),
    "stereo": CameraNoise(sigma_a=0.0, sigma_b=0.0025, dropout_start_deg=70.0, dropout_end_deg=85.0,
                          flying_fraction=0.5, hole_fraction=0.03, hole_size=12, quantization=0.001),
    "tof": CameraNoise(sigma_a=0.0015, sigma_b=0.0, dropout_start_deg=75.0, dropout_end_deg=88.0,
                       flying_fraction=0.8, hole_fraction=0.005, hole_size=4),
}


def sensor_profile(name: str, seed: int = 0) -> CameraNoise:
    """The :class:`CameraNoise` of a named profile of :data:`SENSOR_PROFILES` with ``seed``."""
    from ..errors import InputError

    if name not in SENSOR_PROFILES:
        raise InputError(f"sensor profile: must be one of {sorted(SENSOR_PROFILES)}, got {name!r}")
    return dataclasses.replace(SENSOR_PROFILES[name], seed=int(seed))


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
      labels: ``(H, W)`` int8: 0 object (the target), 1 table, 2 flying pixel (mixed depth), -1 no
        return, ``OTHER_LABEL + i`` (3, 4, ...) the ``i``-th of ``scene.others``.
      points: ``(n, 3)`` float64 returns [m], camera frame, row-major pixel order (``depth > 0``);
        every object's returns and the table's.
      point_labels: ``(n,)`` int8 label of each point.
      intrinsics: the camera's :class:`Intrinsics`.
      camera_pose: ``(4, 4)`` world-from-camera [m].
      object_vertices, object_faces: ``(V, 3)`` [m] / ``(F, 3)`` object mesh in the camera frame
        (for tests and figures); the target's.
      others_meshes: one ``(vertices (V, 3) [m], faces (F, 3))`` pair per other object, camera
        frame, in the order of ``scene.others`` (empty for a single object).
    """

    depth: np.ndarray
    labels: np.ndarray
    points: np.ndarray
    point_labels: np.ndarray
    intrinsics: Intrinsics
    camera_pose: np.ndarray
    object_vertices: np.ndarray
    object_faces: np.ndarray
    others_meshes: tuple = ()

    @property
    def object_points(self) -> np.ndarray:
        """``(n_obj, 3)`` returns that hit the object (the target) [m], camera frame."""
        return self.points[self.point_labels == OBJECT_LABEL]

    @property
    def object_index(self) -> np.ndarray:
        """``(H, W)`` int8 object of each pixel: 0 the target, ``1 + i`` the ``i``-th of
        ``scene.others``, -1 table, flying pixel or no return."""
        return _object_index(self.labels)

    @property
    def point_object_index(self) -> np.ndarray:
        """``(n,)`` int8 object of each point (as :attr:`object_index`)."""
        return _object_index(self.point_labels)

    def other_points(self, i: int) -> np.ndarray:
        """``(n_i, 3)`` returns that hit ``scene.others[i]`` [m], camera frame."""
        return self.points[self.point_labels == other_label(i)]


def _object_index(labels: np.ndarray) -> np.ndarray:
    lab = np.asarray(labels)
    out = np.where(lab >= OTHER_LABEL, lab.astype(np.int16) - OTHER_LABEL + 1, -1)
    return np.where(lab == OBJECT_LABEL, 0, out).astype(np.int8)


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


def _edges(depth: np.ndarray, valid: np.ndarray, edge: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth discontinuities of a clean depth image: ``(at_edge, near, far)`` ``(H, W)``: whether
    the valid depths of a pixel's 3x3 neighbourhood span more than ``edge`` [m], and their
    smallest and largest values."""
    H, W = depth.shape
    big = np.where(valid, depth, np.nan)
    pad = np.pad(big, 1, constant_values=np.nan)
    stack = np.stack([pad[i:i + H, j:j + W] for i in range(3) for j in range(3)])
    with warnings.catch_warnings():  # all-NaN neighbourhoods (no return around a pixel)
        warnings.simplefilter("ignore", RuntimeWarning)
        near, far = np.nanmin(stack, 0), np.nanmax(stack, 0)
    at = valid & np.isfinite(near) & (far - near > edge)
    return at, near, far


def _holes(rng, shape: tuple[int, int], fraction: float, size: int) -> np.ndarray:
    """``(H, W)`` bool: blobs of about ``size`` px covering ``fraction`` of the image (a smooth
    random field, bilinearly up-sampled from one value per ``size`` px, below its quantile)."""
    from scipy.ndimage import zoom

    H, W = shape
    h0, w0 = max(2, -(-H // size) + 1), max(2, -(-W // size) + 1)
    field = zoom(rng.standard_normal((h0, w0)), (H / h0 * 1.0001, W / w0 * 1.0001), order=1)[:H, :W]
    return field < np.quantile(field, fraction)


def _sensor(noise: CameraNoise, depth, labels, valid, dirs, nrm):
    """Apply the sensor model to a clean depth image: ``(depth, labels, points or None)``
    (``points`` ``(H, W, 3)`` when the noise is isotropic). Each artefact draws from its own
    seeded stream, so one artefact's setting does not change another's draws."""
    rng = np.random.default_rng(noise.seed)  # depth noise and dropout (as before the artefacts)
    gauss = rng.standard_normal(depth.shape)
    drop_u = rng.random(depth.shape)
    d_unit = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
    cos_inc = np.abs(np.sum(nrm * d_unit, -1))
    angle = np.degrees(np.arccos(np.clip(cos_inc, 0.0, 1.0)))
    lo, hi = noise.dropout_start_deg, noise.dropout_end_deg
    if hi > lo:
        p_drop = np.clip((angle - lo) / (hi - lo), 0.0, 1.0)
    else:
        p_drop = (angle >= hi).astype(float)
    keep = valid & (drop_u >= p_drop)
    labels = labels.copy()
    if noise.flying_fraction > 0:
        r = np.random.default_rng([noise.seed, 1])
        at, near, far = _edges(depth, valid, noise.flying_edge)
        fly = at & (r.random(depth.shape) < noise.flying_fraction)
        a = r.random(depth.shape)
        depth = np.where(fly, a * near + (1 - a) * far, depth)
        labels[fly] = FLYING_LABEL
        keep = keep | fly
    if noise.hole_fraction > 0:
        keep = keep & ~_holes(np.random.default_rng([noise.seed, 2]), depth.shape, noise.hole_fraction,
                              noise.hole_size)
    sig = noise.sigma(depth)
    pts = None
    if noise.direction == "ray":
        depth = depth + sig * gauss
    else:
        g3 = np.random.default_rng([noise.seed, 3]).standard_normal(depth.shape + (3,))
        pts = dirs * depth[..., None] + sig[..., None] * g3
        depth = pts[..., 2].copy()
    depth = np.where(keep & (depth > 0), depth, 0.0)
    if noise.quantization > 0:
        # disparity (1/z) quantised to steps of `quantization`: depth steps of quantization z^2
        inv = np.round(1.0 / np.where(depth > 0, depth, 1.0) / noise.quantization) * noise.quantization
        q = np.where((depth > 0) & (inv > 0), 1.0 / np.where(inv > 0, inv, 1.0), 0.0)
        if pts is not None:
            pts = pts * np.where(depth > 0, q / np.where(depth > 0, depth, 1.0), 0.0)[..., None]
        depth = q
    labels = np.where(depth > 0, labels, NO_RETURN).astype(np.int8)
    return depth, labels, pts


def render(scene: TableScene, noise: CameraNoise | None = NO_NOISE, resolution: int = 48) -> Rendering:
    """Ray-cast ``scene`` from its camera.

    Args:
      scene: object on a table and a camera (world-from-camera pose, intrinsics); its
        ``others`` are cast too (labels ``OTHER_LABEL + i``, see :class:`Rendering`).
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
    others, other_ids = [], []
    if len(scene.others) > 127 - OTHER_LABEL:
        from ..errors import InputError

        raise InputError(f"scene.others: at most {127 - OTHER_LABEL} other objects can be labelled, "
                         f"got {len(scene.others)}")
    for o, T in scene.others:
        v, f = object_mesh(o, resolution)
        v_c = transform_points(cam_from_world @ np.asarray(T, float), v)
        others.append((v_c, f))
        other_ids.append(_add(rc, v_c, f))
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
    for i, gi in enumerate(other_ids):
        labels[valid & (gid == gi)] = other_label(i)
    depth = np.where(valid, t, 0.0)
    pts = None
    if noise is not None and noise != NO_NOISE:
        depth, labels, pts = _sensor(noise, depth, labels, valid, dirs, nrm)
    depth = depth.astype(np.float32)
    on = depth > 0
    if pts is None:
        pts = dirs[on] * depth[on][:, None].astype(np.float64)
    else:
        pts = pts[on]
    return Rendering(
        depth=depth,
        labels=labels,
        points=pts,
        point_labels=labels[on],
        intrinsics=intr,
        camera_pose=np.asarray(scene.camera_pose, float),
        object_vertices=ov_c,
        object_faces=of,
        others_meshes=tuple(others),
    )
