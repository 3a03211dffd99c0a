# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""Coarse alignment over a window at the start of a log: inertial-frame (any angular motion) or TRIAD (still).

**Inertial frame** (:func:`coarse_align` with ``method="inertial"``, the default; the family of PSINS
``aligni0`` and of the optimisation-based alignment). Frames: ``i0`` is the navigation frame n (ENU) at the window's start,
frozen in inertial space; ``p0`` is the IMU frame at the window's start, frozen likewise. The site is
earth-fixed; the IMU may turn in any way (turntable, sway). Then::

    C_n(t)_p(t) = C_n(t)_i0 C_i0_p0 C_p0_p(t),   C_i0_n(t) = exp(t [w x]),  w = w_ie^n
    V^p0(t) = int_0^t C_p0_p f^p dt     (gyros carry C_p0_p; each dv is rotated with the
                                         two-sample rotation and sculling terms of the strapdown)
    V^i0(t) = int_0^t C_i0_n f^n dt     (closed form, f^n = [0, 0, g])
    C_i0_p0 V^p0(t) = V^i0(t)           for every t in the window.

C_i0_p0 is found by TRIAD on V(T) and V(T/2), then three Gauss-Newton steps of the generalised
least-squares fit of ``V^i0(t_j) - C V^p0(t_j) = -[V^i0(t_j) x] delta - C B nabla - C E eps`` on a
grid of M <= 120 times, weighted by the covariance of the integrated-velocity noise:
``VRW^2 min(t_i, t_j)`` on every axis (velocity random walk) plus ``ARW^2 g^2 (t_i^2 t_j / 2 -
t_i^3 / 6)`` (t_i <= t_j) on the horizontal axes (the attitude random walk of C_p0_p tilting
gravity). The IMU-frame biases nabla and eps (what B and E carry into V^p0) are nuisance unknowns
with priors (:func:`effective_bias_sigma`: a turning IMU's misalignment acts as a bias). A lever arm
from the rotation centre of a swaying base is taken out of V^p0 (:func:`lever_arm_velocity_p0`).
The attitude is reported at the window's end, where the fine filter starts, so no sample serves
both stages.

Error (derived for a still, level IMU; :func:`noise_limit_rad` evaluates it). In i0 the fit reads
the north residual ``r_N/g = -phi_E t + phi_U (w_ie cos L / 2) t^2 + int theta_E dt``: twice
differentiated, phi_U w_ie cos L is the mean of the east gyro's white noise, and the velocity noise
enters through a quadratic fit of a random walk, so::

    sigma_U ~ sqrt((ARW / sqrt T)^2 + (4 VRW / (g T^1.5))^2) / (w_ie cos L)  (+ eps_E / (w_ie cos L))
    sigma_E,N ~ VRW / (g sqrt(T))                                          (+ nabla / g)

(60 s, the paper's IMU at 34.2 N: 38" from ARW, 147" from VRW). A turning IMU modulates the
horizontal biases, so their terms shrink; white noise stays. The reported covariance is not this
approximation but the exact first-order propagation of every error term of the IMU spec through the
estimator (:func:`sensitivities`: Jacobians of the end attitude's error with respect to each sample's
increments, for white noise, and their sums against the sample's signals, for bias, scale factor,
misalignment and Markov drift, which the window takes as constant). It holds for any motion in the
window.

**TRIAD** (``method="triad"``, :func:`coarse_c_n_p`; a still IMU only): the mean rate and specific force over the window
against ``w_ie^n`` and ``[0, 0, g]``. On a still IMU it reads the earth rate directly, so its
heading noise is ``ARW / (w_ie cos L sqrt T)`` alone (38" at 60 s for the paper's IMU, against the
inertial frame's 150"). It assumes the IMU does not turn in the window; its covariance is the same
first-order propagation and says nothing of motion that breaks that assumption.
"""

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._base import validate
from ..physics import earth, frames, sensor_errors, strapdown
from . import states
from .kalman import cholesky_solve
from .model import Compensation, compensate

#: The default coarse-alignment window at the start of a log, s.
DEFAULT_COARSE_WINDOW_S = 60.0
COARSE_METHODS = ("inertial", "triad")
#: Largest number of fit times of the inertial-frame method (the fit's matrices are 3M x 3M).
MAX_FIT_TIMES = 120
_GAUSS_NEWTON_STEPS = 3


class Sensitivity(NamedTuple):
    """First-order error (3,) rad of the coarse attitude, E N U, per unit of each constant error term.

    Each field is (3, m) with m the length of the :class:`~aligncore.physics.sensor_errors.ImuSpec`
    field of the same name (rad per SI unit of the term); ``phi = sum_f S_f x_f + noise``.
    """

    gyro_bias_radps: Float[Array, "3 3"]
    gyro_sf: Float[Array, "3 3"]
    gyro_misalignment_rad: Float[Array, "3 6"]
    gyro_markov_radps: Float[Array, "3 3"]
    accel_bias_mps2: Float[Array, "3 3"]
    accel_sf: Float[Array, "3 3"]
    accel_misalignment_rad: Float[Array, "3 6"]


#: The terms of :class:`Sensitivity`, and the white-noise terms, in report order.
CONSTANT_TERMS = Sensitivity._fields
NOISE_TERMS = ("gyro_arw_radpsrs", "accel_vrw_mpsrs")


class CoarseAlignment(NamedTuple):
    """A coarse attitude and its error model (a pytree).

    Attributes:
        c_n_p: the IMU attitude C_n_p (3, 3) at the window's end.
        window_s: the window's length, s (the fine filter starts there).
        cov_phi_rad2: covariance (3, 3) rad^2 of its attitude error phi (E N U, ``C_true C_est^T
            = I + [phi x]``) from every error term of the IMU spec it was given.
        sensitivity: phi per unit of each constant error term (:class:`Sensitivity`).
        noise_cov_rad2: the part (2, 3, 3) rad^2 of ``cov_phi_rad2`` from gyro and accelerometer
            white noise (ARW, VRW).
    """

    c_n_p: Float[Array, "3 3"]
    window_s: Float[Array, ""]
    cov_phi_rad2: Float[Array, "3 3"]
    sensitivity: Sensitivity
    noise_cov_rad2: Float[Array, "2 3 3"]


def _triad(f, w):
    u1 = f / jnp.linalg.norm(f)
    c = jnp.cross(f, w)
    u2 = c / jnp.linalg.norm(c)
    return jnp.stack([u1, u2, jnp.cross(u1, u2)], -1)


def _site_vectors(site, dtype):
    g = jnp.asarray(earth.gravity(site.lat_rad, site.height_m), dtype)
    f_n = jnp.stack([jnp.zeros_like(g), jnp.zeros_like(g), g])
    return f_n, jnp.asarray(earth.earth_rate_n(site.lat_rad), dtype)


def coarse_c_n_p(dtheta, dv, dt_s: float, site: earth.Site):
    """TRIAD attitude C_n_p (3, 3) of a still IMU from its raw increments (W, 3) rad and (W, 3) m/s at interval ``dt_s`` s."""
    w_p = jnp.sum(dtheta, 0) / (dtheta.shape[0] * dt_s)
    f_p = jnp.sum(dv, 0) / (dv.shape[0] * dt_s)
    f_n, w_n = _site_vectors(site, dtheta.dtype)
    return _triad(f_n, w_n) @ _triad(f_p, w_p).T


RelativeCarry = tuple  # (q (4,), V^p0 (3,) m/s, B (3, 3) s, E (3, 3) m, previous dtheta (3,) rad, previous dv (3,) m/s)


def relative_start(dtype) -> RelativeCarry:
    """The carry of :func:`relative_step` at the window's start (p0 = p, nothing integrated)."""
    z, z3 = jnp.zeros(3, dtype), jnp.zeros((3, 3), dtype)
    return jnp.asarray([1.0, 0.0, 0.0, 0.0], dtype), z, z3, z3, z, z


def relative_step(carry: RelativeCarry, dtheta, dv, dt_s) -> RelativeCarry:
    """One sample (dtheta (3,) rad, dv (3,) m/s) of :func:`_relative_attitude`'s integration."""
    q, v, b, e, dth_prev, dv_prev = carry
    c = frames.quat_to_dcm(q)
    rot, dv_rot = strapdown.compensated_increments(dth_prev, dv_prev, dtheta, dv)
    dv_p0 = c @ dv_rot
    b_mid = b + 0.5 * dt_s * c
    e = e - frames.skew(dv_p0) @ b_mid
    q = frames.quat_normalize(frames.quat_mul(q, frames.rotvec_to_quat(rot)))
    b = b + 0.5 * dt_s * (c + frames.quat_to_dcm(q))
    return q, v + dv_p0, b, e, dtheta, dv


def _relative_attitude(dtheta, dv, dt_s):
    """The gyro-propagated frame p0 of the window's start: arrays per sample end (W, ...).

    Returns (C_p0_p (W, 3, 3), V^p0 (W, 3) m/s, B (W, 3, 3) s, E (W, 3, 3) m): the strapdown's
    rotation and sculling terms are applied to each dv; ``B = int C_p0_p dt`` maps a constant
    IMU-frame accelerometer bias into V^p0 and, as ``B eps``, a gyro bias into the attitude error
    of C_p0_p; ``E = -int [f^p0 x] B dt`` maps that gyro bias into V^p0.
    """

    def step(carry, xs):
        carry = relative_step(carry, *xs, dt_s)  # pyright: ignore[reportCallIssue]  (xs: a sample's (dtheta, dv))
        return carry, carry[:4]

    _, (q, v, b, e) = jax.lax.scan(step, relative_start(dtheta.dtype), (dtheta, dv))
    return frames.quat_to_dcm(q), v, b, e


def effective_bias_sigma(spec: sensor_errors.ImuSpec, dtheta, dv, dt_s: float):
    """Prior sigmas (3,) rad/s and (3,) m/s^2 of the gyro and accelerometer biases as the window sees them.

    A constant IMU-frame error that the fit can absorb: the bias (and Markov drift), plus the scale
    factor and misalignment times the window's RMS rate (gyro) and specific force (accelerometer) on
    each axis (a turning IMU's misalignment acts as a bias while it turns one way).
    """
    return _bias_sigma(spec, jnp.mean((dtheta / dt_s) ** 2, 0), jnp.mean((dv / dt_s) ** 2, 0))


def _bias_sigma(spec, w2, f2):
    """:func:`effective_bias_sigma` from the window's mean squared rate w2 (3,) (rad/s)^2 and specific force f2 (3,) (m/s^2)^2."""

    def total(bias2, sf, mis, x2):
        m2 = jnp.zeros(3, x2.dtype)
        for (r, c), s in zip(sensor_errors._MIS_INDEX, range(6)):
            m2 = m2.at[r].add(mis[s] ** 2 * x2[c])
        return jnp.sqrt(bias2 + sf**2 * x2 + m2)

    gyro = total(spec.gyro_bias_radps**2 + spec.gyro_markov_radps**2, spec.gyro_sf, spec.gyro_misalignment_rad, w2)
    accel = total(spec.accel_bias_mps2**2, spec.accel_sf, spec.accel_misalignment_rad, f2)
    return gyro, accel


def _earth_turn(w, t):
    """exp(t [w x]) (..., 3, 3) and its integral int_0^t exp(s [w x]) ds for times t (...,) s."""
    om = jnp.linalg.norm(w)
    k = frames.skew(w / om)
    a = om * t[..., None, None]
    eye = jnp.eye(3, dtype=w.dtype)
    rot = eye + jnp.sin(a) * k + (1.0 - jnp.cos(a)) * (k @ k)
    integral = t[..., None, None] * eye + (1.0 - jnp.cos(a)) / om * k + (a - jnp.sin(a)) / om * (k @ k)
    return rot, integral


def fit_times(n_samples: int, dt_s: float) -> tuple:
    """Sample indices (M,) (0-based, ends of the fit intervals) and times (M,) s of the inertial-frame fit."""
    m = min(n_samples, MAX_FIT_TIMES, max(2, int(round(n_samples * dt_s))))
    idx = tuple(int(round(n_samples * (j + 1) / m)) - 1 for j in range(m))
    return idx, tuple((i + 1) * dt_s for i in idx)


def _fit_weights(times_s, spec, g, dtype):
    """Cholesky factor (3M, 3M) of the integrated-velocity noise covariance of the fit (weights only)."""
    t = jnp.asarray(times_s, dtype)
    lo, hi = jnp.minimum(t[:, None], t[None, :]), jnp.maximum(t[:, None], t[None, :])
    walk = lo
    integrated = lo**2 * hi / 2.0 - lo**3 / 6.0
    vrw = jnp.mean(spec.accel_vrw_mpsrs)
    arw = jnp.mean(spec.gyro_arw_radpsrs)
    vrw = jnp.where(vrw > 0, vrw, 1e-6)  # an ideal IMU: still a well-posed weighting
    arw = jnp.where(arw > 0, arw, 1e-9)
    horiz = jnp.diag(jnp.asarray([1.0, 1.0, 0.0], dtype))
    cov = vrw**2 * jnp.kron(walk, jnp.eye(3, dtype=dtype)) + (arw * g) ** 2 * jnp.kron(integrated, horiz)
    return jnp.linalg.cholesky(cov + 1e-12 * jnp.max(jnp.diag(cov)) * jnp.eye(cov.shape[0], dtype=dtype))


def rates_at_sample_ends(dtheta, dt_s):
    """Angular rate (W + 1, 3) rad/s at t = 0 and at each sample's end, from the increments (W, 3) rad (second order in dt)."""
    mid = dtheta / dt_s
    inner = 0.5 * (mid[:-1] + mid[1:])
    return jnp.concatenate([1.5 * mid[:1] - 0.5 * mid[1:2], inner, 1.5 * mid[-1:] - 0.5 * mid[-2:-1]])


def lever_arm_velocity_p0(c_p0_p, rates, lever_arm_m):
    """Velocity (W, 3) m/s in p0 of an IMU at ``lever_arm_m`` from an earth-fixed centre, less its value at t = 0.

    ``v = omega x r`` with the gyros' rate ``rates`` (W + 1, 3) rad/s at t = 0 and the sample ends
    (:func:`rates_at_sample_ends`; the earth's rate in it moves the point by ``omega_ie |r|`` times
    the IMU's turn, micrometres per second), carried into p0 by ``c_p0_p`` (W, 3, 3). ``lever_arm_m``
    is (3,) m in the IMU frame, or (W + 1, 3) at the same times (:func:`lever_arm_in_imu`).
    """
    v = jnp.cross(rates, lever_arm_m)
    return jnp.einsum("kij,kj->ki", c_p0_p, v[1:]) - v[0]


def lever_arm_in_imu(rates, lever_arm_b, table):
    """(rates (K, 3) rad/s, lever arm (K, 3) m) in the IMU frame, of an IMU on a turntable off its centre.

    ``lever_arm_b`` (3,) m is the IMU's offset from the centre, body frame.

    The point moves with the body, not with the table: ``v^p = (omega_ip^p - omega_bp^p) x (C_p_b r^b)``.
    ``table`` is (C_b_p (K, 3, 3), omega_bp^p (K, 3) rad/s) at the times of ``rates``; None: p = b.
    """
    if table is None:
        return rates, lever_arm_b
    c_b_p, w_bp_p = table
    return rates - w_bp_p, jnp.einsum("kji,j->ki", c_b_p, lever_arm_b)


def _inertial_end_attitude(dtheta, dv, dt_s, site, times_idx, times_s, chol, bias_sigma, lever_arm_m, table=None):
    """C_n_p (3, 3) at the window's end, inertial-frame method (module docstring).

    The fit's unknowns are the attitude correction delta (3,) and, with priors of ``bias_sigma``
    ((3,) rad/s, (3,) m/s^2; in units of those sigmas), the IMU-frame gyro and accelerometer biases.
    With ``lever_arm_m`` (3,) m (IMU frame, from the earth-fixed rotation centre) the IMU's own
    velocity ``omega x r`` is taken out of V^p0.
    """
    c_p0_p, v_p0, b, e = _relative_attitude(dtheta, dv, dt_s)
    if lever_arm_m is not None:
        rates, r_p = lever_arm_in_imu(rates_at_sample_ends(dtheta, dt_s), lever_arm_m, table)
        v_p0 = v_p0 - lever_arm_velocity_p0(c_p0_p, rates, r_p)
    sel = jnp.asarray(times_idx)
    whiten = lambda x: jax.scipy.linalg.solve_triangular(chol, x, lower=True)  # noqa: E731
    return fit_end_attitude(
        c_p0_p[sel],
        v_p0[sel],
        b[sel],
        e[sel],
        c_p0_p[-1],
        dtheta.shape[0] * dt_s,
        site,
        times_s,
        whiten,
        bias_sigma,
        jnp.linalg.solve,
    )


def fit_end_attitude(c_p0_p, v_p0, b, e, c_p0_p_end, window_s, site, times_s, whiten, bias_sigma, solve):
    """The inertial-frame fit: C_n_p (3, 3) at the window's end from the integrated arrays at the M fit times.

    Args:
        c_p0_p: C_p0_p (M, 3, 3) at the fit times (:func:`_relative_attitude`).
        v_p0: V^p0 (M, 3) m/s at the fit times, the lever-arm velocity already taken out.
        b: B (M, 3, 3) s at the fit times.
        e: E (M, 3, 3) m at the fit times.
        c_p0_p_end: C_p0_p (3, 3) at the window's end.
        window_s: the window's length, s.
        site: the earth-fixed site.
        times_s: the fit times (M,), s.
        whiten: ``x -> L^-1 x`` for the fit's noise covariance ``L L^T`` (:func:`_fit_weights`).
        bias_sigma: ((3,) rad/s, (3,) m/s^2) priors of the IMU-frame biases.
        solve: ``(A (9, 9), y (9,)) -> A^-1 y`` for the symmetric positive definite normal equations.
    """
    del c_p0_p  # the fit reads the attitude through V^p0, B and E only
    dtype = v_p0.dtype
    f_n, w = _site_vectors(site, dtype)
    _, integral = _earth_turn(w, jnp.asarray(times_s, dtype))
    v_i0 = integral @ f_n  # (M, 3)
    m = len(times_s)
    half = m // 2 - 1 if m > 1 else 0
    c = _triad(v_i0[-1], v_i0[half]) @ _triad(v_p0[-1], v_p0[half]).T
    sig_g, sig_a = bias_sigma
    prior = jnp.diag(jnp.concatenate([jnp.zeros(3, dtype), jnp.ones(6, dtype)]))
    for _ in range(_GAUSS_NEWTON_STEPS):
        # r = V^i0 - C V^p0 = -[V^i0 x] delta - C B nabla - C E eps + noise
        a = jnp.concatenate([-frames.skew(v_i0), -(c @ b) * sig_a, -(c @ e) * sig_g], -1).reshape(-1, 9)
        wa = whiten(a)
        wr = whiten((v_i0 - v_p0 @ c.T).reshape(-1))
        x = solve(wa.T @ wa + prior, wa.T @ wr)
        c = frames.rotvec_to_dcm(x[:3]) @ c
    rot_end, _ = _earth_turn(w, jnp.asarray(window_s, dtype))
    return rot_end.T @ c @ c_p0_p_end


def sensitivities(estimate, dtheta, dv, dt_s: float, spec: sensor_errors.ImuSpec):
    """First-order error of a coarse estimator: (c_n_p (3, 3), Sensitivity, noise covariance (2, 3, 3) rad^2).

    ``phi(dtheta + a, dv + b) = J_theta a + J_v b`` (rotvec of ``C(0) C(a, b)^T``); white noise of
    ``ARW^2 dt`` per sample gives ``sum_k J_theta,k ARW^2 dt J_theta,k^T`` (likewise VRW); a constant
    term enters every sample as the error model (:mod:`aligncore.physics.sensor_errors`) says:
    bias ``b dt``, scale factor ``dK dtheta``, misalignment ``G dtheta``; Markov drift as a bias.

    Args:
        estimate: ``(dtheta, dv) -> C_n_p (3, 3)``.
        dtheta: the window's raw angle increments (W, 3), rad.
        dv: the window's raw velocity increments (W, 3), m/s.
        dt_s: sample interval, s.
        spec: the IMU spec whose white-noise sizes weigh the noise part.
    """
    c0 = estimate(dtheta, dv)

    def phi(a, b):
        return frames.vee(c0 @ estimate(dtheta + a, dv + b).T)

    j_th, j_v = jax.jacrev(phi, argnums=(0, 1))(jnp.zeros_like(dtheta), jnp.zeros_like(dv))  # (3, W, 3) each
    per_axis = lambda j, x: jnp.einsum("ika,ka->ia", j, x)  # noqa: E731  (3, 3): a scale factor on axis a
    mis = lambda j, x: jnp.stack([jnp.einsum("ik,k->i", j[:, :, r], x[:, c]) for r, c in sensor_errors._MIS_INDEX], -1)  # noqa: E731
    bias_g = jnp.sum(j_th, 1) * dt_s
    sens = Sensitivity(
        bias_g, per_axis(j_th, dtheta), mis(j_th, dtheta), bias_g, jnp.sum(j_v, 1) * dt_s, per_axis(j_v, dv), mis(j_v, dv)
    )
    white = lambda j, q: jnp.einsum("ika,a,jka->ij", j, q**2 * dt_s, j)  # noqa: E731
    noise = jnp.stack([white(j_th, spec.gyro_arw_radpsrs), white(j_v, spec.accel_vrw_mpsrs)])
    return c0, sens, noise


def term_covariances(coarse: CoarseAlignment, spec: sensor_errors.ImuSpec) -> dict:
    """Each error term's share (3, 3) rad^2 of ``coarse.cov_phi_rad2``.

    ``{field name: S diag(sigma^2) S^T}``, plus the noise terms.
    """
    out = {f: s @ jnp.diag(getattr(spec, f) ** 2) @ s.T for f, s in zip(CONSTANT_TERMS, coarse.sensitivity)}
    out.update({f: coarse.noise_cov_rad2[i] for i, f in enumerate(NOISE_TERMS)})
    return out


def coarse_align(
    dtheta, dv, dt_s: float, site: earth.Site, spec: sensor_errors.ImuSpec, method: str = "inertial", lever_arm_m=None, table=None
) -> CoarseAlignment:
    """Coarse attitude at the end of a window of raw increments, with its error model.

    Args:
        dtheta: raw angle increments (W, 3), rad, IMU frame, float64 (W >= 2).
        dv: raw velocity increments (W, 3), m/s.
        dt_s: sample interval, s.
        site: the earth-fixed site.
        spec: the IMU spec whose error terms the covariance covers.
        method: "inertial" (any angular motion, the default) or "triad" (a still IMU).
        lever_arm_m: the IMU's position (3,) m, IMU frame, from the earth-fixed centre its base
            turns about (a swaying base), or None (the IMU is at the centre). Inertial method only.
        table: with a lever arm on a turntable: (C_b_p (W + 1, 3, 3), omega_bp^p (W + 1, 3)
            rad/s) at t = 0 and each sample's end; ``lever_arm_m`` is then in the body frame,
            which the point moves with (:func:`lever_arm_in_imu`). None: p = b.

    Returns:
        :class:`CoarseAlignment`.

    Raises:
        ValueError: an unknown method, fewer than 2 samples, or a lever arm with TRIAD.

    Example:
        A rotation-scheme log (turning at 6 deg/s from t = 0) of the paper's IMU, 60 s:

        >>> import jax, numpy as np, aligncore as ac
        >>> ac.enable_x64()
        >>> from aligncore import filter as kf
        >>> euler = np.radians([1.0, -2.0, 40.0])
        >>> setup = ac.make_setup(ac.load_scheme("rotation", 60.0), ac.load_imu("paper"), body_euler_rad=euler)
        >>> dth, dv = kf.measurements(setup, jax.random.PRNGKey(3), ac.RunConfig(time_s=60.0, noise="per-sample"))
        >>> ca = kf.coarse_align(dth, dv, 0.01, setup.truth.site, setup.truth_spec)
        >>> truth = ac.physics.signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, 60.0)
        >>> phi = ac.physics.frames.attitude_error(truth, ca.c_n_p)
        >>> sigma = np.sqrt(np.diag(ca.cov_phi_rad2))
        >>> bool(np.all(np.abs(phi) < 4 * sigma)), [round(float(s)) for s in ac.units.rad_to_arcsec(sigma)]
        (True, [2, 2, 178])
    """
    validate.one_of("coarse_method", method, COARSE_METHODS)
    n = dtheta.shape[0]
    if n < 2:
        raise ValueError(f"coarse_window_s: the window holds {n} sample(s); the coarse alignment needs at least 2")
    if lever_arm_m is not None:
        if method == "triad":
            raise ValueError("lever_arm_m: TRIAD takes the IMU as still; a lever arm needs the inertial method")
        lever_arm_m = jnp.asarray(
            lever_arm_m if isinstance(lever_arm_m, jax.Array) else validate.vector("lever_arm_m", lever_arm_m, 3), dtheta.dtype
        )
    if table is not None and lever_arm_m is None:
        raise ValueError("table: the turntable's motion is needed only with a lever arm (lever_arm_m)")
    return _coarse_align(method, float(dt_s), dtheta, dv, site, spec, lever_arm_m, table)


@partial(jax.jit, static_argnums=(0, 1))
def _coarse_align(method, dt_s, dtheta, dv, site, spec, lever_arm_m=None, table=None):
    n = dtheta.shape[0]
    if method == "triad":

        def est(dth, dvk):  # pyright: ignore[reportRedeclaration]  (one est per method)
            return coarse_c_n_p(dth, dvk, dt_s, site)
    else:
        idx, ts = fit_times(n, dt_s)
        chol = _fit_weights(ts, spec, earth.gravity(site.lat_rad, site.height_m), dtheta.dtype)
        bias_sigma = effective_bias_sigma(spec, dtheta, dv, dt_s)

        def est(dth, dvk):
            return _inertial_end_attitude(dth, dvk, dt_s, site, idx, ts, chol, bias_sigma, lever_arm_m, table)

    c, sens, noise = sensitivities(est, dtheta, dv, dt_s, spec)
    cov = jnp.sum(noise, 0)
    for f, s in zip(CONSTANT_TERMS, sens):
        cov = cov + s @ jnp.diag(getattr(spec, f) ** 2) @ s.T
    return CoarseAlignment(c, jnp.asarray(n * dt_s, dtheta.dtype), 0.5 * (cov + cov.T), sens, noise)


class CoarseStart(NamedTuple):
    """What a simulated coarse start shares across runs (a pytree; :func:`aligncore.filter.coarse_start` builds it).

    Attributes:
        nominal: the coarse stage on the window's noise-free increments: its covariance and
            sensitivities (first order, so the same for every run of the setup) give the fine
            filter's P0 (:func:`initial_covariance`).
        whiten: ``L^-1`` (3M, 3M) of the fit's noise covariance ``L L^T`` (:func:`_fit_weights`),
            so that a run's fit is matrix products only (no triangular solve per run).
    """

    nominal: CoarseAlignment
    whiten: Float[Array, "m3 m3"]


def whitening(times_s, spec: sensor_errors.ImuSpec, site: earth.Site, dtype):
    """``L^-1`` (3M, 3M) of the inertial-frame fit's noise covariance at ``times_s`` (M,) s (:class:`CoarseStart`)."""
    chol = _fit_weights(times_s, spec, earth.gravity(site.lat_rad, site.height_m), dtype)
    return jax.scipy.linalg.solve_triangular(chol, jnp.eye(chol.shape[0], dtype=dtype), lower=True)


def step_fit_indices(window_samples: int, dt_s: float, samples_per_step: int) -> tuple:
    """Filter-step indices (M,) whose ends are the inertial-frame fit times of a window (:func:`fit_times`).

    Raises:
        ValueError: a fit time does not fall on a filter step's end (the window then cannot be fitted
            from per-step sums; choose a window of a whole number of seconds up to
            ``MAX_FIT_TIMES`` s, or one whose ``MAX_FIT_TIMES`` intervals are whole filter steps).
    """
    idx, _ = fit_times(window_samples, dt_s)
    bad = [i for i in idx if (i + 1) % samples_per_step]
    if bad:
        raise ValueError(
            f"coarse_window_s: {window_samples * dt_s:g} s puts the coarse fit's time {(bad[0] + 1) * dt_s:g} s "
            f"inside a filter step of {samples_per_step * dt_s:g} s; use a whole number of seconds up to "
            f"{MAX_FIT_TIMES} s"
        )
    return tuple((i + 1) // samples_per_step - 1 for i in idx)


def window_estimate(
    rel_steps,
    rate_ends,
    mean_squares,
    start: CoarseStart,
    spec: sensor_errors.ImuSpec,
    site: earth.Site,
    dt_s: float,
    window_samples: int,
    step_idx: tuple,
    lever_arm_m=None,
    table=None,
):
    """A run's coarse attitude C_n_p (3, 3) at the window's end from its per-step integration.

    The same estimator as :func:`coarse_align` on the same samples (to rounding), with the fit's
    whitening from ``start`` and the normal equations solved by :func:`aligncore.filter.kalman.cholesky_solve`.

    Args:
        rel_steps: :func:`relative_step`'s (q (S, 4), V^p0 (S, 3), B (S, 3, 3), E (S, 3, 3)) at each
            filter step's end.
        rate_ends: the gyro rates (M + 1, 3) rad/s at t = 0 and at the fit times
            (:func:`rates_at_sample_ends`), or None without a lever arm.
        mean_squares: (mean (dtheta / dt)^2 (3,), mean (dv / dt)^2 (3,)) over the window.
        start: the shared :class:`CoarseStart`.
        spec: the IMU spec the fit's bias priors come from (the filter's).
        site: the earth-fixed site.
        dt_s: sample interval, s.
        window_samples: samples in the window.
        step_idx: :func:`step_fit_indices` (static).
        lever_arm_m: the IMU's lever arm (3,) m, or None.
        table: (C_b_p (M + 1, 3, 3), omega_bp^p (M + 1, 3)) at the times of ``rate_ends``, or None
            (:func:`lever_arm_in_imu`).
    """
    q, v, b, e = rel_steps
    sel = jnp.asarray(step_idx)
    c_p0_p = frames.quat_to_dcm(q[sel])
    v_p0 = v[sel]
    if lever_arm_m is not None:
        rates, r_p = lever_arm_in_imu(rate_ends, lever_arm_m, table)
        v_p0 = v_p0 - lever_arm_velocity_p0(c_p0_p, rates, r_p)
    _, times_s = fit_times(window_samples, dt_s)
    bias_sigma = _bias_sigma(spec, *mean_squares)
    whiten = lambda x: start.whiten @ x  # noqa: E731
    return fit_end_attitude(
        c_p0_p,
        v_p0,
        b[sel],
        e[sel],
        frames.quat_to_dcm(q[-1]),
        window_samples * dt_s,
        site,
        times_s,
        whiten,
        bias_sigma,
        cholesky_solve,
    )


def initial_covariance(fcfg, tuning, coarse: CoarseAlignment):
    """The fine filter's P0 (n, n), scaled units, at the end of a coarse window.

    The attitude block is the coarse stage's covariance; its rows against the sensor states are
    the coarse error's correlation with them (``S_f diag(sigma_f^2)``: a level error that is an
    accelerometer bias over g stays one); the rest is :func:`aligncore.filter.states.initial_covariance`.
    Error terms the filter does not estimate stay in the attitude block only.
    """
    scale = jnp.asarray(states.state_scale(fcfg), coarse.cov_phi_rad2.dtype)
    P = states.initial_covariance(fcfg, tuning) * jnp.outer(scale, scale)
    P = P.at[0:3, 0:3].set(coarse.cov_phi_rad2)
    for b in states.layout(fcfg)[2:]:
        field = states.SENSOR_FIELDS[b.name]
        s, sig = getattr(coarse.sensitivity, field), getattr(tuning.spec, field)
        if b.name == "dkg":
            cols = jnp.asarray(["xyz".index(a) for a in fcfg.gyro_sf_axes])
            s, sig = s[:, cols], sig[cols]
        cross = s * sig**2
        P = P.at[0:3, b.start : b.start + b.size].set(cross).at[b.start : b.start + b.size, 0:3].set(cross.T)
    return P / jnp.outer(scale, scale)


@jax.jit
def carried_back(c_n_p_end, dtheta, dt_s, site, comp: Compensation | None = None):
    """The start attitude C_n_p (3, 3) that an end attitude implies on an earth-fixed site.

    ``C_n(0)_p(0) = exp(T [w_ie^n x]) C_n(T)_p(T) C_p(T)_p(0)``, with C_p(0)_p(T) the product of
    the (compensated) angle increments ``dtheta`` (N, 3) rad and their coning terms, T = N dt_s.
    With ``comp`` (:class:`aligncore.filter.model.Compensation`) the increments are raw: each is
    compensated as the scan reaches it, so that a long log needs no corrected copy of them.
    """

    def step(carry, dth):
        q, prev = carry
        dth = dth if comp is None else compensate(comp, dth, jnp.zeros_like(dth), dt_s)[0]
        rot, _ = strapdown.compensated_increments(prev, jnp.zeros_like(dth), dth, jnp.zeros_like(dth))
        return (frames.quat_normalize(frames.quat_mul(q, frames.rotvec_to_quat(rot))), dth), None

    dtype = dtheta.dtype
    (q, _), _ = jax.lax.scan(step, (jnp.asarray([1.0, 0.0, 0.0, 0.0], dtype), jnp.zeros(3, dtype)), dtheta)
    _, w = _site_vectors(site, dtype)
    rot, _ = _earth_turn(w, jnp.asarray(dtheta.shape[0] * dt_s, dtype))
    return rot @ c_n_p_end @ frames.quat_to_dcm(q).T


def noise_limit_rad(spec: sensor_errors.ImuSpec, site: earth.Site, window_s: float) -> tuple:
    """(level, heading) sigma, rad, of a still IMU's white noise over a window (module docstring's formulas)."""
    arw = float(jnp.mean(spec.gyro_arw_radpsrs))
    vrw = float(jnp.mean(spec.accel_vrw_mpsrs))
    g = float(earth.gravity(site.lat_rad, site.height_m))
    t = float(window_s)
    horizontal = float(earth.earth_rate_n(site.lat_rad)[1])
    level = vrw / (g * math.sqrt(t))
    heading = math.hypot(arw / math.sqrt(t), 4.0 * vrw / (g * t**1.5)) / horizontal
    return level, heading


def window_samples(window_s: float, dt_s: float, n_samples: int) -> int:
    """Samples in a coarse window of ``window_s`` s at interval ``dt_s`` s.

    Raises:
        ValueError: the window is not inside the record of ``n_samples`` samples.
    """
    w = validate.positive("coarse_window_s", window_s)
    k = int(round(w / dt_s)) if w <= n_samples * dt_s else n_samples + 1  # 1e308 s: no int() of an overflow
    if k < 1 or k > n_samples:
        raise ValueError(f"coarse_window_s: {w:g} s is not inside the record of {n_samples * dt_s:g} s")
    return k
