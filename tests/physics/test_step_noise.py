"""The per-step noise draws (sensor_errors.corrupt_step) against the per-sample law they stand for."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore.physics import sensor_errors as se


@pytest.mark.parametrize("k", [1, 2, 3, 10, 20])
def test_shares_are_orthonormal_and_reproduce_sum_and_first_moment(k):
    w = se.white_shares(k)
    r = 1 if k == 1 else 2
    np.testing.assert_allclose(w[:, :r].T @ w[:, :r], np.eye(r), atol=1e-14)  # (u, w) -> samples keeps the law of (u, w)
    z = np.random.default_rng(k).normal(size=k)
    c = np.arange(k) - 0.5 * (k - 1)
    u, v = z.sum() / math.sqrt(k), (c @ z) / math.sqrt(max(c @ c, 1e-300))
    share = w @ np.array([u, v])
    np.testing.assert_allclose(share.sum(), z.sum(), atol=1e-12)
    np.testing.assert_allclose(c @ share, c @ z, atol=1e-12)
    # any weight affine in the sample index sees the same value
    a = 0.3 + 1.7 * np.arange(k)
    np.testing.assert_allclose(a @ share, a @ z, atol=1e-12)


def _bridge_weights(a, k):
    """E[m_j | m_0, m_k] weights from the stationary AR(1) covariance a^|i-j| (direct Gaussian conditioning)."""
    idx = np.arange(k + 1)
    cov = a ** np.abs(idx[:, None] - idx[None, :])
    ends = [0, k]
    return cov[:k][:, ends] @ np.linalg.inv(cov[np.ix_(ends, ends)])


@pytest.mark.parametrize("tau_s", [0.05, 3.0, 3000.0])
def test_markov_bridge_is_the_conditional_mean(tau_s):
    dt, k = 0.01, 10
    spec = se.make_spec(gyro_markov_dph=1.0, gyro_markov_tau_s=tau_s)
    noise = se.step_noise(spec, dt, k)
    want = _bridge_weights(math.exp(-dt / tau_s), k)
    np.testing.assert_allclose(np.asarray(noise.markov_from_start[:, 0]), want[:, 0], atol=1e-9)
    np.testing.assert_allclose(np.asarray(noise.markov_from_end[:, 0]), want[:, 1], atol=1e-9)
    np.testing.assert_allclose(noise.markov_phi, math.exp(-k * dt / tau_s), rtol=1e-14)


def test_markov_bridge_holds_for_a_very_long_time_constant():
    noise = se.step_noise(se.make_spec(gyro_markov_dph=1.0, gyro_markov_tau_s=1e8), 1e-4, 10)
    j = np.arange(10)
    np.testing.assert_allclose(np.asarray(noise.markov_from_end[:, 0]), j / 10, atol=1e-6)  # linear interpolation
    np.testing.assert_allclose(np.asarray(noise.markov_from_start[:, 0] + noise.markov_from_end[:, 0]), 1.0, atol=1e-6)


def _step_and_samples(spec, k, dt, key):
    """(per-step increments, per-sample increments) of one step from the same sum and first moment."""
    errors = se.draw_errors(spec, key)
    model = se.sensor_model(spec, errors, dt)
    z = np.array(jax.random.normal(key, (k, se.NOISE_DIM)))
    z[:, 6:9] = 0.0
    c = np.arange(k) - 0.5 * (k - 1)
    stats = np.concatenate([z[:, :6].sum(0) / math.sqrt(k), c @ z[:, :6] / math.sqrt(c @ c), np.zeros(3)])
    noise = se.step_noise(spec, dt, k)
    rng = np.random.default_rng(0)
    dth0, dv0 = jnp.asarray(rng.normal(size=(k, 3)) * 1e-3), jnp.asarray(rng.normal(size=(k, 3)) * 0.1)
    per_step = se.corrupt_step(model, noise, jnp.zeros(3), dth0, dv0, dt, jnp.asarray(stats))
    per_sample = []
    m = jnp.zeros(3)
    for j in range(k):
        a, b, m = se.corrupt(model, m, dth0[j], dv0[j], dt, jnp.asarray(z[j]))
        per_sample.append((a, b))
    return per_step, [jnp.stack(x) for x in zip(*per_sample)]


def test_a_step_keeps_the_sum_and_first_moment_of_the_sample_noise():
    spec = se.make_spec(gyro_arw_dpsh=0.1, accel_vrw_ug_rthz=100.0, gyro_bias_dph=1.0, gyro_sf_ppm=100.0, accel_bias_ug=100.0)
    k, dt = 10, 0.01
    (dth_s, dv_s, _), (dth, dv) = _step_and_samples(spec, k, dt, jax.random.PRNGKey(4))
    c = np.arange(k) - 0.5 * (k - 1)
    for got, want in ((dth_s, dth), (dv_s, dv)):
        np.testing.assert_allclose(np.sum(got, 0), np.sum(want, 0), rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(c @ np.asarray(got), c @ np.asarray(want), rtol=1e-10, atol=1e-18)
        assert not np.allclose(got, want)  # the individual samples differ: only the statistics are kept


def test_markov_end_point_has_the_exact_step_law():
    spec = se.make_spec(gyro_markov_dph=0.1, gyro_markov_tau_s=0.5)
    dt, k, n = 0.01, 10, 20000
    model = se.sensor_model(spec, se.draw_errors(spec, jax.random.PRNGKey(0)), dt)
    noise = se.step_noise(spec, dt, k)
    m0 = jnp.full(3, float(spec.gyro_markov_radps[0]))
    z = jax.random.normal(jax.random.PRNGKey(1), (n, se.STEP_NOISE_DIM))
    _, _, m_end = jax.vmap(lambda zz: se.corrupt_step(model, noise, m0, jnp.zeros((k, 3)), jnp.zeros((k, 3)), dt, zz))(z)
    phi = math.exp(-k * dt / 0.5)
    sigma = float(spec.gyro_markov_radps[0])
    np.testing.assert_allclose(np.mean(m_end, 0) / (phi * sigma), 1.0, atol=4 * math.sqrt(1 - phi**2) / phi / math.sqrt(n))
    np.testing.assert_allclose(np.std(m_end, 0) / (sigma * math.sqrt(1 - phi**2)), 1.0, atol=4 / math.sqrt(2 * n))
