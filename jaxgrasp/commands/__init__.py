"""Sub-commands of the ``jaxgrasp`` CLI, one module each, discovered by :mod:`jaxgrasp.cli`.

Each module defines ``register(subparsers)``, which adds its parser and sets ``func=run``, and
``run(args) -> int``. Module tops import only the standard library and argparse helpers: heavy
imports (jax, open3d, mujoco) happen inside ``run`` so that ``jaxgrasp --help`` is instant.

This package's own helpers, shared by the commands and benchmarks: :func:`add_normals_argument`
and :func:`check_normals` (``--normals``), :func:`progress_bar` (a tqdm progress callback), and
:data:`EXIT_NO_GRASP`.
"""

from __future__ import annotations

import argparse
from typing import Callable, Optional

__all__ = ["add_normals_argument", "check_normals", "progress_bar", "EXIT_NO_GRASP"]

#: exit code of ``plan`` and ``demo`` when they ran through but found no feasible grasp (the
#: record is written with ``"grasp": null``): scripts can tell "nothing to grasp" from success
#: (0) and from bad input or a failed step (2)
EXIT_NO_GRASP = 3

_NORMALS_RULE = "an integer >= 1 (grasp points)"


def check_normals(value) -> Optional[int]:
    """``value`` as a ``--normals`` count (None stays None); :class:`~jaxgrasp.errors.InputError`
    naming ``--normals`` and its range otherwise."""
    if value is None:
        return None
    try:
        n = int(value)
        ok = n >= 1 and (not isinstance(value, float) or n == value)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        from ..errors import InputError

        raise InputError(f"--normals: must be {_NORMALS_RULE}, got {value!r}")
    return n


def _normals_type(text: str) -> int:
    try:
        return check_normals(text)
    except Exception:  # noqa: BLE001 - argparse reports it as a usage error
        raise argparse.ArgumentTypeError(f"must be {_NORMALS_RULE}, got {text!r}") from None


def add_normals_argument(p, default: str = "search.num_normals, or all") -> None:
    """``--normals N``: grasp points searched, an evenly strided subsample of N real points
    (:func:`jaxgrasp.sources.grasp_indices`); ``default`` says what applies without the flag."""
    p.add_argument("--normals", type=_normals_type, metavar="N",
                   help=f"grasp points searched: an evenly strided subsample of N points, N >= 1 "
                        f"(default: {default})")


def progress_bar(label: str, enabled: bool = True, stream=None) -> Optional[Callable[[int, int, str], None]]:
    """A ``progress(done, total, message)`` callback that draws a tqdm bar named ``label`` on
    ``stream`` (default stderr), or None when not ``enabled`` (quiet flags). A bar closes when
    ``done`` reaches ``total``; the next call opens a new one."""
    if not enabled:
        return None
    from tqdm import tqdm

    bar = None

    def progress(done: int, total: int, message: str = "") -> None:
        nonlocal bar
        total = max(int(total), 1)
        if bar is None or bar.total != total:
            if bar is not None:
                bar.close()
            bar = tqdm(total=total, desc=label, file=stream, dynamic_ncols=True, mininterval=0)
        bar.set_postfix_str(message, refresh=False)
        bar.update(min(int(done), total) - bar.n)
        if done >= total:
            bar.close()
            bar = None

    return progress
