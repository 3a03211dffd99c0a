"""Closed forms of Guan et al. (2024), Sensors 24, 1938, Sec. 3.1, and the classic alignment limits.

Pure functions of SI inputs (rad, rad/s, m/s^2, s, dimensionless ratios) built on
``jax.numpy``: they accept Python floats, NumPy and JAX arrays (broadcasting), and
work under ``jit``, ``vmap`` and ``grad``.

Conventions (those of :mod:`aligncore.physics.frames`): n = ENU, the IMU frame p turns about
its z axis from p == b == n, so ``C_n_p = Rz(theta)`` with ``theta = w t`` (paper
Eq. 15), and the attitude error obeys the paper's Eq. 5,
``phi_dot = phi x w_in + dw_in - C_n_p dw_ip``: a gyro error enters with a minus sign.

Sign caveat. Eqs. 14, 16, 17 and 19 are written by the paper as ``+C_n_p dw_ip``
(no minus sign), whereas Eqs. 10, 11 and 20 follow Eq. 5. Under Eq. 5 the z-gyro
scale-factor azimuth error is ``-dK_gz * theta``; the magnitudes are unaffected.
Functions named after an equation reproduce that equation as printed and say so.
"""

import jax.numpy as jnp
import numpy as np

from .. import units
from ..physics import earth
from ..physics.earth import OMEGA_IE_RADPS


def _sin_over(x):
    """sin(x)/x, smooth at x = 0."""
    return jnp.sinc(x / jnp.pi)


def _one_minus_cos_over(x):
    """(1 - cos x)/x = (x/2) (sin(x/2)/(x/2))^2, smooth at x = 0."""
    return 0.5 * x * _sin_over(0.5 * x) ** 2


def _horizontal_earth_rate(lat_rad):
    return OMEGA_IE_RADPS * jnp.cos(lat_rad)


def level_limit(accel_bias_e_mps2, accel_bias_n_mps2, g_mps2):
    """Steady-state level errors set by the horizontal accelerometer biases.

    ``(phi_E, phi_N) = (-nabla_N / g, nabla_E / g)`` in rad, from the velocity error
    equation (paper Eq. 6) at rest: the tilt that cancels the bias in the level channels.

    Args: east and north equivalent accelerometer biases (m/s^2), gravity magnitude (m/s^2).
    Returns: tuple ``(phi_E, phi_N)`` (rad).
    """
    return -jnp.asarray(accel_bias_n_mps2) / g_mps2, jnp.asarray(accel_bias_e_mps2) / g_mps2


def azimuth_limit(gyro_bias_e_radps, accel_bias_e_mps2, lat_rad, g_mps2):
    """Steady-state gyrocompass azimuth error (rad).

    ``phi_U = -eps_E / (w_ie cos L) + nabla_E tan L / g``: the east gyro term of paper
    Eq. 10 plus the east accelerometer term through ``phi_N = nabla_E / g``.

    Args: east equivalent gyro drift (rad/s), east accelerometer bias (m/s^2), latitude
    (rad), gravity magnitude (m/s^2).
    """
    return azimuth_error_from_east_drift(gyro_bias_e_radps, lat_rad) + (accel_bias_e_mps2 * jnp.tan(lat_rad) / g_mps2)


def noise_limited_azimuth_sigma(arw_radpsrs, vrw_mpsrs, time_s, lat_rad, g_mps2):
    """1-sigma azimuth error (rad) left by white sensor noise after ``time_s`` of static alignment.

    ``sqrt((ARW / sqrt(T))^2 + (4 VRW / (g T^1.5))^2) / (w_ie cos L)``: the east gyro
    noise averaged over T, and the east drift equivalent to the noise of the level-rate
    estimate from velocity, both divided by the horizontal earth rate. A rule of thumb
    (reference notes), not from the paper. For the paper's IMU (0.0003 deg/sqrt(h),
    5 micro-g/sqrt(Hz), 600 s, 34.2 deg N) it gives about 13.0 arcsec.

    Args: angle random walk (rad/sqrt(s)), velocity random walk ((m/s)/sqrt(s), numerically
    equal to (m/s^2)/sqrt(Hz)), alignment time (s), latitude (rad), gravity (m/s^2).
    """
    gyro = arw_radpsrs / jnp.sqrt(time_s)
    accel = 4.0 * vrw_mpsrs / (g_mps2 * time_s**1.5)
    return jnp.sqrt(gyro**2 + accel**2) / _horizontal_earth_rate(lat_rad)


def equivalent_east_drift_rotation(eps_x_radps, rate_radps, rotation_time_s):
    """Paper Eq. 7: mean east drift (rad/s) of the x gyro while turning at ``rate_radps``.

    ``(1/t_s) int_0^{t_s} eps_x cos(w t) dt = eps_x sin(w t_s) / (w t_s)``; zero for a
    180 deg turn, ``eps_x`` for w -> 0.
    """
    return eps_x_radps * _sin_over(rate_radps * rotation_time_s)


def two_position_equivalent_east_drift_x(eps_x_radps, t1_s, ts_s, t2_s, rate_radps):
    """Paper Eq. 8: mean east drift (rad/s) of the x gyro over a two-position alignment.

    ``[eps_x t1 + int_0^{ts} eps_x cos(w t) dt - eps_x t2] / (t1 + ts + t2)`` with the
    integral ``eps_x sin(w ts)/w``. Dwell ``t1`` (s) with x east, turn of duration ``ts``
    (s) at ``rate_radps``, dwell ``t2`` (s) with x west (the ``-eps_x t2`` term assumes
    the turn ends at 180 deg). Zero for t1 == t2 and a 180 deg turn.
    """
    integral = eps_x_radps * ts_s * _sin_over(rate_radps * ts_s)
    return (eps_x_radps * t1_s + integral - eps_x_radps * t2_s) / (t1_s + ts_s + t2_s)


def two_position_equivalent_east_drift_y(eps_y_radps, total_time_s, rate_radps, ts_s):
    """Paper Eq. 9: mean east drift (rad/s) of the y gyro over a two-position alignment.

    Exact: ``-(1/t) int_0^{ts} eps_y sin(w t) dt = -eps_y (1 - cos(w ts)) / (w t)``, with
    ``t = total_time_s`` the whole alignment time and ``ts`` the turn duration (s); the
    dwells add nothing (y points north, then south). For a 180 deg turn (``w ts = pi``)
    it equals the paper's ``-2 eps_y / (w t)``.
    """
    integral = eps_y_radps * ts_s * _one_minus_cos_over(rate_radps * ts_s)
    return -integral / total_time_s


def azimuth_error_from_east_drift(eps_e_radps, lat_rad):
    """Paper Eq. 10: azimuth estimation error (rad) ``-eps_E / (w_ie cos L)``.

    Args: equivalent east gyro drift (rad/s), latitude (rad).
    """
    return -eps_e_radps / _horizontal_earth_rate(lat_rad)


def azimuth_error_z_gyro_bias(eps_z_radps, total_time_s):
    """Paper Eq. 11: azimuth estimation error (rad) ``-eps_z t / 2`` from a z gyro bias (rad/s) over ``t`` (s).

    Half the free azimuth drift ``-eps_z t``: the minimum-variance estimate over the interval.
    0.01 deg/h over 600 s gives -3.0 arcsec; the paper's "about 6 arcsec" is the full
    drift ``eps_z t``, not its Eq. 11.
    """
    return -0.5 * eps_z_radps * total_time_s


def rotation_equivalent_east_drift(eps_x_radps, eps_y_radps, rate_radps, time_s):
    """Paper Eq. 12: mean east drift (rad/s) for continuous rotation at ``rate_radps`` from theta = 0.

    ``(1/t) int_0^t (eps_x cos wt - eps_y sin wt) dt
    = eps_x sin(wt)/(wt) - eps_y (1 - cos wt)/(wt)``; zero after whole turns.
    """
    x = rate_radps * time_s
    return eps_x_radps * _sin_over(x) - eps_y_radps * _one_minus_cos_over(x)


def rotation_azimuth_error(eps_x_radps, eps_y_radps, rate_radps, time_s, lat_rad):
    """Paper Eq. 13: azimuth estimation error (rad) for continuous rotation: Eq. 12 through Eq. 10."""
    return azimuth_error_from_east_drift(rotation_equivalent_east_drift(eps_x_radps, eps_y_radps, rate_radps, time_s), lat_rad)


def scale_factor_attitude_error(dkgx, dkgy, dkgz, rate_radps, t_s, lat_rad):
    """Paper Eq. 16 as typeset: attitude error (rad, ENU, shape (..., 3)) from gyro scale-factor errors.

    Rows, with W = w_ie, theta = w t::

        W cos L sin^2(theta) / (2 w) (dKx - dKy)
        W cos L sin^2(theta) / (4 w) (dKy - dKx) + t W cos L (dKx + dKy) / 2
        dKz (W sin L + w) t

    This is the paper's expression (sign of Eq. 14, i.e. ``+int C_n_p dK w_ip``). The
    exact integral has ``sin(2 theta)`` in place of ``sin^2(theta)`` in the second row;
    see :func:`scale_factor_attitude_error_integrated`. Args: scale-factor errors
    (ratio), turn rate (rad/s, nonzero), time from theta = 0 (s), latitude (rad).
    """
    wh = _horizontal_earth_rate(lat_rad)
    s2 = jnp.sin(rate_radps * t_s) ** 2
    e = wh * s2 / (2.0 * rate_radps) * (dkgx - dkgy)
    n = wh * s2 / (4.0 * rate_radps) * (dkgy - dkgx) + t_s * wh * (dkgx + dkgy) / 2.0
    u = dkgz * (OMEGA_IE_RADPS * jnp.sin(lat_rad) + rate_radps) * t_s
    return jnp.stack(jnp.broadcast_arrays(e, n, u), -1)


def scale_factor_attitude_error_integrated(dkgx, dkgy, dkgz, rate_radps, t_s, lat_rad):
    """Exact ``int_0^t C_n_p dK_g w_ip^p dt`` (rad, shape (..., 3)) for Eqs. 14-15, same sign as Eq. 16.

    Equal to Eq. 16 except the second row's periodic term, ``W cos L sin(2 theta)/(4 w)
    (dKy - dKx)``. Under Eq. 5 the attitude error is minus this. Smooth at w = 0.
    """
    wh = _horizontal_earth_rate(lat_rad)
    x = rate_radps * t_s
    # sin^2(x)/(2w) = t sin(x) sin(x)/x / 2 ; sin(2x)/(4w) = t sinc(2x) / 2
    e = wh * t_s * jnp.sin(x) * _sin_over(x) / 2.0 * (dkgx - dkgy)
    n = wh * t_s * _sin_over(2.0 * x) / 2.0 * (dkgy - dkgx) + t_s * wh * (dkgx + dkgy) / 2.0
    u = dkgz * (OMEGA_IE_RADPS * jnp.sin(lat_rad) + rate_radps) * t_s
    return jnp.stack(jnp.broadcast_arrays(e, n, u), -1)


def azimuth_error_scale_factor(dkgz, angle_rad):
    """Paper Eq. 17: azimuth error (rad) ``dK_gz * theta`` after turning ``angle_rad`` about z.

    Earth-rate terms dropped. 30 ppm over 180 deg gives 30e-6 * pi rad = 19.44 arcsec;
    the paper's text says "about 10 arcsec", which disagrees with its own Eq. 17 (and
    with the notes' 19.4 arcsec). Sign as printed; under Eq. 5 it is ``-dK_gz * theta``.
    """
    return dkgz * angle_rad


def rotation_scale_factor_swing(dkgz, angle_rad):
    """Paper Eq. 18: peak-to-peak azimuth swing (rad) ``dK_gz * |theta|`` of a reciprocating turn of ``angle_rad``.

    The error grows by ``dK_gz theta`` on the forward turn and returns on the reverse
    one; 30 ppm over 360 deg gives 38.88 arcsec.
    """
    return dkgz * jnp.abs(angle_rad)


def misalignment_gyro_error_n(gxy, gyx, gxz, gyz, gzx, gzy, rate_radps, t_s, lat_rad):
    """Paper Eq. 19: ``C_n_p G w_ip^p`` (rad/s, ENU, shape (..., 3)) while turning about z.

    ``G = [[0, Gxy, Gxz], [Gyx, 0, Gyz], [Gzx, Gzy, 0]]`` (rad, paper Eq. 3),
    ``w_ip^p = C_p_n w_ie^n + [0, 0, w]``, ``C_n_p = Rz(w t)``. The paper labels this
    ``phi_dot_G``; under Eq. 5 the attitude-error rate is minus it.
    """
    wh = _horizontal_earth_rate(lat_rad)
    wz = OMEGA_IE_RADPS * jnp.sin(lat_rad) + rate_radps
    c, s = jnp.cos(rate_radps * t_s), jnp.sin(rate_radps * t_s)
    e = wh * (gxy * c**2 - gyx * s**2) + wz * (gxz * c - gyz * s)
    n = wh * s * c * (gxy + gyx) + wz * (gxz * s + gyz * c)
    u = gzx * wh * s + gzy * wh * c
    return jnp.stack(jnp.broadcast_arrays(e, n, u), -1)


def misalignment_level_errors(gxz, gyz, rate_radps, t_s):
    """Paper Eq. 20: level errors (rad) from the z-axis gyro misalignments while turning at ``rate_radps``.

    ``(phi_GE, phi_GN) = (-Gxz sin wt - Gyz cos wt, Gxz cos wt - Gyz sin wt)``.
    It is the antiderivative of minus the first two rows of Eq. 19 (earth rate dropped),
    so its sign follows Eq. 5, but the integration constant is left out: the free
    error from theta = 0 is Eq. 20 plus ``(Gyz, -Gxz)``, see
    :func:`misalignment_level_errors_free`.
    """
    c, s = jnp.cos(rate_radps * t_s), jnp.sin(rate_radps * t_s)
    return -gxz * s - gyz * c, gxz * c - gyz * s


def misalignment_level_errors_free(gxz, gyz, angle_rad):
    """Free-strapdown level errors (rad) after turning ``angle_rad`` about z from theta = 0 with zero error.

    Integrating Eq. 5, ``phi_dot = -C_n_p G [0, 0, theta_dot]`` with ``C_n_p = Rz(theta)``
    and earth rate dropped::

        phi_E = -(Gxz sin theta + Gyz (cos theta - 1))
        phi_N = -(Gxz (1 - cos theta) + Gyz sin theta)

    It depends on the turned angle only, not on the rate profile; it equals the paper's
    Eq. 20 plus the constant ``(Gyz, -Gxz)``. A full turn leaves no error, a 180 deg turn
    leaves ``(2 Gyz, -2 Gxz)``.
    """
    c, s = jnp.cos(angle_rad), jnp.sin(angle_rad)
    return -(gxz * s + gyz * (c - 1.0)), -(gxz * (1.0 - c) + gyz * s)


def noise_limit_arcsec(spec, site, time_s) -> float:
    """The noise limit of gyrocompassing (:func:`noise_limited_azimuth_sigma`), arcsec.

    For the IMU spec ``spec`` (RMS of its axes' ARW and VRW), the site ``site`` and the
    alignment time ``time_s`` (s).
    """
    g = float(earth.gravity(site.lat_rad, site.height_m))
    arw = float(np.sqrt(np.mean(np.asarray(spec.gyro_arw_radpsrs) ** 2)))
    vrw = float(np.sqrt(np.mean(np.asarray(spec.accel_vrw_mpsrs) ** 2)))
    return units.rad_to_arcsec(float(noise_limited_azimuth_sigma(arw, vrw, time_s, site.lat_rad, g)))
