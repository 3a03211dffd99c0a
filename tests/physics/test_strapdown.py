import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import units
from aligncore.physics import earth, frames, motion, scheme, signals, strapdown
from aligncore.physics import sensor_errors as se

SITE = earth.site()
N600 = 60000


def _truth(name, euler=(0.0, 0.0, 0.0)):
    return motion.Truth(scheme.run_profile(scheme.preset(name)), SITE, frames.euler_to_dcm(jnp.asarray(euler)))


@pytest.mark.parametrize("name", ["static", "two-position", "three-position", "rotation"])
def test_error_free_imu_reproduces_truth(name):
    rec = motion.free_run(
        _truth(name, (0.02, -0.03, 0.7)), se.preset("ideal"), jax.random.PRNGKey(0), jnp.zeros(3), n_samples=N600
    )
    assert rec.t_s.shape == (600,)
    assert float(jnp.max(jnp.abs(units.rad_to_arcsec(rec.phi_rad)))) < 0.01
    assert float(jnp.max(jnp.abs(rec.v_n_mps))) < 1e-3


def test_error_free_multi_axis_scheme_reproduces_truth():
    s = scheme.Scheme(
        "xz",
        [
            scheme.Dwell(10.0),
            scheme.Rotate("x", 1.2, 6.0),
            scheme.Dwell(5.0),
            scheme.Rotate("y", -2.0, 8.0, 2.0),
            scheme.Rotate("z", 3.0, 6.0),
            scheme.Dwell(5.0),
        ],
    )
    truth = motion.Truth(scheme.run_profile(s), SITE, frames.euler_to_dcm(jnp.array([0.1, 0.2, -1.0])))
    rec = motion.free_run(truth, se.preset("ideal"), jax.random.PRNGKey(0), jnp.zeros(3), n_samples=4000)
    assert float(jnp.max(jnp.abs(units.rad_to_arcsec(rec.phi_rad)))) < 0.01
    assert float(jnp.max(jnp.abs(rec.v_n_mps))) < 1e-3


def test_ideal_increments_integrate_the_closed_form_rates():
    truth = _truth("two-position")
    t_end, dt = 300.0, 0.01
    dth, dv = signals.ideal_increments(truth.profile, SITE, truth.c_n_b, t_end, dt)
    ts = jnp.linspace(t_end - dt, t_end, 2001)
    w, f = signals.ideal_rates(truth.profile, SITE, truth.c_n_b, ts)
    np.testing.assert_allclose(dth, jnp.trapezoid(w, ts, axis=0), rtol=1e-7)
    np.testing.assert_allclose(dv, jnp.trapezoid(f, ts, axis=0), rtol=1e-7)


def test_z_gyro_bias_drifts_azimuth_six_arcsec_in_600_s():
    spec = se.make_spec(fixed=True, gyro_bias_dph=[0.0, 0.0, 0.01])
    rec = motion.free_run(_truth("static"), spec, jax.random.PRNGKey(0), jnp.zeros(3), n_samples=N600)
    phi_u = units.rad_to_arcsec(float(rec.phi_rad[-1, 2]))
    assert phi_u == pytest.approx(-6.0, abs=0.01)


def test_feedback_correction_removes_the_error():
    c_true = frames.euler_to_dcm(jnp.array([0.01, 0.02, 0.3]))
    phi = jnp.array([2e-4, -1e-4, 5e-3])
    st = strapdown.init(frames.apply_attitude_error(c_true, phi), SITE, jnp.array([0.1, 0.0, -0.2]))
    st = strapdown.correct(st, phi, jnp.array([0.1, 0.0, -0.2]))
    np.testing.assert_allclose(strapdown.c_n_p(st), c_true, atol=1e-15)
    np.testing.assert_allclose(st.v_n_mps, 0.0, atol=1e-15)


def test_compile_once_for_any_parameter_values_and_segment_count():
    spec = se.preset("ideal")
    a = motion.Truth(scheme.run_profile(scheme.preset("three-position")), SITE, jnp.eye(3))
    # other values, axes and segment count (4 against 5): one program, through the run profile's padding
    p2 = scheme.run_profile(
        scheme.Scheme(
            "4p", [scheme.Dwell(100.0), scheme.Rotate("z", 2.0, 20.0), scheme.Dwell(360.0), scheme.Rotate("x", -1.0, 5.0)]
        )
    )
    b = motion.Truth(p2, SITE, frames.euler_to_dcm(jnp.array([0.0, 0.0, 1.0])))
    motion.free_run(a, spec, jax.random.PRNGKey(0), jnp.zeros(3), n_samples=2000)
    n0 = motion.free_run._cache_size()
    motion.free_run(b, spec, jax.random.PRNGKey(1), jnp.ones(3) * 1e-3, n_samples=2000)
    assert motion.free_run._cache_size() == n0


def test_sample_rate_must_fit_the_run():
    with pytest.raises(ValueError, match="sample_rate_hz: total time 600.005 s is not a whole number"):
        signals.num_samples(600.005, 100.0)
    with pytest.raises(ValueError, match="sample_rate_hz: must be > 0"):
        signals.num_samples(600.0, 0.0)
    assert signals.num_samples(600.0, 100.0) == 60000
