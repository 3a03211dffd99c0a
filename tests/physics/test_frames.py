import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore.physics import frames


def _random_euler(n, seed=0):
    r = np.random.default_rng(seed)
    return np.stack([r.uniform(-1.4, 1.4, n), r.uniform(-3.0, 3.0, n), r.uniform(-3.1, 3.1, n)], -1)


def test_euler_matrix_matches_written_out_form():
    p, r, y = 0.1, -0.2, 0.7
    cp, sp, cr, sr, cy, sy = np.cos(p), np.sin(p), np.cos(r), np.sin(r), np.cos(y), np.sin(y)
    expected = np.array(
        [
            [cy * cr - sy * sp * sr, -sy * cp, cy * sr + sy * sp * cr],
            [sy * cr + cy * sp * sr, cy * cp, sy * sr - cy * sp * cr],
            [-cp * sr, sp, cp * cr],
        ]
    )
    np.testing.assert_allclose(frames.euler_to_dcm(jnp.array([p, r, y])), expected, atol=1e-15)


def test_yaw_is_counter_clockwise_from_above():
    c = frames.euler_to_dcm(jnp.array([0.0, 0.0, np.pi / 2]))
    # body forward (y) points west after +90 deg yaw
    np.testing.assert_allclose(c @ jnp.array([0.0, 1.0, 0.0]), [-1.0, 0.0, 0.0], atol=1e-15)


def test_euler_round_trip():
    e = _random_euler(200)
    back = frames.dcm_to_euler(frames.euler_to_dcm(jnp.asarray(e)))
    np.testing.assert_allclose(back, e, atol=1e-12)


def test_quaternion_dcm_round_trip_and_product():
    e = _random_euler(200, 1)
    c = frames.euler_to_dcm(jnp.asarray(e))
    q = frames.dcm_to_quat(c)
    np.testing.assert_allclose(frames.quat_to_dcm(q), c, atol=1e-13)
    q2 = frames.quat_mul(q[:-1], q[1:])
    np.testing.assert_allclose(frames.quat_to_dcm(q2), c[:-1] @ c[1:], atol=1e-13)


@pytest.mark.parametrize("scale", [0.0, 1e-9, 1e-3, 1.0, 3.0])
def test_rotvec_round_trip_at_every_size(scale):
    rv = jnp.array([0.3, -0.5, 0.8]) / np.sqrt(0.98) * scale
    np.testing.assert_allclose(frames.dcm_to_rotvec(frames.rotvec_to_dcm(rv)), rv, atol=1e-13)
    np.testing.assert_allclose(frames.quat_to_rotvec(frames.rotvec_to_quat(rv)), rv, atol=1e-13)
    np.testing.assert_allclose(frames.quat_to_dcm(frames.rotvec_to_quat(rv)), frames.rotvec_to_dcm(rv), atol=1e-13)


def test_rotvec_gradient_finite_at_zero():
    g = jax.grad(lambda v: jnp.sum(frames.rotvec_to_quat(v) ** 3))(jnp.zeros(3))
    assert np.all(np.isfinite(g))


def test_attitude_error_convention():
    c_true = frames.euler_to_dcm(jnp.array([0.01, 0.02, 1.0]))
    phi = jnp.array([1e-4, -2e-4, 3e-3])
    c_est = frames.apply_attitude_error(c_true, phi)
    np.testing.assert_allclose(frames.attitude_error(c_true, c_est), phi, atol=1e-15)
    # first order: C_true C_est^T = I + [phi x]
    np.testing.assert_allclose(c_true @ c_est.T, np.eye(3) + frames.skew(phi), atol=1e-5)


def test_small_azimuth_error_is_minus_yaw_error_when_level():
    # phi_U > 0 means the computed frame lags: estimated yaw = true yaw - phi_U
    c_true = frames.euler_to_dcm(jnp.array([0.0, 0.0, 0.4]))
    c_est = frames.apply_attitude_error(c_true, jnp.array([0.0, 0.0, 1e-4]))
    np.testing.assert_allclose(frames.euler_error(c_true, c_est)[2], -1e-4, rtol=1e-9)
