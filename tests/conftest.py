"""Shared test setup: float64 and two CPU devices; fixtures of the shared pieces in ``support``."""

import os
from pathlib import Path

import jax
import pytest

from aligncore.cli import compile_cache

# JAX's persistent compilation cache for the tests and their CLI subprocesses: kept in the
# checkout's pytest cache between runs (a rerun reads back what the last one compiled; three
# quarters of a cold run is compiling), never the user's own. `pytest --cache-clear` empties it,
# ALIGNCORE_CACHE_DIR points it elsewhere, ALIGNCORE_NO_CACHE=1 turns it off.
if not os.environ.get(compile_cache.CACHE_DIR_ENV):
    os.environ[compile_cache.CACHE_DIR_ENV] = str(Path(__file__).resolve().parents[1] / ".pytest_cache" / "d" / "aligncore")
compile_cache.enable()

# Entry point: float64 is switched on here, never as an import side effect of aligncore.
jax.config.update("jax_enable_x64", True)
# Two emulated CPU devices, so sharding across devices is tested on any machine.
jax.config.update("jax_num_cpu_devices", 2)

import support  # noqa: E402


def pytest_xdist_auto_num_workers(config):
    """``-n auto`` (the default): one worker per usable core, at most 8 (each holds its own JAX, about 1 GB)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return min(cores, 8)


@pytest.fixture
def short_scheme():
    """The 30 s scheme of :data:`support.SHORT_SCHEME`."""
    return support.SHORT_SCHEME


@pytest.fixture
def log_scheme():
    """The 120 s scheme of :data:`support.LOG_SCHEME`."""
    return support.LOG_SCHEME


@pytest.fixture
def cli():
    """:func:`support.run_cli`: the CLI as a subprocess."""
    return support.run_cli
