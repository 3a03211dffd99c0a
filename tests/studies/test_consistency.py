"""Filter consistency: NEES and NIS over 1,000 runs against the chi-square band."""

import numpy as np
import pytest

from aligncore import filter as kf
from aligncore.physics import scheme
from aligncore.physics import sensor_errors as se
from aligncore.studies import consistency, statistics
from aligncore.studies import covariance_analysis as cv
from aligncore.studies import montecarlo as mc

FCFG = kf.THIRTEEN_STATE


def test_chi2_band_of_the_mean():
    lo, hi = consistency.chi2_band(3, 1000)
    assert lo == pytest.approx(2.850, abs=2e-3) and hi == pytest.approx(3.154, abs=2e-3)
    with pytest.raises(ValueError, match="prob"):
        consistency.chi2_band(3, 10, prob=1.0)


def test_matched_spec_keeps_only_the_modelled_terms():
    full = se.preset("paper")
    m = consistency.matched_spec(full, FCFG)
    np.testing.assert_array_equal(m.gyro_sf, [0.0, 0.0, full.gyro_sf[2]])
    for f in ("gyro_misalignment_rad", "gyro_markov_radps", "accel_sf", "accel_misalignment_rad"):
        assert not np.any(np.asarray(getattr(m, f))), f
    for f in ("gyro_bias_radps", "gyro_arw_radpsrs", "accel_bias_mps2", "accel_vrw_mpsrs"):
        np.testing.assert_array_equal(getattr(m, f), getattr(full, f))


def _matched_setup(truth_arw_factor=1.0):
    spec = consistency.matched_spec(se.preset("paper"), FCFG)
    tuning = kf.make_tuning(spec, initial_attitude_sigma_deg=[0.05, 0.05, 0.1])
    truth = spec._replace(gyro_arw_radpsrs=spec.gyro_arw_radpsrs * truth_arw_factor)
    return kf.make_setup(scheme.preset("three-position", 300.0), truth, tuning=tuning)


def _window_scores(setup, cfg, n_runs, seed):
    cov = kf.nominal_covariance(setup, cfg)
    assert np.all(np.asarray(cov.health.min_pivot) > 0) and not np.any(np.asarray(cov.health.nan))
    nees = np.concatenate(
        [mc.run_chunk(setup, cfg, cov, seed, np.arange(a, min(a + 500, n_runs)))["nees"] for a in range(0, n_runs, 500)]
    )
    return np.stack([consistency.window_scores(nees[:, :, i], dof) for i, dof in enumerate(consistency.dofs(kf.n_states(FCFG)))])


def test_window_scores_refuse_bad_shapes():
    with pytest.raises(ValueError, match="n_windows"):
        consistency.window_scores(np.ones((5, 12)), 3, n_windows=5)
    with pytest.raises(ValueError, match="per_run"):
        consistency.window_scores(np.ones((1, 10)), 3)
    rng = np.random.default_rng(0)
    z = consistency.window_scores(rng.chisquare(3, (4000, 50)), 3, n_windows=5)
    assert np.all(np.abs(z) < 4) and z.shape == (5,)
    assert np.all(consistency.window_scores(1.1 * rng.chisquare(3, (4000, 50)), 3, n_windows=5) > 4)  # 10 % optimistic


@pytest.mark.slow
def test_matched_truth_is_consistent_over_1000_runs():
    """Truth = the filter's model (its terms only, random start from P0, noisy velocity
    measurement), in the default noise mode. Start errors of a coarse alignment (3', 3', 6'):
    the linear model holds. Attitude NEES, full-state NEES and NIS, each averaged over ten 30 s
    windows, are within 3.5 standard errors of their dof in every window (30 scores: a
    consistent filter fails about 1.4 % of seeds); a truth whose ARW is 1.3x the filter's
    fails with 500 runs (the test can tell)."""
    cfg = kf.RunConfig(filter=FCFG, time_s=300.0, random_start=True, measurement_noise=True)
    z = _window_scores(_matched_setup(), cfg, 1000, seed=1)
    assert np.all(np.abs(z) < 3.5), np.round(z, 2)
    z_bad = _window_scores(_matched_setup(truth_arw_factor=1.3), cfg, 500, seed=1)
    assert np.max(z_bad[0]) > 3.5, np.round(z_bad, 2)


@pytest.mark.slow
def test_paper_truth_inconsistency_matches_the_true_error_covariance():
    """Full paper truth against the 13-state filter: measured per-axis NEES (RMS / filter
    sigma)^2 equals the covariance analysis's prediction. Yaw is consistent (the filter
    models delta K_gz); the level errors from the unmodelled misalignments (2") are some
    100x the filter's variance (0.2")."""
    setup = kf.make_setup(scheme.preset("three-position"), se.preset("paper"))
    cfg = kf.RunConfig(filter=FCFG)
    summ = statistics.summarize(mc.simulate(setup, cfg, 500, seed=2))
    a = cv.analyse(setup, cfg)
    measured = (summ.rms["error"][-1, :3] / summ.filter_sigma[-1, :3]) ** 2  # per-axis NEES, 1 dof
    predicted = (np.asarray(cv.rms(a))[-1, :3] / np.asarray(a.filter_sigma)[-1, :3]) ** 2
    # chi-square(500)/500 is within +-13 % at 95 %
    np.testing.assert_allclose(measured / predicted, 1.0, atol=0.15)
    assert np.all(predicted[:2] > 50) and predicted[2] == pytest.approx(1.0, abs=0.05)
    lo, hi = consistency.chi2_band(3, 500)
    assert summ.mean["nees"][-1, 0] > 50 * hi
