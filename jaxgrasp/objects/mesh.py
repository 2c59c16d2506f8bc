"""Triangle meshes of primitives, objects and table scenes (numpy only).

Every mesh is a pair ``(vertices, faces)``: ``vertices`` ``(V, 3)`` float64 [m], ``faces``
``(F, 3)`` int64 indices, counter-clockwise seen from outside (outward normals). The virtual
camera (:mod:`jaxgrasp.perception.camera`) ray-casts these meshes; physics uses the primitives
themselves.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .base import ObjectModel, Primitive, TableScene

__all__ = [
    "quat_to_matrix",
    "transform_points",
    "box_mesh",
    "ellipsoid_mesh",
    "capsule_mesh",
    "prism_mesh",
    "primitive_mesh",
    "object_mesh",
    "merge_meshes",
    "table_mesh",
    "scene_meshes",
    "quat_axis_angle",
    "convex_prism",
    "TABLE_THICKNESS",
]

#: thickness of the table top box [m] (the top face is at ``TableScene.table_z``).
TABLE_THICKNESS = 0.04


def quat_to_matrix(quat) -> np.ndarray:
    """``(3, 3)`` rotation matrix of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = np.asarray(quat, float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply the ``(4, 4)`` rigid transform ``T`` to ``(n, 3)`` points."""
    T = np.asarray(T, float)
    return np.asarray(points, float) @ T[:3, :3].T + T[:3, 3]


def box_mesh(half_extents) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box centred at the origin with the given ``(3,)`` half extents [m]."""
    h = np.asarray(half_extents, float)
    v = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * h
    # vertex index = 4*ix + 2*iy + iz
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = []
    for a, b, c, d in quads:
        f += [(a, b, c), (a, c, d)]
    return v, np.array(f, np.int64)


def _lat_lon(n_lat: int, n_lon: int, ring_fn):
    """Grid mesh over latitude rings. ``ring_fn(i)`` gives ``(radius_xyz_scale, z)`` per ring
    ``i = 1 .. n_lat-1``; poles at ring 0 (top) and ``n_lat`` (bottom) come from ``ring_fn``
    with radius 0."""
    phi = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    verts = []
    for i in range(n_lat + 1):
        r, z = ring_fn(i)
        if i in (0, n_lat):
            verts.append([[0.0, 0.0, z]])
        else:
            verts.append(np.stack([r[0] * np.cos(phi), r[1] * np.sin(phi), np.full(n_lon, z)], 1))
    v = np.concatenate(verts, 0)
    faces = []
    top, bottom = 0, len(v) - 1

    def ring(i):  # first vertex index of ring i (1..n_lat-1)
        return 1 + (i - 1) * n_lon

    for j in range(n_lon):
        jn = (j + 1) % n_lon
        faces.append((top, ring(1) + j, ring(1) + jn))
        faces.append((bottom, ring(n_lat - 1) + jn, ring(n_lat - 1) + j))
    for i in range(1, n_lat - 1):
        a, b = ring(i), ring(i + 1)
        for j in range(n_lon):
            jn = (j + 1) % n_lon
            faces.append((a + j, b + j, b + jn))
            faces.append((a + j, b + jn, a + jn))
    return v, np.array(faces, np.int64)


def ellipsoid_mesh(semi_axes, n_lat: int = 16, n_lon: int = 32):
    """Ellipsoid centred at the origin with ``(3,)`` semi-axes [m] (a sphere: three equal)."""
    a, b, c = (float(s) for s in semi_axes)
    theta = np.linspace(0, np.pi, n_lat + 1)

    def ring(i):
        return (a * np.sin(theta[i]), b * np.sin(theta[i])), c * np.cos(theta[i])

    return _lat_lon(n_lat, n_lon, ring)


def capsule_mesh(radius: float, half_length: float, n_lat: int = 16, n_lon: int = 32):
    """Capsule along z centred at the origin: cylinder part of half length ``half_length`` [m]
    capped by hemispheres of radius ``radius`` [m] (MuJoCo's convention). ``n_lat`` even."""
    n_lat += n_lat % 2
    half = n_lat // 2
    # rings 0..half on the top hemisphere (ring `half` = its equator), then the bottom one.
    theta = np.concatenate([np.linspace(0, np.pi / 2, half + 1), np.linspace(np.pi / 2, np.pi, half + 1)])
    off = np.concatenate([np.full(half + 1, half_length), np.full(half + 1, -half_length)])

    def ring(i):
        return (radius * np.sin(theta[i]),) * 2, radius * np.cos(theta[i]) + off[i]

    return _lat_lon(n_lat + 1, n_lon, ring)


def prism_mesh(outline_xy, z0: float, z1: float):
    """Convex prism: a convex ``(n, 2)`` counter-clockwise outline [m] extruded from ``z0`` to
    ``z1`` [m]. Gives ``2n`` vertices: small enough for an MJX convex mesh."""
    p = np.asarray(outline_xy, float)
    n = len(p)
    if n < 3 or not z1 > z0:
        raise InputError(f"prism_mesh: need >= 3 outline points and z1 > z0, got n={n}, z=({z0}, {z1})")
    v = np.concatenate([np.c_[p, np.full(n, z0)], np.c_[p, np.full(n, z1)]])
    f = []
    for j in range(1, n - 1):
        f.append((0, j + 1, j))  # bottom, facing -z
        f.append((n, n + j, n + j + 1))  # top, facing +z
    for j in range(n):
        jn = (j + 1) % n
        f += [(j, jn, n + jn), (j, n + jn, n + j)]
    return v, np.array(f, np.int64)


def primitive_mesh(part: Primitive, resolution: int = 32):
    """Mesh of one primitive in the object frame (``resolution`` segments around round parts)."""
    n_lon = max(8, int(resolution))
    n_lat = max(4, n_lon // 2)
    if part.kind == "box":
        v, f = box_mesh(part.size)
    elif part.kind == "sphere":
        v, f = ellipsoid_mesh((part.size[0],) * 3, n_lat, n_lon)
    elif part.kind == "ellipsoid":
        v, f = ellipsoid_mesh(part.size, n_lat, n_lon)
    elif part.kind == "capsule":
        v, f = capsule_mesh(part.size[0], part.size[1], n_lat, n_lon)
    else:
        v, f = np.asarray(part.vertices, float), np.asarray(part.faces, np.int64)
    R = quat_to_matrix(part.quat)
    return v @ R.T + np.asarray(part.pos), f


def merge_meshes(meshes) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate ``[(V_i, F_i), ...]`` into one mesh (faces re-indexed)."""
    vs, fs, off = [], [], 0
    for v, f in meshes:
        vs.append(np.asarray(v, float))
        fs.append(np.asarray(f, np.int64) + off)
        off += len(v)
    return np.concatenate(vs, 0), np.concatenate(fs, 0)


def object_mesh(obj: ObjectModel, resolution: int = 32):
    """The object's render mesh in its own frame: its explicit mesh if it has one (a user's file),
    else the union of its parts' meshes (overlapping parts are fine for ray casting)."""
    if obj.mesh_vertices is not None and obj.mesh_faces is not None:
        return np.asarray(obj.mesh_vertices, float), np.asarray(obj.mesh_faces, np.int64)
    return merge_meshes(primitive_mesh(p, resolution) for p in obj.parts)


def table_mesh(scene: TableScene):
    """The table top as a box mesh in the world frame (top face at ``table_z``)."""
    h = scene.table_half_extent
    v, f = box_mesh((h, h, TABLE_THICKNESS / 2))
    return v + np.array([0.0, 0.0, scene.table_z - TABLE_THICKNESS / 2]), f


def scene_meshes(scene: TableScene, resolution: int = 32):
    """``(object_mesh, table_mesh)`` of a scene, both in the world frame."""
    v, f = object_mesh(scene.obj, resolution)
    return (transform_points(scene.object_pose, v), f), table_mesh(scene)


def quat_axis_angle(axis, angle: float) -> tuple[float, float, float, float]:
    """Unit quaternion ``(w, x, y, z)`` of a rotation by ``angle`` [rad] about ``axis``."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    s = math.sin(angle / 2)
    return (math.cos(angle / 2), a[0] * s, a[1] * s, a[2] * s)


def convex_prism(rx: float, ry: float, z0: float, z1: float, sides: int = 20, pos=(0.0, 0.0, 0.0),
                 phase: float = 0.0) -> Primitive:
    """A ``mesh`` primitive: elliptic prism with semi-axes ``rx``, ``ry`` [m] from height ``z0`` to
    ``z1`` [m] (``sides`` vertices per cap: ``2 * sides`` in all, the first at angle ``phase``
    [rad] from x), stand-in for a cylinder."""
    t = np.linspace(0, 2 * np.pi, sides, endpoint=False) + phase
    v, f = prism_mesh(np.c_[rx * np.cos(t), ry * np.sin(t)], z0, z1)
    return Primitive("mesh", pos=pos, vertices=v, faces=f)
