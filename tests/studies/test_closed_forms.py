import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import units
from aligncore.physics import earth, frames
from aligncore.studies import closed_forms

LAT = units.deg_to_rad(34.2)
G_SITE = float(earth.gravity(LAT, 400.0))
RAD_TO_ARCSEC = 180.0 / math.pi * 3600.0  # independent of aligncore.units
W_IE = 7.292115e-5


def _cumtrapz(y, x):
    """Cumulative trapezoid along the first axis, starting at 0 (works on numpy < 2 too)."""
    dx = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    return np.concatenate([np.zeros_like(y[:1]), np.cumsum(0.5 * (y[1:] + y[:-1]) * dx, axis=0)])


def _sf2(x):
    """x rounded to 2 significant figures."""
    return float(f"{x:.2g}")


# --- classic limits


def test_level_limit_20ug():
    # different E and N biases so a swapped or sign-flipped component fails
    phi_e, phi_n = closed_forms.level_limit(units.ug_to_mps2(20.0), units.ug_to_mps2(-10.0), G_SITE)
    assert float(phi_e) * RAD_TO_ARCSEC == pytest.approx(10e-6 * 9.80665 / G_SITE * RAD_TO_ARCSEC, rel=1e-12)
    assert float(phi_n) * RAD_TO_ARCSEC == pytest.approx(20e-6 * 9.80665 / G_SITE * RAD_TO_ARCSEC, rel=1e-12)
    assert float(phi_n) * RAD_TO_ARCSEC == pytest.approx(4.130, abs=1e-3)  # "about 4.1 arcsec"


def test_azimuth_limit_gyro_and_accel_terms_at_34_2_north():
    eps_e = units.dph_to_radps(0.002)
    nab_e = units.ug_to_mps2(20.0)
    gyro = float(closed_forms.azimuth_limit(eps_e, 0.0, LAT, G_SITE)) * RAD_TO_ARCSEC
    accel = float(closed_forms.azimuth_limit(0.0, nab_e, LAT, G_SITE)) * RAD_TO_ARCSEC
    both = float(closed_forms.azimuth_limit(eps_e, nab_e, LAT, G_SITE)) * RAD_TO_ARCSEC
    # independent: 0.002 deg/h over 15.041 deg/h * cos L, in arcsec; 20 ug tan L / g
    gyro_ref = -0.002 / (15.041067 * math.cos(math.radians(34.2))) * RAD_TO_ARCSEC  # rate ratio = rad
    accel_ref = 20e-6 * 9.80665 * math.tan(math.radians(34.2)) / G_SITE * RAD_TO_ARCSEC
    assert _sf2(gyro) == _sf2(gyro_ref) == -33.0
    assert _sf2(accel) == _sf2(accel_ref) == 2.8
    assert gyro == pytest.approx(gyro_ref, rel=1e-6)
    assert accel == pytest.approx(accel_ref, rel=1e-9)
    assert both == pytest.approx(gyro + accel, rel=1e-12)


def test_noise_limited_azimuth_sigma_for_the_paper_imu():
    sigma = closed_forms.noise_limited_azimuth_sigma(
        units.dpsh_to_radpsrs(0.0003), units.ugrthz_to_mpsrs(5.0), 600.0, LAT, G_SITE
    )
    sigma_as = float(sigma) * RAD_TO_ARCSEC  # 13.0447 arcsec (g at 400 m)
    assert 12.5 < sigma_as < 13.5
    # independent evaluation of the same formula
    arw = 0.0003 * math.pi / 180 / 60
    vrw = 5e-6 * 9.80665
    ref = math.hypot(arw / math.sqrt(600), 4 * vrw / (G_SITE * 600**1.5)) / (W_IE * math.cos(LAT))
    assert sigma_as == pytest.approx(ref * RAD_TO_ARCSEC, rel=1e-12)


# --- Sec. 3.1.1


def test_eq7_rotation_mean_east_drift():
    eps = 1e-7
    w = math.pi / 10.0
    assert float(closed_forms.equivalent_east_drift_rotation(eps, w, 10.0)) == pytest.approx(0.0, abs=1e-22)
    assert float(closed_forms.equivalent_east_drift_rotation(eps, w, 5.0)) == pytest.approx(eps * 2 / math.pi, rel=1e-12)
    assert float(closed_forms.equivalent_east_drift_rotation(eps, 0.0, 10.0)) == pytest.approx(eps, rel=1e-12)


def test_eq8_zero_for_equal_dwells_and_180_turn():
    eps = units.dph_to_radps(0.01)
    w = math.pi / 10.0  # 180 deg in 10 s
    assert float(closed_forms.two_position_equivalent_east_drift_x(eps, 295.0, 10.0, 295.0, w)) == pytest.approx(
        0.0, abs=1e-12 * eps
    )
    # unequal dwells: the 180 deg turn adds nothing, the dwell imbalance remains
    v = float(closed_forms.two_position_equivalent_east_drift_x(eps, 395.0, 10.0, 195.0, w))
    assert v == pytest.approx(eps * 200.0 / 600.0, rel=1e-12)
    # a 90 deg turn does contribute: eps * int_0^ts cos(wt) dt = eps / w
    v90 = float(closed_forms.two_position_equivalent_east_drift_x(eps, 295.0, 5.0, 295.0, w))
    assert v90 == pytest.approx(eps / w / 595.0, rel=1e-12)


@pytest.mark.parametrize("angle_deg", [90.0, 180.0, 270.0])
def test_eq9_closed_form_against_numerical_integration(angle_deg):
    eps_y = units.dph_to_radps(0.01)
    ts = 10.0
    w = math.radians(angle_deg) / ts
    total = 600.0
    t = np.linspace(0.0, ts, 20001)
    ref = -_cumtrapz(eps_y * np.sin(w * t), t)[-1] / total
    got = float(closed_forms.two_position_equivalent_east_drift_y(eps_y, total, w, ts))
    assert got == pytest.approx(ref, rel=1e-7)


def test_eq9_180_turn_equals_minus_2_eps_over_w_t():
    eps_y = units.dph_to_radps(0.01)
    w, ts, total = math.pi / 10.0, 10.0, 600.0
    got = float(closed_forms.two_position_equivalent_east_drift_y(eps_y, total, w, ts))
    assert got == pytest.approx(-2.0 * eps_y / (w * total), rel=1e-12)


def test_eq10_and_eq11():
    eps = units.dph_to_radps(0.01)
    az = float(closed_forms.azimuth_error_from_east_drift(eps, LAT)) * RAD_TO_ARCSEC
    assert az == pytest.approx(-eps / (W_IE * math.cos(LAT)) * RAD_TO_ARCSEC, rel=1e-12)
    # 0.01 deg/h over 600 s: full drift 6 arcsec, Eq. 11 half of it, negative
    assert float(closed_forms.azimuth_error_z_gyro_bias(eps, 600.0)) * RAD_TO_ARCSEC == pytest.approx(-3.0, rel=1e-9)


def test_eq12_eq13_vanish_over_whole_turns_only():
    ex, ey = units.dph_to_radps(0.01), units.dph_to_radps(-0.007)
    w = math.radians(6.0)  # 60 s per turn
    for t in (60.0, 120.0, 600.0):
        assert float(closed_forms.rotation_equivalent_east_drift(ex, ey, w, t)) == pytest.approx(0.0, abs=1e-12 * ex)
        assert float(closed_forms.rotation_azimuth_error(ex, ey, w, t, LAT)) == pytest.approx(0.0, abs=1e-12)
    # a part turn leaves a residual, equal to the numerical mean
    t_end = 25.0
    tt = np.linspace(0.0, t_end, 20001)
    ref = _cumtrapz(ex * np.cos(w * tt) - ey * np.sin(w * tt), tt)[-1] / t_end
    got = float(closed_forms.rotation_equivalent_east_drift(ex, ey, w, t_end))
    assert abs(got) > 0.1 * ex
    assert got == pytest.approx(ref, rel=1e-7)
    az = float(closed_forms.rotation_azimuth_error(ex, ey, w, t_end, LAT))
    assert az == pytest.approx(-ref / (W_IE * math.cos(LAT)), rel=1e-7)


# --- Sec. 3.1.2


def _scale_factor_numeric(dk, w, t_end, n=40001):
    t = np.linspace(0.0, t_end, n)
    wie_n = np.array([0.0, W_IE * math.cos(LAT), W_IE * math.sin(LAT)])
    c_n_p = np.asarray(frames.rot_z(w * t))
    w_ip = np.einsum("kji,j->ki", c_n_p, wie_n) + np.array([0.0, 0.0, w])
    rate = np.einsum("kij,kj->ki", c_n_p, np.asarray(dk) * w_ip)
    return _cumtrapz(rate, t)[-1]


def test_eq16_against_numerical_integration():
    dk = (30e-6, -20e-6, 30e-6)
    w, t_end = math.pi / 10.0, 7.0  # stop mid-turn so the periodic terms are non-zero
    num = _scale_factor_numeric(dk, w, t_end)
    exact = np.asarray(closed_forms.scale_factor_attitude_error_integrated(*dk, w, t_end, LAT))
    typeset = np.asarray(closed_forms.scale_factor_attitude_error(*dk, w, t_end, LAT))
    np.testing.assert_allclose(exact, num, rtol=1e-7, atol=1e-16)
    np.testing.assert_allclose(typeset[[0, 2]], num[[0, 2]], rtol=1e-7)
    # the printed second row (sin^2 instead of sin 2wt) is not the integral
    assert abs(typeset[1] - num[1]) > 1e-3 * abs(num[1])


def test_eq17_30ppm_over_180_deg():
    v = float(closed_forms.azimuth_error_scale_factor(30e-6, math.pi)) * RAD_TO_ARCSEC
    assert v == pytest.approx(19.44, abs=0.01)
    assert float(closed_forms.azimuth_error_scale_factor(30e-6, -math.pi)) == pytest.approx(-30e-6 * math.pi)


def test_eq18_swing_30ppm_360_deg():
    v = float(closed_forms.rotation_scale_factor_swing(30e-6, -2 * math.pi)) * RAD_TO_ARCSEC
    assert v == pytest.approx(38.88, abs=1e-9)


# --- Sec. 3.1.3

G_MIS = dict(
    gxy=units.arcsec_to_rad(2.0),
    gyx=units.arcsec_to_rad(-3.0),
    gxz=units.arcsec_to_rad(5.0),
    gyz=units.arcsec_to_rad(-4.0),
    gzx=units.arcsec_to_rad(1.5),
    gzy=units.arcsec_to_rad(2.5),
)


def _g_matrix(m):
    return np.array([[0.0, m["gxy"], m["gxz"]], [m["gyx"], 0.0, m["gyz"]], [m["gzx"], m["gzy"], 0.0]])


def test_eq19_equals_matrix_form_with_earth_rate():
    w = math.radians(6.0)
    t = np.linspace(0.0, 90.0, 37)
    c_n_p = np.asarray(frames.rot_z(w * t))
    wie_n = np.array([0.0, W_IE * math.cos(LAT), W_IE * math.sin(LAT)])
    w_ip = np.einsum("kji,j->ki", c_n_p, wie_n) + np.array([0.0, 0.0, w])
    ref = np.einsum("kij,jl,kl->ki", c_n_p, _g_matrix(G_MIS), w_ip)
    got = np.asarray(closed_forms.misalignment_gyro_error_n(**G_MIS, rate_radps=w, t_s=t, lat_rad=LAT))
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-22)


def test_misalignment_free_closed_form_against_numerical_integration():
    # 180 deg turn in 10 s with a quintic smoothstep: the result depends on the angle only
    n = 200001
    t = np.linspace(0.0, 10.0, n)
    u = t / 10.0
    theta = math.pi * (10 * u**3 - 15 * u**4 + 6 * u**5)
    theta_dot = math.pi / 10.0 * (30 * u**2 - 60 * u**3 + 30 * u**4)
    dw = theta_dot[:, None] * _g_matrix(G_MIS)[:, 2][None, :]  # G [0, 0, w]
    phi_dot = -np.einsum("kij,kj->ki", np.asarray(frames.rot_z(theta)), dw)  # Eq. 5
    phi = _cumtrapz(phi_dot, t)
    pe, pn = closed_forms.misalignment_level_errors_free(G_MIS["gxz"], G_MIS["gyz"], theta)
    np.testing.assert_allclose(np.asarray(pe), phi[:, 0], rtol=0, atol=1e-9 * units.arcsec_to_rad(5.0))
    np.testing.assert_allclose(np.asarray(pn), phi[:, 1], rtol=0, atol=1e-9 * units.arcsec_to_rad(5.0))
    np.testing.assert_allclose(phi[:, 2], 0.0, atol=1e-20)
    # end of a 180 deg turn: (2 Gyz, -2 Gxz)
    assert float(pe[-1]) == pytest.approx(2 * G_MIS["gyz"], rel=1e-12)
    assert float(pn[-1]) == pytest.approx(-2 * G_MIS["gxz"], rel=1e-12)


def test_eq20_is_free_error_less_its_constant():
    gxz, gyz = G_MIS["gxz"], G_MIS["gyz"]
    w = math.radians(6.0)
    t = np.linspace(0.0, 75.0, 31)
    e20, n20 = closed_forms.misalignment_level_errors(gxz, gyz, w, t)
    ef, nf = closed_forms.misalignment_level_errors_free(gxz, gyz, w * t)
    np.testing.assert_allclose(np.asarray(ef) - np.asarray(e20), gyz, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(nf) - np.asarray(n20), -gxz, rtol=1e-9)
    # Eq. 20's time derivative is minus Eq. 19's level rows (earth rate dropped): the Eq. 5 sign
    rows = np.asarray(closed_forms.misalignment_gyro_error_n(0.0, 0.0, gxz, gyz, 0.0, 0.0, w, t, math.pi / 2))
    d_e20 = w * (-gxz * np.cos(w * t) + gyz * np.sin(w * t))
    d_n20 = w * (-gxz * np.sin(w * t) - gyz * np.cos(w * t))
    wz = W_IE + w  # Eq. 19's (w_ie sin L + w) at L = 90 deg, where w_ie cos L = 0
    np.testing.assert_allclose(d_e20, -rows[:, 0] * w / wz, rtol=1e-9, atol=1e-22)
    np.testing.assert_allclose(d_n20, -rows[:, 1] * w / wz, rtol=1e-9, atol=1e-22)


# --- JAX transformations


def test_jit_and_grad():
    ey, total, ts = units.dph_to_radps(0.01), 600.0, 10.0
    f = jax.jit(closed_forms.two_position_equivalent_east_drift_y)
    w = math.pi / 10.0
    eager = float(closed_forms.two_position_equivalent_east_drift_y(ey, total, w, ts))
    assert float(f(ey, total, w, ts)) == pytest.approx(eager, rel=1e-14)
    # d/dw at a 180 deg turn: d/dw[-(1 - cos w ts)/(w t)] = -(ts sin(w ts) w - (1 - cos w ts))/(w^2 t) = 2/(w^2 t)
    dgdw = jax.grad(lambda r: f(ey, total, r, ts))(w)
    assert float(dgdw) == pytest.approx(ey * 2.0 / (w**2 * total), rel=1e-10)
    # smooth at zero rate (no 0/0): derivative of eps_x sin(w t)/(w t) is 0 there
    d0 = jax.grad(lambda r: closed_forms.rotation_azimuth_error(1e-8, 0.0, r, 60.0, LAT))(0.0)
    assert np.isfinite(float(d0)) and float(d0) == pytest.approx(0.0, abs=1e-20)
    # gradient of the noise limit in time against a central difference
    sig = jax.jit(lambda T: closed_forms.noise_limited_azimuth_sigma(8.7e-8, 4.9e-5, T, LAT, G_SITE))
    dT = float(jax.grad(sig)(600.0))
    fd = (float(sig(600.0 + 1e-3)) - float(sig(600.0 - 1e-3))) / 2e-3
    assert dT < 0 and dT == pytest.approx(fd, rel=1e-6)
    # vmap over the turned angle
    angles = jnp.linspace(0.0, 2 * jnp.pi, 5)
    pe, pn = jax.vmap(lambda a: closed_forms.misalignment_level_errors_free(1e-5, 2e-5, a))(angles)
    np.testing.assert_allclose(np.asarray(pe)[[0, -1]], 0.0, atol=1e-18)
    assert float(pe[2]) == pytest.approx(2 * 2e-5)
