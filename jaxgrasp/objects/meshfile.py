"""A user's mesh file (OBJ, STL, PLY) as an :class:`ObjectModel` (trimesh reads and writes the
files; scipy for the hull).

The render mesh is the file's triangles; physics gets a convex-hull proxy (one ``mesh``
primitive of at most ``max_hull_vertices`` vertices, small enough for MJX). The model is placed in
the object-frame convention: resting on z = 0 with the origin at the centre of its footprint's
bounding box.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import atomic_write
from .base import ObjectModel, Primitive

__all__ = ["read_mesh", "write_mesh", "object_from_mesh", "convex_hull_mesh", "MESH_SUFFIXES"]

MESH_SUFFIXES = (".obj", ".stl", ".ply")


# ------------------------------------------------------------------------------------ files


def _weld(v: np.ndarray, f: np.ndarray):
    """Shared vertices of a triangle soup (STL stores three corners per triangle): corners equal
    to 1e-9 merge, vertices in lexicographic order."""
    uniq, inv = np.unique(np.round(v[f].reshape(-1, 3), 9), axis=0, return_inverse=True)
    return uniq.astype(float), inv.reshape(-1, 3).astype(np.int64)


def read_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """Read an OBJ, STL (binary or ASCII) or PLY (ASCII or binary) triangle mesh (trimesh;
    polygons are split into triangles, STL corners welded into shared vertices).

    Returns ``(vertices (V, 3) float64, faces (F, 3) int64)`` in the file's units. Errors
    (:class:`InputError`) name the file and the problem: missing, unknown suffix, unparsable,
    no triangles, non-finite vertices or out-of-range indices.
    """
    import trimesh  # here only: jaxgrasp.objects imports with numpy alone

    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file does not exist")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"{path}: unknown mesh format {suffix!r}; valid: {', '.join(MESH_SUFFIXES)}")
    kind = suffix[1:].upper()
    try:
        mesh = trimesh.load(path, file_type=suffix[1:], force="mesh", process=False)
        v = np.asarray(mesh.vertices, float).reshape(-1, 3)
        f = np.asarray(mesh.faces, np.int64).reshape(-1, 3)
    except Exception as exc:  # noqa: BLE001 - re-raised with the file name
        raise InputError(f"{path}: cannot be parsed as {kind} ({exc})") from None
    if len(v) == 0 and len(f) == 0:
        raise InputError(f"{path}: cannot be parsed as {kind}: no vertices or triangles (the file is "
                         f"empty or not {kind})")
    if len(v) == 0 or len(f) == 0:
        raise InputError(f"{path}: mesh is empty ({len(v)} vertices, {len(f)} triangles)")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{path}: {int(np.sum(~np.isfinite(v)))} non-finite vertex coordinate(s)")
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(f"{path}: face indices out of range [0, {len(v) - 1}]")
    return _weld(v, f) if suffix == ".stl" else (v, f)


def write_mesh(path, vertices, faces) -> Path:
    """Write a triangle mesh as ASCII OBJ, binary STL or binary little-endian PLY (float32
    vertices) by suffix (trimesh), atomically."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"{path}: unknown mesh format {suffix!r}; valid: {', '.join(MESH_SUFFIXES)}")
    import trimesh

    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
    options = {".obj": {"digits": 9, "header": None}, ".ply": {"encoding": "binary"}, ".stl": {}}[suffix]
    return atomic_write(path, lambda tmp: mesh.export(tmp, file_type=suffix[1:], **options))


# ------------------------------------------------------------------------------------ hull


def convex_hull_mesh(points, max_vertices: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of ``(n, 3)`` points with at most ``max_vertices`` vertices (farthest-point
    subsampling of the hull's vertices when it has more), faces oriented outwards."""
    from scipy.spatial import ConvexHull  # scipy only here: jaxgrasp.objects imports with numpy

    pts = np.asarray(points, float)
    hull = ConvexHull(pts)
    v = pts[hull.vertices]
    if len(v) > max_vertices:
        chosen = [int(np.argmax(np.linalg.norm(v - v.mean(0), axis=1)))]
        d = np.linalg.norm(v - v[chosen[0]], axis=1)
        for _ in range(max_vertices - 1):
            i = int(np.argmax(d))
            chosen.append(i)
            d = np.minimum(d, np.linalg.norm(v - v[i], axis=1))
        v = v[chosen]
    hull = ConvexHull(v)
    v = v[hull.vertices]
    hull = ConvexHull(v)
    f = hull.simplices.astype(np.int64)
    centre = v.mean(0)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", n, tri[:, 0] - centre) < 0
    f[flip] = f[flip][:, ::-1]
    return v, f


def object_from_mesh(
    path,
    name: str | None = None,
    *,
    scale: float = 1.0,
    mass: float | None = None,
    density: float = 500.0,
    friction: float = 0.8,
    max_hull_vertices: int = 64,
) -> ObjectModel:
    """Load a mesh file as an :class:`ObjectModel`.

    Args:
      path: ``.obj``, ``.stl`` or ``.ply`` file.
      name: model name (default: the file's stem).
      scale: factor from file units to metres (0.001 for millimetres), > 0.
      mass: total mass [kg]; None: ``density`` times the hull's volume.
      density: [kg/m^3], used when ``mass`` is None, > 0.
      friction: sliding friction coefficient, > 0.
      max_hull_vertices: vertex cap of the physics proxy (convex hull), >= 4.

    The render mesh (``mesh_vertices``/``mesh_faces``) is the file's triangles; ``parts`` is one
    convex ``mesh`` primitive, the hull. Both are shifted so the model rests on z = 0 with its
    footprint's bounding-box centre at the origin.
    """
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"object_from_mesh.scale: must be > 0, got {scale!r}")
    if not (np.isfinite(density) and density > 0):
        raise InputError(f"object_from_mesh.density: must be > 0 kg/m^3, got {density!r}")
    if int(max_hull_vertices) < 4:
        raise InputError(f"object_from_mesh.max_hull_vertices: must be >= 4, got {max_hull_vertices!r}")
    v, f = read_mesh(path)
    v = v * float(scale)
    lo, hi = v.min(0), v.max(0)
    v = v - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    try:
        hv, hf = convex_hull_mesh(v, int(max_hull_vertices))
    except Exception as exc:  # noqa: BLE001 - degenerate (flat) meshes
        raise InputError(f"{path}: no 3-D convex hull for the physics proxy ({exc})") from None
    if mass is None:
        tri = hv[hf]
        volume = float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6)
        mass = density * volume
    return ObjectModel(
        name or Path(path).stem,
        (Primitive("mesh", vertices=hv, faces=hf),),
        mass=float(mass),
        friction=friction,
        mesh_vertices=v,
        mesh_faces=f,
    )
