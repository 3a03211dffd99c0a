"""aligncore's 12-state alignment against pyins's answers on the cross-check fixtures (no pyins needed).

    .venv/bin/python -m pytest tests/filter/test_crosscheck_pyins.py [-m "slow or not slow"]

Reads ``tests/data/crosscheck_logs_*.npz``
(logs made by pyins) and ``tests/data/crosscheck_answers.npz`` (pyins's final attitude errors
per log and update rate, and one aligncore-made log), aligns each log with aligncore at the
fixture's tuning and compares the final attitude error phi (E, N, U) at 600 s.

``pyins_zero`` (pyins's filter with its NedVelocity linearised at the true zero velocity,
the same measurement model as aligncore's) agrees to 0.0023" in level and 0.0042" in
heading when the fixture was made; the test allows 0.01" and 0.02". ``pyins_ned`` (pyins's
stock NedVelocity, ``H[:, PHI] = [v_ins x]``) differs by up to 0.9" in heading at 1 Hz from
that linearisation (benchmarks/crosscheck/README.md); it is held to the cross-check's aim
(0.1" level, 1" heading) at 10 Hz.
"""

import json
import math
from functools import lru_cache
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from aligncore import filter as kf  # noqa: E402
from aligncore import units  # noqa: E402
from aligncore.physics import earth, frames, sensor_errors  # noqa: E402


def _root():
    p = Path(__file__).resolve()
    while not (p / "pyproject.toml").exists():
        p = p.parent
    return p


DATA = _root() / "tests" / "data"
ANSWERS = DATA / "crosscheck_answers.npz"
LOG_FILES = ("crosscheck_logs_errorfree.npz", "crosscheck_logs_errors.npz", "crosscheck_answers.npz")

MATCHED_LEVEL_ARCSEC, MATCHED_HEADING_ARCSEC = 0.01, 0.02
AIM_LEVEL_ARCSEC, AIM_HEADING_ARCSEC = 0.1, 1.0


@lru_cache(maxsize=None)
def _answers():
    d = np.load(ANSWERS)
    meta = json.loads(str(d["meta_json"]))["answers"]
    return {k: d[k] for k in d.files}, meta


@lru_cache(maxsize=None)
def _log(case):
    for name in LOG_FILES:
        d = np.load(DATA / name)
        if f"{case}_dtheta_rad" in d.files:
            site = json.loads(str(d["meta_json"]))["site"]
            return d[f"{case}_dtheta_rad"], d[f"{case}_dv_mps"], d[f"{case}_c_n_p_truth"], site
    raise KeyError(case)


@lru_cache(maxsize=None)
def _aligncore(case, rate_hz):
    """(phi E N U arcsec, sigma pitch roll yaw arcsec) of aligncore's final estimate."""
    _, meta = _answers()
    t = meta["tuning"]
    assert t["velocity_noise_mps"] == "0.01 * sqrt(rate_hz)"
    dth, dv, c_truth, s = _log(case)
    spec = sensor_errors.make_spec(**t["spec_edge"])
    tuning = kf.make_tuning(
        spec,
        initial_attitude_sigma_deg=t["initial_attitude_sigma_deg"],
        initial_velocity_sigma_mps=t["initial_velocity_sigma_mps"],
        velocity_noise_mps=0.01 * math.sqrt(rate_hz),
    )
    cfg = kf.RunConfig(
        filter=kf.FilterConfig(
            gyro_sf_axes="", update_hz=rate_hz, covariance="computed", specific_force="gravity", closed_loop=True
        ),
        fs_hz=100.0,
    )
    c0 = frames.apply_attitude_error(jnp.asarray(c_truth[0]), jnp.radians(jnp.asarray(t["phi0_enu_deg"], jnp.float64)))
    site = earth.site(s["lat_deg"], s["lon_deg"], s["height_m"])
    res = kf.align_increments(jnp.asarray(dth), jnp.asarray(dv), c0, site, tuning, cfg)
    assert abs(float(res.t_s[-1]) - 600.0) < 1e-9
    phi = units.rad_to_arcsec(np.asarray(frames.attitude_error(jnp.asarray(c_truth[-1]), res.c_n_p[-1])))
    return phi, units.rad_to_arcsec(np.asarray(res.euler_sigma_rad[-1]))


def _pyins(who, case, rate_hz):
    arrays, _ = _answers()
    i = int(np.flatnonzero(arrays["rates_hz"] == rate_hz)[0])
    return arrays[f"{who}__{case}__phi_enu_arcsec"][i], arrays[f"{who}__{case}__sigma_pitch_roll_yaw_arcsec"][i]


CASES = ("static", "two_position", "three_position", "aligncore_two_position")
RATES = (1.0, pytest.param(2.0, marks=pytest.mark.slow), pytest.param(5.0, marks=pytest.mark.slow), 10.0)


@pytest.mark.slow
@pytest.mark.parametrize("rate_hz", RATES)
@pytest.mark.parametrize("case", CASES)
def test_final_attitude_matches_pyins_with_the_same_measurement_model(case, rate_hz):
    phi, sigma = _aligncore(case, rate_hz)
    phi_py, sigma_py = _pyins("pyins_zero", case, rate_hz)
    d = phi - phi_py
    assert abs(d[0]) <= MATCHED_LEVEL_ARCSEC and abs(d[1]) <= MATCHED_LEVEL_ARCSEC, (phi, phi_py)
    assert abs(d[2]) <= MATCHED_HEADING_ARCSEC, (phi, phi_py)
    # the filters' own sigma (same P0, Q, R, F) agree as well
    np.testing.assert_allclose(sigma, sigma_py, atol=0.01)


@pytest.mark.parametrize("case", CASES)
def test_final_attitude_is_within_the_aim_of_stock_pyins_at_10_hz(case):
    phi, _ = _aligncore(case, 10.0)
    phi_py, _ = _pyins("pyins_ned", case, 10.0)
    d = phi - phi_py
    assert abs(d[0]) <= AIM_LEVEL_ARCSEC and abs(d[1]) <= AIM_LEVEL_ARCSEC and abs(d[2]) <= AIM_HEADING_ARCSEC, (phi, phi_py)


@pytest.mark.slow
def test_update_rate_does_not_move_the_attitude_on_a_pyins_log():
    """The update-rate sweep of tests/filter/test_estimator.py on a log aligncore did not make
    (pyins's turntable, two-position): 1 to 100 Hz with information-equivalent R."""
    dth, dv, c_truth, s = _log("two_position")
    _, meta = _answers()
    t = meta["tuning"]
    spec = sensor_errors.make_spec(**t["spec_edge"])
    site = earth.site(s["lat_deg"], s["lon_deg"], s["height_m"])
    c0 = frames.apply_attitude_error(jnp.asarray(c_truth[0]), jnp.radians(jnp.asarray(t["phi0_enu_deg"], jnp.float64)))
    phis = []
    for hz in (1.0, 2.0, 5.0, 10.0, 50.0, 100.0):
        tuning = kf.make_tuning(
            spec, initial_attitude_sigma_deg=t["initial_attitude_sigma_deg"], velocity_noise_mps=0.01 * math.sqrt(hz)
        )
        cfg = kf.RunConfig(filter=kf.FilterConfig(gyro_sf_axes="", update_hz=hz, covariance="computed"), fs_hz=100.0)
        res = kf.align_increments(jnp.asarray(dth), jnp.asarray(dv), c0, site, tuning, cfg)
        phis.append(units.rad_to_arcsec(np.asarray(frames.attitude_error(jnp.asarray(c_truth[-1]), res.c_n_p[-1]))))
    phis = np.array(phis)
    assert np.ptp(phis[:, 2]) < 0.5, phis
    assert np.all(np.ptp(phis[:, :2], axis=0) < 0.05), phis
    assert np.all(np.abs(phis[:, 2]) < 1.0), phis
