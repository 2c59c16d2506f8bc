"""Synthetic partial point clouds, as one depth camera sees an object on a table (numpy only).

Each scene ray-casts analytic primitives (capped cylinders and cone frusta, boxes, spheres) resting
on the table plane ``z = 0`` of a world frame (z up) from a pinhole camera about 0.5 m away,
looking down at the object at about 45 degrees. It returns the points hit on the **object** (not
the table) in the camera frame (OpenCV convention: x right, y down, z forward; camera centre at
the origin), their exact outward normals (which face the camera), optional Gaussian depth noise,
and the unseen points of ALGORITHM.md section 2:

* boundary points: object pixels with a non-object pixel among their 8 neighbours (an image-space
  silhouette, exact for rendered data);
* for each boundary point ``b`` with ray direction ``d = b / |b|``, samples ``b + t d`` for
  ``t = dt, 2 dt, ..., L`` (``dt`` the voxel size, ``L`` by default the largest side of the seen
  points' bounding box), kept only on the camera's side of the table plane;
* voxel down-sampled (the mean of the samples in each voxel).

Everything is deterministic (noise from ``numpy.random.default_rng(seed)``) and takes a few tens of
milliseconds per cloud.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .errors import InputError
from .settings import Spec, check, setting
from .settings import value as settings_value
from .types import ObjectCloud

__all__ = [
    "Camera",
    "SceneInfo",
    "cylinder",
    "box",
    "cone",
    "sphere",
    "bottle",
    "default_scene",
    "voxel_downsample",
    "SHAPES",
]

_IN_TOL = 1e-7  # [m] tolerance of the inside tests of the ray casts


@dataclasses.dataclass(frozen=True)
class Camera:
    """A pinhole depth camera looking at the object's bounding-box centre.

    Attributes:
      width, height: image size [pixels], >= 8.
      fov_deg: horizontal field of view [deg], in (0, 170).
      distance: distance from the camera centre to the object's bounding-box centre [m], > 0.
      elevation_deg: angle of the viewing direction below the horizontal [deg], in (0, 90].
      azimuth_deg: direction from the object to the camera in the table plane, measured from the
        world x axis [deg]; the default -90 puts the camera on the -y side, so an object lying
        along x is seen from the side.
    """

    width: int = setting(320, "px", 8, None, kind=int, help="image width")
    height: int = setting(240, "px", 8, None, kind=int, help="image height")
    fov_deg: float = setting(60.0, "deg", 0.0, 170.0, lo_open=True, hi_open=True, help="horizontal field of view")
    distance: float = setting(0.5, "m", 0.0, None, lo_open=True, help="camera centre to the object's box centre")
    elevation_deg: float = setting(45.0, "deg", 0.0, 90.0, lo_open=True, help="viewing direction below the horizontal")
    azimuth_deg: float = setting(-90.0, "deg", help="direction from the object to the camera, from world x")

    def __post_init__(self):
        check(self)

    @property
    def focal(self) -> float:
        """Focal length [pixels] (square pixels)."""
        return (self.width / 2) / math.tan(math.radians(self.fov_deg) / 2)

    @property
    def intrinsics(self) -> np.ndarray:
        """``(3, 3)`` camera matrix ``K`` (principal point at the image centre)."""
        f = self.focal
        return np.array([[f, 0, (self.width - 1) / 2], [0, f, (self.height - 1) / 2], [0, 0, 1.0]])

    def camera_from_world(self, target) -> np.ndarray:
        """``(4, 4)`` rigid transform taking world points [m] to the camera frame, for a camera
        looking at ``target`` ``(3,)`` [m, world]."""
        el, az = math.radians(self.elevation_deg), math.radians(self.azimuth_deg)
        target = np.asarray(target, dtype=np.float64)
        pos = target + self.distance * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        fwd = (target - pos) / self.distance
        up = np.array([0.0, 0.0, 1.0])
        right = np.cross(fwd, up)
        if np.linalg.norm(right) < 1e-9:  # looking straight down: image x along world x
            right = np.array([1.0, 0.0, 0.0])
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        r_wc = np.stack([right, down, fwd], axis=1)  # camera axes in world
        T = np.eye(4)
        T[:3, :3] = r_wc.T
        T[:3, 3] = -r_wc.T @ pos
        return T


@dataclasses.dataclass(frozen=True)
class SceneInfo:
    """What a synthetic scene was made of (all camera frame, metres, unless said otherwise).

    Attributes:
      shape: the shape's name (``cylinder``, ``box``, ``cone``, ``sphere``, ``bottle``).
      params: the shape's size parameters [m] and pose parameters (``standing``, ``yaw_deg``).
      pose: ``(4, 4)`` the object's frame in the camera frame (camera_from_object): origin the
        primitive's centre (bottle: the body's base centre; cone: its base centre), z its main
        axis (cylinder/cone/bottle axis, box's third side).
      centre: ``(3,)`` the origin of ``pose``.
      axis: ``(3,)`` unit main axis (third column of ``pose``).
      table_plane: ``(4,)`` ``(n, d)`` with ``n . x + d = 0`` on the table, ``|n| = 1``, and
        ``n . x + d > 0`` on the camera's side (``d > 0``).
      camera_from_world: ``(4, 4)`` world (table z = 0, z up) to camera frame.
      intrinsics: ``(3, 3)`` camera matrix [pixels].
      points: ``(n, 3)`` float64 seen object points (the cloud's real points, same order).
      normals: ``(n, 3)`` float64 exact outward unit normals, facing the camera.
      unseen: ``(u, 3)`` float64 unseen points.
      boundary: ``(b, 3)`` float64 silhouette points the unseen rays start from.
      pixels: ``(n, 2)`` int (row, column) of each seen point in the image.
      voxel: voxel size and ray step ``dt`` of the unseen points [m].
      unseen_depth: ray length ``L`` [m].
    """

    shape: str
    params: dict
    pose: np.ndarray
    centre: np.ndarray
    axis: np.ndarray
    table_plane: np.ndarray
    camera_from_world: np.ndarray
    intrinsics: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    unseen: np.ndarray
    boundary: np.ndarray
    pixels: np.ndarray
    voxel: float
    unseen_depth: float


# --------------------------------------------------------------------------------------------
# validation


_NUMBER = Spec()
_POSITIVE = Spec(unit="m", lo=0.0, lo_open=True)
_NONNEG = Spec(unit="m", lo=0.0)


def _finite(name: str, v) -> float:
    return settings_value(name, v, _NUMBER)


def _positive(name: str, v) -> float:
    return settings_value(name, v, _POSITIVE)


def _nonneg(name: str, v) -> float:
    return settings_value(name, v, _NONNEG)


# --------------------------------------------------------------------------------------------
# ray casts: each returns (t, normal) per ray, t = inf where missed; rays (o (3,), d (R, 3)) world


def _basis(axis: np.ndarray) -> np.ndarray:
    """``(3, 3)`` rotation whose third column is ``axis`` (unit)."""
    a = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, a)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(a, x), a], axis=1)


def _cast_frustum(o, d, base, axis, r0, r1, h):
    """Capped cone frustum: radius ``r0`` at ``base``, ``r1`` at ``base + h axis`` (r1 = r0: a
    cylinder, r1 = 0: a cone). Convex, so the entry is the smallest boundary candidate inside."""
    R = _basis(np.asarray(axis, dtype=np.float64))
    ol = R.T @ (o - base)
    dl = d @ R
    s = (r1 - r0) / h
    dx, dy, dz = dl[:, 0], dl[:, 1], dl[:, 2]
    ox, oy, oz = ol
    a = dx * dx + dy * dy - s * s * dz * dz
    b = 2 * (ox * dx + oy * dy - s * dz * (r0 + s * oz))
    c = ox * ox + oy * oy - (r0 + s * oz) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b * b - 4 * a * c
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        quad = np.abs(a) > 1e-12
        t1 = np.where(quad, (-b - sq) / (2 * a), -c / b)
        t2 = np.where(quad, (-b + sq) / (2 * a), np.nan)
        tz0 = -oz / dz
        tzh = (h - oz) / dz
    T = np.stack([t1, t2, tz0, tzh], axis=1)  # (R, 4)
    ok = np.isfinite(T) & (T > 0)
    T = np.where(ok, T, 0.0)
    P = ol[None, None, :] + T[..., None] * dl[:, None, :]  # (R, 4, 3)
    z = P[..., 2]
    rad = r0 + s * z
    inside = ok & (z >= -_IN_TOL) & (z <= h + _IN_TOL) & (np.hypot(P[..., 0], P[..., 1]) <= rad + _IN_TOL)
    T = np.where(inside, T, np.inf)
    j = np.argmin(T, axis=1)
    t = T[np.arange(len(T)), j]
    p = P[np.arange(len(T)), j]
    lat = np.stack([p[:, 0], p[:, 1], -(r0 + s * p[:, 2]) * s], axis=1)  # grad of x^2+y^2-rad^2
    nl = np.where((j < 2)[:, None], lat, 0.0)
    nl[:, 2] = np.where(j == 2, -1.0, np.where(j == 3, 1.0, nl[:, 2]))
    nl /= np.maximum(np.linalg.norm(nl, axis=1, keepdims=True), 1e-12)
    return t, nl @ R.T


def _cast_box(o, d, centre, rot, half):
    """Box of half extents ``half`` (3,) with axes the columns of ``rot``, centred at ``centre``."""
    ol = rot.T @ (o - centre)
    dl = d @ rot
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (-half - ol) / dl
        tb = (half - ol) / dl
    lo = np.minimum(ta, tb)
    hi = np.maximum(ta, tb)
    par = dl == 0  # parallel to a slab: inside it for all t, or never
    inside_slab = np.abs(ol) <= half
    lo = np.where(par, np.where(inside_slab, -np.inf, np.inf), lo)
    hi = np.where(par, np.where(inside_slab, np.inf, -np.inf), hi)
    tin = lo.max(axis=1)
    tout = hi.min(axis=1)
    hit = (tin <= tout) & (tin > 0)
    t = np.where(hit, tin, np.inf)
    j = np.argmax(lo, axis=1)
    nl = np.zeros_like(dl)
    nl[np.arange(len(d)), j] = -np.sign(dl[np.arange(len(d)), j])
    return t, nl @ rot.T


def _cast_sphere(o, d, centre, r):
    oc = o - centre
    b = d @ oc
    c = oc @ oc - r * r
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    t = np.where((disc >= 0) & (t > 0), t, np.inf)
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    return t, (p - centre) / r


_CASTS = {"frustum": _cast_frustum, "box": _cast_box, "sphere": _cast_sphere}


def _bounding_sphere(kind, args):
    """``(centre (3,), radius)`` [m, world] enclosing a primitive."""
    if kind == "frustum":
        base, axis, r0, r1, h = args
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        return np.asarray(base, float) + a * h / 2, math.hypot(h / 2, max(r0, r1))
    if kind == "box":
        centre, _, half = args
        return np.asarray(centre, float), float(np.linalg.norm(half))
    centre, r = args
    return np.asarray(centre, float), float(r)


# --------------------------------------------------------------------------------------------
# rendering


def voxel_downsample(points, voxel: float) -> np.ndarray:
    """Mean of the points in each cubic voxel of side ``voxel`` [m] (grid anchored at the
    origin), in numpy, so the synthetic scenes run without open3d.

    :func:`jaxgrasp.perception.preprocess.voxel_down_sample` (open3d) gives the same means on a
    grid anchored at the points' lower bound minus half a voxel, in open3d's (hash) order: the
    perception pipeline keeps open3d's, whose point order its later steps (RANSAC, clustering)
    depend on.

    Args:
      points: ``(n, 3)`` points [m], any frame.
      voxel: voxel side [m], > 0.

    Returns:
      ``(v, 3)`` float64, one point per occupied voxel, in lexicographic voxel order.
    """
    voxel = _positive("voxel", voxel)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        return np.zeros((0, 3))
    keys = np.floor(pts / voxel).astype(np.int64)
    _, inv, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    out = np.zeros((counts.size, 3))
    for c in range(3):
        out[:, c] = np.bincount(inv, weights=pts[:, c], minlength=counts.size)
    return out / counts[:, None]


def _render(shape, params, prims, target, pose_w, camera, noise, seed, voxel, unseen_depth):
    if not isinstance(camera, Camera):
        raise InputError(f"camera: must be a jaxgrasp.synthetic.Camera, got {type(camera).__name__}")
    noise = _nonneg("noise", noise)
    voxel = _positive("voxel", voxel)
    if unseen_depth is not None:
        unseen_depth = _nonneg("unseen_depth", unseen_depth)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed: must be an integer, got {seed!r}")

    T_cw = camera.camera_from_world(target)
    R_cw, t_cw = T_cw[:3, :3], T_cw[:3, 3]
    o_w = -R_cw.T @ t_cw  # camera centre, world
    K = camera.intrinsics
    H, W = camera.height, camera.width
    v, u = np.mgrid[0:H, 0:W]
    dc = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    dc = dc.reshape(-1, 3)
    dc /= np.linalg.norm(dc, axis=1, keepdims=True)
    dw = dc @ R_cw  # = (R_cw.T @ dc.T).T

    t_obj = np.full(len(dw), np.inf)
    n_obj = np.zeros_like(dw)
    for kind, args in prims:
        # only rays through the primitive's bounding sphere are cast (exact: the others miss)
        bc, br = _bounding_sphere(kind, args)
        oc = bc - o_w
        along = dw @ oc
        near = np.nonzero((oc @ oc - along * along <= br * br * (1 + 1e-6)) & (along > -br))[0]
        if near.size == 0:
            continue
        t, n = _CASTS[kind](o_w, dw[near], *args)
        better = t < t_obj[near]
        t_obj[near[better]] = t[better]
        n_obj[near[better]] = n[better]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_tab = np.where(dw[:, 2] < 0, -o_w[2] / dw[:, 2], np.inf)
    hit = np.isfinite(t_obj) & (t_obj < t_tab)
    if np.count_nonzero(hit) < 3:
        raise InputError(
            f"{shape}: the camera sees {int(np.count_nonzero(hit))} object pixel(s); enlarge the "
            "object or the image (Camera.width/height), or move the camera closer (Camera.distance)"
        )
    mask = hit.reshape(H, W)
    rng = np.random.default_rng(int(seed))
    t = t_obj[hit]
    if noise > 0:
        t = t + rng.normal(0.0, noise, size=t.shape)
    pts = dc[hit] * t[:, None]  # camera frame (camera centre at origin)
    nrm = n_obj[hit] @ R_cw.T
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    flip = np.einsum("ij,ij->i", nrm, -pts) < 0  # numerical guard: face the camera
    nrm[flip] *= -1
    rows, cols = np.nonzero(mask)

    # boundary: object pixels with a non-object 8-neighbour (outside the image counts as non-object)
    pad = np.pad(mask, 1, constant_values=False)
    full = np.ones_like(mask)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                full &= pad[1 + di: 1 + di + H, 1 + dj: 1 + dj + W]
    is_b = (mask & ~full)[rows, cols]
    bnd = pts[is_b]

    table = np.concatenate([R_cw[:, 2], [-(R_cw[:, 2] @ t_cw)]])  # world z=0: n=e_z, d=0
    if table[3] < 0:
        table = -table
    L = float(np.max(pts.max(0) - pts.min(0))) if unseen_depth is None else unseen_depth
    steps = np.arange(1, int(math.floor(L / voxel + 1e-9)) + 1) * voxel
    if steps.size and bnd.shape[0]:
        dirs = bnd / np.linalg.norm(bnd, axis=1, keepdims=True)
        samp = bnd[:, None, :] + steps[None, :, None] * dirs[:, None, :]
        samp = samp.reshape(-1, 3)
        samp = samp[samp @ table[:3] + table[3] > 0]
        uns = voxel_downsample(samp, voxel)
    else:
        uns = np.zeros((0, 3))

    pose = T_cw @ pose_w
    info = SceneInfo(
        shape=shape, params=dict(params), pose=pose, centre=pose[:3, 3].copy(), axis=pose[:3, 2].copy(),
        table_plane=table, camera_from_world=T_cw, intrinsics=K, points=pts, normals=nrm,
        unseen=uns, boundary=bnd, pixels=np.stack([rows, cols], 1), voxel=voxel, unseen_depth=L,
    )
    cloud = ObjectCloud.create(pts, nrm, uns, camera=(0.0, 0.0, 0.0), plane=table)
    return cloud, info


def _shape_pose(origin, axis, yaw_axis=None) -> np.ndarray:
    """``(4, 4)`` world-from-shape: origin ``origin``, z along ``axis`` (or the rotation
    ``yaw_axis`` as given)."""
    T = np.eye(4)
    R = _basis(np.asarray(axis, float)) if yaw_axis is None else yaw_axis
    T[:3, :3] = R
    T[:3, 3] = origin
    return T


def _yaw(yaw_deg: float) -> np.ndarray:
    a = math.radians(yaw_deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])


_COMMON_DOC = """
    Common args:
      camera: :class:`Camera` (default ``Camera()``: 320 x 240, 60 deg, 0.5 m, 45 deg down).
      noise: standard deviation of Gaussian depth noise along each ray [m], >= 0.
      seed: integer seed of the noise.
      voxel: voxel size of the unseen points and their ray step ``dt`` [m], > 0.
      unseen_depth: ray length ``L`` [m]; None: the largest side of the seen points' bounding box.

    Returns:
      ``(cloud, info)``: an :class:`ObjectCloud` (camera frame, metres, camera at the origin) and
      its :class:`SceneInfo`.
"""


def _doc(f):
    f.__doc__ = (f.__doc__ or "") + _COMMON_DOC
    return f


@_doc
def cylinder(radius: float = 0.03, length: float = 0.2, *, standing: bool = False, yaw_deg: float = 0.0,
             camera: Camera | None = None, noise: float = 0.0, seed: int = 0, voxel: float = 0.003,
             unseen_depth: float | None = None):
    """A capped cylinder on the table: lying (axis along world x rotated by ``yaw_deg`` about
    world z; with the default camera seen from the side) or standing (axis world z).

    Args:
      radius: cylinder radius [m], > 0.
      length: cylinder length [m], > 0.
      standing: axis vertical instead of lying on the table.
      yaw_deg: rotation of a lying cylinder's axis about world z [deg].
    """
    r, L = _positive("cylinder.radius", radius), _positive("cylinder.length", length)
    yaw = _finite("cylinder.yaw_deg", yaw_deg)
    if standing:
        axis, centre = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, L / 2])
    else:
        axis, centre = _yaw(yaw)[:, 0], np.array([0.0, 0.0, r])
    prims = [("frustum", (centre - axis * L / 2, axis, r, r, L))]
    params = dict(radius=r, length=L, standing=bool(standing), yaw_deg=yaw)
    return _render("cylinder", params, prims, centre, _shape_pose(centre, axis), camera or Camera(),
                   noise, seed, voxel, unseen_depth)


@_doc
def box(size=(0.12, 0.12, 0.06), *, yaw_deg: float = 0.0, camera: Camera | None = None,
        noise: float = 0.0, seed: int = 0, voxel: float = 0.003, unseen_depth: float | None = None):
    """A box on the table.

    Args:
      size: ``(3,)`` full side lengths [m] along the box's x, y (horizontal) and z (up), > 0.
      yaw_deg: rotation about world z [deg].
    """
    try:
        sz = [_positive(f"box.size[{j}]", s) for j, s in enumerate(size)]
    except TypeError:
        raise InputError(f"box.size: must be 3 positive lengths [m], got {size!r}") from None
    if len(sz) != 3:
        raise InputError(f"box.size: must be 3 positive lengths [m], got {len(sz)} value(s)")
    yaw = _finite("box.yaw_deg", yaw_deg)
    rot = _yaw(yaw)
    centre = np.array([0.0, 0.0, sz[2] / 2])
    prims = [("box", (centre, rot, np.asarray(sz) / 2))]
    params = dict(size=tuple(sz), yaw_deg=yaw)
    return _render("box", params, prims, centre, _shape_pose(centre, None, rot), camera or Camera(),
                   noise, seed, voxel, unseen_depth)


@_doc
def cone(radius: float = 0.05, height: float = 0.15, *, camera: Camera | None = None,
         noise: float = 0.0, seed: int = 0, voxel: float = 0.003, unseen_depth: float | None = None):
    """A solid cone standing on its base, apex up; half angle ``atan(radius / height)``.

    Args:
      radius: base radius [m], > 0.
      height: height [m], > 0.
    """
    r, h = _positive("cone.radius", radius), _positive("cone.height", height)
    axis, base = np.array([0.0, 0.0, 1.0]), np.zeros(3)
    prims = [("frustum", (base, axis, r, 0.0, h))]
    params = dict(radius=r, height=h, half_angle=math.atan(r / h))
    return _render("cone", params, prims, np.array([0.0, 0.0, h / 2]), _shape_pose(base, axis),
                   camera or Camera(), noise, seed, voxel, unseen_depth)


@_doc
def sphere(radius: float = 0.04, *, camera: Camera | None = None, noise: float = 0.0, seed: int = 0,
           voxel: float = 0.003, unseen_depth: float | None = None):
    """A sphere resting on the table.

    Args:
      radius: radius [m], > 0.
    """
    r = _positive("sphere.radius", radius)
    centre = np.array([0.0, 0.0, r])
    prims = [("sphere", (centre, r))]
    return _render("sphere", dict(radius=r), prims, centre, _shape_pose(centre, (0, 0, 1.0)),
                   camera or Camera(), noise, seed, voxel, unseen_depth)


@_doc
def bottle(body_radius: float = 0.035, body_height: float = 0.15, shoulder_height: float = 0.04,
           neck_radius: float = 0.013, neck_height: float = 0.04, *, camera: Camera | None = None,
           noise: float = 0.0, seed: int = 0, voxel: float = 0.003, unseen_depth: float | None = None):
    """A standing bottle: cylinder body, conical shoulder (frustum) and a thin cylindrical neck.

    Args:
      body_radius: body radius [m], > neck_radius.
      body_height: body height [m], > 0.
      shoulder_height: height of the frustum joining body and neck [m], > 0.
      neck_radius: neck radius [m], > 0.
      neck_height: neck height [m], > 0.
    """
    rb = _positive("bottle.body_radius", body_radius)
    hb = _positive("bottle.body_height", body_height)
    hs = _positive("bottle.shoulder_height", shoulder_height)
    rn = _positive("bottle.neck_radius", neck_radius)
    hn = _positive("bottle.neck_height", neck_height)
    if rn >= rb:
        raise InputError(f"bottle.neck_radius: must be < body_radius ({rb:g} m), got {rn:g} m")
    z = np.array([0.0, 0.0, 1.0])
    prims = [
        ("frustum", (np.zeros(3), z, rb, rb, hb)),
        ("frustum", (hb * z, z, rb, rn, hs)),
        ("frustum", ((hb + hs) * z, z, rn, rn, hn)),
    ]
    params = dict(body_radius=rb, body_height=hb, shoulder_height=hs, neck_radius=rn, neck_height=hn)
    total = hb + hs + hn
    return _render("bottle", params, prims, np.array([0.0, 0.0, total / 2]), _shape_pose(np.zeros(3), z),
                   camera or Camera(), noise, seed, voxel, unseen_depth)


def default_scene(*, noise: float = 0.0, seed: int = 0):
    """The demo's default object: :func:`bottle` with default sizes and camera (about 5k points).

    Args:
      noise: Gaussian depth noise [m], >= 0.
      seed: noise seed.

    Returns:
      ``(cloud, info)`` as :func:`bottle`.
    """
    return bottle(noise=noise, seed=seed)


SHAPES: dict[str, Any] = {
    "cylinder": cylinder, "box": box, "cone": cone, "sphere": sphere, "bottle": bottle,
}
"""Name -> scene function, for command lines and benchmarks."""
