"""The Schmidt consider covariance: the sigma covers the error terms the filter does not estimate; the estimate stays."""

import aligncore

aligncore.enable_x64()

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import aligncore as ac  # noqa: E402
from aligncore import filter as kf  # noqa: E402
from aligncore.io.logs import ImuLog  # noqa: E402
from aligncore.physics import frames, signals  # noqa: E402


@pytest.mark.slow
def test_consider_covers_the_gyro_misalignments_of_a_rotating_log_and_keeps_the_estimate():
    """aligncore's rotation-scheme log of the paper's IMU (300 s, coarse start): the 13-state level error is
    about 2" (its 2" gyro misalignments, which it does not estimate); its own sigma says 0.2", the consider
    sigma 2" (measured at 600 s: z = -14.0, 7.6 plain; -1.0, 0.5 with consider)."""
    setup = ac.make_setup(ac.load_scheme("rotation", 300.0), ac.load_imu("paper"), body_euler_rad=np.radians([0.0, 0.0, 40.0]))
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(2), kf.RunConfig(time_s=300.0, noise="per-sample"))
    log = ImuLog(np.arange(1, 30001) / 100.0, np.asarray(dth), np.asarray(dv), None, 0.01, 0.0)
    cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed"), time_s=300.0)
    c_end = signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, 300.0)
    plain, cons = (
        kf.align_recorded(log, setup.truth.site, setup.tuning, cfg, coarse_window_s=60.0, consider=c) for c in (False, True)
    )
    np.testing.assert_array_equal(np.asarray(plain.c_n_p), np.asarray(cons.c_n_p))
    phi = np.asarray(frames.attitude_error(c_end, cons.c_n_p[-1]))
    z_plain, z_cons = phi / np.asarray(plain.sigma[-1, :3]), phi / np.asarray(cons.sigma[-1, :3])
    assert np.max(np.abs(z_plain[:2])) > 5.0, z_plain
    assert np.all(np.abs(z_cons) < 3.0), z_cons
    assert np.all(np.asarray(cons.sigma[-1, :2]) > 5.0 * np.asarray(plain.sigma[-1, :2]))  # the level's unestimated part


def test_the_consider_structure_holds_every_filters_states():
    for fcfg in (kf.TWELVE_STATE, kf.THIRTEEN_STATE, kf.FilterConfig(gyro_sf_axes="xyz", gyro_misalignment=True)):
        idx = kf.ins.consider_index(fcfg)
        full = kf.state_names(kf.ins.consider_config(fcfg))
        assert [full[i] for i in idx] == kf.state_names(fcfg) and len(full) == 33


def test_the_consider_p0_holds_the_filters_own_p0():
    setup = ac.make_setup(ac.load_scheme("rotation", 60.0), ac.load_imu("paper"))
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(0), kf.RunConfig(time_s=60.0))
    ca = kf.coarse_align(dth, dv, 0.01, setup.truth.site, setup.truth_spec)
    for fcfg in (kf.TWELVE_STATE, kf.THIRTEEN_STATE):
        full, own = kf.ins.consider_config(fcfg), np.ix_(kf.ins.consider_index(fcfg), kf.ins.consider_index(fcfg))
        np.testing.assert_array_equal(
            np.asarray(kf.coarse.initial_covariance(full, setup.tuning, ca))[own],
            np.asarray(kf.coarse.initial_covariance(fcfg, setup.tuning, ca)),
        )
        np.testing.assert_array_equal(
            np.asarray(kf.states.initial_covariance(full, setup.tuning))[own],
            np.asarray(kf.states.initial_covariance(fcfg, setup.tuning)),
        )


@pytest.mark.slow
def test_simulated_runs_carry_the_consider_covariance_and_keep_the_estimate():
    """Two-position, 60 s, paper IMU, the shared pass: consider=True leaves each run's records and widens the level
    sigma to what the unestimated misalignments leave (2" against the filter's own 0.2")."""
    setup = ac.make_setup(ac.load_scheme("two-position", 60.0), ac.load_imu("paper"))
    key = jax.random.PRNGKey(4)
    runs = {
        c: kf.align(setup, key, kf.RunConfig(filter=kf.THIRTEEN_STATE._replace(consider=c), time_s=60.0, measurement_noise=True))
        for c in (False, True)
    }
    np.testing.assert_array_equal(np.asarray(runs[False].record.phi_rad), np.asarray(runs[True].record.phi_rad))
    own, cons = np.asarray(runs[False].sigma), np.asarray(runs[True].sigma)
    assert np.all(cons >= own * (1 - 1e-9))
    assert cons[-1, 0] > 3 * own[-1, 0]
    nees_own = np.asarray(runs[False].record.consistency.attitude_nees)
    nees_cons = np.asarray(runs[True].record.consistency.attitude_nees)
    assert np.mean(nees_cons[-20:]) < np.mean(nees_own[-20:]) / 5


@pytest.mark.slow
def test_the_per_run_consider_covariance_agrees_with_the_shared_one():
    """The same from a 0.01 deg start, per run (computed) against shared (nominal): the per-run F follows the
    measured increments, 0.73 % apart here, as the filter's own covariance (0.81 %)."""
    near = ac.make_setup(ac.load_scheme("two-position", 60.0), ac.load_imu("paper"), phi0_rad=np.radians([0.01, 0.01, 0.01]))
    f = kf.THIRTEEN_STATE._replace(consider=True)
    key = jax.random.PRNGKey(4)
    both = [kf.align(near, key, kf.RunConfig(filter=f._replace(covariance=m), time_s=60.0)) for m in ("nominal", "computed")]
    np.testing.assert_allclose(np.asarray(both[1].sigma), np.asarray(both[0].sigma), rtol=2e-2)
