"""Truth simulation: ideal increments -> sensor errors -> strapdown, one ``lax.scan``.

:func:`free_run` integrates one IMU through a scheme with no filter (free inertial
attitude), recording the attitude error against the truth at a decimated rate. The
sample loop is a scan over blocks (one block per record) of a scan over samples, so
compile time does not depend on the run length, and the noise of each block is drawn
at once from ``fold_in(noise_key, block)``.
"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._base import prng, validate
from . import earth, frames, sensor_errors, signals, strapdown
from . import scheme as scheme_mod
from . import sway as sway_mod


class Truth(NamedTuple):
    """What stays fixed through a run (a pytree).

    Attributes:
        profile: the turntable profile.
        site: the base's site (:class:`aligncore.physics.earth.Site`).
        c_n_b: body attitude C_n_b (3, 3); of a swaying body its mean attitude.
        sway: the body's sway (:class:`aligncore.physics.sway.Sway`), or None (default): a still
            body, whose runs are those of a Truth without the field, bit for bit.
    """

    profile: scheme_mod.Profile
    site: earth.Site
    c_n_b: jnp.ndarray
    sway: sway_mod.Sway | None = None


class FreeRecord(NamedTuple):
    """Records of a free inertial run (R records).

    Attributes:
        t_s: time (R,) of each record, s.
        phi_rad: attitude error (R, 3) (E, N, U), rad.
        euler_err_rad: Euler error (R, 3) (pitch, roll, yaw; estimate minus truth), rad.
        v_n_mps: velocity (R, 3) of the INS, ENU, m/s (on a swaying body, the truth's is
            :func:`aligncore.physics.sway.imu_velocity_n`).
    """

    t_s: jnp.ndarray
    phi_rad: jnp.ndarray
    euler_err_rad: jnp.ndarray
    v_n_mps: jnp.ndarray


def run_keys(key):
    """(constants key, noise key) of a run key: ``fold_in(key, 0)``, ``fold_in(key, 1)``."""
    return prng.fold_in(key, 0), prng.fold_in(key, 1)


def record_period(n_samples: int, fs_hz: float, record_hz: float) -> int:
    """Samples per record.

    Raises:
        ValueError: ``record_hz`` does not divide ``fs_hz`` or the record does not divide the run.
    """
    m = int(round(fs_hz / record_hz))
    if m < 1 or abs(fs_hz / record_hz - m) > 1e-9 or n_samples % m:
        raise ValueError(
            f"record_rate_hz: {record_hz:g} Hz must divide the sample rate {fs_hz:g} Hz and the run of {n_samples} samples"
        )
    return m


def sample_step(truth: Truth, model: sensor_errors.SensorModel, cfg, dt, carry, k, normals):
    """One IMU sample k (1-based): ideal increments at t_k, errors, strapdown update.

    Args:
        truth: the run's truth.
        model: the run's sensor error model.
        cfg: strapdown options (static).
        dt: sample interval, s.
        carry: (NavState, Markov drift (3,) rad/s) before the sample.
        k: sample index, 1-based.
        normals: standard normals (NOISE_DIM,) of the sample.

    Returns:
        The carry after the sample.
    """
    nav, markov = carry
    t = k * dt
    dth0, dv0 = signals.ideal_increments(truth.profile, truth.site, truth.c_n_b, t, dt, truth.sway)
    dth, dv, markov = sensor_errors.corrupt(model, markov, dth0, dv0, dt, normals)
    nav = strapdown.step(cfg, nav, dth, dv, dt, truth.site)
    return nav, markov


@partial(jax.jit, static_argnames=("n_samples", "fs_hz", "record_hz", "cfg"))
def free_run(
    truth: Truth, spec, key, phi0_rad, *, n_samples, fs_hz=signals.DEFAULT_RATE_HZ, record_hz=1.0, cfg=strapdown.StrapdownConfig()
) -> FreeRecord:
    """Free inertial attitude of one IMU (no filter).

    Args:
        truth: the run's truth; float64.
        spec: the IMU errors to draw.
        key: the run's PRNG key.
        phi0_rad: attitude error (3,) of the start, rad (the start velocity is the truth's).
        n_samples: samples in the run (static).
        fs_hz: sample rate, Hz (static).
        record_hz: record rate, Hz (static).
        cfg: strapdown options (static).

    Returns:
        :class:`FreeRecord`, one record every ``fs_hz / record_hz`` samples.
    """
    validate.require_float64("truth", truth.c_n_b)
    dt = 1.0 / fs_hz
    m = record_period(n_samples, fs_hz, record_hz)
    k_const, k_noise = run_keys(key)
    errors = sensor_errors.draw_errors(spec, k_const)
    model = sensor_errors.sensor_model(spec, errors, dt)
    c0 = frames.apply_attitude_error(signals.true_c_n_p(truth.profile, truth.c_n_b, 0.0, truth.sway), phi0_rad)
    if truth.sway is None:
        nav = strapdown.init(c0, truth.site)
    else:  # a swaying IMU starts with its true velocity about the rotation centre
        nav = strapdown.init(c0, truth.site, sway_mod.imu_velocity_n(truth.sway, truth.c_n_b, 0.0))
    dtype = nav.v_n_mps.dtype

    def block(carry, b):
        normals = sensor_errors.noise_block(k_noise, b, m, dtype)
        ks = b * m + 1 + jnp.arange(m)

        def inner(c, xs):
            k, z = xs
            return sample_step(truth, model, cfg, dt, c, k, z), None

        carry, _ = jax.lax.scan(inner, carry, (ks, normals))
        nav = carry[0]
        t = (b + 1) * m * dt
        c_true = signals.true_c_n_p(truth.profile, truth.c_n_b, t, truth.sway)
        c_est = strapdown.c_n_p(nav)
        out = (t, frames.attitude_error(c_true, c_est), frames.euler_error(c_true, c_est), nav.v_n_mps)
        return carry, out

    _, (t, phi, eul, v) = jax.lax.scan(block, (nav, errors.markov0_radps), jnp.arange(n_samples // m))
    return FreeRecord(t, phi, eul, v)


def truth_samples(truth: Truth, model: sensor_errors.SensorModel, markov, j, normals, dt):
    """Measured increments of samples ``j`` (k,) (1-based).

    Args:
        truth: the run's truth.
        model: the run's sensor error model.
        markov: the Markov drift (3,) rad/s before the samples.
        j: sample indices (k,), 1-based.
        normals: standard normals (k, NOISE_DIM).
        dt: sample interval, s.

    Returns:
        (dtheta (k, 3) rad, dv (k, 3) m/s, the next Markov drift (3,) rad/s).
    """
    dth0, dv0 = signals.ideal_increments(truth.profile, truth.site, truth.c_n_b, j * dt, dt, truth.sway)

    def one(mk, ys):
        a, b, z = ys
        dth, dv, mk = sensor_errors.corrupt(model, mk, a, b, dt, z)
        return mk, (dth, dv)

    markov, (dth, dv) = jax.lax.scan(one, markov, (dth0, dv0, normals))
    return dth, dv, markov


def truth_step(truth: Truth, model: sensor_errors.SensorModel, noise: sensor_errors.StepNoise, markov, j, normals, dt):
    """Measured increments of one filter step of samples ``j`` (k,) (1-based) from its drawn statistics.

    As :func:`truth_samples`, with ``normals`` the step's (STEP_NOISE_DIM,) normals of the
    per-step mode (:func:`aligncore.physics.sensor_errors.corrupt_step`).
    """
    dth0, dv0 = signals.ideal_increments(truth.profile, truth.site, truth.c_n_b, j * dt, dt, truth.sway)
    return sensor_errors.corrupt_step(model, noise, markov, dth0, dv0, dt, normals)
