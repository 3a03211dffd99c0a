import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import filter as kf
from aligncore import units
from aligncore.physics import scheme
from aligncore.physics import sensor_errors as se
from aligncore.studies import covariance_analysis as cv
from aligncore.studies import montecarlo as mc
from aligncore.studies import statistics

PAPER = se.preset("paper")
SHORT = scheme.Scheme("short", [scheme.Dwell(40.0), scheme.Rotate("z", math.pi, 10.0), scheme.Dwell(70.0)])
CFG = kf.RunConfig(time_s=120.0)


@pytest.fixture(scope="module")
def short_analysis():
    setup = kf.make_setup(SHORT, PAPER)
    return setup, cv.analyse(setup, CFG)


def test_filter_part_is_the_nominal_riccati(short_analysis):
    setup, a = short_analysis
    np.testing.assert_allclose(a.filter_sigma, kf.nominal_covariance(setup, CFG).sigma, rtol=1e-10)


def test_budget_adds_up_to_the_predicted_rms(short_analysis):
    _, a = short_analysis
    for state in (0, 1, 2):
        b = cv.error_budget(a, state=state)
        assert sum(b.values()) == pytest.approx(float(cv.rms(a)[-1, state]) ** 2, rel=1e-9)
    grouped = cv.error_budget(a, per_axis=False)
    assert sum(grouped.values()) == pytest.approx(sum(cv.error_budget(a).values()), rel=1e-12)


def test_one_midpoint_per_filter_step_keeps_the_true_rms_within_a_milliarcsecond_of_every_sample(short_analysis):
    setup, a = short_analysis
    fast = cv.analyse(setup, CFG, substeps=1, split_noise=False)
    assert fast.var_noise.shape[0] == 1
    # the 10 s turn changes the model fastest; 1 mas = 4.8e-9 rad, about 1e-4 of the 120 s azimuth RMS
    np.testing.assert_allclose(cv.rms(fast)[:, :3], cv.rms(a)[:, :3], rtol=1e-4, atol=units.arcsec_to_rad(1e-3))
    np.testing.assert_allclose(fast.filter_sigma, kf.nominal_covariance(setup, CFG, substeps=1).sigma, rtol=1e-10)
    one = cv.analyse(setup, CFG, split_noise=False)
    np.testing.assert_allclose(cv.rms(one), cv.rms(a), rtol=1e-10, atol=1e-15)  # the noises' sum is their sum
    with pytest.raises(ValueError, match="error_budget needs the noises split"):
        cv.error_budget(one)


@pytest.mark.slow
def test_true_error_prediction_matches_monte_carlo(short_analysis):
    setup, a = short_analysis
    stats = mc.simulate(setup, CFG, 400, seed=11)
    phi = stats.final["phi"]
    pred = np.asarray(cv.rms(a)[-1, :3])
    r, lo, hi = statistics.rms_ci(phi)
    for i in range(3):
        assert lo[i] < pred[i] < hi[i], (i, units.rad_to_arcsec(pred[i]), units.rad_to_arcsec(lo[i]), units.rad_to_arcsec(hi[i]))


@pytest.mark.slow
def test_single_fixed_error_predicts_the_run_exactly():
    truth = se.make_spec(fixed=True, gyro_bias_dph=[0.01, 0.0, 0.0], gyro_sf_ppm=[0.0, 0.0, 30.0])
    setup = kf.make_setup(SHORT, truth, filter_spec=PAPER, phi0_rad=jnp.zeros(3))
    a = cv.analyse(setup, CFG)
    run = kf.align(setup, jax.random.PRNGKey(0), CFG)
    # no noise, no random constants: the analysis is a deterministic prediction of the run
    np.testing.assert_allclose(units.rad_to_arcsec(np.asarray(a.mean[:, :3])), units.rad_to_arcsec(np.asarray(run.record.phi_rad)), atol=0.05)
    assert float(jnp.max(cv.sigma(a))) == 0.0


def test_z_scale_factor_is_unobservable(short_analysis):
    _, a = short_analysis
    obs = cv.observability(a, kf.THIRTEEN_STATE)
    assert obs["dkg_z"] > 0.9
    assert obs["nabla_x"] < 0.05 and obs["nabla_y"] < 0.05


@pytest.mark.slow
def test_gradient_of_final_azimuth_sigma_matches_central_differences():
    s = scheme.Scheme("g", [scheme.Dwell(20.0), scheme.Rotate("z", 2.5, 8.0), scheme.Dwell(32.0)])
    setup = kf.make_setup(s, PAPER)
    cfg = kf.RunConfig(time_s=60.0)

    def f(durations, angles):
        prof = setup.truth.profile._replace(duration_s=durations, angle_rad=angles)
        a = cv.analyse(setup._replace(truth=setup.truth._replace(profile=prof)), cfg)
        return units.rad_to_arcsec(cv.rms(a)[-1, 2])

    d0, a0 = setup.truth.profile.duration_s, setup.truth.profile.angle_rad
    gd, ga = jax.grad(f, argnums=(0, 1))(d0, a0)
    # keep the total time fixed: move 1 s of dwell from the first to the last position
    u = jnp.zeros_like(d0).at[0].set(1.0).at[2].set(-1.0)  # the run profile's padding after the end stays
    h = 1e-4
    fd = (f(d0 + h * u, a0) - f(d0 - h * u, a0)) / (2 * h)
    np.testing.assert_allclose(float(gd @ u), float(fd), rtol=1e-4)
    e = jnp.zeros_like(a0).at[1].set(1.0)
    fd_a = (f(d0, a0 + h * e) - f(d0, a0 - h * e)) / (2 * h)
    np.testing.assert_allclose(float(ga[1]), float(fd_a), rtol=1e-4)


def test_embedding_maps_filter_states_into_the_truth():
    m = cv.embedding(kf.THIRTEEN_STATE)
    assert m.shape == (33, 13)
    names_t, names_f = kf.state_names(cv.FULL_TRUTH), kf.state_names(kf.THIRTEEN_STATE)
    for j, i in zip(*np.nonzero(m.T)):
        assert names_f[j] == names_t[i]


def test_whole_record_smoothing_cannot_beat_the_filter_at_the_end(short_analysis):
    setup, a = short_analysis
    r = cv.smoothed_sigma(setup, CFG)
    np.testing.assert_allclose(r.filtered[-1], a.filter_sigma[-1], rtol=1e-9)
    np.testing.assert_allclose(r.smoothed[-1], r.filtered[-1], rtol=1e-9)
    assert np.all(np.asarray(r.smoothed) <= np.asarray(r.filtered) * (1 + 1e-9) + 1e-30)
    # mid-record the smoother knows the azimuth better than the filter did then
    mid = r.smoothed.shape[0] // 2
    assert float(r.smoothed[mid, 2]) < 0.8 * float(r.filtered[mid, 2])
    # and the z-gyro scale factor stays unobservable even from the whole record
    assert float(r.smoothed_initial[12]) / 30e-6 > 0.9
