"""Shared test setup: float64 and two CPU devices, short schemes, and the CLI as a subprocess."""

import math
import subprocess
import sys

import jax
import pytest

# Entry point: float64 is switched on here, never as an import side effect of aligncore.
jax.config.update("jax_enable_x64", True)
# Two emulated CPU devices, so sharding across devices is tested on any machine.
jax.config.update("jax_num_cpu_devices", 2)

from aligncore.physics import scheme  # noqa: E402

#: 30 s: dwell, half a turn, dwell (Monte Carlo and bad-input tests).
SHORT_SCHEME = scheme.Scheme("short", [scheme.Dwell(10.0), scheme.Rotate("z", math.pi, 5.0), scheme.Dwell(15.0)])
#: 120 s two-position with a 40 s first dwell (coarse alignment over 30 s fits in it).
LOG_SCHEME = scheme.Scheme("short", [scheme.Dwell(40.0), scheme.Rotate("z", math.pi, 10.0), scheme.Dwell(70.0)])


def run_cli(args, cwd, module="aligncore.cli", timeout=600, **kw):
    """``python -m <module> args...`` in ``cwd``; the CompletedProcess with text stdout and stderr."""
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout, **kw)


@pytest.fixture
def short_scheme():
    return SHORT_SCHEME


@pytest.fixture
def log_scheme():
    return LOG_SCHEME
