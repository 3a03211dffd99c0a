import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import aligncore as ac
from aligncore import filter as kf
from aligncore import units
from aligncore.filter import riccati
from aligncore.physics import scheme
from aligncore.physics import sensor_errors as se
from aligncore.physics import sway as sw
from aligncore.studies import covariance_analysis as cv
from aligncore.studies import montecarlo as mc
from aligncore.studies import scheme_runs, statistics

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
    np.testing.assert_allclose(
        units.rad_to_arcsec(np.asarray(a.mean[:, :3])), units.rad_to_arcsec(np.asarray(run.record.phi_rad)), atol=0.05
    )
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


def test_still_base_with_the_drawn_start_is_unchanged_bit_for_bit(short_analysis):
    """Against the values saved before the swaying base and the coarse start entered the analysis (with the
    per-sample model, the default then)."""
    setup, _ = short_analysis
    a = cv.analyse(setup, CFG._replace(filter=kf.FilterConfig(model_rate="sample")))
    ref = np.load(Path(__file__).parents[1] / "data" / "covariance_analysis_still.npz")
    np.testing.assert_array_equal(np.asarray(cv.rms(a)), ref["rms"])
    np.testing.assert_array_equal(np.asarray(a.filter_sigma), ref["filter_sigma"])
    np.testing.assert_array_equal(np.asarray(a.const_contrib), ref["const_contrib"])
    np.testing.assert_array_equal(np.asarray(a.var_noise[:, -1]), ref["var_noise"])
    np.testing.assert_array_equal(np.asarray(a.mean[-1]), ref["mean"])


SWAY = sw.make_sway([2.0, 3.0, 1.0], [6.0, 8.0, 10.0], [0.0, 30.0, 60.0], [0.3, 0.5, 1.0])
MEASURED = kf.FilterConfig(specific_force="measured")


@pytest.mark.parametrize(
    "base, window",
    [pytest.param(SWAY, None, marks=pytest.mark.slow), pytest.param(None, 30.0, marks=pytest.mark.slow), (SWAY, 30.0)],
)
def test_swaying_base_and_coarse_start_keep_the_filter_part_and_the_budget(base, window):
    """60 s at 20 Hz: the filter part is the shared nominal covariance of the same setup (lever-arm H, coarse P0)."""
    f = MEASURED if base is not None else kf.THIRTEEN_STATE
    a = ac.covariance_analysis("two-position", time_s=60.0, fs_hz=20.0, filter=f, base=base, coarse_window_s=window)
    cfg = kf.RunConfig(filter=f, time_s=60.0, fs_hz=20.0, coarse_window_s=window or 0.0)
    tuning = kf.make_tuning(PAPER, lever_arm_m=None if base is None else base.lever_arm_m.tolist())
    setup = scheme_runs.make_scheme_setup(ac.load_scheme("two-position", 60.0), PAPER, None, tuning, cfg, base)
    np.testing.assert_allclose(a.filter_sigma, kf.nominal_covariance(setup, cfg).sigma, rtol=1e-10)
    np.testing.assert_allclose(a.p0_filter, np.diag(riccati.start_covariance(setup, cfg, f)), rtol=1e-12)
    assert float(a.t_s[0]) == (window or 0.0) + 1.0 and a.t_s.shape[0] == 60 - int(window or 0)
    b = cv.error_budget(a)
    assert sum(b.values()) == pytest.approx(float(cv.rms(a)[-1, 2]) ** 2, rel=1e-9)
    if window:  # the window's white noise is in the noise shares; a coarse start's mean error is the sway's velocity only
        assert b["gyro ARW"] > 0.0 and b["accel VRW"] > 0.0
        assert (b["initial attitude error"] == 0.0) if base is None else (b["initial attitude error"] < 1e-6 * sum(b.values()))
    if base is not None:  # without the lever-arm H the same truth reads the sway's velocity as heading
        assert float(cv.rms(a)[-1, 2]) < 3.0 * float(a.filter_sigma[-1, 2])


def test_analysis_refuses_a_window_that_does_not_fit_and_a_bad_base(tmp_path):
    with pytest.raises(ValueError, match="coarse_window_s: the coarse window must be shorter than the run"):
        ac.covariance_analysis("two-position", time_s=60.0, fs_hz=20.0, coarse_window_s=60.0)
    with pytest.raises(ValueError, match="coarse_window_s: must be > 0, got -5"):
        ac.covariance_analysis("two-position", time_s=60.0, fs_hz=20.0, coarse_window_s=-5.0)
    p = tmp_path / "base.toml"
    p.write_text("[sway]\namplitude_deg = [2.0, -3.0, 1.0]\nperiod_s = [6.0, 8.0, 10.0]\n")
    with pytest.raises(ValueError, match=r"sway.amplitude_deg\[1\] \(roll\): must be >= 0, got -3"):
        ac.covariance_analysis("two-position", time_s=60.0, fs_hz=20.0, base=str(p))
    with pytest.raises(ValueError, match="filter.specific_force"):
        ac.covariance_analysis("two-position", time_s=60.0, fs_hz=20.0, base=SWAY)


@pytest.mark.slow
@pytest.mark.parametrize("base, window", [(None, 60.0), (SWAY, 60.0), (SWAY, None)])
def test_swaying_base_and_coarse_start_match_monte_carlo(base, window):
    """two-position, 120 s at 20 Hz, 200 runs: the final attitude RMS inside the Monte Carlo's 95 % band.

    Measured (seed 3; analysis / Monte Carlo [95 %], arcsec, heading): coarse start 124.2 / 120.4 [109.7, 133.5];
    sway with a lever arm and a coarse start 137.8 / 137.4 [125.2, 152.3].
    """
    f = MEASURED if base is not None else kf.THIRTEEN_STATE
    sch = ac.load_scheme("two-position", 120.0)
    a = ac.covariance_analysis(sch, fs_hz=20.0, filter=f, base=base, coarse_window_s=window)
    cfg = kf.RunConfig(filter=f, time_s=120.0, fs_hz=20.0, coarse_window_s=window or 0.0)
    tuning = kf.make_tuning(PAPER, lever_arm_m=None if base is None else base.lever_arm_m.tolist())
    stats = mc.simulate(scheme_runs.make_scheme_setup(sch, PAPER, None, tuning, cfg, base), cfg, 200, seed=3)
    _, lo, hi = statistics.rms_ci(stats.final["phi"])
    pred = np.asarray(cv.rms(a)[-1, :3])
    for i in range(3):
        assert lo[i] < pred[i] < hi[i], (i, units.rad_to_arcsec(pred[i]), units.rad_to_arcsec(lo[i]), units.rad_to_arcsec(hi[i]))
