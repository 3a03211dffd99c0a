# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""The INS with feedback: compensation of the raw increments, one INS + filter step, feedback.

A filter step takes k raw IMU samples: it compensates them with the fed-back sensor
estimates, runs the strapdown over them (computed mode: accumulating Phi and Q from the
INS's own attitude), predicts, updates with the INS velocity against a still base, and
(closed loop) feeds the attitude, velocity and sensor estimates back, resetting those
states. The filter state is scaled (``x = S x_s``, :func:`aligncore.filter.states.state_scale`).

Lever arm (``tuning.lever_arm_m``, r^b): on a base that sways about an earth-fixed centre,
the IMU at r^b from the centre is not still. With ``d/dt C_n_b = C_n_b [omega_nb^b x]`` its
position ``C_n_b r^b`` moves with ``v_lever = C_n_b (omega_nb^b x r^b)``, and the INS velocity
is ``v_ins = v_lever + dv``. The measurement is therefore ``z = v_ins - v_lever`` (to first order
``dv``), with v_lever from the INS's own quantities (:func:`lever_arm_velocity`)::

    omega_nb^p = omega_ip^p - omega_bp^p - C_p_n omega_ie^n     (gyros minus turntable and earth rate)
    omega_nb^b = C_b_p omega_nb^p,   C_n_b = C_n_p C_p_b

omega_ip^p is the compensated rate of the step's last sample, extrapolated to the step's end
(``1.5 w_k - 0.5 w_{k-1}``, second order; one sample per step: ``w_k``, first order), C_b_p and
omega_bp^p the turntable's at the step's end. The INS's attitude error enters v_lever:
with ``C_est = exp(-[phi x]) C_true``, ``v_lever_est = v_lever - phi x v_lever``, so
``z = dv + phi x v_lever = [-[v_lever x], I, 0] x`` and H gets the attitude columns
``-[v_lever x]`` (:func:`lever_arm_matrix`). They matter: a heading error of 1 deg on
0.06 m/s of sway velocity reads as 1e-3 m/s, far above the gyrocompass's own signal, and
without them the filter diverged from a zero start (lever arm [1, 1, 1] m). The gyro errors
in omega (a 0.01 deg/h bias: 5e-8 m/s per m) and the transport rate (1e-8 rad/s) are left out.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ..physics import earth, frames, sensor_errors, strapdown
from ..physics import sway as sway_mod
from .config import FilterConfig, FilterTuning, RunConfig
from .kalman import (
    accumulate,
    accumulate_rows,
    empty_row_step,
    empty_step,
    gain,
    innovation_covariance,
    mat_mat,
    measured_rows,
    predict,
    predict_rows,
    update_covariance,
    velocity_gain,
    velocity_innovation,
    velocity_joseph,
    whole_step,
)
from .model import compensate, compensation, error_rates, sample_model
from .states import (
    STATE_UNITS,
    block,
    dynamic_rows,
    measurement_matrix,
    measurement_noise,
    n_states,
    state_names,
    state_scale,
)


class Ins(NamedTuple):
    """INS and filter state of one run.

    Attributes:
        nav: the strapdown state.
        x: the filter state (n,), scaled units.
        fed_back: the fed-back estimates (n,), SI (sensor states: the compensation applied).
    """

    nav: strapdown.NavState
    x: Float[Array, " n"]
    fed_back: Float[Array, " n"]


def fed_back_mask(fcfg: FilterConfig) -> np.ndarray:
    """Mask (n,) bool of the states that closed-loop feedback resets (all but Markov)."""
    mask = np.ones(n_states(fcfg), bool)
    if (b := block(fcfg, "markov")) is not None:
        mask[b] = False
    return mask


def lever_arm_velocity(
    r_b: Float[Array, " 3"],
    c_n_p: Float[Array, "3 3"],
    omega_ip_p: Float[Array, " 3"],
    site: earth.Site,
    table: tuple[Float[Array, "3 3"], Float[Array, " 3"]] | None = None,
) -> Float[Array, " 3"]:
    """The velocity v_lever (3,) m/s, n frame, of an IMU at ``r_b`` from a swaying base's rotation centre (module docstring).

    Args:
        r_b: the lever arm (3,), body frame, m.
        c_n_p: the IMU attitude C_n_p (3, 3).
        omega_ip_p: the IMU's angular rate (3,), rad/s, IMU frame.
        site: the base's site (its earth rate).
        table: (C_b_p (3, 3), omega_bp^p (3,) rad/s) of the turntable, or None: p = b (no turntable).

    Returns:
        ``C_n_b (omega_nb^b x r^b)`` by :func:`aligncore.physics.sway.lever_arm_velocity_n`.
    """
    w_ie_p = c_n_p.T @ earth.earth_rate_n(site.lat_rad).astype(c_n_p.dtype)
    if table is None:
        return sway_mod.lever_arm_velocity_n(c_n_p, omega_ip_p - w_ie_p, r_b)
    c_b_p, w_bp_p = table
    return sway_mod.lever_arm_velocity_n(c_n_p @ c_b_p.T, c_b_p @ (omega_ip_p - w_bp_p - w_ie_p), r_b)


def lever_arm_columns(v_lever_n: Float[Array, " 3"], scale: Float[Array, " n"]) -> Float[Array, "3 3"]:
    """The attitude columns (3, 3), scaled units, of the lever-arm-compensated H: ``-[v_lever x]`` (module docstring).

    Args:
        v_lever_n: the lever-arm velocity (3,), m/s, n frame.
        scale: the state scale S (n,), SI per scaled unit.
    """
    return -frames.skew(v_lever_n) * scale[0:3][None, :] / STATE_UNITS["dv"]


def lever_arm_matrix(H: Float[Array, "3 n"], v_lever_n: Float[Array, " 3"], scale: Float[Array, " n"]) -> Float[Array, "3 n"]:
    """H (3, n), scaled units, of the lever-arm-compensated measurement: the still base's H (3, n), plus its attitude columns.

    Args:
        H: the still base's H (3, n), scaled units.
        v_lever_n: the lever-arm velocity (3,), m/s, n frame.
        scale: the state scale S (n,), SI per scaled unit.
    """
    return H.at[:, 0:3].add(lever_arm_columns(v_lever_n, scale))


def _update_and_feedback(fcfg, ins: Ins, K, H, scale, z_noise, v_lever=None, mat_vec=jnp.matmul):
    """(ins after the update and feedback, innovation (3,) scaled units); ``mat_vec`` forms ``H x`` and ``K nu``."""
    v = ins.nav.v_n_mps if v_lever is None else ins.nav.v_n_mps - v_lever
    z = v / STATE_UNITS["dv"] + z_noise
    nu = z - mat_vec(H, ins.x)
    x = ins.x + mat_vec(K, nu)
    return (_feedback(fcfg, ins._replace(x=x), scale) if fcfg.closed_loop else ins._replace(x=x)), nu


def _feedback(fcfg, ins: Ins, scale):
    xs = ins.x * scale
    nav = strapdown.correct(ins.nav, xs[0:3], xs[3:6])
    mask = jnp.asarray(fed_back_mask(fcfg))
    sensor = mask.at[0:6].set(False)
    fed_back = ins.fed_back + jnp.where(sensor, xs, 0.0)
    return Ins(nav, jnp.where(mask, 0.0, ins.x), fed_back)


def estimated_c_n_p(ins: Ins, scale: Float[Array, " n"]) -> Float[Array, "3 3"]:
    """C_n_p (3, 3) of the INS corrected by the current attitude estimate.

    Args:
        ins: INS and filter state.
        scale: the state scale S (n,), SI per scaled unit.
    """
    phi = ins.x[0:3] * scale[0:3]
    return frames.rotvec_to_dcm(phi) @ strapdown.c_n_p(ins.nav)


def estimate_si(ins: Ins, scale: Float[Array, " n"]) -> Float[Array, " n"]:
    """Total estimate (n,) of every state, SI (sensor states: compensation + filter state)."""
    return ins.fed_back + ins.x * scale


def sigma_si(P: Float[Array, "n n"], scale: Float[Array, " n"]) -> Float[Array, " n"]:
    """Filter sigma (n,) of every state, SI, from the scaled covariance P (n, n) (negative variances read 0)."""
    return jnp.sqrt(jnp.clip(jnp.diag(P), 0.0)) * scale


class StepConstants(NamedTuple):
    """What every INS + filter step of a run shares (:func:`step_constants`).

    Attributes:
        H: the measurement matrix (3, n), scaled units.
        R: the velocity measurement noise (3, 3), scaled units.
        scale: the state scale (n,), SI per scaled unit.
        dt: the IMU sample interval, s.
    """

    H: Float[Array, "3 n"]
    R: Float[Array, "3 3"]
    scale: Float[Array, " n"]
    dt: float


def step_constants(fcfg, tuning, fs_hz, dtype) -> StepConstants:
    """The :class:`StepConstants` of filter ``fcfg`` and ``tuning`` at ``fs_hz`` Hz, in ``dtype``."""
    return StepConstants(
        measurement_matrix(fcfg, dtype), measurement_noise(tuning), jnp.asarray(state_scale(fcfg), dtype), 1.0 / fs_hz
    )


def ins_filter_step(
    cfg: RunConfig,
    tuning: FilterTuning,
    site: earth.Site,
    c: StepConstants,
    ins: Ins,
    P: Float[Array, "n n"] | Float[Array, ""] | tuple[Float[Array, "n n"], Float[Array, "m m"]],
    dtheta: Float[Array, "k 3"],
    dv: Float[Array, "k 3"],
    cov_step: tuple[Float[Array, "n n"], Float[Array, "n 3"]] | None = None,
    z_noise: Float[Array, " 3"] | None = None,
    table: tuple[Float[Array, "3 3"], Float[Array, " 3"]] | None = None,
    algebra: str = "fused",
    boundary: Bool[Array, ""] | None = None,
) -> tuple[Ins, Float[Array, "n n"] | Float[Array, ""] | tuple, Float[Array, " 3"], Float[Array, "3 3"] | None]:
    """One filter step over k raw samples.

    Compensate, strapdown (computed mode: accumulate Phi, Q from the INS's own attitude),
    predict, update, feed back.

    Args:
        cfg: the run's settings (static).
        tuning: the filter's beliefs.
        site: the still base.
        c: per-call constants (H, R, scale, dt).
        ins: INS and filter state before the step.
        P: filter covariance (n, n), scaled (computed mode; unused in nominal mode).
        dtheta: raw angle increments (k, 3), rad, IMU frame.
        dv: raw velocity increments (k, 3), m/s, IMU frame.
        cov_step: (Phi (n, n), K (n, 3)) of this step in nominal mode, else None.
        z_noise: noise (3,) added to the velocity measurement, scaled units (default none).
        table: (C_b_p (3, 3), omega_bp^p (3,) rad/s) of the turntable at the step's end, for
            the lever-arm compensation (``tuning.lever_arm_m``); None: p = b (a log without
            table angles). Unused without a lever arm.
        algebra: the computed mode's covariance algebra (static): ``"fused"`` (default;
            :func:`aligncore.filter.kalman.accumulate_rows` and the unrolled 3 x 3 Cholesky:
            no LAPACK call, so a batch of runs fuses and cannot deadlock XLA:CPU) or
            ``"dense"`` (the dense n x n products and LAPACK solves of the nominal pass; the
            reference the fused form is tested against, equal to rounding).
        boundary: the fused algebra's products are written once at it
            (:func:`aligncore.filter.kalman.materialize`): a traced True that no vmap batches, as
            :func:`aligncore.filter.runs.run` passes; None: as XLA fuses them (the same values).

    With ``P = (P, P_consider)`` (computed mode) the step also carries the Schmidt consider
    covariance (m, m) of :func:`consider_config`: the covariance of this filter's error under the
    whole error model of ``tuning.spec``, propagated with the full F and Q and updated in Joseph
    form with the filter's own gain (zero rows for the states it does not estimate); S is then
    the innovation covariance that covariance predicts.

    Returns:
        (ins, P, innovation (3,), S (3, 3)) in scaled units; S (computed mode) is the
        innovation covariance, None in nominal mode (it is in the Covariance).
    """
    if algebra not in ("fused", "dense"):
        raise ValueError(f"algebra: expected 'fused' or 'dense', got {algebra!r}")
    fcfg = cfg.filter
    computed = cov_step is None
    open_loop = not fcfg.closed_loop
    n = ins.x.shape[0]
    comp = compensation(fcfg, ins.fed_back)
    P, P_c = P if isinstance(P, tuple) else (P, None)
    ccfg = consider_config(fcfg) if P_c is not None else None
    fused = algebra == "fused"
    rows = dynamic_rows(fcfg)
    rows_c = dynamic_rows(ccfg) if ccfg is not None else None

    def acc(model, F_s, Q_s, rw, h=c.dt, order=2):
        return accumulate_rows(model, F_s, Q_s, h, rw, order, boundary) if fused else accumulate(model, F_s, Q_s, h, order)

    def empty(m, rw):
        return empty_row_step(rw, m, ins.x.dtype) if fused else empty_step(m, ins.x.dtype)

    if computed and fcfg.model_rate == "step":  # F and Q once per filter step
        ins, (model, model_c) = _step_rate_model(cfg, tuning, site, c, comp, ins, dtheta, dv, fused, rows, ccfg, rows_c, boundary)
    else:

        def sample(carry, ys):
            ins, (model, model_c) = carry
            dth, dvk = compensate(comp, ys[0], ys[1], c.dt)
            c_ins = strapdown.c_n_p(ins.nav)
            if open_loop and computed:  # the estimate follows the exact error dynamics; F is relinearised about it
                rates = open_loop_rates(fcfg, tuning.spec, site, c_ins, dth, dvk, c.dt)
                _, Q_s = sample_model(fcfg, tuning.spec, site, c_ins, dth, dvk, c.dt)
                model = acc(model, relinearised(rates, ins.x, c.scale), Q_s, rows)
                ins = ins._replace(x=open_loop_advance(rates, ins.x, c.scale, c.dt))
            elif computed:
                F_s, Q_s = sample_model(fcfg, tuning.spec, site, c_ins, dth, dvk, c.dt)
                model = acc(model, F_s, Q_s, rows)
            if ccfg is not None:
                model_c = acc(model_c, *sample_model(ccfg, tuning.spec, site, c_ins, dth, dvk, c.dt), rows_c)
            return (ins._replace(nav=strapdown.step(cfg.strapdown_cfg, ins.nav, dth, dvk, c.dt, site)), (model, model_c)), None

        model0 = empty(n, rows) if computed else None
        model_c0 = None if ccfg is None else empty(P_c.shape[0], rows_c)  # pyright: ignore[reportOptionalMemberAccess]  (P_c is set with ccfg)
        (ins, (model, model_c)), _ = jax.lax.scan(sample, (ins, (model0, model_c0)), (dtheta, dv))
    v_lever, lever, H = None, None, c.H
    if tuning.lever_arm_m is not None:
        w_k = compensate(comp, dtheta[-1], dv[-1], c.dt)[0] / c.dt
        w = w_k if dtheta.shape[0] < 2 else 1.5 * w_k - 0.5 * compensate(comp, dtheta[-2], dv[-2], c.dt)[0] / c.dt
        v_lever = lever_arm_velocity(tuning.lever_arm_m, strapdown.c_n_p(ins.nav), w, site, table)
        lever = lever_arm_columns(v_lever, c.scale)
        H = lever_arm_matrix(c.H, v_lever, c.scale)
    S = None
    if computed and fused:  # H = E_dv + lever E_phi (states.measurement_matrix): its selections are slices
        x, P = predict_rows(ins.x, P, model, rows, boundary)  # pyright: ignore[reportArgumentType]  (model is None in nominal mode only)
        x = ins.x if open_loop else x
        v0, phi0 = block(fcfg, "dv").start, block(fcfg, "phi").start  # pyright: ignore[reportOptionalMemberAccess]  (every layout has both)
        K, S, HP = velocity_gain(P, c.R, v0, phi0, lever, boundary)
        P = velocity_joseph(P, K, HP, c.R, v0, phi0, lever, boundary)
        if ccfg is not None:
            idx = consider_index(fcfg)
            _, P_c = predict_rows(jnp.zeros(P_c.shape[0], P_c.dtype), P_c, model_c, rows_c, boundary)  # pyright: ignore[reportArgumentType, reportOptionalMemberAccess]  (set with ccfg)
            v_c, phi_c = block(ccfg, "dv").start, block(ccfg, "phi").start  # pyright: ignore[reportOptionalMemberAccess]  (every layout has both)
            HP_c = measured_rows(P_c, v_c, phi_c, lever)
            S = velocity_innovation(HP_c, c.R, v_c, phi_c, lever)
            K_c = jnp.zeros((P_c.shape[0], 3), P_c.dtype).at[idx].set(K)
            P_c = velocity_joseph(P_c, K_c, HP_c, c.R, v_c, phi_c, lever, boundary)
            P = (P, P_c)
    elif computed:
        x, P = predict(ins.x, P, model)  # pyright: ignore[reportArgumentType]  (model is None in nominal mode only)
        x = ins.x if open_loop else x
        S = innovation_covariance(P, H, c.R)
        K = gain(P, H, c.R)
        P = update_covariance(P, K, H, c.R)
        if ccfg is not None:
            idx = jnp.asarray(consider_index(fcfg))
            _, P_c = predict(jnp.zeros(P_c.shape[0], P_c.dtype), P_c, model_c)  # pyright: ignore[reportArgumentType, reportOptionalMemberAccess]  (set with ccfg)
            H_c = jnp.zeros((3, P_c.shape[0]), P_c.dtype).at[:, idx].set(H)
            S = innovation_covariance(P_c, H_c, c.R)
            P_c = update_covariance(P_c, jnp.zeros((P_c.shape[0], 3), P_c.dtype).at[idx].set(K), H_c, c.R)
            P = (P, P_c)
    else:
        x, K = cov_step[0] @ ins.x, cov_step[1]
    z_noise = jnp.zeros(3, x.dtype) if z_noise is None else z_noise
    mv = frames.mat_vec if computed and fused else jnp.matmul  # a run's own K: written out, as the fused algebra
    ins, nu = _update_and_feedback(fcfg, ins._replace(x=x), K, H, c.scale, z_noise, v_lever, mv)
    return ins, P, nu, S


def open_loop_rates(
    fcfg: FilterConfig,
    spec: sensor_errors.ImuSpec,
    site: earth.Site,
    c_n_p: Float[Array, "3 3"],
    dtheta: Float[Array, " 3"],
    dv: Float[Array, " 3"],
    h: float,
):
    """``x_si -> x_dot``: the open-loop filter's exact error dynamics (:func:`aligncore.filter.model.error_rates`), SI.

    At the INS attitude ``c_n_p`` (3, 3) and the mean rates of the compensated increments ``dtheta``
    (3,) rad and ``dv`` (3,) m/s over ``h`` s.
    """
    return lambda x_si: error_rates(fcfg, spec, x_si, c_n_p, dtheta / h, dv / h, site)


def relinearised(rates, x: Float[Array, " n"], scale: Float[Array, " n"]) -> Float[Array, "n n"]:
    """The open loop's scaled F (n, n), 1/s: the Jacobian of ``rates`` (:func:`open_loop_rates`) at the scaled ``x``."""
    return jax.jacfwd(rates)(x * scale) * scale[None, :] / scale[:, None]


def open_loop_advance(rates, x: Float[Array, " n"], scale: Float[Array, " n"], dt: float) -> Float[Array, " n"]:
    """The scaled estimate ``x`` (n,) one sample of ``dt`` s on along ``rates`` (:func:`open_loop_rates`), Euler."""
    x_si = x * scale
    return (x_si + rates(x_si) * dt) / scale


def mid_sample_attitude(
    c_n_p: Float[Array, "3 3"], dtheta_half: Float[Array, " 3"], site: earth.Site, dt: float
) -> Float[Array, "3 3"]:
    """C_n_p (3, 3) half a sample after ``c_n_p``: ``exp(-[w_ie dt/2 x]) C_n_p exp([dtheta_half x])``.

    Args:
        c_n_p: the attitude at the sample's start (3, 3).
        dtheta_half: the angle increment (3,) over the sample's first half, rad, IMU frame
            (:func:`first_half_increment`).
        site: the still base (its earth rate w_ie^n).
        dt: the sample interval, s.

    The middle of a filter step of an odd number of samples falls inside one; the transport
    rate of the (near-zero) velocity and the coning term of the half sample are left out.
    """
    w_ie = earth.earth_rate_n(site.lat_rad).astype(c_n_p.dtype)
    return mat_mat(mat_mat(frames.rotvec_to_dcm(-0.5 * dt * w_ie), c_n_p), frames.rotvec_to_dcm(dtheta_half))


def first_half_increment(
    before: Float[Array, " 3"], this: Float[Array, " 3"], after: Float[Array, " 3"] | None = None
) -> Float[Array, " 3"]:
    """The angle increment (3,) rad over the first half of sample ``this`` (3,) rad, second order in the rate.

    With the rate linear over the samples around it, ``this / 2 - (after - before) / 16`` from the
    samples before and after (3,) rad; without ``after``, ``this / 2 - (this - before) / 8``. The
    plain ``this / 2`` errs by ``alpha dt^2 / 8`` in an angular acceleration alpha: 2e-6 rad at
    the paper's turntable ramps and 100 Hz, which moved the per-run sigma 1e-6 relative from the
    shared one at 20 Hz updates.
    """
    if after is None:
        return 0.5 * this - 0.125 * (this - before)
    return 0.5 * this - 0.0625 * (after - before)


def _step_rate_model(
    cfg: RunConfig,
    tuning: FilterTuning,
    site: earth.Site,
    c: "StepConstants",
    comp,
    ins: Ins,
    dtheta,
    dv,
    fused,
    rows,
    ccfg,
    rows_c,
    boundary=None,
):
    """The strapdown over a filter step's k samples and its model formed once (``model_rate="step"``).

    F and Q (:func:`aligncore.filter.model.sample_model`) of the step's summed compensated increments (the
    mean rates over the step) at the INS attitude of the step's middle (after k/2 samples; for odd k
    :func:`mid_sample_attitude` of the middle sample), Phi and Q over T = k dt by
    :func:`aligncore.filter.kalman.whole_step`: the interval that
    :func:`aligncore.filter.riccati.step_intervals` forms from the nominal signals, so the per-run and
    the shared modes agree on them (tested to 1e-10 in P).

    The open loop (``closed_loop=False``) advances its estimate along the exact error dynamics at every
    sample, as the per-sample model does, and takes F once: the Jacobian of those dynamics at the step's
    mean rates and middle attitude, about the estimate after k/2 samples (for odd k the middle sample's
    start: the estimate moves by its rate times dt/2 there, which F reads only through the attitude error).

    Returns:
        (ins after the k samples, (model, consider model or None)).
    """
    fcfg = cfg.filter
    open_loop = not fcfg.closed_loop
    k = dtheta.shape[0]
    half = k // 2

    def nav_sample(carry, ys):
        ins, (sum_th, sum_v) = carry
        dth, dvk = compensate(comp, ys[0], ys[1], c.dt)
        if open_loop:  # the estimate follows the exact error dynamics sample by sample, as with model_rate="sample"
            rates = open_loop_rates(fcfg, tuning.spec, site, strapdown.c_n_p(ins.nav), dth, dvk, c.dt)
            ins = ins._replace(x=open_loop_advance(rates, ins.x, c.scale, c.dt))
        nav = strapdown.step(cfg.strapdown_cfg, ins.nav, dth, dvk, c.dt, site)
        return (ins._replace(nav=nav), (sum_th + dth, sum_v + dvk)), None

    z = jnp.zeros(3, ins.x.dtype)
    (ins, sums), _ = jax.lax.scan(nav_sample, (ins, (z, z)), (dtheta[:half], dv[:half]))
    c_mid, x_mid = strapdown.c_n_p(ins.nav), ins.x
    if k % 2:  # the middle falls inside sample `half`
        th = lambda i: compensate(comp, dtheta[i], dv[i], c.dt)[0]  # noqa: E731
        before = th(half - 1) if half else ins.nav.dtheta_prev
        c_mid = mid_sample_attitude(
            c_mid, first_half_increment(before, th(half), th(half + 1) if half + 1 < k else None), site, c.dt
        )
    (ins, (sum_th, sum_v)), _ = jax.lax.scan(nav_sample, (ins, sums), (dtheta[half:], dv[half:]))
    T = k * c.dt

    def once(f, rw, relinearise=False):
        F_s, Q_s = sample_model(f, tuning.spec, site, c_mid, sum_th, sum_v, T)
        if relinearise:
            F_s = relinearised(open_loop_rates(f, tuning.spec, site, c_mid, sum_th, sum_v, T), x_mid, c.scale)
        return whole_step(F_s, Q_s, T, rw if fused else None, boundary=boundary if fused else None)

    return ins, (once(fcfg, rows, open_loop), None if ccfg is None else once(ccfg, rows_c))


def consider_config(fcfg: FilterConfig) -> FilterConfig:
    """The structure of a Schmidt consider covariance for ``fcfg``: every error block of the IMU model.

    The filter estimates only its own states (:func:`consider_index` places them); the others
    (the gyro scale factors it leaves out, the misalignments, the Markov drift, the accelerometer
    scale factors) enter its error covariance through their correlations and get no gain, so the
    covariance covers them while the estimate stays the filter's. Cost: the covariance grows from
    n to 33 states (measured: 2.7x the time of the 13-state filter alone on a 600 s log).
    """
    return FilterConfig(
        gyro_sf_axes="xyz",
        gyro_misalignment=True,
        gyro_markov=True,
        accel_sf=True,
        accel_misalignment=True,
        update_hz=fcfg.update_hz,
        closed_loop=fcfg.closed_loop,
        covariance="computed",
        specific_force=fcfg.specific_force,
    )


def consider_index(fcfg: FilterConfig) -> np.ndarray:
    """Positions (n,) of ``fcfg``'s states in the state vector of :func:`consider_config`."""
    full = state_names(consider_config(fcfg))
    return np.asarray([full.index(name) for name in state_names(fcfg)])
