# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""One fine alignment: truth IMU -> INS (strapdown with feedback) -> Kalman filter.

Time structure (all static): ``k = fs / update_hz`` IMU samples make one filter step,
``m = fs / record_hz`` samples one record (k divides m). A run is a scan over records of
a scan over filter steps of a scan over samples; its cost and compile time do not grow
with the run length, and its noise is drawn per record block from
``fold_in(noise_key, block)``: 9 normals per sample, or 15 per filter step in the
per-step mode (``RunConfig.noise``), whose shares the truth spreads over the step's samples.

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
from jax.experimental import checkify
from jaxtyping import Array, Float

from .. import prng, validate
from ..physics import frames, motion, sensor_errors, signals, strapdown
from ..physics import scheme as scheme_mod
from ..physics import sway as sway_mod
from ..physics.motion import truth_samples
from .config import AlignSetup, RunConfig, check_start, steps
from .ins import Ins, _consts, estimate_si, estimated_c_n_p, ins_filter_step, sigma_si
from .kalman import Health, _non_finite_rows, check_records, health, normalized_error, normalized_error_fused, raise_failure
from .riccati import Covariance, nominal_covariance
from .states import STATE_UNITS, initial_covariance, n_states, stack_blocks


class Consistency(NamedTuple):
    """Normalised errors against the filter's own covariance, one per record.

    A consistent filter averages them to 3, n and 3 over runs.

    Attributes:
        attitude_nees: NEES of the attitude error (R,), 3 dof.
        state_nees: NEES of all n states (R,), n dof.
        nis: NIS of the record's last velocity update (R,), 3 dof.
    """

    attitude_nees: Float[Array, " records"]
    state_nees: Float[Array, " records"]
    nis: Float[Array, " records"]


class Record(NamedTuple):
    """Per-run records, SI (R records; a vmap over runs adds a leading axis).

    Attributes:
        t_s: time (R,) of each record, s.
        phi_rad: true attitude error (R, 3) of the corrected estimate (E, N, U), rad.
        euler_err_rad: body pitch, roll, yaw (R, 3) of the estimate minus truth (on a swaying
            base: minus the body's attitude at the record), rad.
        estimate: the filter's estimate (R, n) of every state (sensor states: compensation
            plus state).
        error: estimate minus the true value (R, n) of each state (phi, dv: of the INS
            before the correction, so ``error_phi = -phi_rad``; dv against the IMU's true
            velocity, which a swaying base's lever arm makes non-zero).
        consistency: :class:`Consistency` (NEES and NIS, (R,) each).
    """

    t_s: Float[Array, " records"]
    phi_rad: Float[Array, "records 3"]
    euler_err_rad: Float[Array, "records 3"]
    estimate: Float[Array, "records n"]
    error: Float[Array, "records n"]
    consistency: Consistency


class Result(NamedTuple):
    """One run.

    Attributes:
        record: its :class:`Record`.
        sigma: the filter's own sigma (R, n) of each state, SI.
        health: :class:`Health` of the filter's P at the records, (R,) each.
    """

    record: Record
    sigma: Float[Array, "records n"]
    health: Health


class RunCarry(NamedTuple):
    """The scan carry of :func:`run`, scaled filter units.

    INS and filter state, the truth's gyro Markov drift (3,) rad/s, the filter's P (n, n), the
    last innovation nu (3,) and its covariance S (3, 3); P and S are () placeholders in nominal
    mode, where they come from the Covariance.
    """

    ins: Ins
    markov: Float[Array, "3"]
    P: Float[Array, "n n"] | Float[Array, ""]
    nu: Float[Array, "3"]
    S: Float[Array, "3 3"] | Float[Array, ""]


START_STREAM, MEASUREMENT_STREAM = 2, 3  # fold_in ids of a run key (0, 1: see simulate.run_keys)


def initial_errors(setup: AlignSetup, cfg: RunConfig, key) -> tuple[Float[Array, "3"], Float[Array, "3"]]:
    """The INS start errors of run ``key``.

    Args:
        setup: the run's arrays (``phi0_rad`` and the tuning's P0).
        cfg: with ``random_start``, the errors are drawn from the filter's P0; else
            ``setup.phi0_rad`` and no velocity error.
        key: the run's PRNG key.

    Returns:
        (attitude error (3,) rad, velocity error (3,) m/s).
    """
    if not cfg.random_start:
        return setup.phi0_rad, jnp.zeros(3, setup.phi0_rad.dtype)
    z = prng.normal(prng.fold_in(key, START_STREAM), (2, 3), setup.phi0_rad.dtype)
    return z[0] * setup.tuning.initial_attitude_sigma_rad, z[1] * setup.tuning.initial_velocity_sigma_mps


def _initial_ins(setup: AlignSetup, cfg: RunConfig, key, dtype):
    truth = setup.truth
    phi0, v0 = initial_errors(setup, cfg, key)
    c0 = frames.apply_attitude_error(signals.true_c_n_p(truth.profile, truth.c_n_b, 0.0, truth.sway), phi0)
    n = n_states(cfg.filter)
    if truth.sway is not None:  # the velocity error is against the swaying IMU's true velocity
        v0 = v0 + sway_mod.imu_velocity_n(truth.sway, truth.c_n_b, 0.0)
    return Ins(strapdown.init(c0, truth.site, v0), jnp.zeros(n, dtype), jnp.zeros(n, dtype))


def _measurement_noise(tuning, cfg: RunConfig, key, b, n_steps, dtype):
    """Velocity measurement noise (n_steps, 3), scaled units, of record b (zeros unless enabled)."""
    if not cfg.measurement_noise:
        return jnp.zeros((n_steps, 3), dtype)
    z = prng.normal(prng.fold_in(prng.fold_in(key, MEASUREMENT_STREAM), b), (n_steps, 3), dtype)
    return z * tuning.velocity_noise_mps / STATE_UNITS["dv"]


def _noise_block(cfg: RunConfig, k_noise, b, n_steps, k, dtype):
    """The truth's standard normals of record b: (n_steps, k, NOISE_DIM) per sample or (n_steps, STEP_NOISE_DIM) per step."""
    if cfg.noise == "per-step":
        return sensor_errors.step_noise_block(k_noise, b, n_steps, dtype)
    return sensor_errors.noise_block(k_noise, b, n_steps * k, dtype).reshape(n_steps, k, -1)


def _truth_step(cfg: RunConfig, truth, spec, model, k):
    """``(markov, j, normals) -> (dtheta (k, 3), dv (k, 3), markov')``: one filter step of the truth in ``cfg.noise`` mode."""
    dt = 1.0 / cfg.fs_hz
    if cfg.noise == "per-step":
        noise = sensor_errors.step_noise(spec, dt, k)
        return lambda markov, j, z: motion.truth_step(truth, model, noise, markov, j, z, dt)
    return lambda markov, j, z: truth_samples(truth, model, markov, j, z, dt)


def _true_state(fcfg, errors: sensor_errors.ImuErrors, markov, phi_nav, v_nav):
    return stack_blocks(fcfg, errors, phi=phi_nav, dv=v_nav, markov=markov)


def run(setup: AlignSetup, key, cfg: RunConfig, cov: Covariance | None = None, *, checks: bool = False) -> Result:
    """One alignment (pure; jit and vmap over ``key`` or ``setup``).

    Args:
        setup: the run's arrays; float64.
        key: the run's PRNG key (its sensor errors, noise and random start).
        cfg: the run's settings (static).
        cov: with ``covariance == "nominal"``, :func:`nominal_covariance` of the same setup
            (pass it in to share it across runs); None in computed mode.
        checks: add the checks of :func:`check_result` (static); the call must then be
            traced inside ``jax.experimental.checkify.checkify`` (outside any vmap), as
            :func:`align` does. False adds nothing to the computation.

    Returns:
        :class:`Result`. Its sigma and health are the filter's own: shared from ``cov`` in
        nominal mode, the run's own in computed mode.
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
    truth_step = _truth_step(cfg, truth, spec, model, k)

    def filter_step(carry: RunCarry, xs):
        s, normals, z_noise = xs
        dth, dv, markov = truth_step(carry.markov, s * k + 1 + jnp.arange(k), normals)
        table = None
        if tuning.lever_arm_m is not None:  # the nominal turntable at the step's end, for the lever-arm velocity
            t_end = (s + 1) * k * c.dt
            table = (scheme_mod.turntable_dcm(truth.profile, t_end), scheme_mod.turntable_rate_p(truth.profile, t_end))
        ins, P, nu, S = ins_filter_step(cfg, tuning, truth.site, c, carry.ins, carry.P, dth, dv,
                                        (cov.phi[s], cov.gain[s]) if nominal else None, z_noise, table)
        return RunCarry(ins, markov, P, nu, S if S is not None else carry.S), None

    def record(carry: RunCarry, b):
        normals = _noise_block(cfg, k_noise, b, per_rec, k, dtype)
        z_noise = _measurement_noise(tuning, cfg, key, b, per_rec, dtype)
        carry, _ = jax.lax.scan(filter_step, carry, (b * per_rec + jnp.arange(per_rec), normals, z_noise))
        ins, markov, P, nu, S = carry
        t = (b + 1) * m * c.dt
        c_true = signals.true_c_n_p(truth.profile, truth.c_n_b, t, truth.sway)
        c_est = estimated_c_n_p(ins, c.scale)
        c_p_b = jnp.swapaxes(scheme_mod.turntable_dcm(truth.profile, t), -1, -2)
        est = estimate_si(fcfg, ins, c.scale)
        v_err = ins.nav.v_n_mps if truth.sway is None else ins.nav.v_n_mps - sway_mod.imu_velocity_n(truth.sway, truth.c_n_b, t)
        tru = _true_state(fcfg, errors, markov, frames.attitude_error(c_true, strapdown.c_n_p(ins.nav)), v_err)
        P_rec, S_rec = (cov.P[b], cov.S[b]) if nominal else (P, S)
        e = (est - tru) / c.scale
        ne = normalized_error if nominal else normalized_error_fused  # a run's own P: no batched LAPACK call
        nees = Consistency(ne(P_rec[0:3, 0:3], e[0:3]), ne(P_rec, e), ne(S_rec, nu))
        rec = Record(t, frames.attitude_error(c_true, c_est), frames.euler_error(signals.true_c_n_b(truth.c_n_b, t, truth.sway), c_est @ c_p_b), est, est - tru, nees)
        if nominal:  # sigma and health are the shared ones of cov
            return carry, Result(rec, None, None)
        return carry, Result(rec, sigma_si(fcfg, P, c.scale), health(P))

    P0 = jnp.zeros((), dtype) if nominal else initial_covariance(fcfg, tuning)
    S0 = jnp.zeros((), dtype) if nominal else jnp.eye(3, dtype=dtype)
    carry = RunCarry(_initial_ins(setup, cfg, key, dtype), errors.markov0_radps, P0, jnp.zeros(3, dtype), S0)
    _, res = jax.lax.scan(record, carry, jnp.arange(n_rec))
    if nominal:
        res = res._replace(sigma=cov.sigma, health=cov.health)
    if checks:
        check_result(res)
    return res


def check_result(res: Result) -> None:
    """Checkify checks (trace inside ``checkify.checkify``) that a run stayed healthy.

    Fails at the earliest record where the filter's covariance P holds a NaN or an
    infinity, is no longer positive definite (smallest LDL^T pivot <= 0), or a record
    (attitude error, Euler error, estimate, error, NEES or NIS) is not finite; the message
    names which, and the record's index and time. See :func:`kalman.check_records`.
    """
    rec, hl = res.record, res.health
    failures: dict = {
        "the covariance P is not finite": hl.nan,
        "the covariance P lost positive definiteness (smallest LDL^T pivot {min_pivot}, scaled units)":
            (~(hl.min_pivot > 0) & ~hl.nan, {"min_pivot": hl.min_pivot}),
    }
    for name in ("phi_rad", "euler_err_rad", "estimate", "error"):
        failures[f"record.{name} is not finite"] = _non_finite_rows(getattr(rec, name))
    for name, v in rec.consistency._asdict().items():
        failures[f"record.consistency.{name} is not finite"] = _non_finite_rows(v)
    check_records(rec.t_s, failures)


@partial(jax.jit, static_argnames=("cfg",))
def measurements(setup: AlignSetup, key, cfg: RunConfig) -> tuple[Float[Array, "N 3"], Float[Array, "N 3"]]:
    """The raw increments that :func:`run` feeds its INS for this key (in ``cfg.noise`` mode).

    To write a log that looks like a real IMU's, use ``noise="per-sample"``: the per-step mode
    keeps each filter step's noise statistics, not each sample's.

    Args:
        setup: the run's arrays.
        key: the run's PRNG key.
        cfg: the run's settings (static).

    Returns:
        (dtheta (N, 3) rad, dv (N, 3) m/s), IMU frame, N = ``cfg.n_samples``.
    """
    k, m, n_rec = steps(cfg)
    truth, spec = setup.truth, setup.truth_spec
    dtype = truth.c_n_b.dtype
    k_const, k_noise = motion.run_keys(key)
    errors = sensor_errors.draw_errors(spec, k_const)
    dt = 1.0 / cfg.fs_hz
    model = sensor_errors.sensor_model(spec, errors, dt)
    truth_step = _truth_step(cfg, truth, spec, model, k)

    def record(markov, b):
        normals = _noise_block(cfg, k_noise, b, m // k, k, dtype)

        def step(mk, xs):
            s, z = xs
            dth, dv, mk = truth_step(mk, s * k + 1 + jnp.arange(k), z)
            return mk, (dth, dv)

        markov, out = jax.lax.scan(step, markov, (b * (m // k) + jnp.arange(m // k), normals))
        return markov, out

    _, (dth, dv) = jax.lax.scan(record, errors.markov0_radps, jnp.arange(n_rec))
    return dth.reshape(-1, 3), dv.reshape(-1, 3)


def align(setup: AlignSetup, key, cfg: RunConfig, *, checks: bool = False) -> Result:
    """One alignment run, jit-compiled; the nominal covariance (if used) is computed inside.

    Args:
        setup: the run's arrays (:func:`make_setup`); float64.
        key: the run's PRNG key.
        cfg: the run's settings.
        checks: fail loudly: raise :class:`FilterFailure` naming what failed first and at
            which record (index and time) when the filter's covariance is no longer finite or
            positive definite or a record turns non-finite (``jax.experimental.checkify``).
            False (default) runs the unchecked computation, which returns NaN instead; a
            healthy run gives the same bits either way.

    Returns:
        :class:`Result`: records (R = ``time_s * record_hz``), sigma and health.

    Raises:
        ValueError: an open-loop nominal filter from too large a start (:func:`check_start`).
        FilterFailure: with ``checks=True``, the run failed.

    Example:
        >>> import jax, aligncore
        >>> aligncore.enable_x64()
        >>> from aligncore import filter as kf
        >>> from aligncore.physics import scheme, sensor_errors
        >>> setup = kf.make_setup(scheme.preset("two-position", 60.0), sensor_errors.preset("paper"))
        >>> res = kf.align(setup, jax.random.PRNGKey(0), kf.RunConfig(time_s=60.0), checks=True)
        >>> res.record.phi_rad.shape, res.sigma.shape         # 60 records of 13 states
        ((60, 3), (60, 13))
        >>> bool(res.sigma[-1, 2] < res.sigma[0, 2])          # the azimuth sigma shrinks
        True
    """
    setup = check_start(setup, cfg)
    if not checks:
        return _align(setup, key, cfg)
    err, res = _align_checked(setup, key, cfg)
    raise_failure(err)
    return res


@partial(jax.jit, static_argnames=("cfg",))
def _align(setup: AlignSetup, key, cfg: RunConfig) -> Result:
    cov = nominal_covariance(setup, cfg) if cfg.filter.covariance == "nominal" else None
    return run(setup, key, cfg, cov)


@partial(jax.jit, static_argnames=("cfg",))
def _align_checked(setup: AlignSetup, key, cfg: RunConfig) -> tuple[checkify.Error, Result]:
    def body(setup, key):
        cov = nominal_covariance(setup, cfg) if cfg.filter.covariance == "nominal" else None
        return run(setup, key, cfg, cov, checks=True)

    return checkify.checkify(body, errors=checkify.user_checks)(setup, key)
