"""The swaying base: its closed forms against finite differences, and its increments against the strapdown."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import units
from aligncore.physics import earth, frames, motion, scheme, signals, strapdown
from aligncore.physics import sensor_errors as se
from aligncore.physics import sway as sw

SITE = earth.site()
SWAY = sw.make_sway([2.0, 3.0, 1.0], [6.0, 8.0, 10.0], [0.0, 30.0, 60.0], [0.3, 0.5, 1.0])
C_MEAN = frames.euler_to_dcm(jnp.array([0.01, -0.02, 0.7]))
T = jnp.linspace(0.3, 50.0, 200)
H = 1e-4  # s, the finite-difference step


def _still_rates_before_sway(profile, site, c_n_b, t):
    """The still-base formula of signals.ideal_rates as it was written before the sway existed (reference)."""
    c_b_p = scheme.turntable_dcm(profile, t)
    c_p_n = jnp.swapaxes(c_n_b @ c_b_p, -1, -2)
    w_ie_n = earth.earth_rate_n(site.lat_rad)
    g = earth.gravity(site.lat_rad, site.height_m)
    f_n = jnp.stack([jnp.zeros_like(g), jnp.zeros_like(g), g])
    return c_p_n @ w_ie_n + scheme.turntable_rate_p(profile, t), c_p_n @ f_n


def test_still_base_is_unchanged_bit_for_bit():
    prof = scheme.run_profile(scheme.preset("two-position", 60.0))
    c = frames.euler_to_dcm(jnp.array([0.02, -0.03, 0.7]))
    t = jnp.arange(1, 3001) * 0.01
    w0, f0 = _still_rates_before_sway(prof, SITE, c, t)
    w1, f1 = signals.ideal_rates(prof, SITE, c, t)
    w2, f2 = signals.ideal_rates(prof, SITE, c, t, sway=None)
    for a, b in ((w0, w1), (f0, f1), (w1, w2), (f1, f2)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    d1 = signals.ideal_increments(prof, SITE, c, t, 0.01)
    d2 = signals.ideal_increments(prof, SITE, c, t, 0.01, sway=None)
    assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(d1, d2))
    assert np.array_equal(np.asarray(signals.true_c_n_p(prof, c, t)), np.asarray(c @ scheme.turntable_dcm(prof, t)))
    spec, key = se.preset("paper"), jax.random.PRNGKey(3)
    r1 = motion.free_run(motion.Truth(prof, SITE, c), spec, key, jnp.zeros(3), n_samples=6000)
    r2 = motion.free_run(motion.Truth(prof, SITE, c, None), spec, key, jnp.zeros(3), n_samples=6000)
    assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(r1, r2))


def test_body_attitude_is_the_mean_euler_angles_plus_the_sinusoids():
    e = sw.euler_rad(SWAY, C_MEAN, T)
    w = 2 * np.pi / np.asarray(SWAY.period_s)
    want = np.asarray(frames.dcm_to_euler(C_MEAN)) + np.asarray(SWAY.amplitude_rad) * np.sin(
        np.asarray(T)[:, None] * w + np.asarray(SWAY.phase_rad)
    )
    np.testing.assert_allclose(e, want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sw.body_dcm(SWAY, C_MEAN, T), frames.euler_to_dcm(e), rtol=0, atol=1e-15)


def test_body_rate_against_finite_differences_of_the_attitude():
    """C_dot = C [omega x] and d omega / dt, by central differences (h = 1e-4 s: error ~ h^2 |d3/dt3| ~ 1e-10).

    Measured: 7.8e-11 (C_dot, |omega| up to 0.042 rad/s) and 7.2e-11 rad/s^2 (omega_dot, up to 0.039).
    """
    c = lambda t: sw.body_dcm(SWAY, C_MEAN, t)  # noqa: E731
    c_dot = (c(T + H) - c(T - H)) / (2 * H)
    w = sw.body_rate(SWAY, C_MEAN, T)
    np.testing.assert_allclose(c_dot, c(T) @ frames.skew(w), rtol=0, atol=5e-10)
    w_dot = (sw.body_rate(SWAY, C_MEAN, T + H) - sw.body_rate(SWAY, C_MEAN, T - H)) / (2 * H)
    np.testing.assert_allclose(sw.body_rate_dot(SWAY, C_MEAN, T), w_dot, rtol=0, atol=5e-10)
    assert float(jnp.max(jnp.abs(w))) > 0.03  # the test sees a real motion


def test_lever_arm_velocity_and_acceleration_against_finite_differences_of_the_position():
    """v^n and a^n against differences of the IMU position C_n_b(t) r^b.

    Measured: 8.0e-11 m/s (|v| up to 0.059) and 5.1e-8 m/s^2 (second difference: rounding / h^2; |a| up to 0.052).
    """
    pos = lambda t: jnp.einsum("...ij,j->...i", sw.body_dcm(SWAY, C_MEAN, t), SWAY.lever_arm_m)  # noqa: E731
    v = sw.imu_velocity_n(SWAY, C_MEAN, T)
    np.testing.assert_allclose(v, (pos(T + H) - pos(T - H)) / (2 * H), rtol=0, atol=5e-10)
    a = sw.imu_acceleration_n(SWAY, C_MEAN, T)
    np.testing.assert_allclose(a, (pos(T + H) - 2 * pos(T) + pos(T - H)) / H**2, rtol=0, atol=3e-7)
    c, w, v2, a2 = sw.motion_n(SWAY, C_MEAN, T)
    np.testing.assert_allclose(v2, v, rtol=0, atol=1e-16)
    np.testing.assert_allclose(a2, a, rtol=0, atol=1e-16)
    assert float(jnp.max(jnp.abs(v))) > 0.05 and float(jnp.max(jnp.abs(a))) > 0.04


def _strapdown_run(truth, fs_hz, time_s):
    """The truth's ideal increments through strapdown.step (position held), from the true start; records at 10 Hz."""
    dt = 1.0 / fs_hz
    n, m = int(round(time_s * fs_hz)), int(round(fs_hz / 10.0))
    nav = strapdown.init(
        signals.true_c_n_p(truth.profile, truth.c_n_b, 0.0, truth.sway),
        truth.site,
        sw.imu_velocity_n(truth.sway, truth.c_n_b, 0.0),
    )
    cfg = strapdown.StrapdownConfig()

    @jax.jit
    def go(nav):
        def block(nav, b):
            def one(nav, k):
                dth, dv = signals.ideal_increments(truth.profile, truth.site, truth.c_n_b, k * dt, dt, truth.sway)
                return strapdown.step(cfg, nav, dth, dv, dt, truth.site), None

            nav, _ = jax.lax.scan(one, nav, b * m + 1 + jnp.arange(m))
            return nav, (nav.v_n_mps, strapdown.c_n_p(nav))

        return jax.lax.scan(block, nav, jnp.arange(n // m))[1]

    v, c = go(nav)
    t = jnp.arange(1, n // m + 1) * m * dt
    v_err = float(jnp.max(jnp.abs(v - sw.imu_velocity_n(truth.sway, truth.c_n_b, t))))
    phi = frames.attitude_error(signals.true_c_n_p(truth.profile, truth.c_n_b, t, truth.sway), c)
    return v_err, units.rad_to_arcsec(float(jnp.max(jnp.abs(phi))))


def test_swaying_increments_keep_the_strapdown_on_the_truth():
    """60 s of a swaying, turning IMU (lever arm 1.2 m, |v| up to 0.06 m/s) through the project's strapdown.

    Measured at 100 and 200 Hz: velocity 1.34e-6 and 1.42e-6 m/s, attitude 0.0025" at both. The
    floor is the strapdown's transport rate of the sway velocity (|v|/R ~ 1e-8 rad/s), which the
    truth, on the site's n frame, leaves out (next test). A missing Coriolis term (2 w_ie x v)
    would leave ~1e-5 m/s, a missing lever-arm acceleration ~0.05 m/s.
    """
    truth = motion.Truth(scheme.run_profile(scheme.preset("two-position", 60.0)), SITE, C_MEAN, SWAY)
    v_err, phi_arcsec = _strapdown_run(truth, 100.0, 60.0)
    assert v_err < 3e-6
    assert phi_arcsec < 0.005


def test_swaying_increments_converge_on_the_truth_without_the_transport_rate(monkeypatch):
    """As above with the strapdown's transport rate set to zero: the error is then the algorithm's and falls with the rate.

    Measured: 3.1e-7 m/s, 2.4e-4" at 100 Hz; 5.3e-8 m/s, 3.0e-5" at 200 Hz.
    """
    monkeypatch.setattr(earth, "transport_rate_n", lambda v, lat, h=0.0: jnp.zeros_like(v))
    truth = motion.Truth(scheme.run_profile(scheme.preset("two-position", 60.0)), SITE, C_MEAN, SWAY)
    v100, phi100 = _strapdown_run(truth, 100.0, 60.0)
    v200, phi200 = _strapdown_run(truth, 200.0, 60.0)
    assert v100 < 6e-7 and phi100 < 5e-4
    assert v200 < 1e-7 and phi200 < 6e-5
    assert v200 < 0.3 * v100


def test_error_free_swaying_free_run_follows_the_truth():
    truth = motion.Truth(scheme.run_profile(scheme.preset("two-position", 60.0)), SITE, C_MEAN, SWAY)
    rec = motion.free_run(truth, se.preset("ideal"), jax.random.PRNGKey(0), jnp.zeros(3), n_samples=6000, record_hz=10.0)
    np.testing.assert_allclose(rec.v_n_mps, sw.imu_velocity_n(SWAY, C_MEAN, rec.t_s), rtol=0, atol=3e-6)
    assert units.rad_to_arcsec(float(jnp.max(jnp.abs(rec.phi_rad)))) < 0.005


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"amplitude_deg": [2.0, float("nan"), 1.0], "period_s": 8.0}, r"base.amplitude_deg\[1\]: must be finite, got nan"),
        ({"amplitude_deg": [2.0, -3.0, 1.0], "period_s": 8.0}, r"base.amplitude_deg\[1\] \(roll\): must be >= 0, got -3"),
        ({"amplitude_deg": [50.0, 0.0, 0.0], "period_s": 8.0}, r"base.amplitude_deg\[0\] \(pitch\): must be <= 45, got 50"),
        ({"amplitude_deg": 1.0, "period_s": [8.0, 0.0, 8.0]}, r"base.period_s\[1\] \(roll\): must be >= 0.5, got 0"),
        (
            {"amplitude_deg": [0.0, 1.0, 0.0], "period_s": [float("inf"), 8.0, 8.0]},
            r"base.period_s\[0\]: must be finite, got inf",
        ),
        (
            {"amplitude_deg": 1.0, "period_s": 8.0, "phase_deg": [0.0, 0.0, 400.0]},
            r"base.phase_deg\[2\] \(yaw\): must be <= 360, got 400",
        ),
        (
            {"amplitude_deg": 1.0, "period_s": 8.0, "lever_arm_m": [0.0, 200.0, 0.0]},
            r"base.lever_arm_m: its length must be <= 100 m, got 200 m",
        ),
        ({"amplitude_deg": [1.0, 1.0], "period_s": 8.0}, r"base.amplitude_deg: expected 3 values, got 2"),
    ],
)
def test_make_sway_refuses_bad_values_naming_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sw.make_sway(**kwargs)


def test_pitch_must_not_sway_through_ninety_degrees():
    s = sw.make_sway([40.0, 0.0, 0.0], 8.0)
    sw.check_attitude(s, [np.radians(49.0), 0.0, 0.0])
    with pytest.raises(ValueError, match=r"base.amplitude_deg\[0\] \(pitch\): 40 deg about a mean pitch of \+-50 deg reaches 90"):
        sw.check_attitude(s, [np.radians(-50.0), 0.0, 0.0])
