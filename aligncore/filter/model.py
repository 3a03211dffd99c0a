# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""The continuous INS error model on a still base: F, Q per IMU sample, and its discretisation.

Derivation of F (static base, v = 0, position held). With the IMU error model
``dw_ip^p = (dKg + G) w_ip^p + eps (+ eps_m)`` and ``df^p = (dKa + A) f^p + nabla``, Eq. 5 and
Eq. 6 give, to first order::

    phi_dot = -[w_ie x] phi + dw_in(dv) - C_n_p (eps + eps_m + diag(w^p) dKg + M(w^p) g6)
    dv_dot  =  [f^n x] phi - [2 w_ie x] dv + C_n_p (nabla + diag(f^p) dKa + M(f^p) a6)

with ``-phi x f^n = f^n x phi``, ``dw_in = [-dv_N/(R_M+h), dv_E/(R_N+h), dv_E tan L/(R_N+h)]``
(the transport rate of the velocity error) and ``M(w) g6 = G w``::

    M(w) = [[w_y, w_z, 0,   0,   0,   0  ],
            [0,   0,   w_x, w_z, 0,   0  ],
            [0,   0,   0,   0,   w_x, w_y]]

Row 4 of the paper's typeset F1 (Eq. 25) reads [0, -f_U, -f_U, ...]; the derivation gives
``[0, -f_U, f_N]`` (f_N = 0 when level, so the typo is harmless there). The z-gyro scale
factor column (Eq. 27) is ``-C_n_p [0, 0, w_ipz]^T``, which matches. Sensor states are
constants (zero process noise); the Markov drift obeys ``eps_m_dot = -eps_m/tau + w``.
Process noise: ARW^2 on phi, VRW^2 on dv (rotated by C_n_p), ``2 sigma_m^2 / tau`` on the
Markov states.

Numerics: the filter works in scaled states ``x = S x_s`` (S: STATE_UNITS, so P is O(1)),
propagates Phi at the IMU rate with the second-order series ``I + F dt + (F dt)^2/2``
(third-order terms are below 1e-10 at 100 Hz; tested against Van Loan), accumulates Phi
and Q over the samples of one filter step, and updates with a Cholesky-solved gain and
the Joseph form, symmetrised.
"""

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ..physics import earth, frames, sensor_errors
from .config import _AXES, FilterConfig
from .states import block, n_states, state_scale


def _mis_jacobian(w: Float[Array, " 3"]) -> Float[Array, "3 6"]:
    """M(w) (3, 6): G w = M(w) g6 for misalignments in MIS_ORDER."""
    z = jnp.zeros_like(w[0])
    return jnp.stack(
        [
            jnp.stack([w[1], w[2], z, z, z, z]),
            jnp.stack([z, z, w[0], w[2], z, z]),
            jnp.stack([z, z, z, z, w[0], w[1]]),
        ]
    )


def specific_force_n(
    cfg: FilterConfig, lat_rad: Float[ArrayLike, ""], height_m: Float[ArrayLike, ""], measured_f_n: Float[Array, " 3"]
) -> Float[Array, " 3"]:
    """The f^n of the velocity error's attitude coupling ``F[dv, phi] = [f^n x]``.

    Args:
        cfg: the filter's structure (its ``specific_force``).
        lat_rad: latitude, rad.
        height_m: height, m.
        measured_f_n: the measured specific force in n (3,), m/s^2.

    Returns:
        f^n (3,) m/s^2: -g^n of the site on a still base (``specific_force="gravity"``),
        else ``measured_f_n``.
    """
    if cfg.specific_force == "gravity":
        return -earth.gravity_n(lat_rad, height_m).astype(measured_f_n.dtype)
    return measured_f_n


def continuous_model(
    cfg: FilterConfig,
    spec: sensor_errors.ImuSpec,
    c_n_p: Float[Array, "3 3"],
    omega_ip_p: Float[Array, " 3"],
    f_p: Float[Array, " 3"],
    lat_rad: Float[ArrayLike, ""],
    height_m: Float[ArrayLike, ""],
) -> tuple[Float[Array, "n n"], Float[Array, "n n"]]:
    """The continuous error model at one instant; see the module docstring for the derivation.

    Args:
        cfg: the filter's structure (static).
        spec: the IMU spec the filter believes (noise and Markov terms).
        c_n_p: IMU attitude (3, 3).
        omega_ip_p: angular rate (3,) sensed by the IMU, rad/s.
        f_p: specific force (3,) sensed by the IMU, m/s^2 (f^n of ``F[dv, phi]`` comes from
            it only with ``specific_force="measured"``).
        lat_rad: latitude, rad.
        height_m: height, m.

    Returns:
        (F (n, n) 1/s, Qc (n, n) spectral density), SI units.
    """
    n = n_states(cfg)
    dtype = c_n_p.dtype
    F = jnp.zeros((n, n), dtype)
    Q = jnp.zeros((n, n), dtype)
    w_ie = earth.earth_rate_n(lat_rad)
    rm, rn = earth.radii(lat_rad, height_m)
    f_n = specific_force_n(cfg, lat_rad, height_m, c_n_p @ f_p)
    ph, dv, eps, nab = block(cfg, "phi"), block(cfg, "dv"), block(cfg, "eps"), block(cfg, "nabla")
    F = F.at[ph, ph].set(-frames.skew(w_ie))
    zero = jnp.zeros((), dtype)
    f_phi_dv = jnp.stack(
        [jnp.stack([zero, -1.0 / rm, zero]), jnp.stack([1.0 / rn, zero, zero]), jnp.stack([jnp.tan(lat_rad) / rn, zero, zero])]
    )
    F = F.at[ph, dv].set(f_phi_dv)
    F = F.at[ph, eps].set(-c_n_p)
    F = F.at[dv, ph].set(frames.skew(f_n))
    F = F.at[dv, dv].set(-frames.skew(2.0 * w_ie))
    F = F.at[dv, nab].set(c_n_p)
    if (b := block(cfg, "dkg")) is not None:
        idx = [_AXES.index(a) for a in cfg.gyro_sf_axes]
        F = F.at[ph, b].set(-c_n_p[:, idx] * omega_ip_p[jnp.asarray(idx)])
    if (b := block(cfg, "gmis")) is not None:
        F = F.at[ph, b].set(-c_n_p @ _mis_jacobian(omega_ip_p))
    if (b := block(cfg, "markov")) is not None:
        F = F.at[ph, b].set(-c_n_p)
        F = F.at[b, b].set(-jnp.diag(1.0 / spec.gyro_markov_tau_s))
        Q = Q.at[b, b].set(jnp.diag(2.0 * spec.gyro_markov_radps**2 / spec.gyro_markov_tau_s))
    if (b := block(cfg, "dka")) is not None:
        F = F.at[dv, b].set(c_n_p * f_p)
    if (b := block(cfg, "amis")) is not None:
        F = F.at[dv, b].set(c_n_p @ _mis_jacobian(f_p))
    Q = Q.at[ph, ph].set((c_n_p * spec.gyro_arw_radpsrs**2) @ c_n_p.T)
    Q = Q.at[dv, dv].set((c_n_p * spec.accel_vrw_mpsrs**2) @ c_n_p.T)
    return F, Q


def scale_model(
    cfg: FilterConfig, F: Float[Array, "n n"], Q: Float[Array, "n n"]
) -> tuple[Float[Array, "n n"], Float[Array, "n n"]]:
    """(F_s, Q_s) (n, n) of the scaled state ``x_s = x / S`` from SI F and Q (n, n)."""
    s = jnp.asarray(state_scale(cfg), F.dtype)
    return F * s[None, :] / s[:, None], Q / (s[:, None] * s[None, :])


def error_rates(
    fcfg: FilterConfig,
    spec: sensor_errors.ImuSpec,
    x: Float[Array, " n"],
    c_n_p: Float[Array, "3 3"],
    omega_ip_p: Float[Array, " 3"],
    f_p: Float[Array, " 3"],
    site: earth.Site,
) -> Float[Array, " n"]:
    """The INS error dynamics on a still base, exact in the attitude error.

    Args:
        fcfg: the filter's structure (static).
        spec: the filter's IMU spec (Markov time constants).
        x: errors (n,) SI of the INS that integrates the raw increments.
        c_n_p: that INS's attitude (3, 3); ``C_true = exp([phi x]) C_n_p``.
        omega_ip_p: measured angular rate (3,), rad/s.
        f_p: measured specific force (3,), m/s^2.
        site: the still base.

    Returns:
        x_dot (n,), SI per second.

    With R = exp([phi x]), J_l its left Jacobian, dw, df the sensor errors of the states
    and the true velocity zero (the INS velocity is dv)::

        J_l(phi) phi_dot = (R - I) w_ie + R w_en(dv) - R C_n_p dw
        dv_dot = (R^T - I) f^n + C_n_p df - (2 w_ie + w_en(dv)) x dv

    f^n = -g^n ("gravity") or R C_n_p (f_p - df) ("measured"). Its Jacobian at x = 0 is
    the linear F of :func:`aligncore.filter.model.continuous_model` (tested); the open-loop
    filter relinearises it about its current estimate.
    """
    dtype = x.dtype
    phi, dv = x[0:3], x[3:6]
    R = frames.rotvec_to_dcm(phi)
    eye = jnp.eye(3, dtype=dtype)
    w_ie = earth.earth_rate_n(site.lat_rad).astype(dtype)
    w_en = earth.transport_rate_n(dv, site.lat_rad, site.height_m)
    comp = compensation(fcfg, x)
    dw = comp.gyro_bias + comp.gyro_matrix @ omega_ip_p
    if (b := block(fcfg, "markov")) is not None:
        dw = dw + x[b]
    df = comp.accel_bias + comp.accel_matrix @ f_p
    k = frames.skew(phi)
    th2 = jnp.sum(phi * phi)
    j_inv = eye - 0.5 * k + (1.0 / 12.0 + th2 / 720.0) * (k @ k)  # J_l^-1, O(|phi|^6) (< 1e-11 below 3 deg)
    phi_dot = j_inv @ ((R - eye) @ w_ie + R @ w_en - R @ (c_n_p @ dw))
    f_n = specific_force_n(fcfg, site.lat_rad, site.height_m, R @ (c_n_p @ (f_p - df)))
    dv_dot = (R.T - eye) @ f_n + c_n_p @ df - jnp.cross(2.0 * w_ie + w_en, dv)
    x_dot = jnp.zeros_like(x).at[0:3].set(phi_dot).at[3:6].set(dv_dot)
    if (b := block(fcfg, "markov")) is not None:
        x_dot = x_dot.at[b].set(-x[b] / spec.gyro_markov_tau_s)
    return x_dot


def sample_model(
    fcfg: FilterConfig,
    spec: sensor_errors.ImuSpec,
    site: earth.Site,
    c_n_p: Float[Array, "3 3"],
    dtheta: Float[Array, " 3"],
    dv: Float[Array, " 3"],
    dt: Float[ArrayLike, ""],
) -> tuple[Float[Array, "n n"], Float[Array, "n n"]]:
    """Scaled (F_s, Q_s) (n, n) of one IMU sample of increments ``dtheta`` (3,) rad and ``dv`` (3,) m/s over ``dt`` s."""
    F, Q = continuous_model(fcfg, spec, c_n_p, dtheta / dt, dv / dt, site.lat_rad, site.height_m)
    return scale_model(fcfg, F, Q)


class Compensation(NamedTuple):
    """Fed-back sensor estimates as applied to raw increments.

    Attributes:
        gyro_matrix: gyro scale factor + misalignment (3, 3).
        accel_matrix: accelerometer scale factor + misalignment (3, 3).
        gyro_bias: gyro bias (3,), rad/s.
        accel_bias: accelerometer bias (3,), m/s^2.
    """

    gyro_matrix: Float[Array, "3 3"]
    accel_matrix: Float[Array, "3 3"]
    gyro_bias: Float[Array, " 3"]
    accel_bias: Float[Array, " 3"]


def compensation(fcfg: FilterConfig, fb: Float[Array, " n"]) -> Compensation:
    """Compensation of the fed-back estimates ``fb`` (n,) SI (or of any state vector, SI)."""
    mg = jnp.zeros((3, 3), fb.dtype)
    ma = jnp.zeros((3, 3), fb.dtype)
    if (b := block(fcfg, "dkg")) is not None:
        idx = jnp.asarray(["xyz".index(a) for a in fcfg.gyro_sf_axes])
        mg = mg.at[idx, idx].add(fb[b])
    if (b := block(fcfg, "gmis")) is not None:
        mg = mg + sensor_errors.misalignment_matrix(fb[b])
    if (b := block(fcfg, "dka")) is not None:
        ma = ma + jnp.diag(fb[b])
    if (b := block(fcfg, "amis")) is not None:
        ma = ma + sensor_errors.misalignment_matrix(fb[b])
    return Compensation(mg, ma, fb[block(fcfg, "eps")], fb[block(fcfg, "nabla")])


def compensate(
    comp: Compensation, dtheta: Float[Array, " 3"], dv: Float[Array, " 3"], dt: Float[ArrayLike, ""]
) -> tuple[Float[Array, " 3"], Float[Array, " 3"]]:
    """Raw increments (3,) rad and (3,) m/s over ``dt`` s corrected by ``comp`` (first order in the errors)."""
    return dtheta - comp.gyro_bias * dt - comp.gyro_matrix @ dtheta, dv - comp.accel_bias * dt - comp.accel_matrix @ dv
