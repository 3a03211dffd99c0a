"""Shared test setup: float64 and two CPU devices; fixtures of the shared pieces in ``support``."""

import atexit
import os
import shutil
import tempfile

import jax
import pytest

from aligncore.cli import compile_cache

# The CLI's persistent compilation cache: one folder for the whole session (its subprocesses
# read what earlier ones compiled), never the user's own.
if not os.environ.get(compile_cache.CACHE_DIR_ENV):
    os.environ[compile_cache.CACHE_DIR_ENV] = tempfile.mkdtemp(prefix="aligncore-test-cache-")
    atexit.register(shutil.rmtree, os.environ[compile_cache.CACHE_DIR_ENV], True)

# Entry point: float64 is switched on here, never as an import side effect of aligncore.
jax.config.update("jax_enable_x64", True)
# Two emulated CPU devices, so sharding across devices is tested on any machine.
jax.config.update("jax_num_cpu_devices", 2)

import support  # noqa: E402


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
