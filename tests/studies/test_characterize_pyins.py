"""ac.characterize on a static log that pyins (an independent INS package) simulated with known noise.

The log (tests/data/crosscheck_allan_static.npz) is made by benchmarks/crosscheck/make_allan_log.py in
the pyins environment: white noise and a bias random walk on every axis, pyins's own error model.
"""

from pathlib import Path

import numpy as np
import pytest

import aligncore as ac
from aligncore.studies import characterize as ch

DATA = Path(__file__).resolve().parents[1] / "data" / "crosscheck_allan_static.npz"


@pytest.fixture(scope="module")
def pyins_log():
    z = np.load(DATA)
    dt = float(z["dt_s"])
    n = z["dtheta_rad"].shape[0]
    log = ac.ImuLog(np.arange(1, n + 1) * dt, z["dtheta_rad"], z["dv_mps"], None, dt, 0.0)
    return z, ch.characterize(log)


@pytest.mark.slow
def test_pyins_white_noise_and_bias_walk_come_back_within_their_intervals(pyins_log):
    z, c = pyins_log
    walks = 0
    for axis in ch.AXES:
        sensor = axis.split("_")[0]
        f = c.fits[axis]
        assert f.consistent, axis
        w, k = f.terms["white"], f.terms["rate_random_walk"]
        assert w.resolved and w.lo <= float(z[f"{sensor}_white"]) <= w.hi, (axis, w)
        assert k.lo <= float(z[f"{sensor}_walk"]) <= k.hi, (axis, k)
        walks += k.resolved
        assert not f.terms["quantization"].resolved
    # a walk may also pass for a Markov drift whose correlation time is near the longest tau: its interval then
    # reaches zero (accel_z here), and still holds the true value
    assert walks >= 5
    assert c.sources["gyro_arw_dpsh"] == "measured" and c.sources["accel_vrw_ug_rthz"] == "measured"
    assert np.allclose(np.asarray(c.spec.gyro_arw_radpsrs), [c.fits[a].terms["white"].value for a in ch.AXES[:3]], rtol=1e-12)
