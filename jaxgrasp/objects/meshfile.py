"""A user's mesh file (OBJ, STL, PLY) as an :class:`ObjectModel` (numpy; scipy for the hull).

The render mesh is the file's triangles; physics gets a convex-hull proxy (one ``mesh``
primitive of at most ``max_hull_vertices`` vertices, small enough for MJX). The model is placed in
the object-frame convention: resting on z = 0 with the origin at the centre of its footprint's
bounding box.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import atomic_write
from .base import ObjectModel, Primitive

__all__ = ["read_mesh", "write_mesh", "object_from_mesh", "convex_hull_mesh", "MESH_SUFFIXES"]

MESH_SUFFIXES = (".obj", ".stl", ".ply")


# ------------------------------------------------------------------------------------ readers


def _read_obj(path: Path):
    verts, faces = [], []
    for line in path.read_text(errors="replace").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            verts.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            for j in range(1, len(idx) - 1):
                faces.append((idx[0], idx[j], idx[j + 1]))
    return np.asarray(verts, float).reshape(-1, 3), np.asarray(faces, np.int64).reshape(-1, 3)


def _weld(tri: np.ndarray):
    """``(F, 3, 3)`` triangle corners -> shared vertices and faces."""
    flat = tri.reshape(-1, 3)
    uniq, inv = np.unique(np.round(flat, 9), axis=0, return_inverse=True)
    return uniq.astype(float), inv.reshape(-1, 3).astype(np.int64)


def _read_stl(path: Path):
    data = path.read_bytes()
    if len(data) >= 84:
        n = struct.unpack("<I", data[80:84])[0]
        if len(data) == 84 + 50 * n:
            rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                                count=n, offset=84)
            return _weld(rec["v"].astype(float))
    text = data.decode("ascii", errors="replace")
    if "vertex" not in text:
        raise ValueError("neither binary STL (size mismatch) nor ASCII STL (no 'vertex' lines)")
    vals = [line.split()[1:4] for line in text.splitlines() if line.strip().startswith("vertex")]
    v = np.asarray(vals, float)
    if len(v) % 3:
        raise ValueError(f"ASCII STL has {len(v)} vertex lines, not a multiple of 3")
    return _weld(v.reshape(-1, 3, 3))


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def _read_ply(path: Path):
    data = path.read_bytes()
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ValueError("missing 'ply' magic or 'end_header'")
    header = data[:end].decode("ascii", errors="replace").splitlines()
    body_start = data.index(b"\n", end) + 1
    fmt, elements = None, []
    for line in header:
        p = line.split()
        if not p:
            continue
        if p[0] == "format":
            fmt = p[1]
        elif p[0] == "element":
            elements.append([p[1], int(p[2]), []])
        elif p[0] == "property" and elements:
            if p[1] == "list":
                elements[-1][2].append((p[4], "list", _PLY_TYPES[p[2]], _PLY_TYPES[p[3]]))
            else:
                elements[-1][2].append((p[2], _PLY_TYPES[p[1]], None, None))
    verts = faces = None
    if fmt == "ascii":
        tokens = data[body_start:].split()
        pos = 0
        for name, count, props in elements:
            rows = []
            for _ in range(count):
                row = []
                for _pname, kind, _ct, _it in props:
                    if kind == "list":
                        k = int(tokens[pos]); pos += 1
                        row.append([int(t) for t in tokens[pos:pos + k]]); pos += k
                    else:
                        row.append(float(tokens[pos])); pos += 1
                rows.append(row)
            names = [pr[0] for pr in props]
            if name == "vertex":
                verts = np.asarray([[r[names.index(a)] for a in "xyz"] for r in rows], float).reshape(-1, 3)
            elif name == "face":
                faces = [r[0] for r in rows]
    elif fmt in ("binary_little_endian", "binary_big_endian"):
        e = "<" if fmt == "binary_little_endian" else ">"
        off = body_start
        for name, count, props in elements:
            if not any(k == "list" for _n, k, _c, _i in props):
                dt = np.dtype([(n, e + k) for n, k, _c, _i in props])
                arr = np.frombuffer(data, dt, count=count, offset=off)
                off += dt.itemsize * count
                if name == "vertex":
                    verts = np.stack([arr[a].astype(float) for a in "xyz"], 1)
                continue
            if name != "face" or len(props) != 1:
                raise ValueError(f"unsupported list properties in element {name!r}")
            _n, _k, ct, it = props[0]
            # fast path: every face a triangle
            dt = np.dtype([("c", e + ct), ("i", e + it, 3)])
            arr = np.frombuffer(data, dt, count=count, offset=off) if off + dt.itemsize * count <= len(data) else None
            if arr is not None and np.all(arr["c"] == 3):
                faces = arr["i"].astype(np.int64)
                off += dt.itemsize * count
            else:
                faces, cs, isz = [], np.dtype(e + ct), np.dtype(e + it)
                for _ in range(count):
                    k = int(np.frombuffer(data, cs, 1, off)[0]); off += cs.itemsize
                    faces.append(np.frombuffer(data, isz, k, off).tolist()); off += isz.itemsize * k
    else:
        raise ValueError(f"unknown PLY format {fmt!r}")
    if verts is None:
        raise ValueError("no 'vertex' element")
    if faces is None:
        faces = np.zeros((0, 3), np.int64)
    if not isinstance(faces, np.ndarray):
        tris = [(f[0], f[j], f[j + 1]) for f in faces for j in range(1, len(f) - 1)]
        faces = np.asarray(tris, np.int64).reshape(-1, 3)
    return verts, faces


def read_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """Read an OBJ, STL (binary or ASCII) or PLY (ASCII or binary) triangle mesh.

    Returns ``(vertices (V, 3) float64, faces (F, 3) int64)`` in the file's units. Errors
    (:class:`InputError`) name the file and the problem: missing, unknown suffix, unparsable,
    no triangles, non-finite vertices or out-of-range indices.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file does not exist")
    suffix = path.suffix.lower()
    reader = {".obj": _read_obj, ".stl": _read_stl, ".ply": _read_ply}.get(suffix)
    if reader is None:
        raise InputError(f"{path}: unknown mesh format {suffix!r}; valid: {', '.join(MESH_SUFFIXES)}")
    try:
        v, f = reader(path)
    except Exception as exc:  # noqa: BLE001 - re-raised with the file name
        raise InputError(f"{path}: cannot be parsed as {suffix[1:].upper()} ({exc})") from None
    if len(v) == 0 or len(f) == 0:
        raise InputError(f"{path}: mesh is empty ({len(v)} vertices, {len(f)} triangles)")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{path}: {int(np.sum(~np.isfinite(v)))} non-finite vertex coordinate(s)")
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(f"{path}: face indices out of range [0, {len(v) - 1}]")
    return v, f


def write_mesh(path, vertices, faces) -> Path:
    """Write a triangle mesh as ASCII OBJ, binary STL or binary little-endian PLY (by suffix),
    atomically."""
    path = Path(path)
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    suffix = path.suffix.lower()

    def write(tmp):
        if suffix == ".obj":
            with open(tmp, "w") as fh:
                fh.writelines(f"v {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in v)
                fh.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f)
        elif suffix == ".stl":
            tri = v[f]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            rec = np.zeros(len(f), np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
            rec["n"], rec["v"] = n, tri
            with open(tmp, "wb") as fh:
                fh.write(b"jaxgrasp".ljust(80, b" ") + struct.pack("<I", len(f)) + rec.tobytes())
        elif suffix == ".ply":
            head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\n"
                    "property float x\nproperty float y\nproperty float z\n"
                    f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n")
            fr = np.zeros(len(f), np.dtype([("c", "u1"), ("i", "<i4", 3)]))
            fr["c"], fr["i"] = 3, f
            with open(tmp, "wb") as fh:
                fh.write(head.encode() + v.astype("<f4").tobytes() + fr.tobytes())
        else:
            raise InputError(f"{path}: unknown mesh format {suffix!r}; valid: {', '.join(MESH_SUFFIXES)}")

    return atomic_write(path, write)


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
