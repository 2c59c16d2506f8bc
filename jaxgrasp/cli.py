"""The ``jaxgrasp`` command: ``demo``, ``plan``, ``sweep``, ``verify``, ``bench``, ``config``.

Sub-commands live in :mod:`jaxgrasp.commands` (one module each) and are discovered here.

Exit codes: 0 done (a grasp found where one is asked for), 2 bad input or a failed step (the
message names the file or option), :data:`EXIT_NO_GRASP` (3) ``plan`` or ``demo`` ran through
but found no feasible grasp (the JSON record is written, with ``"grasp": null``); 1 ``bench
--perception`` missed one of its targets.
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

__all__ = ["main", "build_parser", "use_host_devices", "EXIT_NO_GRASP"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxgrasp",
        description="Batched cylinder-searching grasp planning on a single partial point cloud "
        "(Lei & Wisse, ICMV 2016), with MuJoCo MJX verification. Lengths in metres, angles in "
        "degrees on the command line.",
        epilog=f"exit codes: 0 done; 2 bad input or a failed step; {EXIT_NO_GRASP} plan/demo found no feasible grasp "
        "(the record is still written); 1 bench --perception missed a target",
    )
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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    use_host_devices()
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except JaxgraspError as exc:
        print(f"jaxgrasp {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
