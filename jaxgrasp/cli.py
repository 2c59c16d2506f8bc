"""The ``jaxgrasp`` command: ``demo``, ``plan``, ``sweep``, ``verify``, ``bench``, ``config``.

Sub-commands live in :mod:`jaxgrasp.commands` (one module each) and are discovered here.

Exit codes: 0 done (a grasp found where one is asked for), 2 bad input or a failed step (the
message names the file or option), :data:`EXIT_NO_GRASP` (3) ``plan`` or ``demo`` ran through
but found no feasible grasp (the JSON record is written, with ``"grasp": null``); 1 ``bench
--perception`` missed one of its targets.

Compiled programs are kept on disk (:mod:`jaxgrasp.programs`: the user cache folder, or
``--cache-dir`` / ``JAXGRASP_CACHE_DIR``) so that a fresh process does not compile the kernel
again; ``--no-cache`` or ``JAXGRASP_CACHE=off`` turns that off.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

from . import commands
from .commands import EXIT_NO_GRASP
from .errors import JaxgraspError

__all__ = ["main", "entry", "build_parser", "use_host_devices", "use_cache", "EXIT_NO_GRASP"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxgrasp",
        description="Batched cylinder-searching grasp planning on a single partial point cloud "
        "(Lei & Wisse, ICMV 2016), with MuJoCo MJX verification. Lengths in metres, angles in "
        "degrees on the command line.",
        epilog=f"exit codes: 0 done; 2 bad input or a failed step; {EXIT_NO_GRASP} plan/demo found no feasible grasp "
        "(the record is still written); 1 bench --perception missed a target",
    )
    parser.add_argument("--no-cache", action="store_true",
                        help="do not keep compiled programs on disk (also: JAXGRASP_CACHE=off); by default "
                             "every command but bench keeps them in the user cache folder, so that the next "
                             "process does not compile again")
    parser.add_argument("--cache-dir", metavar="DIR", default=None,
                        help="the folder of the compiled-program cache (default: $JAXGRASP_CACHE_DIR, else "
                             "$XDG_CACHE_HOME/jaxgrasp, else ~/.cache/jaxgrasp); delete it to clear the cache")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


_HOST_FLAG = "--xla_force_host_platform_device_count"


def use_host_devices(count: int | None = None) -> None:
    """Split the CPU into ``count`` XLA host devices (default: one per core) so that the kernel's
    sharded path keeps every core busy (XLA runs one CPU device's kernels on one thread). Only
    the command line calls this, before jax starts a backend; an ``XLA_FLAGS`` that already sets
    the count wins. GPU runs are unaffected (the flag only shapes the host platform)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if _HOST_FLAG in flags:
        return
    count = int(count or os.cpu_count() or 1)
    if count > 1:
        os.environ["XLA_FLAGS"] = f"{flags} {_HOST_FLAG}={count}".strip()


NO_CACHE_COMMANDS = ("bench",)
"""Commands that do not turn the compiled-program cache on by themselves: benchmarks report
compile times, which a warm cache would hide (``bench --latency`` manages its own caches)."""


def use_cache(args) -> None:
    """Turn :mod:`jaxgrasp.programs`' caches on for this command unless ``--no-cache``,
    ``JAXGRASP_CACHE=off`` or a command of :data:`NO_CACHE_COMMANDS` says otherwise
    (``--cache-dir`` turns it on for those too)."""
    from . import programs

    if args.no_cache or programs.switched_off():
        return
    if args.command in NO_CACHE_COMMANDS and args.cache_dir is None:
        return
    programs.enable(args.cache_dir)


def _note_startup() -> None:
    """Record ``JAXGRASP_STARTUP_S``: seconds from a benchmark's spawn (``JAXGRASP_SPAWN_TIME``,
    see :mod:`jaxgrasp.benchmarks.latency`) to here, for the record of ``jaxgrasp plan``."""
    spawn = os.environ.get("JAXGRASP_SPAWN_TIME")
    if spawn:
        import time

        try:
            os.environ["JAXGRASP_STARTUP_S"] = repr(time.time() - float(spawn))
        except ValueError:
            pass


def main(argv: list[str] | None = None) -> int:
    _note_startup()
    parser = build_parser()
    args = parser.parse_args(argv)
    use_host_devices()
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        use_cache(args)
        return int(args.func(args) or 0)
    except JaxgraspError as exc:
        print(f"jaxgrasp {args.command}: error: {exc}", file=sys.stderr)
        return 2


def entry() -> None:  # pragma: no cover - the console script
    """The ``jaxgrasp`` console script: :func:`main`, then exit at once. Every output is written
    (atomically) and the streams flushed before; skipping the interpreter's teardown of jax,
    XLA and open3d saves 0.25-0.4 s per command on the 2-core development CPU (measured:
    ``jaxgrasp bench --latency``'s write column)."""
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
