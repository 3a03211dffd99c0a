"""FilterConfig.model_rate="step": the error model formed once per filter step, in both covariance modes.

The per-run mode (ins._step_rate_model) and the shared one (riccati.step_intervals) form the same
interval: summed increments, attitude at the step's middle, kalman.whole_step. Fed the nominal
signals, a run's own P must then be the shared P, to 1e-10 where the strapdown integrates them
exactly (a turntable at rest) and to the strapdown's own error while it turns.
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import scipy.linalg  # noqa: E402

from aligncore import filter as kf  # noqa: E402
from aligncore.filter import ins as ins_mod  # noqa: E402
from aligncore.filter import kalman, riccati  # noqa: E402
from aligncore.physics import earth, frames, scheme  # noqa: E402
from aligncore.physics import sensor_errors as se  # noqa: E402

SITE = earth.site()
EVERY_BLOCK = kf.FilterConfig(
    gyro_sf_axes="xyz", gyro_misalignment=True, gyro_markov=True, accel_sf=True, accel_misalignment=True
)


def _assert_cov_close(a, b, tol):
    """Every entry of covariance a within tol of b's, against sqrt(b_ii b_jj)."""
    a, b = np.asarray(a), np.asarray(b)
    d = np.sqrt(np.abs(np.diag(b)))
    scale = np.outer(d, d)
    assert np.all(a[scale == 0] == b[scale == 0])
    assert float(np.max(np.abs(a - b)[scale > 0] / scale[scale > 0])) <= tol


@pytest.mark.parametrize("fcfg", [kf.THIRTEEN_STATE, EVERY_BLOCK], ids=["13", "33"])
def test_whole_step_is_the_exponential_and_the_trapezoid_in_both_layouts(fcfg):
    """Mid-turn on the rotation scheme, T = 0.1 s: Phi = expm(F T) to rounding; Q = (Phi Qc Phi^T + Qc) T / 2; fused = dense."""
    setup = kf.make_setup(scheme.preset("rotation", 60.0), se.preset("paper"))
    cfg = kf.RunConfig(filter=fcfg._replace(model_rate="step"), time_s=60.0)
    c, dth, dv, T = riccati.step_intervals(setup.truth, cfg).interval(jnp.asarray(150))
    F, Q = kf.model.sample_model(fcfg, setup.tuning.spec, SITE, c, dth, dv, T)
    dense = kalman.whole_step(F, Q, T)
    E = scipy.linalg.expm(np.asarray(F) * T)
    assert float(np.max(np.abs(np.asarray(dense.phi) - E))) < 1e-15
    _assert_cov_close(dense.q, 0.5 * T * (E @ np.asarray(Q) @ E.T + np.asarray(Q)), 1e-12)
    rows = kf.states.dynamic_rows(fcfg)
    fused = kalman.whole_step(F, Q, T, rows)
    idx = np.concatenate([np.arange(s, e) for s, e in rows])
    np.testing.assert_allclose(fused.phi, np.asarray(dense.phi)[idx], rtol=1e-14, atol=1e-18)
    _assert_cov_close(fused.q, np.asarray(dense.q)[np.ix_(idx, idx)], 1e-13)
    assert np.all(np.asarray(dense.q)[np.setdiff1d(np.arange(len(dense.q)), idx)] == 0)


def test_first_half_increment_is_exact_for_a_rate_linear_in_time():
    dt, a, b = 0.01, jnp.array([0.1, -0.2, 0.3]), jnp.array([2.0, 0.5, -1.0])  # w(t) = a + b t, rad/s and rad/s^2
    inc = lambda t0: dt * (a + b * (t0 + 0.5 * dt))  # noqa: E731  the increment over [t0, t0 + dt]
    half = 0.5 * dt * (a + b * (1.0 + 0.25 * dt))  # over [1, 1 + dt/2]
    np.testing.assert_allclose(ins_mod.first_half_increment(inc(1.0 - dt), inc(1.0), inc(1.0 + dt)), half, rtol=1e-12)
    np.testing.assert_allclose(ins_mod.first_half_increment(inc(1.0 - dt), inc(1.0)), half, rtol=1e-12)
    assert float(jnp.max(jnp.abs(0.5 * inc(1.0) - half))) > 1e-6  # what the plain half leaves


def _per_run_and_shared(name, time_s, update_hz, model_rate):
    """sigma (R, n) of one per-run filter and of the shared pass, the runs fed the nominal signals from the true start."""
    setup = kf.make_setup(scheme.preset(name, time_s), se.preset("ideal"), filter_spec=se.preset("paper"), phi0_rad=jnp.zeros(3))
    fcfg = kf.FilterConfig(update_hz=update_hz, model_rate=model_rate)
    cfg = kf.RunConfig(filter=fcfg, time_s=time_s, noise="per-sample")
    shared = kf.nominal_covariance(setup, cfg).sigma
    own = kf.align(setup, jax.random.PRNGKey(0), cfg._replace(filter=fcfg._replace(covariance="computed"))).sigma
    return np.asarray(own), np.asarray(shared)


# A turntable at rest: the strapdown integrates the nominal signals to 2e-14 rad, so P agrees to 1e-10
# (sigma to 5e-11). While it turns, the INS attitude the per-run F reads is the strapdown's, off the
# truth by up to 1.3e-9 rad (the coning of the earth rate with the table rate): sigma agrees to 5e-10 at
# 10 Hz and 20 Hz (the middle inside a sample), against 3e-3 with model_rate="sample", whose per-run
# F reads each sample's start and the shared one its middle.
@pytest.mark.parametrize(
    "name,update_hz,tol",
    [
        ("static", 10.0, 5e-11),
        ("three-position", 20.0, 2e-9),
        pytest.param("three-position", 10.0, 2e-9, marks=pytest.mark.slow),
        pytest.param("rotation", 10.0, 2e-9, marks=pytest.mark.slow),
    ],
)
def test_per_run_step_model_equals_the_shared_one_on_the_nominal_signals(name, update_hz, tol):
    own, shared = _per_run_and_shared(name, 60.0, update_hz, "step")
    rel = np.abs(own - shared) / shared
    assert float(rel.max()) < tol, float(rel.max())


def test_step_model_serves_the_consider_covariance():
    """The consider pass takes the step model too, in both modes: the consider sigma agrees as the filter's own."""
    setup = kf.make_setup(
        scheme.preset("three-position", 60.0), se.preset("ideal"), filter_spec=se.preset("paper"), phi0_rad=jnp.zeros(3)
    )
    fcfg = kf.FilterConfig(model_rate="step", consider=True)
    cfg = kf.RunConfig(filter=fcfg, time_s=60.0, noise="per-sample")
    shared = np.asarray(kf.nominal_covariance(setup, cfg).sigma)
    own = np.asarray(kf.align(setup, jax.random.PRNGKey(0), cfg._replace(filter=fcfg._replace(covariance="computed"))).sigma)
    assert float(np.max(np.abs(own - shared) / shared)) < 2e-9


def test_open_loop_step_model_follows_the_per_sample_one_from_a_degree_start():
    """The open loop relinearises F once per step about its estimate: from the paper's 0.5/0.5/1 deg start
    (where the linear F is 179" off), it ends where the per-sample relinearisation ends, and so does its sigma.

    Measured: the azimuth 0.40" apart (1.5e-3 of its 273" sigma at 60 s), the level 6e-4", every sigma
    3.6e-5 relative; the closed loop's two models differ as much (0.42", 4.4e-5)."""
    setup = kf.make_setup(scheme.preset("two-position", 60.0), se.preset("paper"))
    out = {}
    for rate in ("sample", "step"):
        cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed", closed_loop=False, model_rate=rate), time_s=60.0)
        r = kf.align(setup, jax.random.PRNGKey(0), cfg)
        out[rate] = np.asarray(r.record.phi_rad)[-1], np.asarray(r.sigma)[-1]
    (e_sample, s_sample), (e_step, s_step) = out["sample"], out["step"]
    assert np.all(np.abs(e_step - e_sample) < 5e-3 * s_sample[:3]), (e_step, e_sample, s_sample[:3])
    assert float(np.max(np.abs(s_step - s_sample) / s_sample)) < 1e-4, (s_step, s_sample)


def test_mid_sample_attitude_is_half_a_sample_of_the_strapdown():
    c = frames.euler_to_dcm(jnp.array([0.1, -0.2, 0.9]))
    dth = jnp.array([1e-3, -2e-4, 3e-3])
    half = ins_mod.mid_sample_attitude(c, 0.5 * dth, SITE, 0.01)
    full = ins_mod.mid_sample_attitude(half, 0.5 * dth, SITE, 0.01)
    w = earth.earth_rate_n(SITE.lat_rad)
    expect = frames.rotvec_to_dcm(-0.01 * w) @ c @ frames.rotvec_to_dcm(dth)
    np.testing.assert_allclose(full, expect, atol=1e-15)
