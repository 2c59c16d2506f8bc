"""jaxgrasp: batched cylinder-searching grasp planning on single partial point clouds (JAX)."""

from .errors import ConfigError, InputError, JaxgraspError, OutOfViewError, PerceptionError, SimulationError
from .kernel import evaluate
from .neighbours import Obstacles
from .planner import Planner, PlanResult
from .select import best, best_per_gripper, top_k
from .types import Candidates, Grasp, Gripper, ObjectCloud, Reason, Search, bucket_size

__version__ = "0.1.0"


def enable_cache(path=None):
    """Keep compiled programs on disk for later processes (:func:`jaxgrasp.programs.enable`):
    call once at the top of a notebook or robot process; returns the cache folder. ``path``:
    the folder (default: ``$JAXGRASP_CACHE_DIR``, else ``$XDG_CACHE_HOME/jaxgrasp``, else
    ``~/.cache/jaxgrasp``)."""
    from . import programs

    return programs.enable(path)

__all__ = [
    "evaluate", "Planner", "PlanResult", "enable_cache", "best", "top_k", "best_per_gripper",
    "Candidates", "Grasp", "Gripper", "ObjectCloud", "Obstacles", "Reason", "Search", "bucket_size",
    "ConfigError", "InputError", "JaxgraspError", "OutOfViewError", "PerceptionError", "SimulationError",
]
