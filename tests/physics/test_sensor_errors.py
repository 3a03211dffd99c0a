import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import units
from aligncore.io import imu_files
from aligncore.physics import sensor_errors as se


def test_paper_preset_is_table_1_in_si():
    s = se.preset("paper")
    np.testing.assert_allclose(s.gyro_bias_radps, 0.002 * math.pi / 180 / 3600)
    np.testing.assert_allclose(s.gyro_arw_radpsrs, 0.0003 * math.pi / 180 / 60)
    np.testing.assert_allclose(s.gyro_sf, 30e-6)
    np.testing.assert_allclose(s.gyro_misalignment_rad, 2 * math.pi / 180 / 3600)
    np.testing.assert_allclose(s.gyro_markov_tau_s, 3000.0)
    np.testing.assert_allclose(s.accel_bias_mps2, 20e-6 * 9.80665)
    np.testing.assert_allclose(s.accel_vrw_mpsrs, 5e-6 * 9.80665)
    assert s.gyro_misalignment_rad.shape == (6,)


def test_constant_terms_have_the_spec_sigma():
    spec = se.preset("paper")
    n = 20000
    draws = jax.vmap(lambda k: se.draw_errors(spec, k))(jax.random.split(jax.random.PRNGKey(3), n))
    tol = 4.0 / math.sqrt(2 * n)  # relative sigma of a sample std, 4 sigma
    for field, sig in [
        ("gyro_bias_radps", spec.gyro_bias_radps),
        ("gyro_sf", spec.gyro_sf),
        ("gyro_misalignment_rad", spec.gyro_misalignment_rad),
        ("accel_bias_mps2", spec.accel_bias_mps2),
        ("accel_sf", spec.accel_sf),
        ("accel_misalignment_rad", spec.accel_misalignment_rad),
        ("markov0_radps", spec.gyro_markov_radps),
    ]:
        x = np.asarray(getattr(draws, field))
        np.testing.assert_allclose(x.std(0) / np.asarray(sig), 1.0, atol=tol, err_msg=field)
        assert np.all(np.abs(x.mean(0)) < 4 * np.asarray(sig) / math.sqrt(n)), field
    # the terms are independent of each other
    c = np.corrcoef(np.asarray(draws.gyro_bias_radps)[:, 0], np.asarray(draws.accel_bias_mps2)[:, 0])[0, 1]
    assert abs(c) < 4 / math.sqrt(n)


def test_fixed_spec_takes_the_values_exactly():
    spec = se.make_spec(fixed=True, gyro_bias_dph=[0.01, 0.0, 0.0], gyro_sf_ppm=[0, 0, 30])
    e = se.draw_errors(spec, jax.random.PRNGKey(0))
    np.testing.assert_allclose(e.gyro_bias_radps, [units.dph_to_radps(0.01), 0, 0])
    np.testing.assert_allclose(e.gyro_sf, [0, 0, 30e-6])


def _noise_run(spec, fs, n, key):
    dt = 1.0 / fs
    errors = se.draw_errors(spec._replace(fixed=jnp.asarray(True)), key)
    model = se.sensor_model(spec, errors, dt)
    z = se.noise_block(key, 0, n)

    def step(m, zk):
        dth, dv, m2 = se.corrupt(model, m, jnp.zeros(3), jnp.zeros(3), dt, zk)
        return m2, (dth, dv, m)

    m0 = spec.gyro_markov_radps * jax.random.normal(jax.random.fold_in(key, 9), (3,))
    _, out = jax.lax.scan(step, m0, z)
    return out


@pytest.mark.slow
def test_random_walks_grow_as_sqrt_time():
    spec = se.make_spec(gyro_arw_dpsh=0.0003, accel_vrw_ug_rthz=5.0)
    n_runs, fs, t = 4000, 100.0, 20.0
    dth, dv, _ = jax.vmap(lambda k: _noise_run(spec, fs, int(t * fs), k))(jax.random.split(jax.random.PRNGKey(1), n_runs))
    tol = 4.0 / math.sqrt(2 * n_runs)
    np.testing.assert_allclose(np.std(np.sum(dth, 1), 0) / (float(spec.gyro_arw_radpsrs[0]) * math.sqrt(t)), 1.0, atol=tol)
    np.testing.assert_allclose(np.std(np.sum(dv, 1), 0) / (float(spec.accel_vrw_mpsrs[0]) * math.sqrt(t)), 1.0, atol=tol)


@pytest.mark.parametrize("fs", [10.0, 100.0])
def test_markov_drift_statistics_do_not_depend_on_the_rate(fs):
    tau = 2.0
    spec = se.make_spec(gyro_markov_dph=0.0003, gyro_markov_tau_s=tau)
    n_runs = 4000
    n = int(3 * tau * fs)
    _, _, m = jax.vmap(lambda k: _noise_run(spec, fs, n, k))(jax.random.split(jax.random.PRNGKey(2), n_runs))
    m = np.asarray(m)  # (runs, n, 3): state at the start of each sample
    sig = float(spec.gyro_markov_radps[0])
    lag = int(tau * fs)
    np.testing.assert_allclose(m[:, -1].std(0) / sig, 1.0, atol=4 / math.sqrt(2 * n_runs))
    rho = np.mean(m[:, 0] * m[:, lag], 0) / sig**2
    np.testing.assert_allclose(rho, math.exp(-1.0), atol=4 / math.sqrt(n_runs))


def test_toml_round_trip_and_units_in_keys(tmp_path):
    spec = se.preset("paper")
    text = imu_files.dumps(spec)
    assert "gyro_bias_dph = 0.002" in text
    back = imu_files.loads(text)
    for a, b in zip(back, spec):
        np.testing.assert_allclose(a, b, rtol=1e-14)
    per_axis = imu_files.loads("gyro_bias_dph = [0.01, 0.0, 0.002]\nfixed = true\n")
    np.testing.assert_allclose(per_axis.gyro_bias_radps[0], units.dph_to_radps(0.01))
    assert bool(per_axis.fixed)


@pytest.mark.parametrize(
    "text,msg",
    [
        ("gyro_bias_dhp = 0.01\n", "unknown key 'gyro_bias_dhp'"),
        ('gyro_bias_dph = "small"\n', "gyro_bias_dph: expected a number or 3 numbers, got 'small'"),
        ("gyro_bias_dph = nan\n", "gyro_bias_dph: must be finite"),
        ("gyro_bias_dph = [0.1, 0.2]\n", "gyro_bias_dph: expected 3 values, got 2"),
        ("accel_bias_ug = -3.0\n", "accel_bias_ug[0]: must be >= 0, got -3"),
        ("gyro_markov_dph = 0.001\n", "gyro_markov_tau_s: missing"),
        ("gyro_markov_dph = 0.001\ngyro_markov_tau_s = 0.0\n", "gyro_markov_tau_s[0]: must be > 0, got 0"),
        ('fixed = "yes"\n', "fixed: expected true or false, got 'yes'"),
    ],
)
def test_bad_imu_toml_names_field_and_value(text, msg):
    with pytest.raises(ValueError) as e:
        imu_files.loads(text)
    assert msg in str(e.value)
