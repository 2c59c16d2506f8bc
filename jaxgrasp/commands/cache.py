"""``jaxgrasp cache``: the compiled-program cache (:mod:`jaxgrasp.programs`): where it is and
what it holds, ``--warm`` to compile the kernel for the usual cloud shapes ahead of time, and
``--clear`` to empty it."""

from __future__ import annotations

import argparse

from . import add_normals_argument


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "cache",
        help="the compiled-program cache: show it, --warm (compile the usual cloud shapes), --clear",
        description="Show the folder of the compiled-program cache (jaxgrasp --cache-dir, "
                    "$JAXGRASP_CACHE_DIR, else $XDG_CACHE_HOME/jaxgrasp, else ~/.cache/jaxgrasp), its "
                    "programs and size. --warm compiles the kernel of the configuration for the "
                    "padded cloud shapes of 256 to 32 k object points (once per install: minutes on a "
                    "CPU), so that a never-seen cloud plans without compiling. Units of --set: lengths in "
                    "metres [m], angles in degrees [deg].",
        epilog="Examples: jaxgrasp cache; jaxgrasp cache --warm --normals 1000; jaxgrasp cache --clear",
    )
    p.add_argument("--warm", action="store_true", help="compile the usual cloud shapes now")
    p.add_argument("--max-points", type=int, default=32768, metavar="N",
                   help="--warm: the largest padded object-point count compiled (default 32768)")
    p.add_argument("--clear", action="store_true", help="delete every cached program")
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="--warm: preset(s) of the configuration to compile for")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="--warm: dotted override of that configuration")
    add_normals_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _summary(folder) -> str:
    files = [f for f in folder.rglob("*") if f.is_file()] if folder.exists() else []
    size = sum(f.stat().st_size for f in files)
    progs = sum(1 for f in files if f.suffix == ".jaxexport")
    xla = sum(1 for f in files if (folder / "xla") in f.parents)
    return f"{folder}: {progs} exported programs, {xla} XLA cache files, {size / 2**20:.1f} MiB"


def run(args: argparse.Namespace) -> int:
    import shutil
    import time

    from .. import programs
    from ..errors import InputError

    folder = programs.enabled_dir()
    if folder is None:
        raise InputError("cache: the cache is off (--no-cache or JAXGRASP_CACHE=off); nothing to show, warm or clear")
    if args.clear:
        for sub in ("programs", "xla"):
            shutil.rmtree(folder / sub, ignore_errors=True)
        programs.disable()
        programs.enable(folder)
        print(f"cleared {folder} (programs/, xla/)")
    if args.warm:
        from ..config import load_config
        from ..planner import WARM_POINTS, Planner
        from . import progress_bar

        if args.max_points < 1:
            raise InputError(f"--max-points: must be >= 1, got {args.max_points}")
        points = [n for n in WARM_POINTS if n <= args.max_points] or [WARM_POINTS[0]]
        planner = Planner(load_config(*args.preset, overrides=args.overrides), num_normals=args.normals)
        t0 = time.perf_counter()
        shapes = planner.warm_up(points, progress=progress_bar("compiling", not args.quiet))
        print(f"compiled {len(shapes)} cloud shapes (points + unseen, padded) in {time.perf_counter() - t0:.0f} s "
              f"for {planner.num_normals or 'every'} grasp points x {planner.search.num_angles} angles")
    print(_summary(folder))
    return 0
