"""``jaxgrasp config``: print the merged configuration, or every settable field.

``jaxgrasp config --preset grippers/large --set search.angle_step_deg=15`` prints the YAML the
other commands would run with; ``jaxgrasp config --fields [SECTION ...]`` lists each field of
the sections (``section.field = default: valid values and unit; meaning``), read from the
settings' own declarations (:mod:`jaxgrasp.settings`).
"""

from __future__ import annotations

import argparse

from ..config import SECTIONS, override_help

UNITS = "Units: lengths in metres [m], angles in degrees [deg], times in seconds [s]."


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "config",
        help="print the merged configuration (YAML) or list every settable field",
        description="Merge configs/default.yaml, the presets and the overrides and print the result "
                    "as YAML, or list the fields of each section with their defaults, units and "
                    "valid ranges. " + UNITS,
    )
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="preset(s) merged over configs/default.yaml, e.g. grippers/lacquey_fetch")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help=override_help())
    p.add_argument("--fields", nargs="*", metavar="SECTION", choices=SECTIONS,
                   help=f"list the fields of these sections (default: all of {', '.join(SECTIONS)})")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..config import fields_help, load_config

    if args.fields is not None:
        print(fields_help(args.fields or None))
        return 0
    cfg = load_config(*args.preset, overrides=args.overrides)
    print("# " + "\n# ".join(cfg.sources))
    print(cfg.to_yaml(), end="")
    return 0
