"""Compiled programs kept across processes, so that a fresh ``jaxgrasp plan`` does not compile.

Two caches live under one user cache folder (:func:`default_dir`):

* ``xla/``: JAX's persistent compilation cache (compiled XLA executables, keyed by XLA on the
  program and the compiler's version and options);
* ``programs/``: the kernel's jitted functions as :mod:`jax.export` artefacts (serialised
  StableHLO), keyed by :func:`program_key` (the function, its static arguments, the argument
  shapes and dtypes, the backend and devices, the jax version and a fingerprint of jaxgrasp's
  own source). Loading one skips Python tracing and lowering (about 1.5 s of the kernel's first
  call on the 2-core development CPU); its compilation is then found in ``xla/``.

The command line turns both on (:func:`enable`) unless ``--no-cache`` or
``JAXGRASP_CACHE=off`` is given; ``JAXGRASP_CACHE_DIR`` moves the folder. A notebook or robot
process calls ``jaxgrasp.programs.enable()`` once (or uses :class:`jaxgrasp.Planner`, which
compiles once per process anyway). Without :func:`enable`, :func:`call` is the plain jitted call.
Results are identical either way (the same program; ``tests/test_latency.py``). A cache entry
that cannot be written, read or exported is skipped with one warning, never an error: the call
then runs as a plain jitted call. Delete the folder to clear it.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path
from typing import Any, Callable

__all__ = ["ENV_DIR", "ENV_SWITCH", "default_dir", "enable", "disable", "enabled_dir", "xla_cache", "call", "program_key",
           "stats"]

ENV_DIR = "JAXGRASP_CACHE_DIR"
"""Environment variable: the cache folder (default: ``$XDG_CACHE_HOME/jaxgrasp``, else
``~/.cache/jaxgrasp``)."""

ENV_SWITCH = "JAXGRASP_CACHE"
"""Environment variable: ``off`` (or ``0``, ``false``, ``no``) keeps the command line from
turning the caches on."""

_STATE: dict[str, Any] = {"dir": None, "fingerprint": None, "warned": set()}
_LOADED: dict[str, Callable] = {}
_STATS = {"exported": 0, "loaded": 0, "memory": 0, "plain": 0}


def default_dir() -> Path:
    """The cache folder: ``$JAXGRASP_CACHE_DIR``, else ``$XDG_CACHE_HOME/jaxgrasp``, else
    ``~/.cache/jaxgrasp``."""
    if os.environ.get(ENV_DIR):
        return Path(os.environ[ENV_DIR]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "jaxgrasp"


def switched_off() -> bool:
    """Whether ``$JAXGRASP_CACHE`` asks for no cache (``off``, ``0``, ``false``, ``no``)."""
    return os.environ.get(ENV_SWITCH, "").strip().lower() in ("off", "0", "false", "no")


def enable(path=None) -> Path:
    """Turn both caches on in the folder ``path`` (default :func:`default_dir`); returns it.

    Sets jax's ``jax_compilation_cache_dir`` to ``path/xla`` (with no minimum compile time or
    entry size: the kernel's small programs are worth keeping too). Call it before the first
    jitted call of the process. Raises :class:`~jaxgrasp.errors.InputError` when the folder
    cannot be created or written (naming it and the reason)."""
    import jax

    from .errors import InputError

    path = Path(path).expanduser() if path is not None else default_dir()
    try:
        (path / "xla").mkdir(parents=True, exist_ok=True)
        (path / "programs").mkdir(parents=True, exist_ok=True)
        probe = path / "programs" / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"cache folder {path}: cannot be written ({exc.strerror or exc}); set {ENV_DIR} to a "
                         f"writable folder, or turn the cache off (--no-cache or {ENV_SWITCH}=off)") from None
    xla_cache(path / "xla")
    _STATE["dir"] = path
    return path


def xla_cache(folder, min_compile_s: float = 0.0, min_entry_bytes: int = -1) -> None:
    """Point jax's persistent compilation cache at ``folder`` (None: off), keeping compiles of
    at least ``min_compile_s`` [s] and entries of at least ``min_entry_bytes`` (-1: any), and
    reset the cache object so that the next compile uses that folder. Only jax's cache: the
    exported programs stay as :func:`enable` / :func:`disable` left them (the test run keeps
    one folder for the whole run this way)."""
    import jax

    jax.config.update("jax_compilation_cache_dir", None if folder is None else str(folder))
    if folder is not None:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_s))
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", int(min_entry_bytes))
    try:
        from jax._src import compilation_cache

        compilation_cache.reset_cache()
    except (ImportError, AttributeError):  # another jax layout: the folder set is enough there
        pass


def disable() -> None:
    """Stop using both caches in this process: the exported programs (those already loaded stay
    in memory) and jax's persistent compilation cache (its folder unset and the cache reset, so
    that later compiles are not written there)."""
    was = _STATE["dir"] is not None
    _STATE["dir"] = None
    _LOADED.clear()
    if was:
        xla_cache(None)


def enabled_dir() -> Path | None:
    """The folder in use, or None when :func:`enable` was not called."""
    return _STATE["dir"]


def stats() -> dict[str, int]:
    """Counts of :func:`call` in this process: programs ``exported`` (traced and written),
    ``loaded`` from the folder, found in ``memory``, and ``plain`` jitted calls (cache off or an
    entry skipped)."""
    return dict(_STATS)


def _fingerprint() -> str:
    """sha256 of jaxgrasp's Python source (every ``.py`` under the package): a code change
    makes new keys, so no stale program is ever loaded."""
    if _STATE["fingerprint"] is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for f in sorted(root.rglob("*.py")):
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
        _STATE["fingerprint"] = h.hexdigest()
    return _STATE["fingerprint"]


def program_key(name: str, static: Any, args: tuple, mesh=None) -> str:
    """The cache key of calling function ``name`` with static arguments ``static`` (their
    ``repr``) on ``args`` (only their tree structure, shapes and dtypes count), on ``mesh``'s
    devices (None: the default device)."""
    import jax
    import numpy as np

    leaves, tree = jax.tree_util.tree_flatten(args)
    avals = [(tuple(np.shape(x)), str(getattr(x, "dtype", np.asarray(x).dtype))) for x in leaves]
    if mesh is None:
        dev = jax.devices()[0]
        where = (dev.platform, dev.device_kind, 1)
    else:
        devs = mesh.devices.ravel()
        where = (devs[0].platform, devs[0].device_kind, int(devs.size), tuple(mesh.axis_names))
    parts = (name, repr(static), str(tree), avals, where, jax.__version__, bool(jax.config.jax_enable_x64),
             _fingerprint())
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:40]


def _warn_once(what: str, exc: BaseException) -> None:
    if what not in _STATE["warned"]:
        _STATE["warned"].add(what)
        warnings.warn(f"jaxgrasp program cache: {what} skipped ({type(exc).__name__}: {exc}); "
                      "running the plain jitted call", RuntimeWarning, stacklevel=3)


def _register_pytrees() -> None:
    from jax import export

    from .types import Candidates, Gripper, ObjectCloud

    if _STATE.get("registered"):
        return
    for cls in (ObjectCloud, Gripper, Candidates):
        try:
            export.register_pytree_node_serialization(
                cls, serialized_name=f"jaxgrasp.{cls.__name__}",
                serialize_auxdata=lambda aux: b"", deserialize_auxdata=lambda data: ())
        except ValueError:  # registered already (a reloaded module)
            pass
    _STATE["registered"] = True


def _wrap(exported, args: tuple, mesh):
    """A jitted callable of ``exported`` (placed on ``mesh``'s devices, replicated, when given)."""
    import jax

    if mesh is None:
        return jax.jit(exported.call)
    from jax.sharding import NamedSharding, PartitionSpec

    rep = NamedSharding(mesh, PartitionSpec())
    return jax.jit(exported.call, in_shardings=tuple(jax.tree_util.tree_map(lambda _: rep, a) for a in args))


def call(name: str, fn: Callable, static: dict, args: tuple, mesh=None):
    """``fn(*args, **static)``, through the exported-program cache when it is on.

    Args:
      name: the function's name in the key (e.g. ``"kernel.evaluate_planned"``).
      fn: the jitted function; ``static``: its static keyword arguments (hashable, with a
        ``repr`` that determines them: NamedTuples and frozen dataclasses of numbers).
      args: its array arguments (pytrees of arrays).
      mesh: the 1-D mesh a sharded ``fn`` runs on (the exported program is called with its
        arguments replicated over the mesh), or None.
    """
    folder = _STATE["dir"]
    if folder is None:
        _STATS["plain"] += 1
        return fn(*args, **static)
    try:
        key = program_key(name, static, args, mesh)
    except Exception as exc:  # noqa: BLE001 - a key that cannot be made: plain call
        _warn_once(f"key of {name}", exc)
        _STATS["plain"] += 1
        return fn(*args, **static)
    prog = _LOADED.get(key)
    if prog is not None:
        _STATS["memory"] += 1
        return prog(*args)
    from jax import export

    _register_pytrees()
    file = Path(folder) / "programs" / f"{key}.jaxexport"
    exported = None
    if file.exists():
        try:
            exported = export.deserialize(bytearray(file.read_bytes()))
            _STATS["loaded"] += 1
        except Exception as exc:  # noqa: BLE001 - a damaged or foreign entry: export again
            _warn_once(f"reading {file.name}", exc)
            exported = None
    if exported is None:
        try:
            import jax

            exported = export.export(jax.jit(lambda *a: fn(*a, **static)), disabled_checks=_checks())(*args)
            blob = exported.serialize()
        except Exception as exc:  # noqa: BLE001 - a program that cannot be exported: plain call
            _warn_once(f"exporting {name}", exc)
            _LOADED[key] = lambda *a: fn(*a, **static)
            _STATS["plain"] += 1
            return fn(*args, **static)
        _write(file, blob)
        _STATS["exported"] += 1
    prog = _wrap(exported, args, mesh)
    _LOADED[key] = prog
    return prog(*args)


def _checks():
    """Export safety checks turned off: the fused GPU kernels (Pallas) are custom calls that
    :mod:`jax.export` does not promise to keep stable across jax versions; our keys include the
    jax version, so an entry is only ever loaded by the jax that wrote it."""
    from jax import export

    return [export.DisabledSafetyCheck.custom_call(t) for t in
            ("triton_kernel_call", "mosaic_gpu", "mosaic_gpu_v2", "__gpu$xla.gpu.triton", "tpu_custom_call")]


def _write(file: Path, blob) -> None:
    from .files import atomic_write

    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(bytes(blob))

    try:
        atomic_write(file, write, suffix=".jaxexport")
    except OSError as exc:
        _warn_once(f"writing {file.name}", exc)
