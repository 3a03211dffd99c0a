"""Watchdog: the per-run covariance mode in one large chunk on two devices finishes.

Its batched LAPACK calls (the health check's dsyevd, a batched dtrsm) once deadlocked
XLA:CPU's thread pool from about 100 runs per chunk on one device and 32 on two emulated
devices (jaxlib's ParallelBatchMap: both pool threads waiting for sub-tasks queued behind
them); montecarlo kept the mode at 64 runs on one device. The Kalman step is now written out
(aligncore.filter.kalman's fused form), so a run holds no custom call and nothing can block.
The chunk runs through ``montecarlo.run_chunk``, 512 runs on each device, in a subprocess so
that a hang fails the test at its timeout instead of holding the suite.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: Seconds the study may take; measured about 130 s on this 2-core machine shared with other
#: jobs (2026-12-23), most of it the computation itself. A deadlock never finishes.
BOUND_S = 900

CODE = """
import jax
import numpy as np
jax.config.update('jax_enable_x64', True)
assert len(jax.devices()) == 2, jax.devices()
from aligncore import filter as kf
from aligncore.physics import scheme, sensor_errors as se
from aligncore.studies import montecarlo as mc
setup = kf.make_setup(scheme.preset('two-position', 120.0), se.preset('paper'))
cfg = kf.RunConfig(filter=kf.FilterConfig(covariance='computed'), time_s=120.0)
out = mc.run_chunk(setup, cfg, None, 0, np.arange(1024), n_devices=2)  # one chunk, split over both devices
print('runs', out['phi'].shape[0], 'positive', bool((out['health_min_pivot'] > 0).all()))
"""


@pytest.mark.slow
def test_per_run_covariance_1024_runs_in_one_chunk_on_two_devices_finishes():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", PYTHONPATH=str(ROOT), JAX_PLATFORMS="cpu")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=BOUND_S, env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "runs 1024 positive True" in r.stdout, (r.stdout, r.stderr[-2000:])
    print(f"1,024 runs x 120 s, per-run covariance, one chunk on two devices: {time.perf_counter() - t0:.0f} s")
