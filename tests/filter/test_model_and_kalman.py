import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import filter as kf
from aligncore import units
from aligncore.physics import earth, frames
from aligncore.physics import sensor_errors as se

SITE = earth.site()


def test_paper_state_vector_and_augmentations_by_configuration():
    assert kf.state_names(kf.THIRTEEN_STATE) == [
        "phi_E",
        "phi_N",
        "phi_U",
        "dv_E",
        "dv_N",
        "dv_U",
        "eps_x",
        "eps_y",
        "eps_z",
        "nabla_x",
        "nabla_y",
        "nabla_z",
        "dkg_z",
    ]
    assert kf.n_states(kf.TWELVE_STATE) == 12
    full = kf.FilterConfig(gyro_sf_axes="xyz", gyro_misalignment=True, gyro_markov=True, accel_sf=True, accel_misalignment=True)
    assert kf.n_states(full) == 12 + 3 + 6 + 3 + 3 + 6
    assert kf.state_names(full)[15:21] == ["gmis_xy", "gmis_xz", "gmis_yx", "gmis_yz", "gmis_zx", "gmis_zy"]


@pytest.mark.parametrize(
    "bad,msg",
    [
        (dict(gyro_sf_axes="zz"), "filter.gyro_sf_axes"),
        (dict(gyro_sf_axes="w"), "filter.gyro_sf_axes"),
        (dict(covariance="shared"), "filter.covariance: must be one of nominal, computed; got 'shared'"),
        (dict(update_hz=0.0), "filter.update_hz: must be > 0, got 0"),
        (dict(model_rate="update"), "filter.model_rate: must be one of sample, step; got 'update'"),
    ],
)
def test_bad_filter_config(bad, msg):
    with pytest.raises(ValueError) as e:
        kf.states.layout(kf.FilterConfig(**bad))
    assert msg in str(e.value)


def _model(cfg, c_n_p, w, f):
    return kf.model.continuous_model(cfg, se.preset("paper"), c_n_p, w, f, SITE.lat_rad, SITE.height_m)


def test_error_model_matches_eqs_5_and_6_numerically():
    """F against finite differences of the nonlinear attitude/velocity error rates."""
    cfg = kf.FilterConfig(gyro_sf_axes="xyz", gyro_misalignment=True, accel_sf=True, accel_misalignment=True)
    c = frames.euler_to_dcm(jnp.array([0.1, -0.2, 0.9]))
    w = jnp.array([0.01, -0.3, 0.5])
    g = float(earth.gravity(SITE.lat_rad, SITE.height_m))
    f = c.T @ jnp.array([0.0, 0.0, g])
    F, _ = _model(cfg, c, w, f)
    w_ie = earth.earth_rate_n(SITE.lat_rad)
    rm, rn = earth.radii(SITE.lat_rad, SITE.height_m)

    def rates(x):
        phi, dv = x[0:3], x[3:6]
        sf, gm, asf, am = x[12:15], x[15:21], x[21:24], x[24:30]
        dw = (jnp.diag(sf) + se.misalignment_matrix(gm)) @ w + x[6:9]
        df = (jnp.diag(asf) + se.misalignment_matrix(am)) @ f + x[9:12]
        dw_in = jnp.array([-dv[1] / rm, dv[0] / rn, dv[0] * jnp.tan(SITE.lat_rad) / rn])
        phi_dot = jnp.cross(phi, w_ie) + dw_in - c @ dw
        dv_dot = -jnp.cross(phi, c @ f) - jnp.cross(2 * w_ie, dv) + c @ df
        return jnp.concatenate([phi_dot, dv_dot])

    J = jax.jacfwd(rates)(jnp.zeros(30))
    np.testing.assert_allclose(F[0:6], J, atol=1e-12)
    assert np.all(np.asarray(F[6:]) == 0.0)


def test_paper_f1_row_four_typo_is_not_reproduced():
    c = jnp.eye(3)
    f = jnp.array([0.0, 0.3, 9.79])  # tilted: f_N != 0
    F, _ = _model(kf.THIRTEEN_STATE._replace(specific_force="measured"), c, jnp.zeros(3), f)
    np.testing.assert_allclose(F[3, 0:3], [0.0, -9.79, 0.3], atol=1e-15)


def test_still_base_model_takes_f_n_from_gravity_not_from_the_ins_attitude():
    """A tilted INS attitude must not leak into F[dv, phi]: f^n = -g^n of the site."""
    g = float(earth.gravity(earth.site().lat_rad, earth.site().height_m))
    c_tilted = frames.euler_to_dcm(jnp.radians(jnp.array([0.5, 0.5, 1.0])))
    F, _ = _model(kf.THIRTEEN_STATE, c_tilted, jnp.zeros(3), jnp.array([0.0, 0.0, g]))
    np.testing.assert_allclose(F[3:6, 0:3], [[0.0, -g, 0.0], [g, 0.0, 0.0], [0.0, 0.0, 0.0]], atol=1e-12)
    Fm, _ = _model(kf.THIRTEEN_STATE._replace(specific_force="measured"), c_tilted, jnp.zeros(3), jnp.array([0.0, 0.0, g]))
    assert abs(float(Fm[3, 2])) > 0.08  # the measured form carries the 0.5 deg tilt (~0.085 m/s^2)
    with pytest.raises(ValueError, match="filter.specific_force: must be one of gravity, measured; got 'none'"):
        kf.FilterConfig(specific_force="none")


def test_thirteenth_column_is_eq_27():
    c = frames.rot_z(jnp.asarray(0.7))
    w = jnp.array([0.0, 0.0, 0.4])
    F, _ = _model(kf.THIRTEEN_STATE, c, w, jnp.array([0.0, 0.0, 9.8]))
    np.testing.assert_allclose(F[0:3, 12], -(c @ jnp.array([0.0, 0.0, 0.4])), atol=1e-15)


def test_series_discretisation_matches_van_loan_over_a_filter_step():
    cfg = kf.FilterConfig(gyro_sf_axes="z", gyro_markov=True)
    c = frames.euler_to_dcm(jnp.array([0.01, 0.02, 0.3]))
    F, Q = _model(cfg, c, jnp.array([1e-5, 4e-5, 0.6]), c.T @ jnp.array([0.0, 0.0, 9.79]))
    F_s, Q_s = kf.model.scale_model(cfg, F, Q)
    dt, k = 0.01, 10
    model = kf.kalman.empty_step(F.shape[0], F.dtype)
    for _ in range(k):
        model = kf.kalman.accumulate(model, F_s, Q_s, dt)
    n = F.shape[0]
    T = k * dt
    vl = jax.scipy.linalg.expm(jnp.block([[-F_s, Q_s], [jnp.zeros((n, n)), F_s.T]]) * T)
    phi_exact = vl[n:, n:].T
    q_exact = phi_exact @ vl[:n, n:]
    np.testing.assert_allclose(model.phi, phi_exact, atol=1e-9 * float(jnp.max(jnp.abs(phi_exact))))
    # Q: rectangle rule per sample, exact to O(dt) of the step
    np.testing.assert_allclose(model.q, q_exact, rtol=2e-2, atol=1e-6 * float(jnp.max(jnp.abs(q_exact))))


def test_update_is_joseph_and_matches_the_textbook_gain():
    r = np.random.default_rng(0)
    a = r.normal(size=(13, 13))
    P = jnp.asarray(a @ a.T + 13 * np.eye(13))
    H = kf.states.measurement_matrix(kf.THIRTEEN_STATE, P.dtype)
    R = jnp.eye(3) * 0.3
    x, P2, K = kf.kalman.update(jnp.zeros(13), P, jnp.array([0.1, -0.2, 0.3]), H, R)
    K_ref = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    np.testing.assert_allclose(K, K_ref, rtol=1e-12)
    np.testing.assert_allclose(P2, (np.eye(13) - K_ref @ H) @ P, atol=1e-10)
    assert float(jnp.max(jnp.abs(P2 - P2.T))) == 0.0
    h = kf.kalman.health(P2)
    assert float(h.min_pivot) > 0 and not bool(h.nan)


def test_initial_covariance_uses_the_filter_spec_sigmas():
    t = kf.make_tuning(se.preset("paper"))
    P0 = kf.states.initial_covariance(kf.THIRTEEN_STATE, t)
    sig = np.sqrt(np.diag(P0)) * kf.states.state_scale(kf.THIRTEEN_STATE)
    np.testing.assert_allclose(units.rad_to_deg(sig[0:3]), [0.5, 0.5, 1.0])
    np.testing.assert_allclose(units.radps_to_dph(sig[6:9]), 0.002)
    np.testing.assert_allclose(units.mps2_to_ug(sig[9:12]), 20.0)
    np.testing.assert_allclose(sig[12], 30e-6)


def test_bad_tuning():
    with pytest.raises(ValueError, match=r"filter.velocity_noise_mps\[0\]: must be > 0, got 0"):
        kf.make_tuning(se.preset("paper"), velocity_noise_mps=0.0)
    with pytest.raises(ValueError, match="filter.initial_attitude_sigma_deg: must be finite"):
        kf.make_tuning(se.preset("paper"), initial_attitude_sigma_deg=float("nan"))
