"""Reading and writing point clouds and depth images (open3d for PLY, PCD and PNG).

Every reader returns a :class:`RawCloud` in the **camera frame** (OpenCV: x right, y down,
z forward; metres). Formats:

* ``.ply`` / ``.pcd``: point clouds (ASCII or binary), points in the camera frame.
* ``.npz``: array ``points`` ``(n, 3)`` [m] (optional ``camera_pose`` ``(4, 4)``); an ``.npz``
  that also holds ``normals`` is a saved :class:`~jaxgrasp.types.ObjectCloud`
  (see :func:`is_object_cloud_file`).
* ``.npy``: ``(n, 3)`` points [m], or ``(H, W)`` float32 depth [m] (a depth image, ``H`` and
  ``W`` at least 4, not a tall table of at most 9 columns); any other shape (``(n, 2)``,
  ``(n, 4)`` to ``(n, 9)``, 3-D) is refused, naming the shape.
* ``.png``: 16-bit depth image in millimetres (0 = no return).

A depth image needs pinhole intrinsics: given by the caller, or read from the **sidecar** JSON
next to it (``depth.png`` -> ``depth.json``: ``fx, fy, cx, cy, width, height`` [pixels] and
optional ``camera_pose``, the ``(4, 4)`` world-from-camera transform [m]), which
:func:`write_depth` writes. Errors (:class:`~jaxgrasp.errors.InputError`) name the file and the
problem: missing, unparsable, truncated (fewer rows than the header declares), empty,
non-finite, wrong shape, in millimetres (:func:`jaxgrasp.cloudcheck.check_metres`).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Optional

import numpy as np
import open3d as o3d

from ..cloudcheck import check_metres
from ..errors import InputError
from ..files import atomic_write, is_object_cloud_file, load_npy, load_npz, save_json_atomic, save_npz_atomic
from ..objects.base import Intrinsics

__all__ = [
    "RawCloud",
    "CLOUD_SUFFIXES",
    "DEPTH_SUFFIXES",
    "read_cloud",
    "read_point_file",
    "read_depth",
    "depth_to_points",
    "write_point_cloud",
    "write_depth",
    "sidecar_path",
    "is_object_cloud_file",
]

CLOUD_SUFFIXES = (".ply", ".pcd", ".npz", ".npy")
DEPTH_SUFFIXES = (".png", ".npy")


@dataclasses.dataclass(frozen=True)
class RawCloud:
    """Points as read, before preprocessing.

    Attributes:
      points: ``(n, 3)`` float64 [m], camera frame, all finite, ``n >= 1``.
      camera_pose: ``(4, 4)`` world-from-camera [m] if the file gave one, else None.
      source: file name (for messages), or a description.
      intrinsics: the depth image's intrinsics when the cloud came from one.
    """

    points: np.ndarray
    camera_pose: Optional[np.ndarray] = None
    source: str = "<array>"
    intrinsics: Optional[Intrinsics] = None


def _check_exists(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path}: file does not exist")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a file")


def _check_points(path, pts: np.ndarray, what: str = "points") -> np.ndarray:
    pts = np.asarray(pts)
    if pts.dtype == object or not np.issubdtype(pts.dtype, np.number):
        raise InputError(f"{path}: {what} must be numeric, got dtype {pts.dtype}")
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{path}: {what} must have shape (n, 3), got {pts.shape}")
    if pts.shape[0] == 0:
        raise InputError(f"{path}: holds no points")
    # (NaN, NaN, NaN): a pixel without a return in an organized cloud (PCL's convention, a ROS
    # PointCloud2 with is_dense false): no point. Anything else non-finite is a broken file.
    missing = np.all(np.isnan(pts), axis=1)
    bad = ~np.all(np.isfinite(pts), axis=1) & ~missing
    if bad.any():
        raise InputError(
            f"{path}: {int(bad.sum())} of {len(pts)} {what} are non-finite (inf, or NaN in some but not all "
            f"coordinates; first at row {int(np.argmax(bad))}); remove them before planning (rows of three NaN, "
            "pixels without a return, are dropped)"
        )
    if missing.all():
        raise InputError(f"{path}: holds no points (all {len(pts)} rows are NaN: no returns)")
    return pts[~missing].astype(np.float64)


def _metres(path, pts: np.ndarray) -> np.ndarray:
    """``pts`` (camera frame), refused when they look like millimetres (:func:`check_metres`)."""
    check_metres(pts, str(path))
    return pts


def _read_pose(path, value) -> Optional[np.ndarray]:
    if value is None:
        return None
    T = np.asarray(value, float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{path}: camera_pose must be a finite (4, 4) matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise InputError(f"{path}: camera_pose's rotation part is not a rotation matrix")
    return T


_SIZES = {"char": 1, "int8": 1, "uchar": 1, "uint8": 1, "short": 2, "int16": 2, "ushort": 2, "uint16": 2,
          "int": 4, "int32": 4, "uint": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def _header(path: Path, raw: bytes) -> Optional[tuple[int, Optional[int], int]]:
    """``(points declared, bytes per point of a binary body or None, body offset)`` from the
    header of a PLY or PCD file (its first bytes ``raw``), or None if there is no readable header.
    The row size is known only where the points are fixed-size records at the start of the body
    (PLY: the vertex element first, no list property)."""
    lines = [line.split() for line in raw.decode("ascii", errors="replace").splitlines()]
    if path.suffix.lower() == ".ply":
        if not raw.startswith(b"ply") or b"end_header" not in raw:
            return None
        count, row, binary, first = None, 0, False, True
        for p in filter(None, lines):
            if p[0] == "format":
                binary = p[1:2] != [] and p[1].startswith("binary")
            elif p[0] == "element":
                if count is not None:
                    break
                if p[1:2] == ["vertex"] and len(p) == 3 and p[2].isdigit():
                    count = int(p[2])
                else:
                    first = False
            elif p[0] == "property" and count is not None and row is not None:
                row = None if p[1:2] == ["list"] else row + _SIZES.get(p[1] if len(p) > 1 else "", 0)
            elif p[0] == "end_header":
                break
        end = raw.index(b"end_header")
        body = raw.index(b"\n", end) + 1 if b"\n" in raw[end:] else end + 10
        return None if count is None else (count, row if binary and first else None, body)
    fields = {p[0].upper(): p[1:] for p in lines if p}
    if "DATA" not in fields or "FIELDS" not in fields:
        return None
    count = next((int(fields[k][0]) for k in ("POINTS", "WIDTH") if fields.get(k) and fields[k][0].isdigit()), None)
    if not count or fields["DATA"][:1] != ["binary"]:
        return None if count is None else (count, None, 0)
    try:
        row = sum(int(a) * int(b) for a, b in zip(fields["SIZE"], fields.get("COUNT", ["1"] * len(fields["SIZE"]))))
        body = raw.index(b"\n", raw.index(b"DATA")) + 1
    except (KeyError, ValueError):
        return None
    return count, row, body


def _header_count(path: Path) -> Optional[int]:
    """Number of points the PLY/PCD header declares, or None if the header cannot be read.

    Raises for a binary file shorter than its header promises (open3d would silently return
    zero-filled points)."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(8192)
        size = path.stat().st_size
    except OSError:
        return None
    head = _header(path, raw)
    if head is None:
        return None
    count, row, body = head
    if count and row and size < body + count * row:
        raise InputError(f"{path}: cannot be parsed as {path.suffix[1:].upper()} (truncated: header declares "
                         f"{count} points, {size - body} bytes of data for {count * row})")
    if count and _is_ascii(path, raw):
        _check_ascii_rows(path, raw)
    return count


def _is_ascii(path: Path, raw: bytes) -> bool:
    """Whether the PLY/PCD file whose first bytes are ``raw`` has an ASCII body."""
    for line in raw.decode("ascii", errors="replace").splitlines():
        p = line.split()
        if path.suffix.lower() == ".ply" and p[:1] == ["format"]:
            return p[1:2] == ["ascii"]
        if path.suffix.lower() == ".pcd" and p[:1] and p[0].upper() == "DATA":
            return p[1:2] == ["ascii"]
    return False


def _ascii_layout(path: Path, raw: bytes) -> tuple[int, int, int, Optional[int], str]:
    """``(rows before the points, points declared, body offset, values per point row or None
    (a list property: any), element name)`` of an ASCII PLY or PCD header (``raw``: its first
    bytes; one body line per element row)."""
    if path.suffix.lower() == ".ply":
        text = raw.decode("ascii", errors="replace")
        end = raw.index(b"end_header")
        body = raw.index(b"\n", end) + 1 if b"\n" in raw[end:] else len(raw)
        before, count, values, seen = 0, 0, 0, False
        for p in filter(None, (line.split() for line in text[:end].splitlines())):
            if p[0] == "element" and len(p) == 3 and p[2].isdigit():
                if seen:
                    break
                if p[1] == "vertex":
                    seen, count = True, int(p[2])
                else:
                    before += int(p[2])
            elif p[0] == "property" and seen and values is not None:
                values = None if p[1:2] == ["list"] else values + 1
        return before, count, body, values, "vertex"
    fields, body = {}, None
    for line in raw.splitlines(keepends=True):
        p = line.decode("ascii", errors="replace").split()
        if p:
            fields[p[0].upper()] = p[1:]
        if p[:1] and p[0].upper() == "DATA":
            body = raw.index(line) + len(line)
            break
    if body is None or not raw[:body].endswith(b"\n"):
        raise ValueError("no complete DATA line")
    count = next(int(fields[k][0]) for k in ("POINTS", "WIDTH") if fields.get(k) and fields[k][0].isdigit())
    counts = fields.get("COUNT") or ["1"] * len(fields.get("FIELDS", []))
    values = sum(int(c) for c in counts) if all(c.isdigit() for c in counts) else None
    return 0, count, body, values, "point"


def _check_ascii_rows(path: Path, raw: bytes) -> None:
    """Refuse an ASCII PLY/PCD whose body holds fewer point rows than its header declares, or a
    point row with fewer or more values than its properties (a file cut short, or corrupt):
    open3d would return the declared count with uninitialised rows. Streams the file (one
    ``split`` per point row)."""
    kind = path.suffix[1:].upper()
    try:
        before, count, body, values, element = _ascii_layout(path, raw)
    except (ValueError, StopIteration):
        return  # no readable layout: open3d's own checks and the count check apply
    rows = 0
    with open(path, "rb") as fh:
        fh.seek(body)
        for line in fh:
            parts = line.split()
            if not parts:
                continue
            rows += 1
            if rows <= before:
                continue
            if values is not None and len(parts) != values:
                if not any(rest.split() for rest in fh):  # the last line: the file was cut there
                    raise InputError(
                        f"{path}: cannot be parsed as {kind} (truncated: the header declares {count} {element} "
                        f"rows, {rows - before - 1} found, then one cut short: {len(parts)} of {values} values)")
                raise InputError(
                    f"{path}: cannot be parsed as {kind} ({element} row {rows - before - 1} (from 0) of the "
                    f"{count} declared has {len(parts)} value(s), the header declares {values} per row: corrupt)")
            if rows >= before + count:
                return
    found = max(0, rows - before)
    raise InputError(f"{path}: cannot be parsed as {kind} (truncated: the header declares {count} {element} "
                     f"rows, {found} found)")


def read_point_file(path) -> RawCloud:
    """Read a PLY, PCD, NPZ or ``(n, 3)`` NPY point cloud (camera frame, metres). Rows of three
    NaN (an organized cloud's pixels without a return) are dropped; other non-finite values are
    refused (:class:`~jaxgrasp.errors.InputError`)."""
    path = Path(path)
    _check_exists(path)
    suffix = path.suffix.lower()
    if suffix in (".ply", ".pcd"):
        declared = _header_count(path)
        if declared is None:
            raise InputError(f"{path}: cannot be parsed as {suffix[1:].upper()} (bad or missing header)")
        if declared == 0:
            raise InputError(f"{path}: holds no points (header declares 0)")
        pcd = o3d.io.read_point_cloud(str(path), format="auto", remove_nan_points=False,
                                      remove_infinite_points=False)
        pts = np.asarray(pcd.points)
        if len(pts) != declared:
            raise InputError(f"{path}: cannot be parsed as {suffix[1:].upper()} (header declares "
                             f"{declared} points, {len(pts)} could be read: truncated or corrupt)")
        return RawCloud(_metres(path, _check_points(path, pts)), None, str(path))
    if suffix == ".npz":
        d = load_npz(path)
        key = "points" if "points" in d else ("xyz" if "xyz" in d else None)
        if key is None:
            raise InputError(f"{path}: no array 'points' (n, 3); found {sorted(d)}")
        return RawCloud(_metres(path, _check_points(path, d[key])), _read_pose(path, d.get("camera_pose")), str(path))
    if suffix == ".npy":
        arr = _load_npy(path)
        if arr.ndim == 2 and arr.shape[1] == 3:
            return RawCloud(_metres(path, _check_points(path, arr)), None, str(path))
        if _looks_like_depth(arr):
            raise InputError(f"{path}: a point array must have shape (n, 3), got {arr.shape}: a depth image? "
                             "(it needs intrinsics: read it with read_depth or read_cloud)")
        raise _npy_shape_error(path, arr)
    raise InputError(f"{path}: unknown point-cloud format {suffix!r}; valid: {', '.join(CLOUD_SUFFIXES)}")


#: pixels: a 2-D array is a depth image only when both its sides have at least this many (an
#: (n, 2) or (n, 3) array is a list of coordinates, not an image)
_MIN_DEPTH_SIDE = 4
#: a 2-D array taller than wide with at most this many columns is a table of points with extra
#: values (x, y, z, intensity; x, y, z, r, g, b; ... normals: 9), not a depth image
_POINT_COLUMNS_MAX = 9


def _looks_like_point_table(arr: np.ndarray) -> bool:
    return arr.ndim == 2 and arr.shape[1] != 3 and arr.shape[1] <= _POINT_COLUMNS_MAX and arr.shape[0] > arr.shape[1]


def _looks_like_depth(arr: np.ndarray) -> bool:
    return (arr.ndim == 2 and arr.shape[1] != 3 and min(arr.shape) >= _MIN_DEPTH_SIDE
            and not _looks_like_point_table(arr))


def _load_npy(path: Path) -> np.ndarray:
    return load_npy(path)


def _npy_shape_error(path: Path, arr: np.ndarray, want: str = "") -> InputError:
    what = want or "neither points nor a depth image"
    if _looks_like_point_table(arr):
        what += (f" (a table of {arr.shape[0]} rows of {arr.shape[1]} values? points need exactly 3 columns, "
                 "x, y, z: save arr[:, :3] if those are the first three)")
    return InputError(f"{path}: an array of shape {arr.shape} is {what}; accepted: (n, 3) points [m], or an "
                      f"(H, W) float depth image [m] with H, W > {_MIN_DEPTH_SIDE - 1} (and its intrinsics)")


def sidecar_path(path) -> Path:
    """The JSON sidecar of a depth image: same name, suffix ``.json``."""
    return Path(path).with_suffix(".json")


def _read_sidecar(path: Path):
    side = sidecar_path(path)
    if not side.exists():
        return None, None
    try:
        meta = json.loads(side.read_text())
        intr = Intrinsics(**{k: meta[k] for k in ("fx", "fy", "cx", "cy", "width", "height")})
    except Exception as exc:  # noqa: BLE001 - re-raised with the file name
        raise InputError(f"{side}: cannot be read as depth-image metadata: needs fx, fy, cx, cy, "
                         f"width, height ({exc})") from None
    return intr, _read_pose(side, meta.get("camera_pose"))


def depth_to_points(depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Back-project an ``(H, W)`` depth image [m] (0 = no return) to ``(n, 3)`` camera-frame
    points [m], row-major pixel order."""
    d = np.asarray(depth, np.float64)
    u, v = np.meshgrid(np.arange(d.shape[1]), np.arange(d.shape[0]))
    on = d > 0
    z = d[on]
    return np.stack([(u[on] - intrinsics.cx) / intrinsics.fx * z, (v[on] - intrinsics.cy) / intrinsics.fy * z, z], 1)


def read_depth(path, intrinsics: Optional[Intrinsics] = None, camera_pose=None) -> RawCloud:
    """Read a depth image (16-bit PNG [mm] or float ``(H, W)`` NPY [m]) as camera-frame points.

    ``intrinsics``/``camera_pose`` override the sidecar JSON's; one of the two must give the
    intrinsics, whose ``width``/``height`` must match the image.
    """
    path = Path(path)
    _check_exists(path)
    suffix = path.suffix.lower()
    if suffix == ".png":
        img = o3d.io.read_image(str(path))
        depth = np.asarray(img) if not img.is_empty() else np.zeros(0)
        if depth.size == 0 or depth.dtype == object:
            raise InputError(f"{path}: cannot be parsed as PNG (no image data)")
        if depth.dtype != np.uint16 or depth.ndim != 2:
            raise InputError(f"{path}: a depth PNG must be single-channel 16-bit (millimetres), got "
                             f"{depth.dtype} with shape {depth.shape}")
        depth = depth.astype(np.float64) / 1000.0
    elif suffix == ".npy":
        depth = _load_npy(path)
        if depth.ndim != 2 or min(depth.shape) < _MIN_DEPTH_SIDE or _looks_like_point_table(depth):
            raise _npy_shape_error(path, depth, "not a depth image")
        if not np.issubdtype(depth.dtype, np.floating):
            raise InputError(f"{path}: a depth .npy must be a float (H, W) array in metres, got "
                             f"{depth.dtype} with shape {depth.shape}")
        bad = ~np.isfinite(depth)
        if bad.any():
            raise InputError(f"{path}: {int(bad.sum())} non-finite depth value(s) (NaN or inf); use 0 "
                             "for pixels without a return")
        if (depth < 0).any():
            raise InputError(f"{path}: {int((depth < 0).sum())} negative depth value(s); depth must be >= 0 m")
        depth = depth.astype(np.float64)
    else:
        raise InputError(f"{path}: unknown depth-image format {suffix!r}; valid: {', '.join(DEPTH_SUFFIXES)}")
    side_intr, side_pose = _read_sidecar(path)
    intr = intrinsics or side_intr
    if intr is None:
        raise InputError(f"{path}: a depth image needs intrinsics (fx, fy, cx, cy): pass them or write "
                         f"{sidecar_path(path).name} next to it")
    if (intr.height, intr.width) != depth.shape:
        raise InputError(f"{path}: image is {depth.shape[1]}x{depth.shape[0]} but intrinsics say "
                         f"{intr.width}x{intr.height}")
    pose = _read_pose(path, camera_pose) if camera_pose is not None else side_pose
    pts = depth_to_points(depth, intr)
    if len(pts) == 0:
        raise InputError(f"{path}: holds no points (every pixel is 0: no return)")
    return RawCloud(_metres(path, pts), pose, str(path), intr)


def read_cloud(path, intrinsics: Optional[Intrinsics] = None, camera_pose=None) -> RawCloud:
    """Read any supported input: a depth image (``.png``, or ``.npy`` of shape ``(H, W)``) or a
    point cloud (``.ply``, ``.pcd``, ``.npz``, ``.npy`` of shape ``(n, 3)``)."""
    path = Path(path)
    _check_exists(path)
    suffix = path.suffix.lower()
    if suffix == ".png":
        return read_depth(path, intrinsics, camera_pose)
    if suffix == ".npy":
        arr = _load_npy(path)
        if _looks_like_depth(arr):
            return read_depth(path, intrinsics, camera_pose)
        if not (arr.ndim == 2 and arr.shape[1] == 3):
            raise _npy_shape_error(path, arr)
    raw = read_point_file(path)
    if camera_pose is not None:
        raw = dataclasses.replace(raw, camera_pose=_read_pose(path, camera_pose))
    return raw


# ------------------------------------------------------------------------------------ writers


def _save_npy(tmp: str, arr: np.ndarray) -> None:
    with open(tmp, "wb") as fh:
        np.save(fh, arr)


def write_point_cloud(path, points, normals=None, camera_pose=None) -> Path:
    """Write ``(n, 3)`` points [m] (and optional normals) as binary PLY/PCD, or NPZ, atomically.

    ``camera_pose`` is stored only in NPZ (PLY/PCD have no place for it).
    """
    path = Path(path)
    pts = np.asarray(points, np.float64)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        arrays = {"points": pts}
        if camera_pose is not None:
            arrays["camera_pose"] = np.asarray(camera_pose, float)
        return save_npz_atomic(path, **arrays)
    if suffix == ".npy":
        return atomic_write(path, lambda tmp: _save_npy(tmp, pts), suffix=".npy")
    if suffix not in (".ply", ".pcd"):
        raise InputError(f"{path}: unknown point-cloud format {suffix!r}; valid: {', '.join(CLOUD_SUFFIXES)}")
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    if normals is not None:
        pcd.normals = o3d.utility.Vector3dVector(np.asarray(normals, np.float64))

    def write(tmp):
        if not o3d.io.write_point_cloud(tmp, pcd, write_ascii=False):
            raise InputError(f"{path}: open3d could not write the point cloud")

    return atomic_write(path, write, suffix=suffix)


def write_depth(path, depth, intrinsics: Intrinsics, camera_pose=None) -> Path:
    """Write an ``(H, W)`` depth image [m] as 16-bit PNG [mm] or float32 NPY [m], atomically,
    with its sidecar JSON (intrinsics, optional world-from-camera ``camera_pose``)."""
    path = Path(path)
    d = np.asarray(depth, np.float64)
    suffix = path.suffix.lower()
    if suffix == ".png":
        mm = np.round(np.clip(d, 0, 65.535) * 1000.0).astype(np.uint16)

        def write(tmp):
            if not o3d.io.write_image(tmp, o3d.geometry.Image(mm)):
                raise InputError(f"{path}: open3d could not write the PNG")

        atomic_write(path, write, suffix=".png")
    elif suffix == ".npy":
        atomic_write(path, lambda tmp: _save_npy(tmp, d.astype(np.float32)), suffix=".npy")
    else:
        raise InputError(f"{path}: unknown depth-image format {suffix!r}; valid: {', '.join(DEPTH_SUFFIXES)}")
    meta = dataclasses.asdict(intrinsics)
    if camera_pose is not None:
        meta["camera_pose"] = np.asarray(camera_pose, float).tolist()
    save_json_atomic(sidecar_path(path), meta)
    return path
