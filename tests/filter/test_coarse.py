"""The coarse stage against logs we did not make (pyins), against its own derived sigma (Monte Carlo), and the passes.

pyins's logs (``tests/data/crosscheck_logs_moving.npz``, ``benchmarks/crosscheck/make_moving_logs.py``):
``turning`` (tilted, 6 deg/s from t = 0, 60.2 N), ``sway`` (pitch/roll/yaw sway, lever arm (0, 0.5, 1) m),
each error-free and with Table-1-like errors. Measured (60 s window, 100 Hz; ``pyins_coarse`` below):

| log | error E, N, U (") | sigma E, N, U (") | still noise limit heading (") |
|---|---|---|---|
| turning | 0.0, 0.0, 0.0 | 0.3, 0.2, 264 | 253 |
| turning_errors | 0.1, 0.2, -130 | 0.3, 0.2, 264 | 253 |
| sway_centre | 0.0, 0.0, -0.2 | 3.0, 2.9, 138 | 152 |
| sway (lever arm given) | -3.6, 5.9, -17 | 3.0, 2.9, 138 | 152 |
| sway (lever arm ignored) | -2769, 1762, -37412 | 2.8, 2.7, 158 | 152 |
"""

import json
from functools import lru_cache
from pathlib import Path

import aligncore

aligncore.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import aligncore as ac  # noqa: E402
from aligncore import filter as kf  # noqa: E402
from aligncore import units  # noqa: E402
from aligncore.io.logs import ImuLog  # noqa: E402
from aligncore.physics import earth, frames, signals  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data" / "crosscheck_logs_moving.npz"
WINDOW = 6000  # 60 s at 100 Hz
#: The Table-1-like spec of pyins's logs (biases, ARW, VRW; no scale factors or misalignments).
PYINS_SPEC = dict(gyro_bias_dph=0.002, gyro_arw_dpsh=0.0003, accel_bias_ug=20.0, accel_vrw_ug_rthz=5.0)
ARCSEC = units.rad_to_arcsec


@lru_cache(maxsize=None)
def _data():
    d = np.load(DATA)
    return {k: d[k] for k in d.files}, json.loads(str(d["meta_json"]))


def _case(name):
    d, meta = _data()
    site = earth.site(float(d[f"{name}_lat_deg"]), float(d[f"{name}_lon_deg"]), float(d[f"{name}_height_m"]))
    return d[f"{name}_dtheta_rad"], d[f"{name}_dv_mps"], d[f"{name}_c_n_p_truth"], site, meta["cases"][name]


def pyins_coarse(name, lever=True, method="inertial"):
    """(error phi (3,) rad, sigma (3,) rad, still heading noise limit rad) of the coarse stage at 60 s."""
    dth, dv, truth, site, meta = _case(name)
    spec = ac.make_spec(**PYINS_SPEC)
    arm = meta.get("lever_arm_m") if lever else None
    ca = kf.coarse_align(
        jnp.asarray(dth[:WINDOW]),
        jnp.asarray(dv[:WINDOW]),
        0.01,
        site,
        spec,
        method,
        lever_arm_m=arm if arm and any(arm) else None,
    )
    phi = np.asarray(frames.attitude_error(jnp.asarray(truth[60]), ca.c_n_p))
    return phi, np.sqrt(np.diag(np.asarray(ca.cov_phi_rad2))), kf.coarse.noise_limit_rad(spec, site, 60.0)[1]


@pytest.mark.parametrize("name", ["turning", "sway_centre"])
def test_inertial_coarse_is_exact_on_error_free_pyins_logs(name):
    phi, _, _ = pyins_coarse(name)
    assert np.all(np.abs(ARCSEC(phi[:2])) < 0.05) and abs(ARCSEC(phi[2])) < 2.0, ARCSEC(phi)


@pytest.mark.parametrize("name", ["turning_errors", "sway"])
def test_inertial_coarse_on_pyins_logs_with_errors_is_within_3_sigma_near_the_noise_limit(name):
    phi, sig, limit = pyins_coarse(name)
    assert np.all(np.abs(phi) < 3.0 * sig), (ARCSEC(phi), ARCSEC(sig))
    assert sig[2] < 2.0 * limit, (ARCSEC(sig[2]), ARCSEC(limit))


def test_a_lever_arm_left_out_or_triad_under_motion_is_far_off():
    phi, sig, _ = pyins_coarse("sway", lever=False)
    assert abs(phi[2]) > 50 * sig[2]  # 37,000" at a 158" sigma: the lever arm's 6 cm/s is not noise
    phi, sig, _ = pyins_coarse("turning", method="triad")
    assert np.max(np.abs(ARCSEC(phi[:2]))) > 1000.0  # TRIAD takes the turning IMU's mean rate as the earth's


def _simulated(scheme, seed, time_s=60.0):
    setup = ac.make_setup(
        ac.load_scheme(scheme, max(time_s, 60.0 if scheme == "rotation" else 120.0)),
        ac.load_imu("paper"),
        body_euler_rad=np.radians([1.0, -2.0, 40.0]),
    )
    cfg = ac.RunConfig(time_s=time_s, noise="per-sample")
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(seed), cfg)
    return setup, dth, dv


def _monte_carlo(scheme, method, runs):
    setup, _, _ = _simulated(scheme, 0)
    cfg = ac.RunConfig(time_s=60.0, noise="per-sample")
    meas = jax.jit(lambda k: kf.measurements(setup, k, cfg))
    truth = signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, 60.0)
    phi, sig = [], []
    for seed in range(runs):
        dth, dv = meas(jax.random.PRNGKey(1000 + seed))
        ca = kf.coarse_align(dth, dv, 0.01, setup.truth.site, setup.truth_spec, method)
        phi.append(np.asarray(frames.attitude_error(truth, ca.c_n_p)))
        sig.append(np.sqrt(np.diag(np.asarray(ca.cov_phi_rad2))))
    return np.sqrt(np.mean(np.square(phi), 0)), np.sqrt(np.mean(np.square(sig), 0))


def test_the_derived_sigma_matches_a_small_monte_carlo_of_the_rotation_scheme():
    """24 runs: the RMS over sigma has a relative spread of about 1 / sqrt(48) = 0.14, so [0.6, 1.45] is 3 spreads."""
    rms, sig = _monte_carlo("rotation", "inertial", 24)
    assert np.all((rms / sig > 0.6) & (rms / sig < 1.45)), rms / sig


@pytest.mark.slow
@pytest.mark.parametrize(
    "scheme,method,runs", [("rotation", "inertial", 200), ("static", "inertial", 100), ("static", "triad", 100)]
)
def test_the_derived_sigma_matches_monte_carlo(scheme, method, runs):
    """Measured: rotation 0.95, 1.02, 0.99; static inertial 0.97, 0.92, 0.94; static TRIAD 0.98, 0.91, 0.89 (E, N, U)."""
    rms, sig = _monte_carlo(scheme, method, runs)
    assert np.all((rms / sig > 0.8) & (rms / sig < 1.2)), rms / sig


def test_triad_has_less_heading_noise_on_a_still_imu():
    """Where TRIAD is kept for: a still IMU, whose gyros read the earth rate itself (51" against 139" at 60 s)."""
    setup, dth, dv = _simulated("static", 3)
    sig = {
        m: np.sqrt(np.asarray(kf.coarse_align(dth, dv, 0.01, setup.truth.site, setup.truth_spec, m).cov_phi_rad2)[2, 2])
        for m in kf.coarse.COARSE_METHODS
    }
    assert sig["triad"] < 0.5 * sig["inertial"], sig


def test_the_fine_filters_p0_carries_the_coarse_correlations():
    setup, dth, dv = _simulated("rotation", 4)
    ca = kf.coarse_align(dth, dv, 0.01, setup.truth.site, setup.truth_spec)
    tun = kf.make_tuning(setup.truth_spec)
    for fcfg in (
        kf.TWELVE_STATE,
        kf.THIRTEEN_STATE,
        kf.FilterConfig(gyro_sf_axes="xyz", gyro_misalignment=True, gyro_markov=True),
    ):
        scale = kf.states.state_scale(fcfg)
        P = np.asarray(kf.coarse.initial_covariance(fcfg, tun, ca)) * np.outer(scale, scale)
        assert np.min(np.linalg.eigvalsh(P / np.sqrt(np.outer(np.diag(P), np.diag(P))))) > -1e-9
        np.testing.assert_allclose(P[:3, :3], np.asarray(ca.cov_phi_rad2), rtol=1e-12)
        nab = kf.states.block(fcfg, "nabla")
        np.testing.assert_allclose(
            P[:3, nab],
            np.asarray(ca.sensitivity.accel_bias_mps2) * np.asarray(setup.truth_spec.accel_bias_mps2) ** 2,
            rtol=1e-9,
            atol=1e-30,
        )
        np.testing.assert_allclose(
            P[3:, 3:], (np.asarray(kf.states.initial_covariance(fcfg, tun)) * np.outer(scale, scale))[3:, 3:], rtol=1e-12
        )


def test_carried_back_recovers_the_start_of_an_error_free_log():
    dth, _, truth, site, _ = _case("turning")
    c0 = kf.coarse.carried_back(jnp.asarray(truth[-1]), jnp.asarray(dth), 0.01, site)
    assert np.max(np.abs(ARCSEC(np.asarray(frames.attitude_error(jnp.asarray(truth[0]), c0))))) < 1e-3


def _log(dth, dv):
    n = dth.shape[0]
    return ImuLog(np.arange(1, n + 1) / 100.0, np.asarray(dth), np.asarray(dv), None, 0.01, 0.0)


def test_the_fine_filter_from_the_coarse_start_on_pyins_logs():
    """Within 3 sigma of pyins's truth, and (the same filter, the same default P0) within 1" in level and
    3" in heading of a start at the truth + 0.1 deg: the coarse start costs nothing in linearisation."""
    spec = ac.make_spec(**PYINS_SPEC)
    cfg = kf.RunConfig(filter=kf.TWELVE_STATE._replace(covariance="computed"), fs_hz=100.0)
    tun = kf.make_tuning(spec, velocity_noise_mps=0.01 * np.sqrt(10.0))
    for name in ("turning_errors", "sway_centre"):
        dth, dv, truth, site, _ = _case(name)
        res = kf.align_recorded(_log(dth, dv), site, tun, cfg, coarse_window_s=60.0)
        assert res.passes.converged and len(res.passes.corrections_rad) == 1
        phi = np.asarray(frames.attitude_error(jnp.asarray(truth[-1]), res.c_n_p[-1]))
        assert np.all(np.abs(phi) < 3.0 * np.asarray(res.sigma[-1, :3])), (name, ARCSEC(phi))
        tail = (jnp.asarray(dth[WINDOW:]), jnp.asarray(dv[WINDOW:]))
        near = frames.apply_attitude_error(jnp.asarray(truth[60]), jnp.radians(jnp.full(3, 0.1)))
        a, b = (
            np.asarray(kf.align_increments(*tail, c0, site, tun, cfg, None, 60.0).c_n_p[-1]) for c0 in (res.coarse.c_n_p, near)
        )
        d = ARCSEC(np.asarray(frames.attitude_error(jnp.asarray(a), jnp.asarray(b))))
        assert np.all(np.abs(d[:2]) < 1.0) and abs(d[2]) < 3.0, (name, d)


@pytest.fixture(scope="module")
def three_position_log():
    setup, dth, dv = _simulated("three-position", 7, time_s=300.0)
    return setup, _log(dth, dv)


@pytest.mark.parametrize("start_deg", [(5.0, -5.0, 30.0), (0.0, 0.0, 90.0), (2.0, 2.0, 45.0)])
def test_a_large_start_error_converges_to_the_answer_of_a_small_one(three_position_log, start_deg):
    """A MEMS coarse stage's start (30 deg heading, 5 deg level) and beyond: the passes end within 0.1 sigma
    of the 0.1 deg start's answer (the same P0); measured 0.001-0.002 sigma, in two passes."""
    setup, log = three_position_log
    cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed"), time_s=300.0)
    tun = kf.make_tuning(setup.truth_spec, initial_attitude_sigma_deg=(5.0, 5.0, 30.0))
    c_true0 = signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, 0.0)
    out = []
    for err in ((0.1, 0.1, 0.1), start_deg):
        c0 = frames.apply_attitude_error(c_true0, jnp.radians(jnp.asarray(err)))
        out.append(kf.align_recorded(log, setup.truth.site, tun, cfg, initial_euler_rad=np.asarray(frames.dcm_to_euler(c0))))
    small, large = out
    assert large.passes.converged and len(large.passes.corrections_rad) >= 2
    d = np.asarray(frames.attitude_error(small.c_n_p[-1], large.c_n_p[-1]))
    assert np.all(np.abs(d) < 0.1 * np.asarray(small.sigma[-1, :3])), d / np.asarray(small.sigma[-1, :3])


def test_a_start_the_passes_cannot_settle_is_said_to_be_outside_the_range(three_position_log):
    setup, log = three_position_log
    cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed"), time_s=300.0)
    tun = kf.make_tuning(setup.truth_spec, initial_attitude_sigma_deg=(5.0, 5.0, 30.0))
    c0 = frames.apply_attitude_error(
        signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, 0.0), jnp.radians(jnp.asarray([0.0, 0.0, 30.0]))
    )
    res = kf.align_recorded(log, setup.truth.site, tun, cfg, initial_euler_rad=np.asarray(frames.dcm_to_euler(c0)), max_passes=1)
    assert not res.passes.converged
    verdict = kf.assess(res.nis, res.innovation_mps, res.t_s, kf.auto_tuning.AUTO_TUNING_SETTLE_S, res.passes)
    assert not verdict.consistent and any("outside the filter's range" in r for r in verdict.reasons)
