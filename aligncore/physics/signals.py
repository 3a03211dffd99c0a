# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""Ideal IMU signals of a turntable-mounted IMU on a static or swaying body.

For a body at rest on the earth with attitude ``C_n_b`` and a turntable profile
``C_b_p(t)``, the IMU (p frame) senses::

    omega_ip^p(t) = C_p_b(t) C_b_n omega_ie^n + omega_bp^p(t)       (rad/s)
    f^p(t)        = C_p_b(t) C_b_n [0, 0, g]                         (m/s^2)

On a swaying body (``sway``: :mod:`aligncore.physics.sway`, mean attitude ``C_n_b``) with
``C_n_p(t) = C_n_b(t) C_b_p(t)``, the body rate ``omega_nb^b`` and the IMU's velocity
``v^n`` and acceleration ``a^n`` about the earth-fixed rotation centre::

    omega_ip^p(t) = C_p_n omega_ie^n + C_p_b omega_nb^b + omega_bp^p            (rad/s)
    f^p(t)        = C_p_n (a^n + 2 omega_ie^n x v^n + [0, 0, g])                 (m/s^2)

(the strapdown's ``v_dot = C_n_p f^p - 2 omega_ie x v + g^n`` solved for f; the transport
rate of v, ``|v| / R`` ~ 1e-8 rad/s, and the gravity change over the IMU's excursion are left
out). The still path (``sway=None``) is the first pair, evaluated as before.

Sample k holds the increments over (t_{k-1}, t_k], ``t_k = k / fs``:
``dtheta_k = int omega_ip^p dt`` (rad) and ``dv_k = int f^p dt`` (m/s), both in the
p frame at the sample's own instant (what a strapdown IMU outputs). They are integrated
by 3-point Gauss-Legendre quadrature of the closed-form rates, never by differencing
angles. The rotation-rate part is piecewise cubic in t and is integrated exactly when
segment boundaries fall on samples; a boundary inside a sample costs an error of order
``dt^3`` times the jump in the second derivative of the rate (micro-arcseconds here).
"""

import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._base import validate
from . import earth
from . import scheme as scheme_mod
from . import sway as sway_mod

_GL_NODES = np.array([-math.sqrt(3.0 / 5.0), 0.0, math.sqrt(3.0 / 5.0)])


_GL_WEIGHTS = np.array([5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0])


DEFAULT_RATE_HZ = 100.0
#: Largest IMU sample rate, Hz (navigation IMUs sample at 100 Hz to 2 kHz).
MAX_SAMPLE_RATE_HZ = 1e4
MAX_RUN_TIME_S = scheme_mod.MAX_RUN_TIME_S


def num_samples(total_time_s: float, fs_hz: float) -> int:
    """Number of IMU samples in a run.

    Segment boundaries inside the run need not fall on samples (see the module docstring),
    but the run itself must end on one.

    Args:
        total_time_s: run length, s.
        fs_hz: sample rate, Hz (> 0).

    Returns:
        ``total_time_s * fs_hz`` as an int.

    Raises:
        ValueError: it is not a whole number (to 1e-6), or the rate is not positive.
    """
    fs = validate.number("sample_rate_hz", fs_hz, lo=0.0, lo_open=True, hi=MAX_SAMPLE_RATE_HZ)
    t = validate.number("total_time_s", total_time_s, lo=0.0, lo_open=True, hi=MAX_RUN_TIME_S)
    n = t * fs
    k = int(round(n))
    if k < 1 or abs(n - k) > 1e-6 * max(1.0, n):
        raise ValueError(f"sample_rate_hz: total time {total_time_s:g} s is not a whole number of samples at {fs:g} Hz")
    return k


def ideal_rates(
    profile: scheme_mod.Profile,
    site: earth.Site,
    c_n_b: Float[Array, "3 3"],
    t: Float[ArrayLike, "*batch"],
    sway: sway_mod.Sway | None = None,
) -> tuple[Float[Array, "*batch 3"], Float[Array, "*batch 3"]]:
    """What an ideal IMU senses (module docstring).

    Args:
        profile: the turntable profile.
        site: the base's site.
        c_n_b: body attitude (3, 3) (the mean attitude of a swaying body).
        t: times (...,), s.
        sway: the body's sway, or None (default) for a still body.

    Returns:
        (omega_ip^p (..., 3) rad/s, f^p (..., 3) m/s^2), IMU frame.
    """
    if sway is not None:
        return _swaying_rates(profile, site, c_n_b, t, sway)
    c_b_p = scheme_mod.turntable_dcm(profile, t)
    c_p_n = jnp.swapaxes(c_n_b @ c_b_p, -1, -2)
    w_ie_n = earth.earth_rate_n(site.lat_rad)
    g = earth.gravity(site.lat_rad, site.height_m)
    f_n = jnp.stack([jnp.zeros_like(g), jnp.zeros_like(g), g])
    omega = c_p_n @ w_ie_n + scheme_mod.turntable_rate_p(profile, t)
    f = c_p_n @ f_n
    return omega, f


def _swaying_rates(profile, site, c_n_b, t, sway):
    """:func:`ideal_rates` of a swaying body (module docstring)."""
    c_b_p = scheme_mod.turntable_dcm(profile, t)
    c_n_b_t, w_nb_b, v_n, a_n = sway_mod.motion_n(sway, c_n_b, t)
    c_p_b = jnp.swapaxes(c_b_p, -1, -2)
    c_p_n = c_p_b @ jnp.swapaxes(c_n_b_t, -1, -2)
    w_ie_n = earth.earth_rate_n(site.lat_rad)
    g = earth.gravity(site.lat_rad, site.height_m)
    f_n = a_n + 2.0 * jnp.cross(jnp.broadcast_to(w_ie_n, v_n.shape), v_n) + jnp.stack([jnp.zeros_like(g), jnp.zeros_like(g), g])
    omega = c_p_n @ w_ie_n + jnp.einsum("...ij,...j->...i", c_p_b, w_nb_b) + scheme_mod.turntable_rate_p(profile, t)
    f = jnp.einsum("...ij,...j->...i", c_p_n, f_n)
    return omega, f


def ideal_increments(
    profile: scheme_mod.Profile,
    site: earth.Site,
    c_n_b: Float[Array, "3 3"],
    t_end: Float[ArrayLike, "*batch"],
    dt: Float[ArrayLike, ""],
    sway: sway_mod.Sway | None = None,
) -> tuple[Float[Array, "*batch 3"], Float[Array, "*batch 3"]]:
    """Ideal increments over ``(t_end - dt, t_end]`` by 3-point Gauss-Legendre quadrature.

    Args:
        profile: the turntable profile.
        site: the base's site.
        c_n_b: body attitude (3, 3) (the mean attitude of a swaying body).
        t_end: end of each interval (...,), s.
        dt: interval, s.
        sway: the body's sway, or None (default) for a still body.

    Returns:
        (dtheta (..., 3) rad, dv (..., 3) m/s), IMU frame.
    """
    t_end = jnp.asarray(t_end)
    nodes = jnp.asarray(_GL_NODES, dtype=t_end.dtype)
    w = jnp.asarray(_GL_WEIGHTS, dtype=t_end.dtype)
    t = (t_end - 0.5 * dt)[..., None] + 0.5 * dt * nodes  # (..., 3)
    omega, f = ideal_rates(profile, site, c_n_b, t, sway)
    dtheta = 0.5 * dt * jnp.einsum("...q,...qi->...i", w, omega)
    dv = 0.5 * dt * jnp.einsum("...q,...qi->...i", w, f)
    # a NumPy dt makes pyright type `0.5 * dt * Array` as NumPy's; at runtime NumPy defers to the JAX Array
    return dtheta, dv  # pyright: ignore[reportReturnType]


def sample_times_s(n_samples: int, fs_hz: float, dtype=None) -> Float[Array, " n_samples"]:
    """End times (n,) s of the samples, ``t_k = k / fs`` for k = 1..n."""
    return jnp.arange(1, n_samples + 1, dtype=dtype) / fs_hz


def true_c_n_p(
    profile: scheme_mod.Profile, c_n_b: Float[Array, "3 3"], t: Float[ArrayLike, "*batch"], sway: sway_mod.Sway | None = None
) -> Float[Array, "*batch 3 3"]:
    """True IMU attitude ``C_n_p(t) = C_n_b C_b_p(t)`` (..., 3, 3) at times ``t`` (...,) s.

    With ``sway``, ``C_n_b`` is the mean body attitude and ``C_n_p(t) = C_n_b(t) C_b_p(t)``
    (:func:`aligncore.physics.sway.body_dcm`).
    """
    if sway is not None:
        return sway_mod.body_dcm(sway, c_n_b, t) @ scheme_mod.turntable_dcm(profile, t)
    return c_n_b @ scheme_mod.turntable_dcm(profile, t)


def true_c_n_b(
    c_n_b: Float[Array, "3 3"], t: Float[ArrayLike, "*batch"], sway: sway_mod.Sway | None = None
) -> Float[Array, "*batch 3 3"]:
    """True body attitude (3, 3) on a still body (``c_n_b`` itself), or C_n_b(t) (..., 3, 3) of a swaying one."""
    return c_n_b if sway is None else sway_mod.body_dcm(sway, c_n_b, t)
