"""How much work one kernel call is, checked before it starts (:func:`jaxgrasp.kernel.evaluate`).

A call evaluates ``M`` grasp points x ``K`` axis angles x ``G`` grippers candidates at once and
returns every one of them (about :data:`BYTES_PER_CANDIDATE` of results each), with no progress
until it ends. A fine ``search.angle_step_deg`` (0.01 deg: K = 18 000) on a full cloud asks for
hundreds of millions: minutes to hours on a CPU, and more memory than the machine has. So the
front door estimates the count first (cheap: three integers), refuses a call above the bound of
its backend (:class:`~jaxgrasp.errors.InputError` naming the options to change) and warns
(:class:`WorkloadWarning`, on stderr) above a lower one. No kernel computation changes.
numpy only.
"""

from __future__ import annotations

import math
import warnings

from .errors import InputError

__all__ = [
    "BYTES_PER_CANDIDATE", "CPU_CANDIDATES_PER_S", "LIMITS", "WorkloadWarning", "candidates", "check_workload",
]

#: [bytes] results per candidate: reason, flags, z_c, lift, centre (3), axis (3), n_grasped,
#: width, sigma, 4 bytes each (float32 / int32)
BYTES_PER_CANDIDATE = 56

#: [candidates/s] the kernel's steady-state rate on a 2-core CPU (jaxgrasp/BENCHMARKS.md, ``bench --devices
#: all``: 117 k), for the time estimate of the messages
CPU_CANDIDATES_PER_S = 100_000

#: ``{backend: (warn above, refuse above)}`` candidates per call. CPU: 50 million candidates is
#: about 8 minutes at :data:`CPU_CANDIDATES_PER_S` and 2.8 GB of results (a bound on both
#: patience and memory); a warning from 5 million (about a minute). Accelerators (GPU, TPU; 20 M
#: candidates/s on an H100): 500 million is 28 GB of results, a third of an 80 GB card; a warning
#: from 100 million.
LIMITS = {"cpu": (5_000_000, 50_000_000), "accelerator": (100_000_000, 500_000_000)}


class WorkloadWarning(UserWarning):
    """A kernel call large enough to take minutes (see :data:`LIMITS`)."""


def candidates(num_grasp_points: int, num_angles: int, num_grippers: int = 1) -> int:
    """The number of candidates of one kernel call: ``M * K * G`` (grasp points x axis angles x
    grippers; counts, no units)."""
    return int(num_grasp_points) * int(num_angles) * int(num_grippers)


def check_workload(num_grasp_points: int, num_angles: int, num_grippers: int = 1, *,
                   angle_step_deg: float | None = None, backend: str | None = None, warn: bool = True) -> int:
    """Refuse or warn about a kernel call of ``M x K x G`` candidates before it runs.

    Args:
      num_grasp_points: ``M``, the grasp points (normals) searched.
      num_angles: ``K``, the axis angles per grasp point (``ceil(180 deg / angle_step_deg)``).
      num_grippers: ``G``, the grippers evaluated in this call (a sweep's batch).
      angle_step_deg: the axis increment [deg], shown in the messages (None: not shown).
      backend: ``"cpu"`` or another jax backend name (``"gpu"``, ``"tpu"``: an accelerator);
        None: jax's default backend.
      warn: issue the :class:`WorkloadWarning` above the lower bound (False: the caller shows
        progress instead; the upper bound still refuses).

    Returns:
      the candidate count ``M * K * G``.

    Raises:
      InputError: above the backend's bound of :data:`LIMITS`, naming the options that make
        the call smaller (``search.angle_step_deg``, ``--normals`` / ``search.num_normals``,
        ``--gripper-batch``). Above the lower bound a :class:`WorkloadWarning` is issued.
    """
    count = candidates(num_grasp_points, num_angles, num_grippers)
    if backend is None:
        import jax

        backend = jax.default_backend()
    kind = "cpu" if backend == "cpu" else "accelerator"
    warn_above, refuse_above = LIMITS[kind]
    if count <= warn_above or (not warn and count <= refuse_above):
        return count
    step = "" if angle_step_deg is None else f", now {angle_step_deg:g} deg"
    sizes = (f"{num_grasp_points} grasp points x {num_angles} axis angles x {num_grippers} gripper(s) = "
             f"{count:,} candidates in one kernel call")
    cost = f"about {count * BYTES_PER_CANDIDATE / 1e9:.1f} GB of results"
    if kind == "cpu":
        cost += f" and {_duration(count / CPU_CANDIDATES_PER_S)} at {CPU_CANDIDATES_PER_S / 1e3:g} k candidates/s"
    fix = (f"a coarser search.angle_step_deg (Search.angle_step{step}: K = ceil(180 / angle_step_deg)), fewer grasp "
           "points (--normals N, search.num_normals, or evaluate's indices), or fewer grippers per call "
           "(--gripper-batch)")
    if count > refuse_above:
        raise InputError(f"evaluate: {sizes}, more than {refuse_above:,} on the {backend.upper()} ({cost}); "
                         f"make it smaller: {fix}")
    warnings.warn(f"jaxgrasp: {sizes} ({cost}, no progress until it ends); to make it smaller: {fix}",
                  WorkloadWarning, stacklevel=3)
    return count


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{math.ceil(seconds)} s"
    if seconds < 5400:
        return f"{math.ceil(seconds / 60)} min"
    return f"{seconds / 3600:.1f} h"
