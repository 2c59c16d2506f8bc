"""Small, dependency-free file helpers: atomic writes (temporary name, then rename), checks that an
output path is writable before any work (:func:`check_output_prefix`, :func:`check_output_dir`,
:func:`check_output_file`), NPZ/NPY reading, and telling a saved
:class:`~jaxgrasp.types.ObjectCloud` from other ``.npz`` files.

Perception formats (PLY, PCD, depth images) live in :mod:`jaxgrasp.perception.io`.
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import tempfile
import time
import zipfile
import zlib
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .errors import InputError

__all__ = ["STALE_TEMPORARY_S", "TEMPORARY_MARK", "atomic_write", "save_npz_atomic", "save_json_atomic",
           "load_npz", "load_npy", "is_object_cloud_file", "check_output_prefix", "check_output_dir",
           "check_output_file"]


#: [s] a temporary of :func:`atomic_write` older than this is stale (its writer was killed, or
#: wrote on another machine of a shared file system) and removed by the next write of its target;
#: one whose writer (on this machine) has exited is removed at once. No output of jaxgrasp takes
#: this long to write.
STALE_TEMPORARY_S = 600.0

#: the marker in the names of :func:`atomic_write`'s temporaries:
#: ``.<name>.jaxgrasp-tmp.<host>.<pid>.<random><suffix>`` in the target's folder
TEMPORARY_MARK = "jaxgrasp-tmp"


def _host_tag() -> str:
    return zlib.crc32(socket.gethostname().encode()).to_bytes(4, "big").hex()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists (another user's), or cannot tell: keep it
    return True


def _remove_stale_temporaries(path: Path, now: float | None = None) -> list[Path]:
    """Remove the temporaries of earlier :func:`atomic_write` calls for ``path`` whose writer is
    gone (this machine's pid no longer runs) or that are older than :data:`STALE_TEMPORARY_S`;
    returns those removed. Best effort: an entry that cannot be read or removed is left."""
    head = f".{path.name}.{TEMPORARY_MARK}."
    host = _host_tag()
    now = time.time() if now is None else now
    removed = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(head):
            continue
        parts = entry.name[len(head):].split(".")
        try:
            old = now - entry.stat(follow_symlinks=False).st_mtime > STALE_TEMPORARY_S
            dead = len(parts) >= 3 and parts[0] == host and parts[1].isdigit() and not _pid_alive(int(parts[1]))
            if old or dead:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


def _new_temporary(path: Path, suffix: str) -> tuple[str, int]:
    """Create ``.<name>.jaxgrasp-tmp.<host>.<pid>.<random><suffix>`` next to ``path``
    (exclusively, with mode ``0o666`` less the umask, as :func:`open` would); returns its path
    and that mode."""
    head = f".{path.name}.{TEMPORARY_MARK}.{_host_tag()}.{os.getpid()}."
    for _ in range(100):
        tmp = os.path.join(path.parent, f"{head}{secrets.token_hex(4)}{suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        try:
            mode = os.fstat(fd).st_mode & 0o777
        finally:
            os.close(fd)
        return tmp, mode
    raise FileExistsError(f"{path}: no free temporary name")


def _fsync(path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path, write: Callable[[str], None], suffix: str = "") -> Path:
    """Call ``write(tmp_path)`` then rename ``tmp_path`` to ``path``; nothing half-written remains.

    The temporary ``.<name>.jaxgrasp-tmp.<host>.<pid>.<random><suffix>`` lives in the destination
    folder (so the rename is atomic) and is removed if ``write`` raises; temporaries of the same
    target left by a killed writer (pid gone, or older than :data:`STALE_TEMPORARY_S`) are removed
    first. The file gets the mode a plain :func:`open` would give it (``0o666`` less the umask),
    and is flushed to disk (``fsync``) before the rename; the folder is synced after it (best
    effort). Returns ``path`` as a :class:`~pathlib.Path`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(path)
    tmp, mode = _new_temporary(path, suffix or path.suffix)
    try:
        write(tmp)
        if os.stat(tmp).st_mode & 0o777 != mode:  # a writer that made its own file
            os.chmod(tmp, mode)
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:
        _fsync(path.parent, directory=True)
    except OSError:
        pass  # best effort: some file systems cannot sync a folder
    return path


def _existing_ancestor(path: Path) -> Path:
    """The nearest of ``path`` and its parents that exists (something always does: ``.`` or
    the root)."""
    for p in (path, *path.parents):
        if os.path.lexists(p):
            return p
    return Path(".")


def check_output_dir(folder, option: str = "--out") -> Path:
    """Make sure output files can be written into ``folder`` before any work is done.

    Creates ``folder`` (and its parents) if needed, then creates and removes a temporary file
    in it. Returns ``folder`` as a :class:`~pathlib.Path`.

    Args:
      folder: the output folder (str or Path; relative to the working directory).
      option: the command-line option (or argument) that gave it, named in messages.

    Raises:
      InputError: naming ``option``, the path and the reason: a file where a folder is needed
        (``somefile.txt/x``), a folder that cannot be created or is not writable (with the
        operating system's reason, e.g. "Permission denied", "Read-only file system").
    """
    folder = Path(folder)
    _check_dir(folder, f"{option} {folder}")
    return folder


def _check_dir(folder: Path, where: str) -> None:
    base = _existing_ancestor(folder)
    if not base.is_dir():
        raise InputError(f"{where}: cannot write there: {base} is a file, not a folder; give a path in a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{where}: cannot create the output folder {folder} ({exc.strerror or exc})") from None
    try:
        fd, tmp = tempfile.mkstemp(prefix=".jaxgrasp-write-check.", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise InputError(f"{where}: cannot write files in the output folder {folder} "
                         f"({exc.strerror or exc})") from None


def check_output_prefix(prefix, option: str = "--out") -> Path:
    """Make sure files ``PREFIX.json``, ``PREFIX.png``, ... can be written, before any work.

    The folder of ``prefix`` (its parent) is created if needed and checked to be a writable
    folder (:func:`check_output_dir`). Returns ``prefix`` as a :class:`~pathlib.Path`.

    Args:
      prefix: the output prefix (str or Path): a folder and the start of a file name
        (``out/run1`` writes ``out/run1.json``).
      option: the command-line option that gave it, named in messages.

    Raises:
      InputError: naming ``option``, the path and the reason (a file where a folder is needed,
        a folder that cannot be created or written to, with the operating system's reason, or a
        prefix without a file name such as ``.``).
    """
    prefix = Path(prefix)
    if prefix.name in ("", ".", ".."):
        raise InputError(f"{option} {prefix}: an output prefix needs a file name part (e.g. {prefix / 'run'}), "
                         f"got a folder")
    _check_dir(prefix.parent, f"{option} {prefix}")
    return prefix


def check_output_file(path, option: str) -> Path:
    """Make sure the file ``path`` can be written, before any work: its folder as
    :func:`check_output_prefix`, and ``path`` itself not a folder. Returns it as a
    :class:`~pathlib.Path`; :class:`InputError` naming ``option``, the path and the reason."""
    path = check_output_prefix(path, option)
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder; give a file name")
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


def _start(path: Path, size: int = 16) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(size)
    except OSError:
        return b""


_PICKLED = ("holds pickled Python objects, which jaxgrasp does not load (unpickling can run code); "
            "save numeric arrays (numpy.save / numpy.savez)")


def load_npz(path, required: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """Read an ``.npz`` file into a dict, with errors that name the file and the missing key.

    A file that is not a zip archive (what every ``.npz`` is), or whose arrays hold pickled
    objects, is refused as such (:class:`InputError`); nothing is ever unpickled."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file does not exist")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a file")
    if not zipfile.is_zipfile(path):
        raise InputError(f"{path}: cannot be read as .npz: not a valid .npz file (an .npz is a zip archive of "
                         f".npy arrays, written by numpy.savez; this file starts with {_start(path)!r})")
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: np.asarray(data[k]) for k in data.files}
    except Exception as exc:  # noqa: BLE001 - re-raised with the file name
        if "pickle" in str(exc):
            raise InputError(f"{path}: cannot be read as .npz: it {_PICKLED}") from None
        raise InputError(f"{path}: cannot be read as .npz ({exc})") from None
    missing = [k for k in required if k not in out]
    if missing:
        raise InputError(f"{path}: missing array(s) {missing}; found {sorted(out)}")
    return out


def load_npy(path) -> np.ndarray:
    """Read an ``.npy`` file (any shape and dtype, no pickled objects); :class:`InputError`
    naming the file when it is not a ``.npy`` file (no NumPy header) or holds pickled objects."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file does not exist")
    head = _start(path)
    if not head.startswith(b"\x93NUMPY"):
        raise InputError(f"{path}: cannot be read as .npy: not a valid .npy file (no NumPy header, as written by "
                         f"numpy.save; this file starts with {head!r})")
    try:
        return np.load(path, allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - re-raised with the file name
        if "pickle" in str(exc):
            raise InputError(f"{path}: cannot be read as .npy: it {_PICKLED}") from None
        raise InputError(f"{path}: cannot be read as .npy ({exc})") from None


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
