"""One fine alignment: truth IMU -> INS (strapdown with feedback) -> Kalman filter.

Time structure (all static): ``k = fs / update_hz`` IMU samples make one filter step,
``m = fs / record_hz`` samples one record (k divides m). A run is a scan over records of
a scan over filter steps of a scan over samples; its cost and compile time do not grow
with the run length, and its noise is drawn per record block from
``fold_in(noise_key, block)``.

Covariance modes (``FilterConfig.covariance``):

* ``"nominal"``: :func:`nominal_covariance` runs the Riccati recursion once from the
  nominal turntable attitude and ideal signals and returns Phi and K per filter step;
  :func:`run` then only propagates the state. Nothing per-run flows into it, so a
  Monte Carlo computes it once for all runs.
* ``"computed"``: each run propagates its own P with F from its computed attitude and
  compensated increments (the only choice for a recorded log).

Closed loop (default): after every update the attitude and velocity estimates correct
the INS, the sensor estimates are added to the compensation applied to the raw
increments, and those states are reset to zero; the Markov states (not fed back) stay
in the filter.

Open loop: the INS integrates the raw increments and is never corrected; the estimate of
its (growing) errors is the output. In the computed mode this is an extended Kalman
filter: the estimate follows the exact still-base error dynamics (:func:`error_rates`)
and F is their Jacobian at the estimate, so it holds from degree-level starts (within
0.6" of the closed loop from 0.5/0.5/1 deg). The nominal mode is linear about the truth
and refuses larger starts (:func:`check_start`).
"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import validate
from ..physics import frames, motion, sensor_errors, signals, strapdown
from ..physics import scheme as scheme_mod
from ..physics.motion import truth_samples
from .config import AlignSetup, RunConfig, check_start, steps
from .ins import Ins, _consts, estimate_si, estimated_c_n_p, ins_filter_step, sigma_si
from .kalman import Health, health, normalized_error
from .riccati import Covariance, nominal_covariance
from .states import STATE_UNITS, initial_covariance, n_states, stack_blocks


class Record(NamedTuple):
    """Per-run records at t_s (R,) s, SI.

    phi_rad (R, 3): true attitude error of the corrected estimate (E, N, U).
    euler_err_rad (R, 3): body pitch, roll, yaw of the estimate minus truth.
    estimate (R, n): the filter's estimate of every state (sensor states: compensation
    plus state). error (R, n): estimate minus the true value of each state (phi, dv: of
    the INS before the correction, so ``error_phi = -phi_rad``).
    nees (R, 3): normalised errors against the filter's own covariance: the attitude
    NEES (3 dof), the NEES of all n states (n dof) and the NIS of the record's last
    update (3 dof). A consistent filter averages them to 3, n and 3.
    """

    t_s: jnp.ndarray
    phi_rad: jnp.ndarray
    euler_err_rad: jnp.ndarray
    estimate: jnp.ndarray
    error: jnp.ndarray
    nees: jnp.ndarray


class Result(NamedTuple):
    """One run: its records plus the filter's own sigma (R, n) SI and health (kf.Health of (R,))."""

    record: Record
    sigma: jnp.ndarray
    health: Health


START_STREAM, MEASUREMENT_STREAM = 2, 3  # fold_in ids of a run key (0, 1: see simulate.run_keys)


def initial_errors(setup: AlignSetup, cfg: RunConfig, key):
    """(attitude error (3,) rad, velocity error (3,) m/s) of the INS start of run ``key``."""
    if not cfg.random_start:
        return setup.phi0_rad, jnp.zeros(3, setup.phi0_rad.dtype)
    z = jax.random.normal(jax.random.fold_in(key, START_STREAM), (2, 3), setup.phi0_rad.dtype)
    return z[0] * setup.tuning.initial_attitude_sigma_rad, z[1] * setup.tuning.initial_velocity_sigma_mps


def _initial_ins(setup: AlignSetup, cfg: RunConfig, key, dtype):
    truth = setup.truth
    phi0, v0 = initial_errors(setup, cfg, key)
    c0 = frames.apply_attitude_error(signals.true_c_n_p(truth.profile, truth.c_n_b, 0.0), phi0)
    n = n_states(cfg.filter)
    return Ins(strapdown.init(c0, truth.site, v0), jnp.zeros(n, dtype), jnp.zeros(n, dtype))


def _measurement_noise(tuning, cfg: RunConfig, key, b, n_steps, dtype):
    """Velocity measurement noise (n_steps, 3), scaled units, of record b (zeros unless enabled)."""
    if not cfg.measurement_noise:
        return jnp.zeros((n_steps, 3), dtype)
    z = jax.random.normal(jax.random.fold_in(jax.random.fold_in(key, MEASUREMENT_STREAM), b), (n_steps, 3), dtype)
    return z * tuning.velocity_noise_mps / STATE_UNITS["dv"]


def _true_state(fcfg, errors: sensor_errors.ImuErrors, markov, phi_nav, v_nav):
    return stack_blocks(fcfg, errors, phi=phi_nav, dv=v_nav, markov=markov)


def run(setup: AlignSetup, key, cfg: RunConfig, cov: Covariance | None = None) -> Result:
    """One alignment (pure; jit and vmap over ``key`` or ``setup``).

    With ``covariance == "nominal"``, ``cov`` must be :func:`nominal_covariance` of the same
    setup (pass it in to share it across runs). The returned sigma and health are the
    filter's own: shared from ``cov`` in nominal mode, the run's own in computed mode.
    """
    fcfg = cfg.filter
    validate.require_float64("setup", setup.truth.c_n_b)
    nominal = fcfg.covariance == "nominal"
    if nominal and cov is None:
        raise ValueError("covariance: nominal mode needs the nominal_covariance() of this setup")
    k, m, n_rec = steps(cfg)
    truth, tuning, spec = setup.truth, setup.tuning, setup.truth_spec
    dtype = truth.c_n_b.dtype
    c = _consts(fcfg, tuning, cfg.fs_hz, dtype)
    k_const, k_noise = motion.run_keys(key)
    errors = sensor_errors.draw_errors(spec, k_const)
    model = sensor_errors.sensor_model(spec, errors, c.dt)
    per_rec = m // k

    def filter_step(carry, xs):
        ins, markov, P, _, _ = carry
        s, normals, z_noise = xs
        dth, dv, markov = truth_samples(truth, model, markov, s * k + 1 + jnp.arange(k), normals, c.dt)
        ins, P, nu, S = ins_filter_step(cfg, tuning, truth.site, c, ins, P, dth, dv,
                                        (cov.phi[s], cov.gain[s]) if nominal else None, z_noise)
        return (ins, markov, P, nu, S if S is not None else carry[4]), None

    def record(carry, b):
        normals = sensor_errors.noise_block(k_noise, b, m, dtype).reshape(per_rec, k, -1)
        z_noise = _measurement_noise(tuning, cfg, key, b, per_rec, dtype)
        carry, _ = jax.lax.scan(filter_step, carry, (b * per_rec + jnp.arange(per_rec), normals, z_noise))
        ins, markov, P, nu, S = carry
        t = (b + 1) * m * c.dt
        c_true = signals.true_c_n_p(truth.profile, truth.c_n_b, t)
        c_est = estimated_c_n_p(ins, c.scale)
        c_p_b = jnp.swapaxes(scheme_mod.turntable_dcm(truth.profile, t), -1, -2)
        est = estimate_si(fcfg, ins, c.scale)
        tru = _true_state(fcfg, errors, markov, frames.attitude_error(c_true, strapdown.c_n_p(ins.nav)), ins.nav.v_n_mps)
        P_rec, S_rec = (cov.P[b], cov.S[b]) if nominal else (P, S)
        e = (est - tru) / c.scale
        nees = jnp.stack([normalized_error(P_rec[0:3, 0:3], e[0:3]), normalized_error(P_rec, e), normalized_error(S_rec, nu)])
        out = (t, frames.attitude_error(c_true, c_est), frames.euler_error(truth.c_n_b, c_est @ c_p_b), est, est - tru, nees)
        if not nominal:
            out = out + (sigma_si(fcfg, P, c.scale), health(P))
        return carry, out

    P0 = jnp.zeros((), dtype) if nominal else initial_covariance(fcfg, tuning)
    S0 = jnp.zeros((), dtype) if nominal else jnp.eye(3, dtype=dtype)
    carry = (_initial_ins(setup, cfg, key, dtype), errors.markov0_radps, P0, jnp.zeros(3, dtype), S0)
    _, out = jax.lax.scan(record, carry, jnp.arange(n_rec))
    rec = Record(*out[:6])
    if nominal:
        return Result(rec, cov.sigma, cov.health)
    return Result(rec, out[6], out[7])


@partial(jax.jit, static_argnames=("cfg",))
def measurements(setup: AlignSetup, key, cfg: RunConfig):
    """The raw increments (N, 3) rad, (N, 3) m/s that :func:`run` feeds its INS for this key."""
    k, m, n_rec = steps(cfg)
    truth, spec = setup.truth, setup.truth_spec
    dtype = truth.c_n_b.dtype
    k_const, k_noise = motion.run_keys(key)
    errors = sensor_errors.draw_errors(spec, k_const)
    dt = 1.0 / cfg.fs_hz
    model = sensor_errors.sensor_model(spec, errors, dt)

    def record(markov, b):
        normals = sensor_errors.noise_block(k_noise, b, m, dtype).reshape(m // k, k, -1)

        def step(mk, xs):
            s, z = xs
            dth, dv, mk = truth_samples(truth, model, mk, s * k + 1 + jnp.arange(k), z, dt)
            return mk, (dth, dv)

        markov, out = jax.lax.scan(step, markov, (b * (m // k) + jnp.arange(m // k), normals))
        return markov, out

    _, (dth, dv) = jax.lax.scan(record, errors.markov0_radps, jnp.arange(n_rec))
    return dth.reshape(-1, 3), dv.reshape(-1, 3)


def align(setup: AlignSetup, key, cfg: RunConfig) -> Result:
    """One alignment run, jit-compiled: the nominal covariance (if used) is computed inside."""
    return _align(check_start(setup, cfg), key, cfg)


@partial(jax.jit, static_argnames=("cfg",))
def _align(setup: AlignSetup, key, cfg: RunConfig) -> Result:
    cov = nominal_covariance(setup, cfg) if cfg.filter.covariance == "nominal" else None
    return run(setup, key, cfg, cov)
