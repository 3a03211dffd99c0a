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
import numpy as np
from jax.experimental import checkify
from jaxtyping import Array, Float

from .._base import prng, validate
from ..physics import frames, motion, sensor_errors, signals, strapdown
from ..physics import scheme as scheme_mod
from ..physics import sway as sway_mod
from ..physics.motion import truth_samples
from . import coarse as coarse_mod
from .config import AlignSetup, RunConfig, check_start, coarse_records, shared_coarse, steps
from .ins import Ins, consider_config, consider_index, estimate_si, estimated_c_n_p, ins_filter_step, sigma_si, step_constants
from .kalman import Health, _non_finite_rows, check_records, health, normalized_error, normalized_error_fused, raise_failure
from .riccati import Covariance, nominal_covariance, start_covariance
from .states import STATE_UNITS, n_states, stack_blocks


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
    P: Float[Array, "n n"] | Float[Array, ""] | tuple
    nu: Float[Array, "3"]
    S: Float[Array, "3 3"] | Float[Array, ""]


START_STREAM, MEASUREMENT_STREAM = 2, 3  # fold_in ids of a run key (0, 1: see physics.motion.run_keys)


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


def run(
    setup: AlignSetup, key, cfg: RunConfig, cov: Covariance | None = None, *, checks: bool = False, checkpoint: bool = False
) -> Result:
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
        checkpoint: recompute each record and each filter step in reverse mode (nested, as
            :func:`nominal_covariance` does; the coarse window's too), so that a gradient through
            the run holds one carry per record instead of every step's intermediates (static).
            The values are the same bits.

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
    c = step_constants(fcfg, tuning, cfg.fs_hz, dtype)
    k_const, k_noise = motion.run_keys(key)
    errors = sensor_errors.draw_errors(spec, k_const)
    model = sensor_errors.sensor_model(spec, errors, c.dt)
    per_rec = m // k
    truth_step = _truth_step(cfg, truth, spec, model, k)

    b0 = coarse_records(cfg)
    s0 = b0 * per_rec
    c_idx = consider_index(fcfg)

    def filter_step(carry: RunCarry, xs):
        s, normals, z_noise = xs
        dth, dv, markov = truth_step(carry.markov, s * k + 1 + jnp.arange(k), normals)
        table = None
        if tuning.lever_arm_m is not None:  # the nominal turntable at the step's end, for the lever-arm velocity
            t_end = (s + 1) * k * c.dt
            table = (scheme_mod.turntable_dcm(truth.profile, t_end), scheme_mod.turntable_rate_p(truth.profile, t_end))
        ins, P, nu, S = ins_filter_step(
            cfg,
            tuning,
            truth.site,
            c,
            carry.ins,
            carry.P,
            dth,
            dv,
            (cov.phi[s - s0], cov.gain[s - s0]) if nominal else None,  # pyright: ignore[reportOptionalMemberAccess]  (nominal: cov is set)
            z_noise,
            table,
            boundary=None if nominal else s >= 0,  # always True, and no vmap batches the step counter
        )
        return RunCarry(ins, markov, P, nu, S if S is not None else carry.S), None

    fs = jax.checkpoint(filter_step) if checkpoint else filter_step

    def record(carry: RunCarry, b):
        normals = _noise_block(cfg, k_noise, b, per_rec, k, dtype)
        z_noise = _measurement_noise(tuning, cfg, key, b, per_rec, dtype)
        carry, _ = jax.lax.scan(fs, carry, (b * per_rec + jnp.arange(per_rec), normals, z_noise))
        ins, markov, P, nu, S = carry
        t = (b + 1) * m * c.dt
        c_true = signals.true_c_n_p(truth.profile, truth.c_n_b, t, truth.sway)
        c_est = estimated_c_n_p(ins, c.scale)
        c_p_b = jnp.swapaxes(scheme_mod.turntable_dcm(truth.profile, t), -1, -2)
        est = estimate_si(ins, c.scale)
        v_err = ins.nav.v_n_mps if truth.sway is None else ins.nav.v_n_mps - sway_mod.imu_velocity_n(truth.sway, truth.c_n_b, t)
        tru = _true_state(fcfg, errors, markov, frames.attitude_error(c_true, strapdown.c_n_p(ins.nav)), v_err)
        P_own, P_rep = (P[0], P[1][np.ix_(c_idx, c_idx)]) if isinstance(P, tuple) else (P, P)  # the sigmas cover P_rep
        P_rec, S_rec = (cov.P[b - b0], cov.S[b - b0]) if nominal else (P_rep, S)  # pyright: ignore[reportOptionalMemberAccess]  (nominal: cov is set)
        e = (est - tru) / c.scale
        ne = normalized_error if nominal else normalized_error_fused  # a run's own P: no batched LAPACK call
        nees = Consistency(ne(P_rec[0:3, 0:3], e[0:3]), ne(P_rec, e), ne(S_rec, nu))
        rec = Record(
            t,
            frames.attitude_error(c_true, c_est),
            frames.euler_error(signals.true_c_n_b(truth.c_n_b, t, truth.sway), c_est @ c_p_b),
            est,
            est - tru,
            nees,
        )
        if nominal:  # sigma and health are the shared ones of cov
            return carry, Result(rec, None, None)  # pyright: ignore[reportArgumentType]  (cov's, after the scan)
        return carry, Result(rec, sigma_si(P_rep, c.scale), health(P_own))

    S0 = jnp.zeros((), dtype) if nominal else jnp.eye(3, dtype=dtype)
    if b0:  # the coarse stage on the window's own samples, then the fine filter from its answer
        c_coarse, markov = _coarse_window(setup, cfg, k_noise, truth_step, errors.markov0_radps, checkpoint)
        n = n_states(fcfg)
        ins0 = Ins(strapdown.init(c_coarse, truth.site, jnp.zeros(3, dtype)), jnp.zeros(n, dtype), jnp.zeros(n, dtype))
    else:
        ins0, markov = _initial_ins(setup, cfg, key, dtype), errors.markov0_radps
    P0 = jnp.zeros((), dtype)
    if not nominal:
        P0 = start_covariance(setup, cfg, fcfg)
        if fcfg.consider:
            P0 = (P0, start_covariance(setup, cfg, consider_config(fcfg)))
    carry = RunCarry(ins0, markov, P0, jnp.zeros(3, dtype), S0)
    _, res = jax.lax.scan(jax.checkpoint(record) if checkpoint else record, carry, jnp.arange(b0, n_rec))
    if nominal:
        res = res._replace(sigma=cov.sigma, health=cov.health)  # pyright: ignore[reportOptionalMemberAccess]  (nominal: cov is set)
    if checks:
        check_result(res)
    return res


def _coarse_window(setup: AlignSetup, cfg: RunConfig, k_noise, truth_step, markov0, checkpoint=False):
    """A run's truth over its coarse window and the coarse stage on it: (C_n_p (3, 3) at the window's end, Markov drift there).

    The samples are the ones :func:`run` would feed its INS over the window (the same noise
    blocks), integrated step by step (:func:`aligncore.filter.coarse.relative_step`) without being
    kept; the fit reads each filter step's end (:func:`aligncore.filter.coarse.window_estimate`).
    ``checkpoint``: recompute each record and step in reverse mode, as :func:`run` does (static).
    """
    start = shared_coarse(setup)
    k, m, _ = steps(cfg)
    per_rec, b0 = m // k, coarse_records(cfg)
    dt = 1.0 / cfg.fs_hz
    dtype = setup.truth.c_n_b.dtype
    lever = setup.tuning.lever_arm_m
    n_win = b0 * m
    step_idx = coarse_mod.step_fit_indices(n_win, dt, k)

    def step(carry, xs):
        markov, rel, w2, f2 = carry
        s, normals = xs
        dth, dv, markov = truth_step(markov, s * k + 1 + jnp.arange(k), normals)
        rel, _ = jax.lax.scan(lambda c, x: (coarse_mod.relative_step(c, *x, dt), None), rel, (dth, dv))
        ends = (dth[0], dth[min(1, k - 1)], dth[max(k - 2, 0)], dth[-1]) if lever is not None else None
        carry = (markov, rel, w2 + jnp.sum((dth / dt) ** 2, 0), f2 + jnp.sum((dv / dt) ** 2, 0))
        return carry, (rel[:4], ends)

    def record(carry, b):
        normals = _noise_block(cfg, k_noise, b, per_rec, k, dtype)
        return jax.lax.scan(jax.checkpoint(step) if checkpoint else step, carry, (b * per_rec + jnp.arange(per_rec), normals))

    z = jnp.zeros(3, dtype)
    (markov, _, w2, f2), (rel, ends) = jax.lax.scan(
        jax.checkpoint(record) if checkpoint else record, (markov0, coarse_mod.relative_start(dtype), z, z), jnp.arange(b0)
    )
    flat = lambda a: a.reshape((-1,) + a.shape[2:])  # noqa: E731  (records, steps per record) -> steps
    rel = tuple(flat(a) for a in rel)
    rates = None
    if lever is not None:
        first, second, second_last, last = (flat(a) for a in ends)  # pyright: ignore[reportOptionalIterable]  (ends is set with a lever arm)
        if k == 1:
            second, second_last = jnp.roll(first, -1, 0), jnp.roll(last, 1, 0)
        rate_ends = 0.5 * (last + jnp.concatenate([first[1:], first[-1:]])) / dt
        rate_ends = rate_ends.at[-1].set((1.5 * last[-1] - 0.5 * second_last[-1]) / dt)
        rate0 = (1.5 * first[0] - 0.5 * second[0]) / dt
        rates = jnp.concatenate([rate0[None], rate_ends[jnp.asarray(step_idx)]])
    table = None
    if lever is not None:
        t = jnp.asarray((0,) + tuple((j + 1) * k for j in step_idx), dtype) * dt
        table = _table_at(setup.truth.profile, t)
    c = coarse_mod.window_estimate(
        rel, rates, (w2 / n_win, f2 / n_win), start, setup.tuning.spec, setup.truth.site, dt, n_win, step_idx, lever, table
    )
    return c, markov


def _table_at(profile, t_s):
    """(C_b_p (K, 3, 3), omega_bp^p (K, 3) rad/s) of the nominal turntable at times ``t_s`` (K,) s."""
    return scheme_mod.turntable_dcm(profile, t_s), scheme_mod.turntable_rate_p(profile, t_s)


@partial(jax.jit, static_argnames=("cfg",))
def coarse_window(setup: AlignSetup, key, cfg: RunConfig) -> Float[Array, "3 3"]:
    """The coarse attitude C_n_p (3, 3) that run ``key`` starts its fine filter from (``cfg.coarse_window_s`` > 0).

    :func:`run`'s own coarse stage, on the run's samples over the window: to rounding, the same as
    :func:`aligncore.filter.coarse_align` on ``measurements(setup, key, cfg)`` cut to the window.
    """
    k, _, _ = steps(cfg)
    spec = setup.truth_spec
    k_const, k_noise = motion.run_keys(key)
    errors = sensor_errors.draw_errors(spec, k_const)
    model = sensor_errors.sensor_model(spec, errors, 1.0 / cfg.fs_hz)
    return _coarse_window(setup, cfg, k_noise, _truth_step(cfg, setup.truth, spec, model, k), errors.markov0_radps)[0]


def coarse_start(setup: AlignSetup, cfg: RunConfig) -> AlignSetup:
    """``setup`` with the coarse stage that the runs of a coarse start share (``cfg.coarse_window_s`` > 0).

    The inertial-frame coarse stage (:func:`aligncore.filter.coarse_align`, with the filter's IMU
    spec and lever arm) on the noise-free increments of the setup's motion over the window. Its
    covariance and sensitivities are first order in the errors, so those of one run's samples differ
    from them only at second order: the fine filter's P0 (with its cross terms,
    :func:`aligncore.filter.coarse.initial_covariance`) is one for all runs, which keeps the shared
    nominal covariance exact. Each run's coarse attitude is its own (:func:`coarse_window`).

    Raises:
        ValueError: no coarse window in ``cfg``, or a fit time inside a filter step
            (:func:`aligncore.filter.coarse.step_fit_indices`).
    """
    if not cfg.coarse_window_s:
        raise ValueError("coarse_window_s: a coarse start needs a window > 0 s")
    k, m, _ = steps(cfg)
    n_win = coarse_records(cfg) * m
    dt = 1.0 / cfg.fs_hz
    coarse_mod.step_fit_indices(n_win, dt, k)
    window_cfg = RunConfig(time_s=n_win * dt, fs_hz=cfg.fs_hz, record_hz=cfg.record_hz, noise="per-sample")
    exact = setup._replace(truth_spec=sensor_errors.preset("ideal", setup.truth.c_n_b.dtype), coarse=None)
    dth, dv = measurements(exact, jax.random.PRNGKey(0), window_cfg)
    tuning = setup.tuning
    table = None if tuning.lever_arm_m is None else _table_at(setup.truth.profile, jnp.arange(n_win + 1, dtype=dth.dtype) * dt)
    nominal = coarse_mod.coarse_align(dth, dv, dt, setup.truth.site, tuning.spec, lever_arm_m=tuning.lever_arm_m, table=table)
    _, times_s = coarse_mod.fit_times(n_win, dt)
    return setup._replace(
        coarse=coarse_mod.CoarseStart(nominal, coarse_mod.whitening(times_s, tuning.spec, setup.truth.site, dth.dtype))
    )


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
        "the covariance P lost positive definiteness (smallest LDL^T pivot {min_pivot}, scaled units)": (
            ~(hl.min_pivot > 0) & ~hl.nan,
            {"min_pivot": hl.min_pivot},
        ),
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
