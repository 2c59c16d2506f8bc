"""Small, dependency-free file helpers: atomic writes (temporary name, then rename), NPZ reading,
and telling a saved :class:`~jaxgrasp.types.ObjectCloud` from other ``.npz`` files.

Perception formats (PLY, PCD, depth images) live in :mod:`jaxgrasp.perception.io`.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .errors import InputError

__all__ = ["atomic_write", "save_npz_atomic", "save_json_atomic", "load_npz", "is_object_cloud_file"]


def atomic_write(path, write: Callable[[str], None], suffix: str = "") -> Path:
    """Call ``write(tmp_path)`` then rename ``tmp_path`` to ``path``; nothing half-written remains.

    The temporary file lives in the destination folder (so the rename is atomic) and is removed if
    ``write`` raises.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def save_npz_atomic(path, **arrays) -> Path:
    """Write arrays to ``path`` (.npz) atomically."""
    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})

    return atomic_write(path, write, suffix=".npz")


def save_json_atomic(path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically."""
    def write(tmp):
        with open(tmp, "w") as f:
            json.dump(obj, f, indent=2, sort_keys=False)
            f.write("\n")

    return atomic_write(path, write, suffix=".json")


def load_npz(path, required: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """Read an ``.npz`` file into a dict, with errors that name the file and the missing key."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: np.asarray(data[k]) for k in data.files}
    except Exception as exc:  # noqa: BLE001 - re-raised with the file name
        raise InputError(f"{path}: cannot be read as .npz ({exc})") from None
    missing = [k for k in required if k not in out]
    if missing:
        raise InputError(f"{path}: missing array(s) {missing}; found {sorted(out)}")
    return out


def is_object_cloud_file(path) -> bool:
    """Whether ``path`` is an ``.npz`` written by :meth:`ObjectCloud.save` (has ``points`` and
    ``normals``)."""
    path = Path(path)
    if path.suffix.lower() != ".npz" or not path.is_file():
        return False
    try:
        with np.load(path, allow_pickle=False) as d:
            return "points" in d.files and "normals" in d.files
    except Exception:  # noqa: BLE001 - not an npz: the reader that gets it reports it
        return False
