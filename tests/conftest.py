"""Fixtures of the shared pieces in ``support`` and the worker count (the cache, float64 and devices: ../conftest.py)."""

import os

import pytest
import support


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
