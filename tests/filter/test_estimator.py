"""The estimator on data it did not tune itself to: no heading bias from the start's tilt,
no dependence on the update rate, an open loop that holds from a degree-level start.

Logs are error-free (an ideal IMU), so the true final attitude error is what the filter
leaves of its 0.5/0.5/1 deg start; velocity noise is information-equivalent across update
rates, sigma_R(f) = 0.01 m/s * sqrt(f / 1 Hz) (a real base's convention).
"""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import filter as kf
from aligncore import units
from aligncore.physics import earth, frames, scheme, signals
from aligncore.physics import sensor_errors as se
from aligncore.studies import montecarlo as mc
from aligncore.studies import statistics

SITE = earth.site()
PAPER = se.preset("paper")
KEY = jax.random.PRNGKey(0)
ARCSEC = units.rad_to_arcsec
START_DEG = kf.PAPER_INITIAL_ATTITUDE_ERROR_DEG


@functools.lru_cache(maxsize=None)
def aligncore_log(name, truth="ideal"):
    """(dtheta, dv, start attitude, true final attitude) of an aligncore-generated 600 s log."""
    setup = kf.make_setup(scheme.preset(name), se.preset(truth), filter_spec=PAPER)
    dth, dv = kf.measurements(setup, KEY, kf.RunConfig())
    prof, c_n_b = setup.truth.profile, setup.truth.c_n_b
    c0 = frames.apply_attitude_error(signals.true_c_n_p(prof, c_n_b, 0.0), setup.phi0_rad)
    return dth, dv, c0, signals.true_c_n_p(prof, c_n_b, 600.0)


def final_error_arcsec(log, update_hz, closed_loop=True, velocity_noise_1hz=0.01, specific_force="gravity"):
    dth, dv, c0, c_end = log
    tuning = kf.make_tuning(PAPER, velocity_noise_mps=velocity_noise_1hz * math.sqrt(update_hz))
    fcfg = kf.FilterConfig(
        gyro_sf_axes="", update_hz=update_hz, covariance="computed", closed_loop=closed_loop, specific_force=specific_force
    )
    res = kf.align_increments(dth, dv, c0, SITE, tuning, kf.RunConfig(filter=fcfg))
    return ARCSEC(np.asarray(frames.attitude_error(c_end, res.c_n_p[-1])))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["static", "two-position"])
def test_no_heading_bias_from_the_start_tilt_at_1_and_10_hz(name):
    """Before the still-base F: +7.1/+3.0" (static) and +17.3/+7.3" (two-position) at 1/10 Hz."""
    log = aligncore_log(name)
    for hz in (1.0, 10.0):
        phi = final_error_arcsec(log, hz)
        assert abs(phi[2]) < 1.0, (hz, phi)
        assert np.all(np.abs(phi[:2]) < 0.1), (hz, phi)


def test_the_measured_specific_force_form_shows_the_bias_it_had():
    """Keeps the regression honest: the old measured-f form with the old 1 mm/s P0 velocity
    reproduces the rate-dependent heading bias that the still-base form removes."""
    dth, dv, c0, c_end = aligncore_log("two-position")
    tuning = kf.make_tuning(PAPER, velocity_noise_mps=0.01, initial_velocity_sigma_mps=0.01)
    tuning = tuning._replace(initial_velocity_sigma_mps=jnp.full(3, 1e-3))  # below R: make_tuning refuses it
    fcfg = kf.FilterConfig(gyro_sf_axes="", update_hz=1.0, covariance="computed", specific_force="measured")
    res = kf.align_increments(dth, dv, c0, SITE, tuning, kf.RunConfig(filter=fcfg))
    assert ARCSEC(float(frames.attitude_error(c_end, res.c_n_p[-1])[2])) > 10.0
    with pytest.raises(
        ValueError, match=r"filter.initial_velocity_sigma_mps\[0\]: 0.001 m/s is below the per-update velocity noise 0.01"
    ):
        kf.make_tuning(PAPER, velocity_noise_mps=0.01, initial_velocity_sigma_mps=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["static", "two-position", "three-position"])
def test_update_rate_does_not_move_the_attitude(name):
    """1, 2, 5, 10, 50, 100 Hz with information-equivalent R: heading within 0.5", level
    within 0.05" (measured spread 0.000" static, 0.000" two-position, after the fix)."""
    log = aligncore_log(name)
    phis = np.array([final_error_arcsec(log, hz) for hz in (1.0, 2.0, 5.0, 10.0, 50.0, 100.0)])
    assert np.ptp(phis[:, 2]) < 0.5, phis
    assert np.all(np.ptp(phis[:, :2], axis=0) < 0.05), phis


@pytest.mark.slow
def test_error_rates_linearise_to_the_filter_model():
    """The exact error dynamics of the open loop and the filter's F (derived separately)
    agree at zero error, for every state block and both specific-force forms."""
    site = earth.site()
    c = frames.euler_to_dcm(jnp.array([0.01, 0.02, 0.3]))
    w, f = jnp.array([1e-5, 4e-5, 0.6]), c.T @ jnp.array([0.0, 0.05, 9.79])
    full = kf.FilterConfig(gyro_sf_axes="xyz", gyro_misalignment=True, gyro_markov=True, accel_sf=True, accel_misalignment=True)
    for cfg in (full, full._replace(specific_force="measured")):
        F, _ = kf.model.continuous_model(cfg, PAPER, c, w, f, site.lat_rad, site.height_m)
        J = jax.jacfwd(lambda x: kf.model.error_rates(cfg, PAPER, x, c, w, f, site))(jnp.zeros(kf.n_states(cfg)))
        np.testing.assert_allclose(J, F, rtol=0, atol=1e-13)


def test_error_rates_are_the_strapdown_error_at_one_degree():
    """The open loop's model against the nonlinear strapdown itself: an INS started 1 deg
    off on an error-free still log; its velocity error after 20 s against the integral of
    ``error_rates`` from the same start (the linear model is off by the |phi|^2 terms)."""
    dth, dv, _, _ = aligncore_log("static")
    c_true = signals.true_c_n_p(scheme.to_profile(scheme.preset("static")), jnp.eye(3), 0.0)
    phi0 = jnp.radians(jnp.array([0.5, 0.5, 1.0]))
    from aligncore.physics import strapdown

    n = 2000
    cfg = kf.FilterConfig(gyro_sf_axes="")

    def step(carry, ys):
        nav, x = carry
        a, b = ys
        c_ins = strapdown.c_n_p(nav)
        x = x + kf.model.error_rates(cfg, PAPER, x, c_ins, a / 0.01, b / 0.01, SITE) * 0.01
        return (strapdown.step(strapdown.StrapdownConfig(), nav, a, b, 0.01, SITE), x), None

    x0 = jnp.zeros(kf.n_states(cfg)).at[0:3].set(phi0)
    nav0 = strapdown.init(frames.apply_attitude_error(c_true, phi0), SITE)
    (nav, x), _ = jax.lax.scan(step, (nav0, x0), (dth[:n], dv[:n]))
    v_ins = np.asarray(nav.v_n_mps)
    assert np.max(np.abs(v_ins)) > 1.0  # 20 s of an uncorrected 0.5 deg tilt
    np.testing.assert_allclose(np.asarray(x[3:6]), v_ins, rtol=0, atol=2e-4 * np.max(np.abs(v_ins)))
    phi_true = frames.attitude_error(
        signals.true_c_n_p(scheme.to_profile(scheme.preset("static")), jnp.eye(3), 20.0), strapdown.c_n_p(nav)
    )
    assert ARCSEC(float(jnp.max(jnp.abs(x[0:3] - phi_true)))) < 0.01


@pytest.mark.slow
def test_open_loop_holds_from_a_one_degree_start():
    """Open loop (INS never corrected, extended filter relinearised about its estimate) and
    closed loop agree on the same error-free log from the paper's 0.5/0.5/1 deg start; the
    linear open loop was 179" off there."""
    log = aligncore_log("two-position")
    closed = final_error_arcsec(log, 10.0, velocity_noise_1hz=1e-4 / math.sqrt(10.0))
    open_ = final_error_arcsec(log, 10.0, closed_loop=False, velocity_noise_1hz=1e-4 / math.sqrt(10.0))
    assert abs(open_[2] - closed[2]) < 1.0, (open_, closed)
    assert np.all(np.abs(open_[:2] - closed[:2]) < 0.1), (open_, closed)


def test_open_loop_with_the_nominal_covariance_refuses_a_degree_start():
    setup = kf.make_setup(scheme.preset("two-position"), PAPER)
    cfg = kf.RunConfig(filter=kf.FilterConfig(closed_loop=False))
    with pytest.raises(
        ValueError,
        match="phi0_deg: an open-loop filter with the nominal covariance holds for start errors up to 0.05 deg, got 1 deg",
    ):
        kf.align(setup, KEY, cfg)
    with pytest.raises(ValueError, match="phi0_deg"):
        mc.simulate(setup, cfg, 10)


@pytest.mark.slow
def test_computed_covariance_monte_carlo_has_no_heading_bias():
    """100 two-position runs with per-run covariance at 1 Hz updates (where the old bias was
    largest: +16.8" over 50 runs): the mean final phi_U lies within its 95 % interval of 0
    (+-3.6" at 100 runs: the old bias is 9 of its standard errors)."""
    setup = kf.make_setup(scheme.preset("two-position"), PAPER)
    cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed", update_hz=1.0))
    stats = mc.simulate(setup, cfg, 100, seed=3)
    phi_u = ARCSEC(stats.final["phi"][:, 2])
    m, lo, hi = statistics.mean_ci(phi_u)
    assert lo < 0.0 < hi, (m, lo, hi)
    assert 10.0 < np.std(phi_u) < 30.0


@functools.lru_cache(maxsize=None)
def swaying_log(sigma_mps=3e-3):
    """300 s three-position log of the paper IMU on a base whose velocity is white with
    sigma ``sigma_mps`` per 100 Hz sample (what a velocity measurement of any rate then sees)."""
    from aligncore.io import logs

    setup = kf.make_setup(scheme.preset("three-position"), PAPER)
    n = 30000
    dth, dv = kf.measurements(setup, KEY, kf.RunConfig(time_s=n / 100.0))
    prof, c_n_b = setup.truth.profile, setup.truth.c_n_b
    t = np.arange(1, n + 1) * 0.01
    v_base = np.random.default_rng(1).normal(size=(n + 1, 3)) * sigma_mps
    c = np.asarray(signals.true_c_n_p(prof, c_n_b, jnp.asarray(t)))
    dv_sway = np.einsum("kji,kj->ki", c, np.diff(v_base, axis=0))
    log = logs.ImuLog(t, np.asarray(dth), np.asarray(dv) + dv_sway, None, 0.01, 0.0)
    c0 = frames.apply_attitude_error(signals.true_c_n_p(prof, c_n_b, 0.0), setup.phi0_rad)
    return log, np.asarray(frames.dcm_to_euler(c0)), signals.true_c_n_p(prof, c_n_b, 300.0)


@pytest.mark.slow
def test_auto_tuning_finds_the_base_motion_and_the_nis_flags_the_default():
    """Measured (10 Hz): the default 1e-4 m/s gives NIS 2.5e3 and a heading 294" off with a
    31" sigma; auto tuning finds 3.1e-3 m/s in two passes (NIS 2.8) and ends 52" off with a
    42" sigma."""
    log, euler0, c_end = swaying_log()
    cfg = kf.RunConfig(filter=kf.FilterConfig(update_hz=10.0))
    tuning = kf.make_tuning(PAPER)
    given = kf.align_recorded(log, SITE, tuning, cfg, initial_euler_rad=euler0)
    verdict = kf.assess(given.nis, given.innovation_mps, given.t_s, kf.auto_tuning.AUTO_TUNING_SETTLE_S, given.passes)
    assert verdict.mean_nis > 100.0 and not verdict.consistent and verdict.cause == "white"
    assert "above its 99.9 % band" in verdict.reasons[0]
    err = ARCSEC(float(frames.attitude_error(c_end, given.c_n_p[-1])[2]))
    assert abs(err) > 5.0 * ARCSEC(float(given.sigma[-1, 2]))
    res, tuned, auto = kf.align_recorded_auto(log, SITE, tuning, cfg, initial_euler_rad=euler0)
    assert auto.converged
    np.testing.assert_allclose(np.asarray(tuned.velocity_noise_mps), 3e-3, rtol=0.15)
    assert kf.assess(res.nis, res.innovation_mps, res.t_s, kf.auto_tuning.AUTO_TUNING_SETTLE_S, res.passes, auto).consistent
    err = ARCSEC(float(frames.attitude_error(c_end, res.c_n_p[-1])[2]))
    assert abs(err) < 3.0 * ARCSEC(float(res.sigma[-1, 2]))


@pytest.mark.slow
def test_auto_tuning_on_an_exact_log_stays_at_its_floor():
    dth, dv, c0, c_end = aligncore_log("two-position")
    from aligncore.io import logs

    log = logs.ImuLog(np.arange(1, dth.shape[0] + 1) * 0.01, np.asarray(dth), np.asarray(dv), None, 0.01, 0.0)
    cfg = kf.RunConfig(filter=kf.FilterConfig(update_hz=10.0))
    res, tuned, auto = kf.align_recorded_auto(
        log, SITE, kf.make_tuning(PAPER), cfg, initial_euler_rad=np.asarray(frames.dcm_to_euler(c0))
    )
    assert np.all(np.asarray(tuned.velocity_noise_mps) < 1e-4)
    assert abs(ARCSEC(float(frames.attitude_error(c_end, res.c_n_p[-1])[2]))) < 1.0
