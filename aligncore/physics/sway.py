# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""A base that sways: sinusoidal body Euler angles about an earth-fixed rotation centre.

Attitude. The body's Euler angles ``[pitch, roll, yaw]`` (rad, the order of
:mod:`aligncore.physics.frames`: ``C_n_b = Rz(yaw) Rx(pitch) Ry(roll)``) are those of the
mean body attitude plus one sinusoid per angle::

    e(t)      = e0 + A sin(2 pi t / T + phase)          e0 = dcm_to_euler(C_n_b mean)
    C_n_b(t)  = euler_to_dcm(e(t))

so "roll +-3 deg, pitch +-2 deg, yaw +-1 deg" means what a user says. Every user of a
swaying truth (signals, the filter's nominal covariance, the records) goes through
:func:`body_dcm`, so this is the one definition.

Body rate. With ``C_dot = C [omega_nb^b x]`` and this Euler order::

    omega_nb^b = [cos r  0  -sin r cos p] [p_dot]
                 [0      1   sin p      ] [r_dot]
                 [sin r  0   cos r cos p] [y_dot]

(p pitch, r roll, y yaw); its time derivative (:func:`body_rate_dot`) differentiates the
matrix and the rates in closed form.

Lever arm. The IMU sits at ``r^b`` (body frame, m) from the earth-fixed rotation centre, so
its position is ``C_n_b(t) r^b`` and, relative to the centre (n-frame components, the n frame
of the site)::

    v^n = C_n_b (omega x r)                              (m/s)
    a^n = C_n_b (omega_dot x r + omega x (omega x r))     (m/s^2)

with ``omega = omega_nb^b`` (``d/dt C_n_b = C_n_b [omega x]``). The IMU's own point is on
the turntable's axes, so the turntable's rotation does not move it. What the IMU then
senses is written in :mod:`aligncore.physics.signals`.
"""

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .. import units
from .._base import validate
from .._base.arrays import host_array
from . import frames
from .scheme import MAX_RUN_TIME_S

#: Largest sway amplitude of any Euler angle, deg: a base that swings further is no base for a
#: fine alignment (ships at anchor roll a few degrees), and pitch must stay off +-90 deg.
MAX_AMPLITUDE_DEG = 45.0
#: Shortest sway period, s: faster motion is vibration, which the increments' quadrature and the
#: strapdown's two-sample coning and sculling terms do not resolve at ordinary IMU rates.
MIN_PERIOD_S = 0.5
#: Largest lever arm |r^b|, m (a ship's IMU is metres from its centre of roll, not kilometres).
MAX_LEVER_ARM_M = 100.0
#: Largest |mean pitch| + pitch amplitude, deg: the Euler angles of a pitch through +-90 deg mean nothing.
MAX_PITCH_REACH_DEG = 89.0

_ANGLES = ("pitch", "roll", "yaw")


class Sway(NamedTuple):
    """A sinusoidal sway of the body (a pytree of arrays, SI); build it with :func:`make_sway`.

    Attributes:
        amplitude_rad: amplitude A (3,) of [pitch, roll, yaw], rad (0: no motion on that angle).
        period_s: period T (3,) of each angle's sinusoid, s.
        phase_rad: phase (3,) of each sinusoid at t = 0, rad.
        lever_arm_m: the IMU's position (3,) from the sway's rotation centre, body frame
            (x right, y forward, z up), m.
    """

    amplitude_rad: Float[Array, "3"]
    period_s: Float[Array, "3"]
    phase_rad: Float[Array, "3"]
    lever_arm_m: Float[Array, "3"]


def make_sway(amplitude_deg, period_s, phase_deg=0.0, lever_arm_m=0.0, where: str = "base", dtype=None) -> Sway:
    """Validated :class:`Sway` from degrees, seconds and metres.

    Args:
        amplitude_deg: amplitude of [pitch, roll, yaw], deg, each in [0, MAX_AMPLITUDE_DEG]
            (a scalar applies to all three).
        period_s: period of each sinusoid, s, each in [MIN_PERIOD_S, MAX_RUN_TIME_S]; it must
            be valid even where the amplitude is 0.
        phase_deg: phase of each sinusoid at t = 0, deg, in [-360, 360] (default 0).
        lever_arm_m: IMU position (3,) from the rotation centre, body frame, m (default 0),
            of norm <= MAX_LEVER_ARM_M.
        where: prefix of the field names in error messages ("base", a file's "[sway]" table).
        dtype: float dtype of the arrays (default JAX's, float64 under x64).

    Returns:
        The sway, in rad, s and m.

    Raises:
        ValueError: naming the field and the value: a non-finite entry, a negative or too
            large amplitude, a period out of range, a phase out of range, a too long lever arm.

    Example:
        >>> s = make_sway([2.0, 3.0, 1.0], [6.0, 8.0, 10.0])
        >>> round(float(s.amplitude_rad[1]), 6)
        0.05236
        >>> make_sway([2.0, -3.0, 1.0], 8.0)
        Traceback (most recent call last):
        ValueError: base.amplitude_deg[1] (roll): must be >= 0, got -3
    """
    amp = validate.vector(f"{where}.amplitude_deg", amplitude_deg, 3)
    per = validate.vector(f"{where}.period_s", period_s, 3)
    ph = validate.vector(f"{where}.phase_deg", phase_deg, 3)
    lev = validate.vector(f"{where}.lever_arm_m", lever_arm_m, 3)
    for i, name in enumerate(_ANGLES):
        validate.number(f"{where}.amplitude_deg[{i}] ({name})", amp[i], lo=0.0, hi=MAX_AMPLITUDE_DEG)
        validate.number(f"{where}.period_s[{i}] ({name})", per[i], lo=MIN_PERIOD_S, hi=MAX_RUN_TIME_S)
        validate.number(f"{where}.phase_deg[{i}] ({name})", ph[i], lo=-360.0, hi=360.0)
    norm = math.sqrt(sum(x * x for x in lev))
    if norm > MAX_LEVER_ARM_M:
        raise ValueError(f"{where}.lever_arm_m: its length must be <= {MAX_LEVER_ARM_M:g} m, got {norm:g} m ({list(lev)!r})")
    return Sway(
        host_array(np.radians(amp), dtype), host_array(per, dtype), host_array(np.radians(ph), dtype), host_array(lev, dtype)
    )


def check_attitude(sway: Sway, body_euler_rad, where: str = "base") -> Sway:
    """``sway`` if the body's pitch stays within +-MAX_PITCH_REACH_DEG while it sways.

    Args:
        sway: the sway.
        body_euler_rad: the mean body attitude [pitch, roll, yaw] (3,), rad.
        where: prefix of the field name in the error message.

    Raises:
        ValueError: |mean pitch| + pitch amplitude exceeds MAX_PITCH_REACH_DEG.
    """
    pitch0 = abs(float(np.degrees(np.asarray(body_euler_rad, dtype=float)[0])))
    a = float(np.degrees(np.asarray(sway.amplitude_rad, dtype=float)[0]))
    if pitch0 + a > MAX_PITCH_REACH_DEG:
        raise ValueError(
            f"{where}.amplitude_deg[0] (pitch): {a:g} deg about a mean pitch of +-{pitch0:g} deg reaches "
            f"{pitch0 + a:g} deg, beyond +-{MAX_PITCH_REACH_DEG:g} deg (the Euler angles are singular at 90 deg)"
        )
    return sway


def to_dict(sway: Sway) -> dict:
    """The edge-unit layout (deg, s, m) of ``sway``, as in a base file's ``[sway]`` table."""
    return {
        "amplitude_deg": units.rad_to_deg(np.asarray(sway.amplitude_rad, dtype=float)).tolist(),
        "period_s": np.asarray(sway.period_s, dtype=float).tolist(),
        "phase_deg": units.rad_to_deg(np.asarray(sway.phase_rad, dtype=float)).tolist(),
        "lever_arm_m": np.asarray(sway.lever_arm_m, dtype=float).tolist(),
    }


def _angle_terms(sway: Sway, t):
    """(sinusoid (..., 3) rad, its rate (..., 3) rad/s, its acceleration (..., 3) rad/s^2) at times t (...,) s."""
    w = 2.0 * jnp.pi / sway.period_s
    arg = jnp.asarray(t)[..., None] * w + sway.phase_rad
    s, c = jnp.sin(arg), jnp.cos(arg)
    return sway.amplitude_rad * s, sway.amplitude_rad * w * c, -sway.amplitude_rad * w * w * s


def euler_rad(sway: Sway, c_n_b: Float[ArrayLike, "3 3"], t: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3"]:
    """Body Euler angles [pitch, roll, yaw] (..., 3), rad, at times t (...,) s: ``e0 + A sin(2 pi t / T + phase)``.

    Args:
        sway: the sway.
        c_n_b: the mean body attitude C_n_b (3, 3); ``e0 = dcm_to_euler(c_n_b)``.
        t: times (...,), s.
    """
    return frames.dcm_to_euler(jnp.asarray(c_n_b)) + _angle_terms(sway, t)[0]


def body_dcm(sway: Sway, c_n_b: Float[ArrayLike, "3 3"], t: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3 3"]:
    """The swaying body attitude ``C_n_b(t) = euler_to_dcm(euler_rad(sway, c_n_b, t))`` (..., 3, 3) (module docstring)."""
    return frames.euler_to_dcm(euler_rad(sway, c_n_b, t))


def _rate_matrix(e):
    """The (..., 3, 3) matrix M(e) with omega_nb^b = M(e) e_dot, and the Euler angles' (sin, cos) of pitch and roll."""
    sp, cp = jnp.sin(e[..., 0]), jnp.cos(e[..., 0])
    sr, cr = jnp.sin(e[..., 1]), jnp.cos(e[..., 1])
    o, i = jnp.zeros_like(sp), jnp.ones_like(sp)
    m = jnp.stack([jnp.stack([cr, o, -sr * cp], -1), jnp.stack([o, i, sp], -1), jnp.stack([sr, o, cr * cp], -1)], -2)
    return m, sp, cp, sr, cr


def body_rate(sway: Sway, c_n_b: Float[ArrayLike, "3 3"], t: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3"]:
    """omega_nb^b (..., 3), rad/s: the body's rate against n, body frame, at times t (...,) s (module docstring).

    Args:
        sway: the sway.
        c_n_b: the mean body attitude C_n_b (3, 3).
        t: times (...,), s.
    """
    s, ds, _ = _angle_terms(sway, t)
    e = frames.dcm_to_euler(jnp.asarray(c_n_b)) + s
    m = _rate_matrix(e)[0]
    return jnp.einsum("...ij,...j->...i", m, ds)


def body_rate_dot(sway: Sway, c_n_b: Float[ArrayLike, "3 3"], t: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3"]:
    """d/dt omega_nb^b (..., 3), rad/s^2, body frame, at times t (...,) s: ``M_dot(e) e_dot + M(e) e_ddot``.

    Args:
        sway: the sway.
        c_n_b: the mean body attitude C_n_b (3, 3).
        t: times (...,), s.
    """
    s, ds, dds = _angle_terms(sway, t)
    e = frames.dcm_to_euler(jnp.asarray(c_n_b)) + s
    m, sp, cp, sr, cr = _rate_matrix(e)
    dp, dr = ds[..., 0], ds[..., 1]
    o = jnp.zeros_like(sp)
    m_dot = jnp.stack(
        [
            jnp.stack([-sr * dr, o, -cr * cp * dr + sr * sp * dp], -1),
            jnp.stack([o, o, cp * dp], -1),
            jnp.stack([cr * dr, o, -sr * cp * dr - cr * sp * dp], -1),
        ],
        -2,
    )
    return jnp.einsum("...ij,...j->...i", m_dot, ds) + jnp.einsum("...ij,...j->...i", m, dds)


def lever_arm_velocity_n(
    c_n_b: Float[ArrayLike, "*batch 3 3"], omega_nb_b: Float[ArrayLike, "*batch 3"], r_b: Float[ArrayLike, "3"]
) -> Float[Array, "*batch 3"]:
    """Velocity (..., 3), m/s, n frame, of a point at ``r_b`` on a body turning about an earth-fixed centre.

    ``v^n = C_n_b (omega_nb^b x r^b)``: the position ``C_n_b r^b`` differentiated with
    ``d/dt C_n_b = C_n_b [omega_nb^b x]``. The truth (:func:`imu_velocity_n`) and the filter's
    zero-velocity measurement (:mod:`aligncore.filter.ins`) both use it.

    Args:
        c_n_b: body attitude (..., 3, 3).
        omega_nb_b: body rate against n (..., 3), rad/s, body frame.
        r_b: the point (3,) from the rotation centre, body frame, m.
    """
    w = jnp.asarray(omega_nb_b)
    return jnp.einsum("...ij,...j->...i", jnp.asarray(c_n_b), jnp.cross(w, jnp.broadcast_to(jnp.asarray(r_b), w.shape)))


def imu_velocity_n(sway: Sway, c_n_b: Float[ArrayLike, "3 3"], t: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3"]:
    """The IMU's velocity v^n (..., 3), m/s, relative to the earth-fixed rotation centre, at times t (...,) s.

    Args:
        sway: the sway (its lever arm places the IMU).
        c_n_b: the mean body attitude C_n_b (3, 3).
        t: times (...,), s.
    """
    return lever_arm_velocity_n(body_dcm(sway, c_n_b, t), body_rate(sway, c_n_b, t), sway.lever_arm_m)


def imu_acceleration_n(sway: Sway, c_n_b: Float[ArrayLike, "3 3"], t: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3"]:
    """The IMU's acceleration a^n (..., 3), m/s^2, relative to the rotation centre: ``C_n_b (w_dot x r + w x (w x r))``.

    Args:
        sway: the sway (its lever arm places the IMU).
        c_n_b: the mean body attitude C_n_b (3, 3).
        t: times (...,), s.
    """
    w = body_rate(sway, c_n_b, t)
    w_dot = body_rate_dot(sway, c_n_b, t)
    r = jnp.broadcast_to(sway.lever_arm_m, w.shape)
    a_b = jnp.cross(w_dot, r) + jnp.cross(w, jnp.cross(w, r))
    return jnp.einsum("...ij,...j->...i", body_dcm(sway, c_n_b, t), a_b)


def motion_n(sway: Sway, c_n_b: Float[ArrayLike, "3 3"], t: Float[ArrayLike, "*batch"]):
    """Everything a swaying truth needs at times t (...,) s, computed once.

    Args:
        sway: the sway.
        c_n_b: the mean body attitude C_n_b (3, 3).
        t: times (...,), s.

    Returns:
        (C_n_b(t) (..., 3, 3), omega_nb^b (..., 3) rad/s, v^n (..., 3) m/s, a^n (..., 3) m/s^2).
    """
    c = body_dcm(sway, c_n_b, t)
    w = body_rate(sway, c_n_b, t)
    w_dot = body_rate_dot(sway, c_n_b, t)
    r = jnp.broadcast_to(sway.lever_arm_m, w.shape)
    v = lever_arm_velocity_n(c, w, sway.lever_arm_m)
    a = jnp.einsum("...ij,...j->...i", c, jnp.cross(w_dot, r) + jnp.cross(w, jnp.cross(w, r)))
    return c, w, v, a
