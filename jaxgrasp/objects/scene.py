"""Placing objects on a table in front of a camera (numpy only).

:class:`ViewConfig` holds the viewpoint of a rendered scene; :func:`make_scene` turns it into a
:class:`TableScene` (world frame: z up, table top at ``table_z``; camera pose in OpenCV
convention: x right, y down, z forward). :func:`make_clutter_scene` places several objects: a
target and its neighbours at seeded gaps (:func:`clutter_names` draws a seeded set of names);
:func:`footprint` and :func:`footprint_gap` are the table-plane rectangles and distances it uses.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import InputError
from ..settings import check, setting
from .base import Intrinsics, ObjectModel, TableScene
from .mesh import object_mesh

__all__ = ["ViewConfig", "look_at", "make_scene", "object_bounds", "make_clutter_scene", "clutter_names", "with_wall",
           "footprint", "footprint_gap", "CLUTTER_COUNT", "TOUCHING_GAP"]

#: ``(min, max)`` number of objects (target included) of a clutter scene.
CLUTTER_COUNT = (3, 6)
#: ``(min, max)`` footprint gap [m] of a neighbour placed touching its nearest neighbour.
TOUCHING_GAP = (0.001, 0.003)


@dataclasses.dataclass(frozen=True)
class ViewConfig:
    """Viewpoint of a rendered scene.

    Attributes:
      distance: camera centre to the object's bounding-box centre [m], in (0.05, 10].
      elevation_deg: angle of the camera above the table plane, seen from the object [deg], in
        (0, 90] (90: straight down; a tiny offset keeps the look-at frame defined).
      azimuth_deg: camera direction around the world z axis, seen from the object [deg], in
        [-360, 360].
      object_yaw_deg: rotation of the object about world z on the table [deg], in [-360, 360].
      table_z: world height of the table top [m], in [-10, 10].
      table_half_extent: half side of the square table top [m], in (0, 10].
    """

    distance: float = setting(0.6, "m", 0.05, 10.0, lo_open=True,
                              help="camera centre to the object's bounding-box centre")
    elevation_deg: float = setting(45.0, "deg", 0.0, 90.0, lo_open=True,
                                   help="camera above the table plane, seen from the object")
    azimuth_deg: float = setting(-60.0, "deg", -360.0, 360.0, help="camera direction around the world z axis")
    object_yaw_deg: float = setting(0.0, "deg", -360.0, 360.0, help="object's rotation about world z on the table")
    table_z: float = setting(0.0, "m", -10.0, 10.0, help="world height of the table top")
    table_half_extent: float = setting(0.4, "m", 0.0, 10.0, lo_open=True, help="half side of the square table top")

    def __post_init__(self):
        check(self)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``(4, 4)`` world-from-camera pose of a camera at ``eye`` looking at ``target`` (OpenCV
    convention: z forward, x right, y down; ``up`` is the world's up)."""
    eye, target, up = (np.asarray(a, float) for a in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking along up: pick any right
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def object_bounds(obj: ObjectModel) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` corners of the object's axis-aligned bounding box in its frame [m]."""
    v, _ = object_mesh(obj, resolution=16)
    return v.min(0), v.max(0)


def _yaw_pose(yaw: float, xy=(0.0, 0.0), z: float = 0.0) -> np.ndarray:
    """``(4, 4)`` world-from-object: a turn by ``yaw`` [rad] about world z, origin at ``(x, y, z)`` [m]."""
    T = np.eye(4)
    T[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    T[:2, 3] = xy
    T[2, 3] = z
    return T


def _camera_at(obj: ObjectModel, T_obj: np.ndarray, view: ViewConfig) -> np.ndarray:
    """World-from-camera looking at the bounding-box centre of ``obj`` at ``T_obj`` from ``view``."""
    lo, hi = object_bounds(obj)
    target = T_obj[:3, :3] @ ((lo + hi) / 2) + T_obj[:3, 3]
    el = math.radians(min(view.elevation_deg, 89.99))
    az = math.radians(view.azimuth_deg)
    eye = target + view.distance * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return look_at(eye, target)


def make_scene(obj: ObjectModel, view: ViewConfig = ViewConfig(), intrinsics: Intrinsics = Intrinsics()) -> TableScene:
    """The object resting on the table at the world origin (yawed by ``view.object_yaw_deg``),
    seen from ``view``: the camera looks at the object's bounding-box centre."""
    T_obj = _yaw_pose(math.radians(view.object_yaw_deg), z=view.table_z)
    return TableScene(
        obj=obj,
        object_pose=T_obj,
        camera_pose=_camera_at(obj, T_obj, view),
        intrinsics=intrinsics,
        table_z=view.table_z,
        table_half_extent=view.table_half_extent,
    )


# ---------------------------------------------------------------------------------------------
# several objects


def with_wall(scene: TableScene, beyond: float, top: float, width: float = 2.0, thickness: float = 0.02) -> TableScene:
    """``scene`` with a wall behind the table: a box ``width`` [m] wide and ``thickness`` [m]
    thick facing the camera across the object (its normal along the camera-to-object direction
    in the table plane), its front face ``beyond - thickness / 2`` [m] behind the object's
    origin, from 1 m below the table top up to ``top`` [m] above it (the table reaches
    ``scene.table_half_extent``). The background of most real views: appended to
    ``scene.others`` and named in ``scene.fixed`` (rendered as the others are; physics holds it
    still, a static box the hand and the arm collide with). ``beyond``, ``top`` in (0, 5],
    ``width`` in (0, 10], ``thickness`` in (0, 1]."""
    for name, v, hi in (("beyond", beyond, 5.0), ("top", top, 5.0), ("width", width, 10.0), ("thickness", thickness, 1.0)):
        if not (isinstance(v, (int, float, np.floating)) and 0.0 < float(v) <= hi):
            raise InputError(f"{name}: must be in (0, {hi:g}] m, got {v!r}")
    from .base import Primitive

    cam, obj = np.asarray(scene.camera_pose, float)[:3, 3], np.asarray(scene.object_pose, float)[:3, 3]
    d = (obj - cam)[:2]
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])
    h = (float(top) + 1.0) / 2.0
    wall = ObjectModel(name="wall", parts=(Primitive("box", (thickness / 2.0, width / 2.0, h), (0, 0, 0), (1, 0, 0, 0)),),
                       mass=100.0)
    T = np.eye(4)
    T[:2, :2] = [[d[0], -d[1]], [d[1], d[0]]]
    T[:3, 3] = [obj[0] + beyond * d[0], obj[1] + beyond * d[1], scene.table_z + float(top) - h]
    return dataclasses.replace(scene, others=tuple(scene.others) + ((wall, T),),
                               fixed=tuple(scene.fixed) + (len(scene.others),))


def footprint(obj: ObjectModel, pose) -> np.ndarray:
    """``(4, 2)`` world ``(x, y)`` corners [m], counter-clockwise, of the object's footprint: the
    ``(x, y)`` extent of its bounding box (:func:`object_bounds`, object frame) turned and moved
    by ``pose`` ``(4, 4)`` world-from-object (an upright pose: only its yaw and ``(x, y)`` matter)."""
    return _place(_corners(obj), pose)


def _corners(obj: ObjectModel) -> np.ndarray:
    """``(4, 2)`` footprint corners [m] in the object frame, counter-clockwise."""
    lo, hi = object_bounds(obj)
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def _place(corners: np.ndarray, pose) -> np.ndarray:
    T = np.asarray(pose, float)
    return corners @ T[:2, :2].T + T[:2, 3]


def _seg_dist(p: np.ndarray, poly: np.ndarray) -> float:
    """Smallest distance [m] of points ``p`` ``(n, 2)`` to the edges of the closed polygon ``poly``
    ``(m, 2)``."""
    a = poly
    ab = np.roll(poly, -1, axis=0) - a  # (m, 2)
    ap = p[:, None, :] - a[None]  # (n, m, 2)
    t = np.clip(np.einsum("nmk,mk->nm", ap, ab) / np.maximum(np.einsum("mk,mk->m", ab, ab), 1e-300), 0.0, 1.0)
    d = ap - t[..., None] * ab[None]
    return float(np.sqrt(np.einsum("nmk,nmk->nm", d, d).min()))


def footprint_gap(a, b) -> float:
    """Gap [m] between two convex table-plane polygons ``a`` ``(n, 2)`` and ``b`` ``(m, 2)``
    (e.g. :func:`footprint` rectangles, world frame): their Euclidean distance when they are
    apart (> 0); <= 0 when they touch or overlap (minus the smallest separating-axis overlap)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    sep = -np.inf
    for poly in (a, b):
        e = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([e[:, 1], -e[:, 0]], axis=1)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        pa, pb = a @ normals.T, b @ normals.T  # (n, k), (m, k)
        gap = np.maximum(pb.min(0) - pa.max(0), pa.min(0) - pb.max(0))
        sep = max(sep, float(gap.max()))
    if sep <= 0:
        return sep
    return min(_seg_dist(a, b), _seg_dist(b, a))


def _check_range(name: str, value, lo: float, hi: float) -> tuple[float, float]:
    try:
        r = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        r = ()
    if len(r) != 2 or not all(np.isfinite(r)) or not (lo < r[0] <= r[1] <= hi):
        raise InputError(f"{name}: must be (min, max) [m] with {lo:g} < min <= max <= {hi:g}, got {value!r}")
    return r


def _resolve(names) -> list[ObjectModel]:
    from .library import get_object

    if isinstance(names, (str, ObjectModel)):
        names = [names]
    try:
        items = list(names)
    except TypeError:
        raise InputError(f"names: must be a sequence of object names or ObjectModels, got {names!r}") from None
    lo, hi = CLUTTER_COUNT
    if not lo <= len(items) <= hi:
        raise InputError(f"names: a clutter scene has {lo} to {hi} objects (the target first), got {len(items)}")
    return [n if isinstance(n, ObjectModel) else get_object(n) for n in items]


def make_clutter_scene(names, seed: int = 0, view: ViewConfig = ViewConfig(), intrinsics: Intrinsics = Intrinsics(),
                       gap=(0.03, 0.08), touching: float = 0.2, *, max_tries: int = 400) -> TableScene:
    """Several objects on the table, arranged from ``seed``: a target and its neighbours.

    Args:
      names: 3 to 6 (:data:`CLUTTER_COUNT`) object names (:func:`jaxgrasp.objects.get_object`) or
        :class:`ObjectModel`; the first is the target. Repeats are allowed (three soda cans).
      seed: seed of the arrangement (same seed, same poses), an integer >= 0.
      view: the viewpoint (as :func:`make_scene`); its ``object_yaw_deg`` turns the whole
        arrangement about the target (so every view of one seed sees the same arrangement);
        ``table_z`` and ``table_half_extent`` give the table.
      intrinsics: the camera's pinhole.
      gap: ``(min, max)`` [m], 0 < min <= max <= 1: the footprint gap between a neighbour and its
        nearest already placed object, drawn uniformly in this range.
      touching: probability in [0, 1] that a neighbour is placed touching instead: a gap drawn in
        :data:`TOUCHING_GAP` (1 to 3 mm; never overlapping).
      max_tries: placements tried per neighbour before giving up (InputError), >= 1.

    The target rests at the world origin (``(x, y) = (0, 0)``, ``z = table_z``), turned by a
    random yaw (plus ``view.object_yaw_deg``); each neighbour, in order, gets a random yaw and is put along a random direction
    from an already placed object (the target for the first half of the tries, then any placed
    one), at the distance where the gap between their footprints (:func:`footprint`, the rotated
    bounding boxes in the table plane) is the drawn gap, and is kept only if every other placed
    footprint is at least that far (so that object is its nearest) and its footprint lies on the
    table top. Footprints never overlap. The camera looks at the target as in
    :func:`make_scene`.

    Returns a :class:`TableScene` with ``obj``/``object_pose`` the target and ``others`` the
    neighbours (world frame, metres).
    """
    models = _resolve(names)
    g_lo, g_hi = _check_range("gap", gap, 0.0, 1.0)
    try:
        p_touch = float(touching)
    except (TypeError, ValueError):
        p_touch = float("nan")
    if not 0.0 <= p_touch <= 1.0:
        raise InputError(f"touching: must be a probability in [0, 1], got {touching!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: must be an integer >= 0, got {seed!r}")
    if not isinstance(max_tries, (int, np.integer)) or max_tries < 1:
        raise InputError(f"max_tries: must be an integer >= 1, got {max_tries!r}")
    rng = np.random.default_rng(int(seed))
    z, half = view.table_z, view.table_half_extent
    Rv = _yaw_pose(math.radians(view.object_yaw_deg))  # the arrangement -> the world

    def off_table(fp):
        return np.abs(fp @ Rv[:2, :2].T).max() > half

    T0 = _yaw_pose(rng.uniform(0.0, 2 * math.pi), z=z)
    placed = [(models[0], T0, footprint(models[0], T0))]
    if off_table(placed[0][2]):
        raise InputError(f"view.table_half_extent: the target {models[0].name!r} does not fit on a table of "
                         f"half side {half:g} m")
    for k, obj in enumerate(models[1:], start=1):
        corners = _corners(obj)
        c_local = corners.mean(0)
        r_obj = float(np.linalg.norm(corners - c_local, axis=1).max())
        touch = bool(rng.random() < p_touch)
        for attempt in range(max_tries):
            g = rng.uniform(*TOUCHING_GAP) if touch else rng.uniform(g_lo, g_hi)
            yaw = rng.uniform(0.0, 2 * math.pi)
            theta = rng.uniform(0.0, 2 * math.pi)
            j = 0 if attempt < max_tries // 2 else int(rng.integers(len(placed)))
            anchor = placed[j][2]
            a_c = anchor.mean(0)
            u = np.array([math.cos(theta), math.sin(theta)])
            R = _yaw_pose(yaw)[:2, :2]

            def at(s):
                T = _yaw_pose(yaw, a_c + s * u - R @ c_local, z)
                return T, _place(corners, T)

            s_lo, s_hi = 0.0, float(np.linalg.norm(anchor - a_c, axis=1).max()) + r_obj + g + 1e-3
            for _ in range(40):  # the gap grows monotonically along the ray beyond contact
                s_mid = 0.5 * (s_lo + s_hi)
                if footprint_gap(anchor, at(s_mid)[1]) < g:
                    s_lo = s_mid
                else:
                    s_hi = s_mid
            T, fp = at(s_hi)
            if off_table(fp):
                continue
            if all(footprint_gap(q[2], fp) >= g - 1e-6 for q in placed):
                placed.append((obj, T, fp))
                break
        else:
            raise InputError(f"names: could not place object {k} ({obj.name!r}) on a table of half side {half:g} m "
                             f"in {max_tries} tries (fewer or smaller objects, a smaller gap, or a larger "
                             f"view.table_half_extent)")
    return TableScene(
        obj=models[0],
        object_pose=Rv @ T0,
        camera_pose=_camera_at(models[0], Rv @ T0, view),
        intrinsics=intrinsics,
        table_z=z,
        table_half_extent=half,
        others=tuple((o, Rv @ T) for o, T, _ in placed[1:]),
    )


def clutter_names(count: int, seed: int = 0, pool=None) -> list[str]:
    """A seeded draw of ``count`` distinct object names for :func:`make_clutter_scene`.

    Args:
      count: number of objects, 3 to 6 (:data:`CLUTTER_COUNT`).
      seed: seed of the draw (same seed, same names, same order), an integer >= 0.
      pool: the names to draw from (default: the development set,
        :func:`jaxgrasp.objects.development_names`); each must be a known object (held-out ones,
        ``heldout_<i>``, and generated ones, ``generated_<i>``, included).

    Returns ``count`` names; the first is the target of :func:`make_clutter_scene`.
    """
    from .library import development_names, development_set

    lo, hi = CLUTTER_COUNT
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not lo <= count <= hi:
        raise InputError(f"count: must be an integer in [{lo}, {hi}], got {count!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: must be an integer >= 0, got {seed!r}")
    from .heldout import MAX_INDEX, is_random_name

    known = development_set()
    names = development_names() if pool is None else [str(n).strip().lower().replace("-", "_").replace(" ", "_")
                                                      for n in ([pool] if isinstance(pool, str) else pool)]
    bad = [n for n in names if n not in known and not is_random_name(n)]
    if bad:
        raise InputError(f"pool: unknown object(s) {', '.join(map(repr, bad))}; valid: {', '.join(known)}, "
                         f"heldout_0 ... heldout_{MAX_INDEX}, generated_0 ... generated_{MAX_INDEX}")
    names = list(dict.fromkeys(names))
    if len(names) < count:
        raise InputError(f"pool: needs at least count={count} distinct names, got {len(names)}")
    rng = np.random.default_rng(int(seed))
    return [names[i] for i in rng.choice(len(names), size=int(count), replace=False)]
