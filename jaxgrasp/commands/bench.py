"""``jaxgrasp bench``: kernel vs reference (default), or ``--table1``, ``--sweep``, ``--verify``,
``--devices``, ``--quality`` (``--clutter``), ``--perception``, ``--latency`` (see each mode's module in :mod:`jaxgrasp.benchmarks`)."""

from __future__ import annotations

import importlib

_MODES = {  # flag -> module of jaxgrasp.benchmarks (the first flag given decides)
    "clutter": "clutter",  # --quality --clutter
    "table1": "table1",
    "sweep": "sweep",
    "verify": "verify",
    "devices": "devices",
    "quality": "quality",
    "quick": "quality",
    "perception": "perception",
    "latency": "latency",
}


def register(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="benchmarks: kernel vs reference (default), --table1, --sweep, --verify, --devices, --quality, "
             "--perception, --latency",
        description="Benchmarks print the device, the sizes, compile and steady-state time apart, "
        "and a ratio against a reference measured in the same run. Lengths in metres, angles in degrees.",
    )
    p.add_argument("--table1", action="store_true", help="the paper's Table I setting on the five library objects")
    p.add_argument("--sweep", action="store_true", help="a 64-gripper sweep against 64 x one gripper")
    p.add_argument("--verify", action="store_true", help="physics verification throughput (episodes/s)")
    p.add_argument("--devices", metavar="WHICH", help="'all': candidates/s per device count (sharded)")
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="--table1, --quality: preset(s) merged over configs/default.yaml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="--table1, --quality: dotted override, e.g. --set unseen.voxel_size=0.006 (metres)")
    for mode in dict.fromkeys(["kernel", *_MODES.values()]):
        module = importlib.import_module(f"jaxgrasp.benchmarks.{mode}")
        if hasattr(module, "add_arguments"):
            group = p.add_argument_group(f"{mode} benchmark")
            module.add_arguments(group)
    p.set_defaults(func=run)


#: the options of the benchmarks that name an output file: (option, attribute)
OUTPUTS = (("--json", "json"), ("--sweep-json", "sweep_json"), ("--verify-json", "verify_json"),
           ("--png", "png"), ("--save-cloud", "save_cloud"))


def check_outputs(args) -> None:
    """Make sure every output file the options name can be written, before any benchmark runs
    (:func:`jaxgrasp.files.check_output_file`; ``--table1 --json DIR`` names a folder)."""
    from pathlib import Path

    from ..files import check_output_dir, check_output_file

    for option, dest in OUTPUTS:
        value = getattr(args, dest, None)
        if not value:
            continue
        if dest == "json" and getattr(args, "table1", False) and Path(value).suffix != ".json":
            check_output_dir(value, option)  # table1 writes DIR/table1.json
        else:
            check_output_file(value, option)


def run(args) -> int:
    check_outputs(args)
    if getattr(args, "true_surface", False) and (getattr(args, "clutter", False) or not
                                                  (getattr(args, "quality", False) or getattr(args, "quick", False))):
        from ..errors import InputError

        raise InputError("--true-surface: needs --quality (or --quick) on single objects; it does not combine with "
                         "--clutter")
    if (getattr(args, "background", None) or "none") != "none" and not (
            getattr(args, "perception", False) or getattr(args, "quality", False) or getattr(args, "quick", False)):
        from ..errors import InputError

        raise InputError("--background: needs --perception or --quality (or --quick, with or without --clutter)")
    for flag, mode in _MODES.items():
        if getattr(args, flag, None):
            return importlib.import_module(f"jaxgrasp.benchmarks.{mode}").run(args)
    return importlib.import_module("jaxgrasp.benchmarks.kernel").run(args)
