"""Closed-form strapdown benchmarks: classic coning, classic sculling, a tilted constant-rate turn.

The truths here are written out from the motion (numpy, float64), not produced by
``aligncore.physics.signals``. The strapdown is ``aligncore.physics.strapdown.step`` run in one ``lax.scan``.

Two facts of ``step`` that the set-ups rely on:

* its navigation frame turns by ``q(-w_in dt)`` each step, so with ``w_in`` about a fixed
  axis the product of those turns is ``exp(-[w_in x] t)`` in closed form; a motion given
  in inertial space, ``C_n_p(t) = exp(-[w_ie x] t) C0 C_ip(t)``, then has gyro increments
  ``int w_ip^p dt`` with no earth term at all;
* with the position held, ``w_en`` comes from ``v`` through ``[-vn/Rm, ve/Rn, ve tanL/Rn]``:
  an east (or up) velocity gives a transport rate parallel to the earth rate, so the
  frame's turn stays about one axis and stays closed form.

References: P. G. Savage, "Strapdown inertial navigation integration algorithm design,
part 1: attitude algorithms" and "part 2: velocity and position algorithms", J. Guidance,
Control, and Dynamics 21(1), 19-28 and 21(2), 1998; P. G. Savage, Strapdown Analytics,
2nd ed., Strapdown Associates, 2007 (attitude and velocity integration algorithms, classic
coning and sculling motions). The error formulas below are derived in the docstrings.

The two-sample algorithms of ``step`` (``coning = dth_prev x dth / 12``,
``sculling = (dth_prev x dv + dv_prev x dth) / 12``), met with the classic motions, leave
a residual per sample of ``-(a^2/2) G(d)`` (coning) and ``-(A B / (2 W)) G(d)`` (sculling),
``d = W dt``, with::

    G0(d) = d - sin d                                   (no correction)
    G(d)  = d - sin d - (1 - cos d) sin d / 3  = d^5/30 - ...   (with the correction)

i.e. drift rates ``a^2 W d^4 / 60`` and ``A B d^4 / 60`` at small ``d``; the derivations
are in the tests' docstrings. A steady turn about a tilted axis shows the second-order
rotation term ``alpha x (alpha x v) / 6`` of the velocity update: without it (and with the
two-sample sculling term) a velocity error grows at ``(rate dt)^2 / 6 * g_perp``
(``turn_residual``); ``step`` carries it with its correction terms on.
"""

import functools

import jax

jax.config.update("jax_enable_x64", True)  # also done by the top conftest.py; this module needs it

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from jax import lax  # noqa: E402

from aligncore.physics import earth, strapdown  # noqa: E402

SITE = earth.site()  # 34.2 N, 108.9 E, 400 m
LAT = float(SITE.lat_rad)
G = float(earth.gravity(SITE.lat_rad, SITE.height_m))
OMEGA = earth.OMEGA_IE_RADPS
W_HAT = np.array([0.0, np.cos(LAT), np.sin(LAT)])  # earth-rate axis in ENU
W_IE = OMEGA * W_HAT
RM_H, RN_H = (float(r) for r in earth.radii(SITE.lat_rad, SITE.height_m))  # R_M + h, R_N + h (step()'s w_en scales)
ARCSEC = np.pi / 180.0 / 3600.0

GL_X, GL_W = np.polynomial.legendre.leggauss(8)  # per-sample quadrature of closed-form integrands


# ------------------------------------------------------------------ numpy truth helpers
def _skew(v):
    v = np.asarray(v, float)
    o = np.zeros(v.shape[:-1])
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([o, -z, y], -1), np.stack([z, o, -x], -1), np.stack([-y, x, o], -1)], -2)


def _rot(axis_unit, angle):
    """Rodrigues, broadcasting over ``angle``: rotation by ``angle`` about ``axis_unit``."""
    k = _skew(axis_unit)
    a = np.asarray(angle, float)[..., None, None]
    return np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)


def _quat_dcm(q):
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _rotvec(c):
    """Rotation vector of a DCM (accurate for small angles)."""
    v = 0.5 * np.stack([c[..., 2, 1] - c[..., 1, 2], c[..., 0, 2] - c[..., 2, 0], c[..., 1, 0] - c[..., 0, 1]], -1)
    s = np.linalg.norm(v, axis=-1)
    ang = np.arctan2(s, 0.5 * (np.trace(c, axis1=-2, axis2=-1) - 1.0))
    return v * np.where(s > 0, ang / np.where(s > 0, s, 1.0), 1.0)[..., None]


def _gl_increments(fun, n, dt):
    """int over (t_{k-1}, t_k] of ``fun(t)`` (..., 3), k = 1..n, by 8-point Gauss-Legendre."""
    t = (np.arange(1, n + 1) - 0.5)[:, None] * dt + 0.5 * dt * GL_X[None, :]  # (n, 8)
    return 0.5 * dt * np.einsum("q,nqi->ni", GL_W, fun(t))


def _g0(d):
    return d - np.sin(d)


def _g2(d):
    return d - np.sin(d) - (1.0 - np.cos(d)) * np.sin(d) / 3.0


def _schuler(t1, t2, radius):
    """Slope factor over [t1, t2] of a horizontal error ``r t`` under the Schuler loop that
    ``step`` closes through ``w_en(v)`` and ``g``: ``x = (r / w_s) sin(w_s t) ~ r (t - w_s^2 t^3 / 6)``,
    ``w_s^2 = g / R`` (about 1e-3 over a minute)."""
    return 1.0 - (G / radius) * (t2**3 - t1**3) / (6.0 * (t2 - t1))


# ------------------------------------------------------------------ strapdown run
@functools.partial(jax.jit, static_argnums=(0,))
def _run(cfg, q0, v0, dth, dv, dt):
    st = strapdown.init(jnp.eye(3), SITE, v0)._replace(q_n_p=q0)

    def body(s, x):
        s = strapdown.step(cfg, s, x[0], x[1], dt, SITE)
        return s, (s.q_n_p, s.v_n_mps)

    _, (q, v) = lax.scan(body, st, (dth, dv))
    return q, v


def _strapdown(c0_n_p, v0, dth, dv, dt, coning_sculling=True):
    """(C_n_p (n, 3, 3), v_n (n, 3)) after each of the n samples, as numpy."""
    q0 = np.asarray(strapdown.init(jnp.asarray(c0_n_p), SITE).q_n_p)
    q, v = _run(
        strapdown.StrapdownConfig(coning_sculling=coning_sculling),
        jnp.asarray(q0),
        jnp.asarray(v0, float),
        jnp.asarray(dth),
        jnp.asarray(dv),
        dt,
    )
    return _quat_dcm(np.asarray(q)), np.asarray(v)


def _r_n(psi):
    """step()'s accumulated navigation-frame turn exp(-[w_hat x] psi) (psi = integral of |w_in|)."""
    return _rot(W_HAT, -psi)


# ------------------------------------------------------------------ 1. coning
C0_CONE = _rot(np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]), 0.9)  # n <- i at t = 0


def coning_case(half_angle, freq_hz, dt=0.01, t_end=60.0, t_ref=1.0, coning_sculling=True):
    """Classic coning; returns (measured, predicted) inertial x drift rate (rad/s) and the max |v| (m/s)."""
    a, w = half_angle, 2.0 * np.pi * freq_hz
    n = int(round(t_end / dt))
    tk = np.arange(n + 1) * dt
    c, s = np.cos(a / 2), np.sin(a / 2)

    def c_ip(t):
        return _quat_dcm(np.stack([np.full_like(t, c), 0 * t, s * np.cos(w * t), s * np.sin(w * t)], -1))

    # dtheta_k = int w dt of w^p = [-W(1 - cos a), -W sin a sin Wt, W sin a cos Wt], in closed form
    t0, t1 = tk[:-1], tk[1:]
    dth = np.stack(
        [
            np.full(n, -w * (1.0 - np.cos(a)) * dt),
            np.sin(a) * (np.cos(w * t1) - np.cos(w * t0)),
            np.sin(a) * (np.sin(w * t1) - np.sin(w * t0)),
        ],
        -1,
    )
    # site-fixed IMU: f^n = [0, 0, g]; f^p = C_ip^T C0^T R_n^T f^n
    f_n = np.array([0.0, 0.0, G])
    dv = _gl_increments(lambda t: np.einsum("...ji,...j->...i", _r_n(OMEGA * t) @ C0_CONE @ c_ip(t), f_n), n, dt)
    c_est, v = _strapdown(C0_CONE @ c_ip(np.array(0.0)), np.zeros(3), dth, dv, dt, coning_sculling)
    # back to inertial: C_ip_est = C0^T R_n^T C_n_p_est; error F = log(C_ip_est C_ip_true^T), inertial frame
    k = np.array([int(round(t_ref / dt)), n])
    c_ip_est = np.swapaxes(C0_CONE, 0, 1) @ np.swapaxes(_r_n(OMEGA * tk[k]), -1, -2) @ c_est[k - 1]
    f_err = _rotvec(c_ip_est @ np.swapaxes(c_ip(tk[k]), -1, -2))
    measured = (f_err[1] - f_err[0]) / (tk[k[1]] - tk[k[0]])
    d = w * dt
    pred_x = -(a * a / 2.0) * (_g2(d) if coning_sculling else _g0(d)) / dt
    horiz = 1.0 - (C0_CONE[2, 0]) ** 2  # squared horizontal part of the drift axis C0 e_x in n
    pred_x *= 1.0 - horiz * (1.0 - _schuler(tk[k[0]], tk[k[1]], RN_H))
    return measured, np.array([pred_x, 0.0, 0.0]), float(np.max(np.abs(v)))


@pytest.mark.parametrize("coning_sculling", [True, False])
def test_classic_coning_drift_matches_closed_form(coning_sculling):
    """Classic coning (Savage 1998 part 1, its coning-error analysis; Strapdown Analytics, the
    attitude-algorithm chapter). Formulas derived here.

    Set-up: the IMU cones in inertial space, ``q_ip(t) = [cos(a/2), 0, sin(a/2) cos Wt,
    sin(a/2) sin Wt]`` (a rotation ``a`` about ``u(t) = [0, cos Wt, sin Wt]``), a = 1 deg,
    W = 2 pi 5 Hz, 100 Hz (d = W dt = 0.1 pi), 60 s; the site-fixed navigation frame turns
    with the earth, ``C_n_p(t) = exp(-[w_ie x] t) C0 C_ip(t)`` (what ``step`` integrates).
    Body rate ``w = 2 q* q' = [-W(1 - cos a), -W sin a sin Wt, W sin a cos Wt]``; the
    gyro increments are its exact integrals (earth rate does not enter: the motion is
    inertial); the accelerometer increments are 8-point Gauss-Legendre integrals of the
    closed-form ``f^p = C_p_n [0, 0, g]``. The estimate is taken back to inertial space with
    the closed-form ``exp(-[w_ie x] t)``, so a wrong earth-rate term shows too.

    Closed-form truth: the exact sample rotation ``q(t_{k-1})* q(t_k) = (c^2 + s^2 cos d,
    cs (u_k - u_{k-1}) - s^2 sin d e_x)`` has x part ``-2 s^2 sin d`` against the gyro
    sum ``-2 s^2 d``; the previous-sample coning term adds
    ``sin^2 a (v_{k-1} x v_k)_x / 12 = sin^2 a (1 - cos d) sin d / 6`` (``v_k = u_k - u_{k-1}``).
    To order a^2 the attitude drifts about the cone's mean axis (inertial x) at
    ``-(a^2/2) G(d) / dt``, ``G = G0 = d - sin d`` without the correction (the classic
    ``0.5 a^2 W (1 - sin d / d)``) and ``G = d - sin d - (1 - cos d) sin d / 3 ~ d^5/30`` with
    it (``~ a^2 W d^4 / 60``); the a^4 d^3 terms cancel, the rest is of relative order
    a^2/d^2. The tilt part of the drift is slowed by the Schuler loop that ``step`` closes
    through ``w_en(v)`` (``_schuler``, -9e-4 over the window; it is in the prediction). The
    rate is measured between t = 1 s and 60 s (whole cone periods, past the first sample,
    which has no previous increment) so the bounded cone-periodic error cancels.

    Measured (this machine): with the correction -1.53392e-6 rad/s (prediction -1.53440e-6,
    -3e-4; 18.7 arcsec in 59 s); without it -7.82436e-5 rad/s (prediction -7.82654e-5, -3e-4);
    y, z rates < 1e-4 of x; max |v| 0.019 / 0.91 m/s (the tilt's doing; bound
    ``g |rate| T^2 / 2`` = 0.027 / 1.38). Asserted to 0.5 %. Removing the coning term makes the
    corrected case 52x off; a wrong sign gives 2x the uncorrected drift.
    """
    measured, pred, vmax = coning_case(np.deg2rad(1.0), 5.0, coning_sculling=coning_sculling)
    assert measured[0] == pytest.approx(pred[0], rel=0.005)
    assert np.all(np.abs(measured[1:]) < 1e-3 * abs(pred[0]))
    assert vmax < G * abs(pred[0]) * 60.0**2 / 2.0  # the speed the drift could give as a pure tilt


# ------------------------------------------------------------------ 2. sculling
# body x = up (the angular oscillation axis: gravity lies along it and produces no
# pseudo-sculling), body y = east (the acceleration), body z = north (the rectification).
C0_SCUL = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def sculling_case(amp_rad, accel, freq_hz, v_east=2.0, dt=0.01, t_end=60.0, t_ref=1.0, coning_sculling=True):
    """Classic sculling; returns (measured, predicted) velocity-error rate in ENU (m/s^2) and max |v - v_true|."""
    A, B, w = amp_rad, accel, 2.0 * np.pi * freq_hz
    n = int(round(t_end / dt))
    tk = np.arange(n + 1) * dt
    e_e, e_u = np.eye(3)[0], np.eye(3)[2]
    cos_l = np.cos(LAT)

    def v_true(t):  # steady east speed plus the oscillation
        return (v_east - (B / w) * np.cos(w * t))[..., None] * e_e

    def psi(t):  # int |w_in| dt with w_in = w_ie + w_en(v_true), both along W_HAT
        return OMEGA * t + (v_east * t - (B / w**2) * np.sin(w * t)) / (RN_H * cos_l)

    def c_n_p(t):
        return _r_n(psi(t)) @ C0_SCUL @ _rot(np.eye(3)[0], A * np.sin(w * t))

    def f_p(t):
        v = v_true(t)
        w_in = (OMEGA + v[..., 0] / (RN_H * cos_l))[..., None] * W_HAT
        f_n = B * np.sin(w * t)[..., None] * e_e + G * e_u + np.cross(W_IE + w_in, v)
        return np.einsum("...ji,...j->...i", c_n_p(t), f_n)

    t0, t1 = tk[:-1], tk[1:]
    dth = np.stack([A * (np.sin(w * t1) - np.sin(w * t0)), np.zeros(n), np.zeros(n)], -1)
    dv = _gl_increments(f_p, n, dt)
    _, v = _strapdown(c_n_p(np.array(0.0)), v_true(np.array(0.0)), dth, dv, dt, coning_sculling)
    err = v - v_true(tk[1:])
    k = np.array([int(round(t_ref / dt)), n])
    measured = (err[k[1] - 1] - err[k[0] - 1]) / (tk[k[1]] - tk[k[0]])
    d = w * dt
    rate = -(A * B / 2.0) * (_g2(d) if coning_sculling else _g0(d)) / d
    # the north error's first-order Coriolis turn into east, and its Schuler loop, over the window
    east = (tk[k[0]] + tk[k[1]]) * OMEGA * np.sin(LAT) * rate
    return measured, np.array([east, rate * _schuler(tk[k[0]], tk[k[1]], RM_H), 0.0]), float(np.max(np.abs(err)))


@pytest.mark.parametrize("coning_sculling", [True, False])
def test_classic_sculling_velocity_drift_matches_closed_form(coning_sculling):
    """Classic sculling (Savage 1998 part 2, its sculling-error analysis and the
    coning/sculling duality; Strapdown Analytics, the velocity-algorithm chapter).
    Formulas derived here.

    Set-up: the IMU oscillates in angle about its x axis, ``theta = A sin Wt``, and in
    acceleration along its y axis in phase, ``f_y = B sin Wt``: A = 1 deg, B = 1 m/s^2,
    W = 2 pi 5 Hz, 100 Hz, 60 s. Body x is up (gravity lies on the oscillation axis, so
    no pseudo-sculling), body y east, body z north. True motion: a steady 2 m/s east plus
    the oscillation, ``a^n = B sin(Wt) e_E``, ``v_true = (2 - (B/W) cos Wt) e_E`` (initial
    velocity set from it), attitude ``C_n_p = exp(-[w_hat x] psi(t)) C0 Rx(A sin Wt)`` with
    ``psi = W_ie t + int ve dt / ((R_N + h) cos L)`` (an east velocity's transport rate is
    parallel to the earth rate: the frame turns about one fixed axis). Gyro increments:
    exact, ``A (sin Wt_k - sin Wt_{k-1}) e_x``; accelerometer increments: 8-point
    Gauss-Legendre of the closed-form ``f^p = C_p_n (a^n - g^n + (2 w_ie + w_en) x v)``.
    Truth velocity: ``v_true(t)``, closed form, no drift.

    Closed-form error: to first order in A the body Delta-v over a sample, in the frame at its
    start, is ``dv + int alpha x f dt``; phase-averaged ``int alpha f_y = (A B / 2W)(d - sin d)``
    while ``(dth x dv / 2)_z`` averages to zero, and the previous-sample term is exactly
    ``(alpha_{k-1} beta_k - beta_{k-1} alpha_k) / 12 = (A B / W)(1 - cos d) sin d / 6``. So the
    velocity error grows along body z (north) at ``-(A B / 2) G(d) / d``: ``G0 = d - sin d``
    without the correction (``-(A B / 2)(1 - sin d / d)``), ``G = d - sin d - (1 - cos d) sin d / 3``
    with it (``~ -A B d^4 / 60``). Over the window the prediction adds the north error's
    Schuler loop and its first-order Coriolis turn into east, ``(t1 + t2) W_ie sin L rate``.
    Rate measured from t = 1 s to 60 s (whole periods).

    Measured (this machine): with the correction north -2.79792e-6 m/s^2 (prediction
    -2.79778e-6, +5e-5; 1.7e-4 m/s in 60 s), east 1.6 % of it off the prediction (gravity's
    pseudo-sculling once the earth has turned the oscillation axis W_ie t cos L off the
    vertical: it grows with t, 2.9x from [1, 30] s to [30, 60] s), up 7e-5 of it; without it
    north -1.427031e-4 (prediction -1.427065e-4, -2e-5), east and up within 2e-4 of it.
    Removing the sculling term makes the corrected case 52x off; flipping its sign or
    either half's fails too; so do a flipped Coriolis term or transport rate.
    """
    measured, pred, emax = sculling_case(np.deg2rad(1.0), 1.0, 5.0, coning_sculling=coning_sculling)
    assert measured[1] == pytest.approx(pred[1], rel=0.003)
    assert abs(measured[0] - pred[0]) < 0.03 * abs(pred[1])
    assert abs(measured[2]) < 1e-3 * abs(pred[1])
    assert emax < 1.1 * abs(pred[1]) * 60.0 + 1e-5


# ------------------------------------------------------------------ 3. tilted constant-rate turn
def tilted_turn_increments(k_n, rate, c0, dt, n):
    """Closed-form increments of ``C_n_p(t) = exp(rate t [k x]) C0`` on the still base.

    ``w_ip^p = C0^T (exp(-rate t K) w_ie^n + rate k)`` and ``f^p = C0^T exp(-rate t K) [0, 0, g]``,
    with ``int exp(-r s K) ds = t I - (1 - cos rt)/r K + (t - sin(rt)/r) K^2``; the differences
    over a sample are written by sum-to-product so nothing cancels.
    """
    kk = _skew(k_n)
    t0 = np.arange(n) * dt
    mid, half = rate * (t0 + 0.5 * dt), 0.5 * rate * dt
    d_cos = 2.0 * np.sin(mid) * np.sin(half) / rate  # (cos r t0 - cos r t1) / r
    d_sin = 2.0 * np.cos(mid) * np.sin(half) / rate  # (sin r t1 - sin r t0) / r
    m = dt * np.eye(3) - d_cos[:, None, None] * kk + (dt - d_sin)[:, None, None] * (kk @ kk)  # (n, 3, 3)
    dth = (m @ W_IE) @ c0 + dt * rate * (c0.T @ k_n)
    dv = (m @ np.array([0.0, 0.0, G])) @ c0
    return dth, dv


def turn_residual(d, coning_sculling=True):
    """Per-sample relative velocity error of ``step`` for a steady turn ``d = rate dt`` (complex).

    In the plane normal to the turn axis ``k`` write ``k x`` as ``i``. A body-frame specific
    force ``f0`` fixed in the navigation frame turns as ``exp(-i rate t) f0`` in the IMU frame,
    so ``dv = h (1 - e^{-id}) / (id) f0``, ``dth x dv / 2 = (i d / 2) dv`` and the sculling term
    ``(dth_prev x dv + dv_prev x dth) / 12 = (i d / 12)(1 - e^{id}) dv``; the true Delta-v is
    ``h f0``. The result ``E`` (Delta-v error = ``h (Re E f0 + Im E k x f0)``) is
    ``d^2/6`` with the sculling term and ``d^2/12`` without: the second-order rotation term
    ``alpha x (alpha x v) / 6``, which a velocity update first order in alpha leaves out
    (``step`` adds it with its correction terms on).
    """
    e = 1.0 + 0.5j * d + ((1j * d / 12.0) * (1.0 - np.exp(1j * d)) if coning_sculling else 0.0)
    return (1.0 - np.exp(-1j * d)) / (1j * d) * e - 1.0


TURN_RATE, TURN_TILT, TURN_AZ = np.deg2rad(10.0), np.deg2rad(30.0), np.deg2rad(40.0)
TURN_K = np.array([np.sin(TURN_TILT) * np.sin(TURN_AZ), np.sin(TURN_TILT) * np.cos(TURN_AZ), np.cos(TURN_TILT)])
TURN_C0 = _rot(np.array([0.2, 0.9, -0.4]) / np.linalg.norm([0.2, 0.9, -0.4]), 1.1)


@pytest.mark.parametrize("coning_sculling", [True, False])
def test_tilted_constant_rate_turn_on_still_base(coning_sculling):
    """Constant-rate turn about a tilted axis on a still base: the exact solution of a steady
    rotation in the earth's field (a standard algorithm check, cf. Savage's papers above).

    Set-up: at the default site (34.2 N, 400 m) the IMU turns at 10 deg/s about the
    earth-fixed axis ``k`` tilted 30 deg from the vertical (azimuth 40 deg):
    ``C_n_p(t) = exp(rate t [k x]) C0``, 600 s at 100 Hz (60000 samples, 16.7 turns).
    True velocity zero. Increments in closed form (``tilted_turn_increments``):
    ``w_ip^p = C0^T (exp(-rate t K) w_ie^n + rate k)``, ``f^p = C0^T exp(-rate t K) [0, 0, g]``,
    integrated analytically.

    Closed-form truth for the velocity error: ``turn_residual``. Gravity's part normal to
    the axis, ``g_perp = g (U - (U.k) k)`` (4.9 m/s^2), is fixed in n while it turns in the
    IMU frame, so ``step``'s per-sample error ``h (Re E g_perp + Im E k x g_perp)`` does not
    average out: the velocity error grows at ``(d^2/6) g_perp`` (2.49e-6 m/s^2 at d =
    1.745e-3 rad; ``d^2/12`` without the sculling term) and, through ``w_en``, tilts the
    attitude quadratically. Measured over the whole turn 36 s -> 72 s, with the error's
    first-order Coriolis turn and Schuler loop added to the prediction:
    |measured - predicted| / |predicted| = 9e-4 with the sculling term, 5.6e-3 without (the
    rest is the same missing term's cross product of turn and earth rate, ~ rate W_ie dt^2 g
    = 1.2e-8 m/s^2). Asserted: |measured| < 1.02 |predicted| and its part off the predicted
    direction < 2 %, so a better velocity algorithm still passes.

    Measured over 600 s: without the correction terms max |v| 4.5e-4 m/s, max |phi| 0.0058
    arcsec (asserted below 1e-2 m/s, 0.15 arcsec). With them, before ``step`` gained the
    second-order rotation term ``dth x (dth x dv) / 6``, 8.8e-4 m/s and 0.0133 arcsec; with
    it 4.4e-7 m/s and 7e-6 arcsec (asserted below 5e-6 m/s, 1e-4 arcsec), and the secular
    rate is below 1 % of the closed-form residual. Also: the increments agree with ``aligncore.physics.signals.ideal_increments``
    on an equivalent one-segment profile (past its ramp) to 4e-19 rad / 4e-17 m/s.
    """
    from aligncore.physics import scheme, signals

    rate, dt, n = TURN_RATE, 0.01, 60000
    k_n, c0 = TURN_K, TURN_C0
    dth, dv = tilted_turn_increments(k_n, rate, c0, dt, n)
    c_est, v = _strapdown(c0, np.zeros(3), dth, dv, dt, coning_sculling)
    tk = np.arange(1, n + 1) * dt

    # secular velocity-error rate over one whole turn (the turning part cancels), against the
    # closed form, with the error's first-order Coriolis turn and Schuler loop over the window
    i1, i2 = 3599, 7199  # t = 36 s, 72 s
    t1, t2 = tk[i1], tk[i2]
    measured = (v[i2] - v[i1]) / (t2 - t1)
    e = turn_residual(rate * dt, coning_sculling)
    g_perp = G * (np.eye(3)[2] - k_n[2] * k_n)
    r = e.real * g_perp + e.imag * np.cross(k_n, g_perp)
    predicted = r - (t1 + t2) * np.cross(W_IE, r) - (1.0 - _schuler(t1, t2, RN_H)) * r * [1.0, 1.0, 0.0]
    if coning_sculling:  # step's second-order rotation term removes the closed-form residual
        assert np.linalg.norm(measured) < 0.01 * np.linalg.norm(predicted)
    else:  # the first-order algorithm leaves exactly the closed-form residual
        assert np.linalg.norm(measured) < 1.02 * np.linalg.norm(predicted)
        assert np.linalg.norm(measured - (measured @ predicted) / (predicted @ predicted) * predicted) < 0.02 * np.linalg.norm(
            predicted
        )

    # attitude and velocity over the whole 600 s
    sel = np.arange(99, n, 100)  # once a second
    c_true = _rot(k_n, rate * tk[sel]) @ c0
    phi_as = np.linalg.norm(_rotvec(c_true @ np.swapaxes(c_est[sel], -1, -2)), axis=-1) / ARCSEC
    assert phi_as.max() < (1e-4 if coning_sculling else 0.15)
    assert np.abs(v).max() < (5e-6 if coning_sculling else 1e-2)

    # extra: our own generator on the same motion. One segment about p-axis a = C0^T k with
    # a 0.5 s S-ramp; past it theta = rate (t - tau/2), i.e. C_n_b = C0 exp(rate tau/2 [a x]).
    tau, dur, m = 0.5, 700.0, 1000
    a_p = c0.T @ k_n
    prof = scheme.Profile(jnp.array([dur]), jnp.array([rate * (dur - tau)]), jnp.array([tau / dur]), jnp.asarray(a_p)[None])
    c_n_b = c0 @ _rot(a_p, rate * tau / 2.0)
    dth_g, dv_g = signals.ideal_increments(prof, SITE, jnp.asarray(c_n_b), jnp.asarray(tk[:m]), dt)
    ok = tk[:m] > tau + dt
    np.testing.assert_allclose(np.asarray(dth_g)[ok], dth[:m][ok], rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.asarray(dv_g)[ok], dv[:m][ok], rtol=0, atol=1e-13)
