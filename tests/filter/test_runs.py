"""Issue 'alignment filter' evidence: single-error physics, filter health, log round trip."""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import filter as kf
from aligncore import units
from aligncore.io import log_writers, logs
from aligncore.physics import earth, frames, motion, scheme, signals
from aligncore.physics import sensor_errors as se
from aligncore.studies import closed_forms

SITE = earth.site()
PAPER = se.preset("paper")
KEY = jax.random.PRNGKey(0)
W_H = earth.OMEGA_IE_RADPS * math.cos(SITE.lat_rad)
G = float(earth.gravity(SITE.lat_rad, SITE.height_m))
ARCSEC = units.rad_to_arcsec


@functools.lru_cache(maxsize=None)
def single_error(name, truth_items, fcfg=kf.THIRTEEN_STATE, phi0=None):
    truth = se.make_spec(fixed=True, **dict(truth_items))
    setup = kf.make_setup(scheme.preset(name), truth, filter_spec=PAPER, phi0_rad=phi0)
    return kf.align(setup, KEY, kf.RunConfig(filter=fcfg))


@functools.lru_cache(maxsize=None)
def free(name, truth_items):
    truth = se.make_spec(fixed=True, **dict(truth_items))
    t = motion.Truth(scheme.run_profile(scheme.preset(name)), SITE, jnp.eye(3))
    return motion.free_run(t, truth, KEY, jnp.zeros(3), n_samples=60000)


X_BIAS = (("gyro_bias_dph", (0.01, 0.0, 0.0)),)
SF_Z = (("gyro_sf_ppm", (0.0, 0.0, 30.0)),)


def test_static_x_gyro_bias_gives_the_gyrocompass_azimuth_limit():
    res = single_error("static", X_BIAS)
    limit = closed_forms.azimuth_error_from_east_drift(units.dph_to_radps(0.01), SITE.lat_rad)
    phi_u = np.asarray(res.record.phi_rad[:, 2])
    assert ARCSEC(float(limit)) == pytest.approx(-165.8, abs=0.1)
    assert phi_u[-1] / float(limit) == pytest.approx(1.0, abs=0.10)
    # converging toward the limit: the last 300 s move by less than the first 300 s
    assert abs(phi_u[-1] - phi_u[299]) < abs(phi_u[299] - phi_u[0])


def test_static_accelerometer_biases_give_the_level_limits():
    res = single_error("static", (("accel_bias_ug", (20.0, -30.0, 0.0)),))
    # at yaw 0 the IMU's x points east and y north
    phi_e_lim, phi_n_lim = closed_forms.level_limit(20.0 * units.UG, -30.0 * units.UG, G)
    np.testing.assert_allclose(res.record.phi_rad[-1, 0] / phi_e_lim, 1.0, atol=0.05)
    np.testing.assert_allclose(res.record.phi_rad[-1, 1] / phi_n_lim, 1.0, atol=0.05)


def test_two_position_modulates_the_x_gyro_bias():
    res = single_error("two-position", X_BIAS)
    limit = float(closed_forms.azimuth_error_from_east_drift(units.dph_to_radps(0.01), SITE.lat_rad))
    phi_u = np.asarray(res.record.phi_rad[:, 2])
    assert phi_u[294] / limit == pytest.approx(1.0, abs=0.10)  # end of the first position (295 s)
    assert abs(phi_u[-1]) < 0.10 * abs(limit)


def test_free_strapdown_z_scale_factor_jumps_with_each_turn():
    jump = 30e-6 * math.pi
    two = np.asarray(free("two-position", SF_Z).phi_rad[:, 2])
    # our phi convention carries the minus sign of Eq. 5: phi_U changes by -dKgz * angle
    assert (two[310] - two[290]) / -jump == pytest.approx(1.0, abs=0.05)
    three = np.asarray(free("three-position", SF_Z).phi_rad[:, 2])
    assert (three[160] - three[140]) / -jump == pytest.approx(1.0, abs=0.05)
    assert abs(ARCSEC(three[-1] - three[140])) < 0.5
    rot = np.asarray(free("rotation", SF_Z).phi_rad[:, 2])
    assert ARCSEC(rot.max() - rot.min()) == pytest.approx(
        ARCSEC(float(closed_forms.rotation_scale_factor_swing(30e-6, 2 * math.pi))), rel=0.05
    )


@pytest.mark.slow
def test_filtered_z_scale_factor_error_is_not_cancelled_by_three_position():
    """The linear-model suspicion holds: the filter re-aligns after the first turn, so the
    second, opposite jump is left uncorrected; three-position ends as far off as two-position."""
    out = {}
    for name in ("two-position", "three-position", "rotation"):
        for fcfg in (kf.TWELVE_STATE, kf.THIRTEEN_STATE):
            out[name, kf.n_states(fcfg)] = ARCSEC(float(single_error(name, SF_Z, fcfg).record.phi_rad[-1, 2]))
    for n in (12, 13):
        assert 5.0 < abs(out["two-position", n]) < 15.0
        assert 5.0 < abs(out["three-position", n]) < 15.0
        assert abs(out["three-position", n]) > 0.7 * abs(out["two-position", n])
        assert np.sign(out["two-position", n]) == -np.sign(out["three-position", n])
    # the 13th state barely helps: dKgz stays unobservable before the azimuth converges
    assert abs(out["three-position", 13]) > 0.8 * abs(out["three-position", 12])


def test_z_scale_factor_stays_unobservable_in_two_position():
    res = single_error("two-position", SF_Z, kf.THIRTEEN_STATE)
    assert float(res.sigma[-1, 12]) / 30e-6 > 0.9


def test_free_strapdown_misalignment_follows_eq_20_during_rotation():
    g5 = units.arcsec_to_rad(5.0)
    rec = free("rotation", (("gyro_misalignment_arcsec", (0.0, 5.0, 0.0, 5.0, 0.0, 0.0)),))
    prof = scheme.to_profile(scheme.preset("rotation"))
    theta = np.asarray(scheme.table_angles(prof, rec.t_s)[:, 2])
    pe, pn = closed_forms.misalignment_level_errors_free(g5, g5, theta)
    amp = math.sqrt(2.0) * g5
    sl = slice(0, 120)  # first two turns, before earth-rate coupling of the level errors builds up
    assert np.max(np.abs(np.asarray(rec.phi_rad[sl, 0]) - np.asarray(pe)[sl])) < 0.1 * amp
    assert np.max(np.abs(np.asarray(rec.phi_rad[sl, 1]) - np.asarray(pn)[sl])) < 0.1 * amp
    # and the swing has the amplitude of Eq. 20
    assert ARCSEC(np.ptp(np.asarray(rec.phi_rad[sl, 0]))) == pytest.approx(ARCSEC(2 * amp), rel=0.1)


@pytest.mark.slow
def test_covariance_stays_healthy_over_60000_steps_in_both_modes():
    for mode in ("nominal", "computed"):
        setup = kf.make_setup(scheme.preset("three-position"), PAPER)
        res = kf.align(setup, KEY, kf.RunConfig(filter=kf.FilterConfig(covariance=mode, update_hz=100.0)))
        h = res.health
        assert not bool(jnp.any(h.nan)), mode
        assert float(jnp.min(h.min_pivot)) > 0.0, mode
        assert float(jnp.max(h.sym_err)) < 1e-12, mode
        assert np.all(np.isfinite(np.asarray(res.record.phi_rad)))


def test_nominal_and_computed_covariance_agree_for_one_run():
    setup = kf.make_setup(scheme.preset("three-position"), PAPER)
    a = kf.align(setup, KEY, kf.RunConfig(filter=kf.FilterConfig(covariance="nominal")))
    b = kf.align(setup, KEY, kf.RunConfig(filter=kf.FilterConfig(covariance="computed")))
    np.testing.assert_allclose(a.sigma[-1, :3], b.sigma[-1, :3], rtol=0.02)
    assert abs(ARCSEC(float(a.record.phi_rad[-1, 2] - b.record.phi_rad[-1, 2]))) < 1.0


@pytest.mark.slow
def test_open_loop_estimates_what_closed_loop_feeds_back():
    """With the nominal covariance they differ only by the linearisation error of the open
    loop, which grows as |phi0|^2 (measured: 2.1, 0.12, 0.014 arcsec for 0.1, 0.02, 0.005 deg
    of initial azimuth error); starts above 0.05 deg are refused (tests/filter/test_estimator.py)."""
    diffs = []
    for d in (0.05, 0.01):
        setup = kf.make_setup(scheme.preset("two-position"), PAPER, phi0_rad=jnp.radians(jnp.array([d / 2, d / 2, d])))
        c = kf.align(setup, KEY, kf.RunConfig())
        o = kf.align(setup, KEY, kf.RunConfig(filter=kf.FilterConfig(closed_loop=False)))
        diffs.append(abs(ARCSEC(float(c.record.phi_rad[-1, 2] - o.record.phi_rad[-1, 2]))))
        assert abs(ARCSEC(float(o.record.phi_rad[-1, 0] - c.record.phi_rad[-1, 0]))) < 0.1
    assert diffs[1] < 0.1
    assert diffs[0] / diffs[1] > 25 / 3  # at least a third of the quadratic ratio 25


def test_full_scale_factor_and_misalignment_augmentation_runs():
    fcfg = kf.FilterConfig(gyro_sf_axes="xyz", gyro_misalignment=True)
    setup = kf.make_setup(scheme.preset("three-position"), PAPER)
    res = kf.align(setup, KEY, kf.RunConfig(filter=fcfg))
    assert res.record.estimate.shape == (600, 21)
    assert float(jnp.min(res.health.min_pivot)) > 0.0
    assert ARCSEC(float(res.sigma[-1, 2])) < 25.0


def test_coarse_alignment_is_exact_without_errors_and_hits_the_limits_with_biases():
    c_true = frames.euler_to_dcm(jnp.array([0.01, -0.02, 2.0]))
    truth = motion.Truth(scheme.run_profile(scheme.preset("static")), SITE, c_true)
    setup = kf.AlignSetup(truth, se.preset("ideal"), kf.make_tuning(PAPER), jnp.zeros(3))
    cfg = kf.RunConfig(time_s=60.0)
    dth, dv = kf.measurements(setup, KEY, cfg)
    c = kf.coarse.coarse_c_n_p(dth, dv, 0.01, SITE)
    assert float(jnp.max(jnp.abs(frames.attitude_error(c_true, c)))) < units.arcsec_to_rad(0.01)
    spec = se.make_spec(fixed=True, gyro_bias_dph=[0.01, 0, 0], accel_bias_ug=[20.0, 0, 0])
    setup = kf.AlignSetup(motion.Truth(truth.profile, SITE, jnp.eye(3)), spec, kf.make_tuning(PAPER), jnp.zeros(3))
    dth, dv = kf.measurements(setup, KEY, cfg)
    phi = frames.attitude_error(jnp.eye(3), kf.coarse.coarse_c_n_p(dth, dv, 0.01, SITE))
    assert float(phi[1] / (20 * units.UG / G)) == pytest.approx(1.0, abs=0.01)
    az = closed_forms.azimuth_limit(units.dph_to_radps(0.01), 20 * units.UG, SITE.lat_rad, G)
    assert float(phi[2] / az) == pytest.approx(1.0, abs=0.01)


def test_simulated_log_through_csv_equals_the_in_memory_run(tmp_path):
    s = scheme.Scheme("short", [scheme.Dwell(40.0), scheme.Rotate("z", math.pi, 10.0), scheme.Dwell(70.0)])
    setup = kf.make_setup(s, PAPER, body_euler_rad=(0.0, 0.0, 0.5))
    cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed"), time_s=120.0)
    mem = kf.align(setup, KEY, cfg)
    dth, dv = kf.measurements(setup, KEY, cfg)
    t = np.arange(1, 12001) * 0.01
    prof = setup.truth.profile
    table = np.asarray(frames.dcm_to_euler(scheme.turntable_dcm(prof, jnp.asarray(t))))
    path = tmp_path / "log.csv"
    log_writers.write_imu_csv(path, t, np.asarray(dth), np.asarray(dv), table)
    log = logs.read_imu_csv(path, min_rows=10)
    c0_body = frames.apply_attitude_error(setup.truth.c_n_b, setup.phi0_rad)
    # one pass, as the in-memory run makes (the (0.5, 0.5, 1) deg start is beyond the tolerance that asks for a second)
    res = kf.align_recorded(log, SITE, setup.tuning, cfg, initial_euler_rad=frames.dcm_to_euler(c0_body), max_passes=1)
    c_true_end = signals.true_c_n_p(prof, setup.truth.c_n_b, 120.0)
    phi_log = frames.attitude_error(c_true_end, res.c_n_p[-1])
    np.testing.assert_allclose(phi_log, mem.record.phi_rad[-1], atol=units.arcsec_to_rad(1e-4))
    np.testing.assert_allclose(res.sigma[-1], mem.sigma[-1], rtol=1e-6)
    # the body attitude comes back through the table angles
    np.testing.assert_allclose(
        frames.euler_error(setup.truth.c_n_b, frames.euler_to_dcm(res.euler_rad[-1])),
        mem.record.euler_err_rad[-1],
        atol=units.arcsec_to_rad(1e-3),
    )


def test_log_alignment_with_coarse_start():
    s = scheme.Scheme("still", [scheme.Dwell(120.0)])
    setup = kf.make_setup(s, PAPER, body_euler_rad=(0.0, 0.0, -1.0))
    cfg = kf.RunConfig(time_s=120.0)
    dth, dv = kf.measurements(setup, KEY, cfg)
    t = np.arange(1, 12001) * 0.01
    log = logs.ImuLog(t, np.asarray(dth), np.asarray(dv), None, 0.01, 0.0)
    res = kf.align_recorded(log, SITE, setup.tuning, cfg, coarse_window_s=30.0)
    err = frames.attitude_error(setup.truth.c_n_b, res.c_n_p[-1])
    assert ARCSEC(float(jnp.max(jnp.abs(err[:2])))) < 20.0
    assert ARCSEC(float(jnp.abs(err[2]))) < 5 * ARCSEC(float(res.sigma[-1, 2])) + 60.0
    with pytest.raises(ValueError, match="coarse_window_s: 500 s is not inside the record of 120 s"):
        kf.align_recorded(log, SITE, setup.tuning, cfg, coarse_window_s=500.0)


def test_run_settings_must_fit():
    with pytest.raises(ValueError, match="filter.update_hz: 30 Hz does not divide the sample rate 100 Hz"):
        kf.config.steps(kf.RunConfig(filter=kf.FilterConfig(update_hz=30.0)))
    with pytest.raises(ValueError, match="record_rate_hz"):
        kf.config.steps(kf.RunConfig(time_s=600.5))
    with pytest.raises(ValueError, match="latitude_deg: 89.5 is within 2 deg of a pole"):
        kf.make_setup(scheme.preset("static"), PAPER, site=earth.site(89.5))
    with pytest.raises(ValueError, match="noise: must be one of per-step, per-sample; got 'per-run'"):
        kf.RunConfig(noise="per-run")


def test_without_noise_terms_both_noise_modes_feed_the_same_increments():
    s = scheme.Scheme("turn", [scheme.Dwell(2.0), scheme.Rotate("z", math.pi, 10.0), scheme.Dwell(8.0)])
    setup = kf.make_setup(s, se.make_spec(gyro_bias_dph=1.0, gyro_sf_ppm=100.0, accel_bias_ug=100.0))
    (a, b), (c, d) = (kf.measurements(setup, KEY, kf.RunConfig(time_s=20.0, noise=n)) for n in se.NOISE_MODES)
    np.testing.assert_allclose(a, c, rtol=0, atol=1e-15)
    np.testing.assert_allclose(b, d, rtol=0, atol=1e-13)


@pytest.mark.slow
def test_z_scale_factor_explains_the_scheme_ordering():
    """Filter sigma of the final azimuth (600 s, paper IMU): with the z-gyro scale factor
    uncertain (30 ppm) rotation is worst; without it rotation ~ three-position < two-position,
    the paper's Figure 10 ordering, all near the noise limit."""
    no_sf = se.make_spec(**{**se.PAPER_TABLE_1, "gyro_sf_ppm": [30.0, 30.0, 0.0]})
    sig = {}
    for name in ("two-position", "three-position", "rotation"):
        for label, spec in (("sf", PAPER), ("no_sf", no_sf)):
            setup = kf.make_setup(scheme.preset(name), PAPER, filter_spec=spec)
            sig[name, label] = ARCSEC(float(kf.nominal_covariance(setup, kf.RunConfig()).sigma[-1, 2]))
    assert sig["rotation", "sf"] > sig["two-position", "sf"] > sig["three-position", "sf"]
    assert sig["rotation", "no_sf"] < sig["three-position", "no_sf"] < sig["two-position", "no_sf"]
    share = {n: math.sqrt(sig[n, "sf"] ** 2 - sig[n, "no_sf"] ** 2) for n in ("two-position", "three-position", "rotation")}
    assert share["rotation"] > 1.5 * share["three-position"]
    assert 8.0 < share["three-position"] < 12.0
    g = float(earth.gravity(SITE.lat_rad, SITE.height_m))
    limit = ARCSEC(
        float(
            closed_forms.noise_limited_azimuth_sigma(
                float(PAPER.gyro_arw_radpsrs[0]), float(PAPER.accel_vrw_mpsrs[0]), 600.0, SITE.lat_rad, g
            )
        )
    )
    assert limit < sig["rotation", "no_sf"] < 1.1 * limit
