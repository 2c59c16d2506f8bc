"""Shared fixtures. Tests that need float64 use ``jax.enable_x64(True)`` locally (the rest of the
suite runs in the library's default float32)."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")
# The CLI's main() asks for one XLA host device per core unless XLA_FLAGS says otherwise; tests
# call main() in this process and start notebook kernels, so pin the default of one device here
# (tests/test_sharding.py runs the several-device path in its own subprocess).
if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=1").strip()

# Convex decompositions of mesh files are cached per user; the tests keep theirs in a folder of
# their own so that they neither read nor write the user's cache.
if "JAXGRASP_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["JAXGRASP_CACHE_DIR"] = tempfile.mkdtemp(prefix="jaxgrasp-test-cache-")


# One persistent XLA compilation cache for the whole run, shared by the pytest-xdist workers
# (the folder is chosen once, by the first process, and inherited through the environment):
# jax.clear_caches() after each module (below) and the workers' separate processes would
# otherwise compile the same kernels again in every module that uses them. Only compiles of
# at least XLA_CACHE_MIN_S are kept. Results do not change (a loaded executable is the compiled
# one); tests that count traces (jaxgrasp.sweep.count_compiles) see the same counts, and
# processes the tests start (fresh-process latency, notebooks) do not use it.
_OWN_XLA_CACHE = "JAXGRASP_TEST_XLA_CACHE" not in os.environ  # this process made it: removes it at the end
if _OWN_XLA_CACHE:
    import tempfile

    os.environ["JAXGRASP_TEST_XLA_CACHE"] = tempfile.mkdtemp(prefix="jaxgrasp-test-xla-")
XLA_CACHE = os.environ["JAXGRASP_TEST_XLA_CACHE"]
XLA_CACHE_MIN_S = 0.5


def _suite_xla_cache() -> None:
    """Point jax's persistent compilation cache at the run's folder (again: a test of
    jaxgrasp.programs may have moved or switched it off)."""
    import jax

    from jaxgrasp import programs

    if jax.config.jax_compilation_cache_dir != XLA_CACHE:
        programs.xla_cache(XLA_CACHE, min_compile_s=XLA_CACHE_MIN_S)


_suite_xla_cache()

import pytest  # noqa: E402

MAX_WORKERS = 4
"""Test processes of ``-n auto`` (pyproject's addopts): one per core, at most this many (each
holds its own compiled programs, about 1-2 GB)."""


FIRST = ("test_mjx.py",)
"""Test files started before all others (the suite's longest: MJX compiles for minutes)."""


def pytest_collection_modifyitems(config, items):
    """The longest files first, so that parallel workers do not end on one of them: the files of
    :data:`FIRST`, then those holding a ``slow`` (physics) test, then the rest, each file's tests
    together and in their order (a stable sort; pytest-xdist's ``--dist loadfile`` hands out
    whole files in this order)."""
    slow = {item.path for item in items if item.get_closest_marker("slow")}
    rank = lambda item: 0 if item.path.name in FIRST else 1 if item.path in slow else 2
    items.sort(key=rank)


def pytest_unconfigure(config):
    """The run's XLA cache folder goes with the process that made it (the workers inherit it)."""
    if _OWN_XLA_CACHE:
        import shutil

        shutil.rmtree(XLA_CACHE, ignore_errors=True)


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one pytest-xdist worker per core (2 on the 2-core CI machine, whose physics
    and XLA compiles are single-threaded), at most :data:`MAX_WORKERS`."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, MAX_WORKERS))


@pytest.fixture(autouse=True)
def _program_cache_off_after_each_test():
    """The CLI's main() turns the exported-program cache on for its process (jaxgrasp.programs);
    tests call main() in this process, so it is turned off again after each test (tests that
    count compiles of the jitted kernel see its plain calls), and the run's XLA cache is put
    back."""
    yield
    from jaxgrasp import programs

    programs.disable()
    _suite_xla_cache()


@pytest.fixture(autouse=True, scope="module")
def _free_compiled_programs_after_each_module():
    """Drop jax's in-memory compiled programs after each test module: the suite compiles several
    hundred kernels of different shapes in one process, and keeping them all grows it by GBs."""
    yield
    import jax

    jax.clear_caches()
