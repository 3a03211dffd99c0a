"""A simulated coarse start (``RunConfig.coarse_window_s``): the coarse stage on each run's own samples, then the fine filter.

Held against the log path's coarse stage on the same samples (:func:`aligncore.filter.coarse_align`), against the truth
(attitude NEES over 1,000 runs, slow), and against the drawn start it must leave bit for bit.
"""

import aligncore

aligncore.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import aligncore as ac  # noqa: E402
from aligncore import filter as kf  # noqa: E402
from aligncore.physics import frames, signals  # noqa: E402
from aligncore.physics import scheme as scheme_mod  # noqa: E402
from aligncore.physics import sway as sway_mod  # noqa: E402
from aligncore.studies import consistency, statistics  # noqa: E402
from aligncore.studies import montecarlo as mc  # noqa: E402

LEVER_M = (0.3, 0.5, 1.0)


def _setup(
    scheme="rotation", time_s=60.0, window_s=20.0, lever=False, fcfg=kf.THIRTEEN_STATE, spec=None, measurement_noise=False
):
    spec = ac.load_imu("paper") if spec is None else spec
    sway = None
    if lever:
        sway = sway_mod.make_sway((2.0, 3.0, 1.0), (8.0, 10.0, 12.0), (0.0, 30.0, 60.0), LEVER_M)
        fcfg = fcfg._replace(specific_force="measured")
    tuning = kf.make_tuning(spec, lever_arm_m=list(LEVER_M) if lever else None)
    cfg = kf.RunConfig(filter=fcfg, time_s=time_s, coarse_window_s=window_s, measurement_noise=measurement_noise)
    setup = kf.make_setup(
        ac.load_scheme(scheme, time_s), spec, tuning=tuning, sway=sway, body_euler_rad=np.radians([0.5, -1.0, 40.0])
    )
    return kf.coarse_start(setup, cfg), cfg


@pytest.mark.parametrize("lever", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_a_runs_coarse_stage_is_the_log_paths_on_its_own_samples(lever):
    setup, cfg = _setup(lever=lever)
    key = jax.random.PRNGKey(7)
    n = int(cfg.coarse_window_s * cfg.fs_hz)
    dth, dv = kf.measurements(setup, key, cfg)
    table = None
    if lever:
        t = jnp.arange(n + 1) / cfg.fs_hz
        table = (scheme_mod.turntable_dcm(setup.truth.profile, t), scheme_mod.turntable_rate_p(setup.truth.profile, t))
    ca = kf.coarse_align(
        dth[:n], dv[:n], 1.0 / cfg.fs_hz, setup.truth.site, setup.tuning.spec, lever_arm_m=setup.tuning.lever_arm_m, table=table
    )
    c = kf.runs.coarse_window(setup, key, cfg)
    assert np.max(np.abs(np.asarray(c) - np.asarray(ca.c_n_p))) < 1e-12
    truth = signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, cfg.coarse_window_s, setup.truth.sway)
    phi = np.asarray(frames.attitude_error(truth, c))
    sigma = np.sqrt(np.diag(np.asarray(setup.coarse.nominal.cov_phi_rad2)))
    assert np.all(np.abs(phi) < 4 * sigma), (phi, sigma)


def test_records_start_after_the_window_and_both_covariance_modes_agree():
    setup, cfg = _setup()
    key = jax.random.PRNGKey(3)
    nominal = kf.align(setup, key, cfg)
    computed = kf.align(setup, key, cfg._replace(filter=cfg.filter._replace(covariance="computed")))
    t = np.asarray(nominal.record.t_s)
    assert t[0] == 21.0 and t[-1] == 60.0 and len(t) == 40
    # the shared P0 and the per-run one are the same matrix; the nominal linearisation differs at second order
    np.testing.assert_allclose(np.asarray(nominal.sigma), np.asarray(computed.sigma), rtol=2e-2)  # measured 0.8 %
    err = np.abs(np.asarray(nominal.record.phi_rad[-1]) - np.asarray(computed.record.phi_rad[-1]))
    assert np.all(err < 0.01 * np.asarray(nominal.sigma[-1, :3])), err
    # P0 is the coarse stage's: the first record's heading sigma is near the coarse one, not the paper's 1 deg
    coarse_u = np.sqrt(np.asarray(setup.coarse.nominal.cov_phi_rad2)[2, 2])
    assert 0.5 * coarse_u < float(nominal.sigma[0, 2]) <= 1.01 * coarse_u


def test_the_drawn_start_is_unchanged_by_the_field():
    setup = kf.make_setup(ac.load_scheme("two-position", 60.0), ac.load_imu("paper"))
    cfg = kf.RunConfig(time_s=60.0)
    assert cfg.coarse_window_s == 0.0 and kf.config.coarse_records(cfg) == 0
    a = kf.align(setup, jax.random.PRNGKey(0), cfg)
    b = kf.align(setup, jax.random.PRNGKey(0), kf.RunConfig(time_s=60.0, coarse_window_s=0.0))
    assert np.array_equal(np.asarray(a.record.phi_rad), np.asarray(b.record.phi_rad))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            dict(time_s=60.0, coarse_window_s=60.0),
            r"coarse_window_s: the coarse window must be shorter than the run \(60 s\), got 60",
        ),
        (dict(time_s=60.0, coarse_window_s=-1.0), r"coarse_window_s: must be >= 0, got -1"),
        (dict(time_s=60.0, coarse_window_s=float("nan")), r"coarse_window_s: must be finite"),
        (dict(time_s=60.0, coarse_window_s=20.0, random_start=True), r"coarse_window_s: .*cannot be drawn as well"),
    ],
)
def test_bad_windows_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        kf.RunConfig(**kwargs)


def test_a_window_off_the_records_or_without_the_shared_stage_is_refused():
    with pytest.raises(ValueError, match=r"coarse_window_s: 20.5 s must be a whole number of records of 1 s"):
        kf.config.coarse_records(kf.RunConfig(time_s=60.0, coarse_window_s=20.5))
    setup = kf.make_setup(ac.load_scheme("rotation", 60.0), ac.load_imu("paper"))
    cfg = kf.RunConfig(time_s=60.0, coarse_window_s=20.0)
    with pytest.raises(ValueError, match=r"setup.coarse: .*coarse_start\(setup, cfg\)"):
        kf.config.check_start(setup, cfg)
    with pytest.raises(ValueError, match=r"setup.coarse: .*coarse_start"):
        kf.align(setup, jax.random.PRNGKey(0), cfg)
    # 150 s: 120 fit times 1.25 s apart, not filter-step ends at 10 Hz
    long = kf.RunConfig(time_s=240.0, coarse_window_s=150.0)
    with pytest.raises(ValueError, match=r"coarse_window_s: 150 s puts the coarse fit's time .* inside a filter step"):
        kf.coarse_start(kf.make_setup(ac.load_scheme("rotation", 240.0), ac.load_imu("paper")), long)


def test_a_stage_built_for_another_window_is_refused():
    setup, _ = _setup(time_s=60.0, window_s=20.0)
    with pytest.raises(ValueError, match=r"setup.coarse: built for a window of 20 s, the run's is 10 s"):
        kf.config.check_start(setup, kf.RunConfig(time_s=60.0, coarse_window_s=10.0))


def test_cholesky_solve_of_the_coarse_fit():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(9, 9))
    a = a @ a.T + 9 * np.eye(9)
    y = rng.normal(size=9)
    np.testing.assert_allclose(
        np.asarray(kf.kalman.cholesky_solve(jnp.asarray(a), jnp.asarray(y))), np.linalg.solve(a, y), rtol=1e-12
    )


@pytest.mark.slow
@pytest.mark.parametrize("lever", [False, True])
def test_1000_coarse_starts_are_consistent(lever):
    """Attitude NEES inside its 95 % band on >= 90 % of the records (1,000 runs, rotation, 180 s, 60 s window).

    The truth has only the errors the filter models, and the measurement noise of its R (the consistency setting).
    Measured: 99 % still, 100 % on a swaying base with lever arm (``benchmarks/coarse_start.py``).
    """
    fcfg = kf.THIRTEEN_STATE
    spec = consistency.matched_spec(ac.load_imu("paper"), fcfg)
    setup, cfg = _setup(time_s=180.0, window_s=60.0, lever=lever, spec=spec, measurement_noise=True)
    report = consistency.report(statistics.summarize(mc.simulate(setup, cfg, 1000)))
    assert report["attitude NEES"]["fraction_inside"] >= 0.9, report
    assert report["NIS"]["fraction_inside"] >= 0.9, report
