"""A user's mesh file (OBJ, STL, PLY) as an :class:`ObjectModel` (trimesh reads and writes the
files; scipy for the hulls; coacd for the convex decomposition).

The render mesh is the file's triangles; physics gets the mesh *as it is*: a non-convex mesh is
split into convex parts by an approximate convex decomposition (CoACD), each part's hull
simplified to at most ``max_hull_vertices`` vertices (small enough for MJX), and each part becomes
a convex ``mesh`` primitive. A mesh that is already (nearly) convex keeps one hull.

Decompositions are cached per mesh, keyed by a hash of the (scaled) vertices, the faces and the
decomposition settings, in :func:`cache_dir` (``$JAXGRASP_CACHE_DIR``, else
``$XDG_CACHE_HOME/jaxgrasp`` or ``~/.cache/jaxgrasp``; sub-folder ``convex``), each entry written
atomically (temporary name, then rename): the second load of the same mesh runs no
decomposition.

Placement (``origin``): ``"footprint"`` (default) puts the model in the object-frame convention,
resting on z = 0 with the origin at the centre of its footprint's bounding box; ``"file"`` keeps
the file's coordinates (times ``scale``). :func:`load_mesh` returns the offset between the two
(``object = file * scale - offset``).

Mass: given, or ``density`` times the volume: the mesh's own volume when it is closed
(watertight) and its shells do not overlap (volume not above its hull's), else the sum of the
convex parts' volumes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import InputError
from ..files import atomic_write, load_npz, save_npz_atomic
from .base import ObjectModel, Primitive

__all__ = [
    "read_mesh", "write_mesh", "object_from_mesh", "load_mesh", "LoadedMesh", "convex_hull_mesh",
    "convex_decomposition", "Decomposition", "cache_dir", "MESH_SUFFIXES", "DECOMPOSE_MODES",
    "ORIGINS", "CACHE_ENV", "MAX_FACE_VERTICES",
]

MESH_SUFFIXES = (".obj", ".stl", ".ply")
#: ``auto``: one hull when the mesh is (nearly) convex, else CoACD; ``coacd``: always CoACD;
#: ``hull``: one convex hull (the old, filled proxy).
DECOMPOSE_MODES = ("auto", "coacd", "hull")
ORIGINS = ("footprint", "file")
#: environment variable naming the cache folder
CACHE_ENV = "JAXGRASP_CACHE_DIR"
#: a closed mesh whose volume is at least this fraction of its hull's is treated as convex (auto)
CONVEX_RATIO = 0.97
# above this ratio the shells overlap: the volume says nothing about convexity (nor the mass)
_OVERLAP = 1.001
_CACHE_FORMAT = 2
# CoACD's search settings (fixed, part of the cache key): a fast search, a few seconds per mesh
_COACD_SEARCH = dict(mcts_iterations=40, mcts_nodes=10, mcts_max_depth=2, resolution=1000,
                     preprocess_resolution=40)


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


#: most vertices of one flat face of a hull (MJX merges coplanar triangles into polygons and
#: warns, slower and less accurate, above 20)
MAX_FACE_VERTICES = 20


def _farthest(v: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` of the points ``v`` by farthest-point sampling (from the one farthest from
    their mean)."""
    chosen = [int(np.argmax(np.linalg.norm(v - v.mean(0), axis=1)))]
    d = np.linalg.norm(v - v[chosen[0]], axis=1)
    for _ in range(k - 1):
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(v - v[i], axis=1))
    return np.asarray(chosen)


def _hull(v: np.ndarray):
    from scipy.spatial import ConvexHull

    hull = ConvexHull(v)
    v = v[hull.vertices]
    return v, ConvexHull(v).simplices.astype(np.int64)


def convex_hull_mesh(points, max_vertices: int = 64,
                     max_face_vertices: Optional[int] = MAX_FACE_VERTICES) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of ``(n, 3)`` points with at most ``max_vertices`` vertices (farthest-point
    subsampling of the hull's vertices when it has more) and at most ``max_face_vertices`` on any
    flat face (coplanar triangles, as MJX merges them; None: no cap), faces oriented outwards."""
    pts = np.asarray(points, float)
    v, f = _hull(pts)  # scipy only here: jaxgrasp.objects imports with numpy
    if len(v) > max_vertices:
        v, f = _hull(v[_farthest(v, max_vertices)])
    if max_face_vertices is not None:
        import trimesh

        for _ in range(16):
            drop = []
            for facet in trimesh.Trimesh(v, f, process=False).facets:
                idx = np.unique(f[facet])
                if len(idx) > max_face_vertices:
                    drop.append(np.delete(idx, _farthest(v[idx], int(max_face_vertices))))
            if not drop:
                break
            v, f = _hull(np.delete(v, np.unique(np.concatenate(drop)), axis=0))
    centre = v.mean(0)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", n, tri[:, 0] - centre) < 0
    f[flip] = f[flip][:, ::-1]
    return v, f


def _volume(v: np.ndarray, f: np.ndarray) -> float:
    tri = np.asarray(v, float)[np.asarray(f)]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6)


def _closed(f: np.ndarray) -> bool:
    """Every directed edge matched by as many reverse edges (closed, consistently oriented
    surfaces: the signed volume is the enclosed volume, shells touching at corners included)."""
    f = np.asarray(f, np.int64)
    if len(f) == 0:
        return False
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = int(e.max()) + 1
    fwd = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    rev = np.unique(e[:, 1] * n + e[:, 0], return_counts=True)
    return len(fwd[0]) == len(rev[0]) and np.array_equal(fwd[0], rev[0]) and np.array_equal(fwd[1], rev[1])


# ------------------------------------------------------------------------------ decomposition


def cache_dir() -> Path:
    """The convex-decomposition cache folder: ``$JAXGRASP_CACHE_DIR/convex``, else
    ``$XDG_CACHE_HOME/jaxgrasp/convex``, else ``~/.cache/jaxgrasp/convex``."""
    root = os.environ.get(CACHE_ENV)
    if not root:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "jaxgrasp"
    return Path(root).expanduser() / "convex"


@dataclasses.dataclass(frozen=True)
class Decomposition:
    """Convex parts of a mesh.

    Attributes:
      parts: tuple of ``(vertices (V, 3), faces (F, 3))`` convex hulls (outward faces), in the
        coordinates of the mesh given, each of at most ``max_hull_vertices`` vertices.
      method: ``"hull"`` (one convex hull) or ``"coacd"``.
      seconds: wall time of this call [s] (decomposition, or cache read).
      cached: True when the parts were read from the cache.
      path: the cache entry, or None (cache off, or one hull: never cached, it is fast).
      convexity: the mesh's volume over its hull's volume (closed meshes), else None.
    """

    parts: tuple
    method: str
    seconds: float
    cached: bool = False
    path: Optional[Path] = None
    convexity: Optional[float] = None


def _key(v: np.ndarray, f: np.ndarray, settings: dict) -> str:
    import coacd  # noqa: F401 - its version is part of the key

    h = hashlib.sha256()
    h.update(np.ascontiguousarray(v, "<f8").tobytes())
    h.update(np.ascontiguousarray(f, "<i8").tobytes())
    version = _coacd_version()
    h.update(json.dumps({"settings": settings, "coacd": version, "format": _CACHE_FORMAT},
                        sort_keys=True).encode())
    return h.hexdigest()[:32]


def _coacd_version() -> str:
    try:
        from importlib.metadata import version

        return version("coacd")
    except Exception:  # noqa: BLE001 - not installed as a distribution
        return "unknown"


def _read_cache(path: Path):
    """The parts stored at ``path``, or None when missing or unreadable (then recomputed)."""
    if not path.exists():
        return None
    try:
        data = load_npz(path, required=("count",))
        n = int(data["count"])
        return tuple((data[f"v{i}"].astype(float), data[f"f{i}"].astype(np.int64)) for i in range(n))
    except Exception:  # noqa: BLE001 - a damaged entry is rebuilt
        return None


def _run_coacd(v, f, threshold: float, max_parts: int, seed: int):
    try:
        import coacd
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise InputError(f"convex decomposition needs coacd (pip install coacd): {exc}") from None
    coacd.set_log_level("error")
    mesh = coacd.Mesh(np.asarray(v, float), np.asarray(f, np.int64))
    raw = coacd.run_coacd(mesh, threshold=float(threshold), max_convex_hull=int(max_parts), seed=int(seed),
                          **_COACD_SEARCH)
    return [np.asarray(pv, float) for pv, _ in raw]


def _convexity(v: np.ndarray, f: np.ndarray) -> Optional[float]:
    """The closed mesh's volume over its convex hull's (1 for a convex mesh; above 1 when shells
    overlap, e.g. a union of primitives written as one mesh), or None for an open mesh."""
    if not _closed(f):
        return None
    from scipy.spatial import ConvexHull

    try:
        return abs(_volume(v, f)) / max(float(ConvexHull(v).volume), 1e-30)
    except Exception:  # noqa: BLE001 - flat meshes
        return None


def convex_decomposition(vertices, faces, *, mode: str = "auto", threshold: float = 0.1, max_parts: int = 16,
                         max_hull_vertices: int = 64, seed: int = 0, cache: bool = True) -> Decomposition:
    """Split a triangle mesh into convex parts small enough for MJX.

    Args:
      vertices, faces: the mesh ``(V, 3)`` [m] and ``(F, 3)``.
      mode: one of :data:`DECOMPOSE_MODES`: ``auto`` (one hull when the mesh is closed and its
        volume is at least ``CONVEX_RATIO`` of its hull's, and not more: overlapping shells; else
        CoACD), ``coacd``, ``hull``.
      threshold: CoACD's concavity threshold, in (0, 1] (smaller: more, tighter parts).
      max_parts: most convex parts, >= 1.
      max_hull_vertices: vertex cap of each part's hull, >= 4.
      seed: CoACD's seed (same seed, same parts).
      cache: read and write the cache (:func:`cache_dir`).
    """
    if mode not in DECOMPOSE_MODES:
        raise InputError(f"decompose: must be one of {', '.join(DECOMPOSE_MODES)}, got {mode!r}")
    if not (np.isfinite(threshold) and 0 < threshold <= 1):
        raise InputError(f"threshold: CoACD's concavity threshold must be in (0, 1], got {threshold!r}")
    if int(max_parts) < 1:
        raise InputError(f"max_parts: must be >= 1, got {max_parts!r}")
    if int(max_hull_vertices) < 4:
        raise InputError(f"max_hull_vertices: must be >= 4, got {max_hull_vertices!r}")
    t0 = time.perf_counter()
    v, f = _weld(np.asarray(vertices, float), np.asarray(faces, np.int64))
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]  # no degenerate triangles
    try:
        hull = convex_hull_mesh(v, int(max_hull_vertices))
    except Exception as exc:  # noqa: BLE001 - degenerate (flat) meshes
        raise InputError(f"mesh: no 3-D convex hull ({exc})") from None
    convexity = _convexity(v, f)
    if mode == "hull" or (mode == "auto" and convexity is not None and CONVEX_RATIO <= convexity <= _OVERLAP):
        return Decomposition((hull,), "hull", time.perf_counter() - t0, convexity=convexity)
    settings = {"threshold": float(threshold), "max_parts": int(max_parts),
                "max_hull_vertices": int(max_hull_vertices), "max_face_vertices": MAX_FACE_VERTICES,
                "seed": int(seed), **_COACD_SEARCH}
    path = cache_dir() / f"{_key(v, f, settings)}.npz" if cache else None
    if path is not None:
        parts = _read_cache(path)
        if parts is not None:
            return Decomposition(parts, "coacd", time.perf_counter() - t0, True, path, convexity)
    parts = []
    for pv in _run_coacd(v, f, threshold, max_parts, seed):
        try:
            parts.append(convex_hull_mesh(pv, int(max_hull_vertices)))
        except Exception:  # noqa: BLE001 - a flat sliver part: no volume, dropped
            continue
    if not parts:
        parts = [hull]
    parts = tuple(parts)
    if path is not None:
        arrays = {"count": np.array(len(parts))}
        for i, (pv, pf) in enumerate(parts):
            arrays[f"v{i}"], arrays[f"f{i}"] = pv, pf
        try:
            save_npz_atomic(path, **arrays)
        except OSError:  # an unwritable cache is no error: the parts are still returned
            path = None
    return Decomposition(parts, "coacd", time.perf_counter() - t0, False, path, convexity)


# ------------------------------------------------------------------------------------ objects


@dataclasses.dataclass(frozen=True)
class LoadedMesh:
    """A mesh file as an object, and how it was made.

    Attributes:
      obj: the :class:`ObjectModel` (parts: the convex decomposition).
      offset: ``(3,)`` [m]: object coordinates = file coordinates * scale - offset (zero for
        ``origin="file"``).
      origin: the placement convention, one of :data:`ORIGINS`.
      decomposition: the :class:`Decomposition` (method, seconds, cache).
      volume: the volume the mass came from [m^3], and ``volume_from``: ``"mesh"`` (closed mesh)
        or ``"parts"``.
    """

    obj: ObjectModel
    offset: np.ndarray
    origin: str
    decomposition: Decomposition
    volume: float
    volume_from: str

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        d = self.decomposition
        return {"name": self.obj.name, "origin": self.origin, "offset_m": np.asarray(self.offset).tolist(),
                "mass_kg": self.obj.mass, "volume_m3": self.volume, "volume_from": self.volume_from,
                "decomposition": d.method, "parts": len(d.parts),
                "part_vertices": [len(p[0]) for p in d.parts], "decomposition_s": d.seconds,
                "cached": d.cached, "convexity": d.convexity}


def load_mesh(
    path,
    name: str | None = None,
    *,
    scale: float = 1.0,
    mass: float | None = None,
    density: float = 500.0,
    friction: float = 0.8,
    max_hull_vertices: int = 64,
    origin: str = "footprint",
    decompose: str = "auto",
    threshold: float = 0.1,
    max_parts: int = 16,
    cache: bool = True,
) -> LoadedMesh:
    """Load a mesh file as a :class:`LoadedMesh` (see :func:`object_from_mesh` for the
    arguments)."""
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"object_from_mesh.scale: must be > 0, got {scale!r}")
    if not (np.isfinite(density) and density > 0):
        raise InputError(f"object_from_mesh.density: must be > 0 kg/m^3, got {density!r}")
    if mass is not None and not (np.isfinite(mass) and mass > 0):
        raise InputError(f"object_from_mesh.mass: must be > 0 kg (or None: from density), got {mass!r}")
    if int(max_hull_vertices) < 4:
        raise InputError(f"object_from_mesh.max_hull_vertices: must be >= 4, got {max_hull_vertices!r}")
    if origin not in ORIGINS:
        raise InputError(f"object_from_mesh.origin: must be one of {', '.join(ORIGINS)}, got {origin!r}")
    if decompose not in DECOMPOSE_MODES:
        raise InputError(f"object_from_mesh.decompose: must be one of {', '.join(DECOMPOSE_MODES)}, "
                         f"got {decompose!r}")
    v, f = read_mesh(path)
    v = v * float(scale)
    try:
        dec = convex_decomposition(v, f, mode=decompose, threshold=threshold, max_parts=max_parts,
                                   max_hull_vertices=int(max_hull_vertices), cache=cache)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    lo, hi = v.min(0), v.max(0)
    offset = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]) if origin == "footprint" else np.zeros(3)
    v = v - offset
    parts = tuple(Primitive("mesh", vertices=pv - offset, faces=pf) for pv, pf in dec.parts)
    wv, wf = _weld(v, f)
    ratio = dec.convexity
    if ratio is not None and ratio <= _OVERLAP and _volume(wv, wf) > 0:
        volume, volume_from = _volume(wv, wf), "mesh"
    else:
        volume, volume_from = float(sum(_volume(pv, pf) for pv, pf in dec.parts)), "parts"
    if mass is None:
        mass = density * volume
    obj = ObjectModel(
        name or Path(path).stem,
        parts,
        mass=float(mass),
        friction=friction,
        mesh_vertices=v,
        mesh_faces=f,
    )
    return LoadedMesh(obj, offset, origin, dec, float(volume), volume_from)


def object_from_mesh(
    path,
    name: str | None = None,
    *,
    scale: float = 1.0,
    mass: float | None = None,
    density: float = 500.0,
    friction: float = 0.8,
    max_hull_vertices: int = 64,
    origin: str = "footprint",
    decompose: str = "auto",
    threshold: float = 0.1,
    max_parts: int = 16,
    cache: bool = True,
) -> ObjectModel:
    """Load a mesh file as an :class:`ObjectModel` (:func:`load_mesh` also returns the offset and
    the decomposition's report).

    Args:
      path: ``.obj``, ``.stl`` or ``.ply`` file.
      name: model name (default: the file's stem).
      scale: factor from file units to metres (0.001 for millimetres), > 0.
      mass: total mass [kg], > 0; None: ``density`` times the volume (the closed mesh's own
        volume, else, open or overlapping shells, the sum of the convex parts').
      density: [kg/m^3], used when ``mass`` is None, > 0.
      friction: sliding friction coefficient, > 0.
      max_hull_vertices: vertex cap of each convex part, >= 4 (64 keeps MJX fast).
      origin: ``"footprint"`` (rest on z = 0, origin at the centre of the footprint's bounding
        box) or ``"file"`` (the file's coordinates times ``scale``).
      decompose: ``"auto"``, ``"coacd"`` or ``"hull"`` (see :func:`convex_decomposition`).
      threshold: CoACD's concavity threshold, in (0, 1].
      max_parts: most convex parts, >= 1.
      cache: use the decomposition cache (:func:`cache_dir`).

    The render mesh (``mesh_vertices``/``mesh_faces``) is the file's triangles; ``parts`` are the
    convex ``mesh`` primitives of the decomposition, both in the frame ``origin`` says.
    """
    return load_mesh(path, name, scale=scale, mass=mass, density=density, friction=friction,
                     max_hull_vertices=max_hull_vertices, origin=origin, decompose=decompose,
                     threshold=threshold, max_parts=max_parts, cache=cache).obj
