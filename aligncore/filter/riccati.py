# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""The nominal Riccati pass: P, Phi and K of the filter from the nominal attitude, shared by all runs.

In the nominal covariance mode nothing per-run enters the covariance: F comes from the
truth's turntable profile and body attitude with ideal increments (:func:`nominal_sample`),
so one pass of the Riccati recursion (:func:`riccati_step`) gives Phi and K of every
filter step and P, sigma, health and S at every record for all the runs of a setup.

On a swaying base (``truth.sway``) the nominal attitude and ideal signals are those of the
nominal swaying motion, so the shared covariance follows the sway's C_n_p(t) and rates. Its
``F[dv, phi]`` follows the swaying specific force only with ``specific_force="measured"``;
with the default ``"gravity"`` it is ``[-g^n x]`` whatever the base does, as in the
computed mode.
"""

from collections.abc import Callable
from functools import partial
from typing import NamedTuple, cast

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._base import validate
from ..physics import motion, signals
from ..physics import sway as sway_mod
from .coarse import initial_covariance as coarse_initial_covariance
from .config import AlignSetup, FilterConfig, RunConfig, coarse_records, shared_coarse, steps
from .ins import consider_config, consider_index, lever_arm_matrix, sigma_si
from .kalman import (
    STEP_SERIES_ORDER,
    Health,
    StepModel,
    accumulate,
    empty_step,
    health,
    innovation_covariance,
    predict,
    riccati_update,
    update_covariance,
    whole_step,
)
from .model import sample_model
from .states import (
    initial_covariance,
    measurement_matrix,
    measurement_noise,
    n_states,
    state_scale,
)


class Covariance(NamedTuple):
    """Result of the nominal Riccati pass (shared by all runs).

    Attributes:
        phi: Phi (S, n, n) of each filter step, scaled units.
        gain: K (S, n, 3) of each filter step, scaled units.
        sigma: filter sigma (R, n) of each state at the records, SI.
        health: :class:`Health` of P at the records, (R,) each.
        P: the updated covariance (R, n, n) at the records, scaled units (for the NEES).
        S: innovation covariance (R, 3, 3) of each record's last update, scaled units (for the NIS).
    """

    phi: Float[Array, "steps n n"]
    gain: Float[Array, "steps n 3"]
    sigma: Float[Array, "records n"]
    health: Health
    P: Float[Array, "records n n"]
    S: Float[Array, "records 3 3"]


class NominalStep(NamedTuple):
    """What one step of the nominal Riccati recursion keeps, scaled units.

    Attributes:
        phi: Phi (n, n) of the step.
        gain: K (n, 3) of its update.
        P_prior: P- (n, n), the predicted covariance before the update.
    """

    phi: Float[Array, "n n"]
    gain: Float[Array, "n 3"]
    P_prior: Float[Array, "n n"]


def nominal_sample(truth: motion.Truth, j, dt: float):
    """Nominal signals of IMU sample ``j`` (1-based; an int or an int array).

    Args:
        truth: the run's truth (turntable profile, site, body attitude).
        j: sample index, 1-based.
        dt: sample interval, s.

    Returns:
        (mid-sample C_n_p (3, 3), ideal dtheta (3,) rad, ideal dv (3,) m/s), batched over ``j``.
    """
    t = j * dt
    dth, dv = signals.ideal_increments(truth.profile, truth.site, truth.c_n_b, t, dt, truth.sway)
    return signals.true_c_n_p(truth.profile, truth.c_n_b, t - 0.5 * dt, truth.sway), dth, dv


class StepIntervals(NamedTuple):
    """How one filter step is cut into intervals for the error model (:func:`step_intervals`).

    Attributes:
        points: ``points(s)`` (m,): the interval points of filter step ``s`` (sample indices or times, s).
        interval: ``interval(x)``: ``(C_n_p (3, 3), dtheta (3,) rad, dv (3,) m/s, h s)`` of point ``x``.
        order: the order of each interval's transition series (see ``kalman.transition``).
        whole: one interval per filter step (``model_rate="step"``), whose Q takes the trapezoid rule
            of :func:`aligncore.filter.kalman.whole_step`; False: Q accumulates ``Qc h`` per interval.
    """

    points: Callable
    interval: Callable
    order: int
    whole: bool = False


def step_intervals(truth: motion.Truth, cfg: RunConfig, substeps: int | None = None) -> StepIntervals:
    """The intervals of a filter step, on the truth's nominal attitude.

    Args:
        truth: the run's truth (turntable profile, site, body attitude).
        cfg: the run's settings (static; its ``FilterConfig.model_rate`` when ``substeps`` is None).
        substeps: None: the filter's own model (``cfg.filter.model_rate``): every IMU sample with
            its ideal increments (``"sample"``, as in the runs; order 2), or one interval per
            filter step (``"step"``): the step's summed ideal increments (its mean rates), the
            attitude at its middle, the series of order :data:`STEP_SERIES_ORDER`, as each run of
            the per-run mode forms it (:func:`aligncore.filter.ins.ins_filter_step`). m: m midpoints
            of equal length h = step / m, with the closed-form rates times h (an objective for
            scheme design: about k/m times cheaper; order 4).

    Returns:
        :class:`StepIntervals`.
    """
    k, _, _ = steps(cfg)
    dt = 1.0 / cfg.fs_hz
    if substeps is None and cfg.filter.model_rate == "step":

        def one_interval(s):
            _, dth, dv = nominal_sample(truth, s * k + 1 + jnp.arange(k), dt)
            c_mid = signals.true_c_n_p(truth.profile, truth.c_n_b, (s * k + 0.5 * k) * dt, truth.sway)
            return c_mid, jnp.sum(dth, 0), jnp.sum(dv, 0), k * dt

        return StepIntervals(lambda s: jnp.reshape(s, (1,)), one_interval, STEP_SERIES_ORDER, whole=True)
    if substeps is None:

        def sample(j):
            c, dth, dv = nominal_sample(truth, j, dt)
            return c, dth, dv, dt

        return StepIntervals(lambda s: s * k + 1 + jnp.arange(k), sample, 2)
    h = k * dt / substeps

    def midpoint(t_mid):
        w, f = signals.ideal_rates(truth.profile, truth.site, truth.c_n_b, t_mid, truth.sway)
        return signals.true_c_n_p(truth.profile, truth.c_n_b, t_mid, truth.sway), w * h, f * h, h

    return StepIntervals(lambda s: (s * k + (jnp.arange(substeps) + 0.5) * k / substeps) * dt, midpoint, STEP_SERIES_ORDER)


def step_measurement_matrix(setup: AlignSetup, cfg: RunConfig):
    """``H(s)`` (3, n), scaled units, of filter step s on the nominal motion.

    The still base's H, or with a lever arm in the tuning and a swaying truth, H with the
    attitude columns of the nominal lever-arm velocity at the step's end
    (:func:`aligncore.filter.ins.lever_arm_matrix`): the filter's lever arm on the truth's
    nominal C_n_b(t) and omega_nb^b(t).
    """
    truth, tuning = setup.truth, setup.tuning
    dtype = truth.c_n_b.dtype
    H = measurement_matrix(cfg.filter, dtype)
    if tuning.lever_arm_m is None or truth.sway is None:
        return lambda s: H
    k, _, _ = steps(cfg)
    dt = 1.0 / cfg.fs_hz
    scale = jnp.asarray(state_scale(cfg.filter), dtype)

    def h(s):
        t = (s + 1) * k * dt
        # sway and lever arm: not None past the return above (pyright does not narrow them into h)
        v = sway_mod.lever_arm_velocity_n(
            sway_mod.body_dcm(truth.sway, truth.c_n_b, t),  # pyright: ignore[reportArgumentType]
            sway_mod.body_rate(truth.sway, truth.c_n_b, t),  # pyright: ignore[reportArgumentType]
            tuning.lever_arm_m,  # pyright: ignore[reportArgumentType]
        )
        return lever_arm_matrix(H, v, scale)

    return h


def nominal_step_model(setup: AlignSetup, cfg: RunConfig, fcfg: FilterConfig, substeps: int | None = None):
    """``s -> StepModel``: Phi and Q of filter step s for the state layout ``fcfg``, on the intervals of :func:`step_intervals`.

    The filter's own pass (:func:`riccati_step`, ``fcfg = cfg.filter``) and the consider pass
    (:func:`consider_step`, its 33-state structure) accumulate the same model on the same nominal motion.
    """
    truth, spec = setup.truth, setup.tuning.spec
    n = n_states(fcfg)
    iv = step_intervals(truth, cfg, substeps)

    if iv.whole:  # one interval: the per-run mode's whole_step

        def whole(s):
            c, dth, dv, h = iv.interval(s)
            return cast(
                StepModel, whole_step(*sample_model(fcfg, spec, truth.site, c, dth, dv, h), h, order=iv.order)
            )  # no rows: a StepModel

        return whole

    def one(model, x):
        c, dth, dv, h = iv.interval(x)
        F_s, Q_s = sample_model(fcfg, spec, truth.site, c, dth, dv, h)
        return accumulate(model, F_s, Q_s, h, order=iv.order), None

    return lambda s: jax.lax.scan(one, empty_step(n, truth.c_n_b.dtype), iv.points(s))[0]


def riccati_step(setup: AlignSetup, cfg: RunConfig, substeps: int | None = None):
    """The nominal Riccati recursion's step ``(P, s) -> (P+, NominalStep(Phi, K, P-))``.

    The model is evaluated on the intervals of :func:`step_intervals`: by default every IMU
    sample, as in the runs; ``substeps`` (an objective for scheme design) evaluates it at
    that many midpoints per filter step, about k/substeps times cheaper.

    Args:
        setup: the run's arrays (truth and tuning).
        cfg: the run's settings (static).
        substeps: midpoints per filter step, or None for every IMU sample (static).

    Returns:
        ``step(P (n, n), s) -> (P+ (n, n), NominalStep)`` for filter step index s, scaled
        units; a function to scan.
    """
    fcfg = cfg.filter
    H = step_measurement_matrix(setup, cfg)
    R = measurement_noise(setup.tuning)
    step_model = nominal_step_model(setup, cfg, fcfg, substeps)

    def filter_step(P, s):
        model = step_model(s)
        P, K, Pp = riccati_update(P, model, H(s), R)
        return P, NominalStep(model.phi, K, Pp)

    return filter_step


def consider_step(setup: AlignSetup, cfg: RunConfig, substeps: int | None = None):
    """The nominal Schmidt consider recursion's step ``(P_c, s, K) -> (P_c+, S_c)`` (``cfg.filter.consider``).

    P_c (m, m), scaled units, is the covariance of the filter's error under every error term of
    the IMU model (:func:`aligncore.filter.ins.consider_config`), propagated with the full model
    on the same intervals as :func:`riccati_step` and updated in Joseph form with the filter's own
    gain K (n, 3) (zero rows for the states it does not estimate); S_c (3, 3) is the innovation
    covariance it predicts. Same cost structure as the filter's own pass, with m = 33 states.
    """
    ccfg = consider_config(cfg.filter)
    dtype = setup.truth.c_n_b.dtype
    m = n_states(ccfg)
    idx = jnp.asarray(consider_index(cfg.filter))
    H = step_measurement_matrix(setup, cfg)
    R = measurement_noise(setup.tuning)
    step_model = nominal_step_model(setup, cfg, ccfg, substeps)

    def step(P_c, s, K):
        _, P_c = predict(jnp.zeros(m, dtype), P_c, step_model(s))
        H_c = jnp.zeros((3, m), dtype).at[:, idx].set(H(s))
        S_c = innovation_covariance(P_c, H_c, R)
        return update_covariance(P_c, jnp.zeros((m, 3), dtype).at[idx].set(K), H_c, R), S_c

    return step


def start_covariance(setup: AlignSetup, cfg: RunConfig, fcfg: FilterConfig):
    """P0 (n, n), scaled, of the state layout ``fcfg`` at the fine filter's start: the tuning's, or a coarse start's.

    ``fcfg`` is the filter's own (``cfg.filter``) or its consider structure (:func:`aligncore.filter.ins.consider_config`).
    """
    if coarse_records(cfg):
        return coarse_initial_covariance(fcfg, setup.tuning, shared_coarse(setup).nominal)
    return initial_covariance(fcfg, setup.tuning)


@partial(jax.jit, static_argnames=("cfg", "substeps", "checkpoint"))
def nominal_covariance(setup: AlignSetup, cfg: RunConfig, substeps: int | None = None, checkpoint: bool = False) -> Covariance:
    """Riccati recursion from the nominal attitude (the truth's profile and body attitude).

    Args:
        setup: the run's arrays; float64.
        cfg: the run's settings (static).
        substeps: see :func:`riccati_step` (static).
        checkpoint: recompute each record and each filter step in reverse mode (nested),
            so gradient memory holds one carry per record (static).

    Returns:
        :class:`Covariance`: Phi and K per filter step, sigma, health, P and S per record.

    Example:
        >>> import aligncore as ac
        >>> ac.enable_x64()
        >>> setup = ac.make_setup(ac.load_scheme("two-position", 60.0), ac.load_imu("paper"))
        >>> cov = ac.nominal_covariance(setup, ac.RunConfig(time_s=60.0))
        >>> cov.gain.shape, cov.sigma.shape        # 600 filter steps, 60 records, 13 states
        ((600, 13, 3), (60, 13))
        >>> bool(cov.health.min_pivot.min() > 0)     # P stayed positive definite
        True
    """
    fcfg = cfg.filter
    validate.require_float64("setup", setup.truth.c_n_b)
    k, m, n_rec = steps(cfg)
    dtype = setup.truth.c_n_b.dtype
    scale = jnp.asarray(state_scale(fcfg), dtype)
    H, R = step_measurement_matrix(setup, cfg), measurement_noise(setup.tuning)
    step = riccati_step(setup, cfg, substeps)

    consider = consider_step(setup, cfg, substeps) if fcfg.consider else None
    idx = consider_index(fcfg)

    # the per-step Covariance holds None in its per-record fields (pyright: ignore[reportArgumentType] below)
    def filter_step(carry, s):  # per step: Phi, K and S (the per-record fields are None)
        P, P_c = carry if consider is not None else (carry, None)
        P, st = step(P, s)
        if consider is None:
            return P, Covariance(st.phi, st.gain, None, None, None, innovation_covariance(st.P_prior, H(s), R))  # pyright: ignore[reportArgumentType]
        P_c, S_c = consider(P_c, s, st.gain)
        return (P, P_c), Covariance(st.phi, st.gain, None, None, None, S_c)  # pyright: ignore[reportArgumentType]

    fs = jax.checkpoint(filter_step) if checkpoint else filter_step

    def record(carry, b):
        carry, st = jax.lax.scan(fs, carry, b * (m // k) + jnp.arange(m // k))
        P, P_rep = (carry, carry) if consider is None else (carry[0], carry[1][np.ix_(idx, idx)])  # what the sigmas cover
        return carry, Covariance(st.phi, st.gain, sigma_si(P_rep, scale), health(P), P_rep, st.S[-1])  # pyright: ignore[reportArgumentType]  (P, P_rep: arrays)

    rec = jax.checkpoint(record) if checkpoint else record
    P0 = start_covariance(setup, cfg, fcfg)  # a coarse start: from the window's end, with its covariance
    if fcfg.consider:
        P0 = (P0, start_covariance(setup, cfg, consider_config(fcfg)))
    _, out = jax.lax.scan(rec, P0, jnp.arange(coarse_records(cfg), n_rec))
    flat = lambda a: a.reshape((-1,) + a.shape[2:])  # noqa: E731  (records, steps per record) -> steps
    return out._replace(phi=flat(out.phi), gain=flat(out.gain))
