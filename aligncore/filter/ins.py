"""TODO"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..physics import frames, strapdown
from .config import RunConfig
from .kalman import (
    accumulate,
    empty_step,
    gain,
    innovation_covariance,
    predict,
    update_covariance,
)
from .model import compensate, compensation, error_rates, sample_model
from .states import (
    STATE_UNITS,
    block,
    measurement_matrix,
    measurement_noise,
    n_states,
    state_scale,
)


class Ins(NamedTuple):
    """INS and filter state of one run: nav, scaled filter state x (n,), compensation fb (n,) SI."""

    nav: strapdown.NavState
    x: jnp.ndarray
    fb: jnp.ndarray


def fed_back_mask(fcfg):
    """Mask (n,) of the states that closed-loop feedback resets (all but Markov)."""
    mask = np.ones(n_states(fcfg), bool)
    if (b := block(fcfg, "markov")) is not None:
        mask[b] = False
    return mask


def _update_and_feedback(fcfg, ins: Ins, K, H, scale, z_noise):
    """(ins after the update and feedback, innovation (3,) scaled units)."""
    z = ins.nav.v_n_mps / STATE_UNITS["dv"] + z_noise
    nu = z - H @ ins.x
    x = ins.x + K @ nu
    return (_feedback(fcfg, ins._replace(x=x), scale) if fcfg.closed_loop else ins._replace(x=x)), nu


def _feedback(fcfg, ins: Ins, scale):
    xs = ins.x * scale
    nav = strapdown.correct(ins.nav, xs[0:3], xs[3:6])
    mask = jnp.asarray(fed_back_mask(fcfg))
    sensor = mask.at[0:6].set(False)
    fb = ins.fb + jnp.where(sensor, xs, 0.0)
    return Ins(nav, jnp.where(mask, 0.0, ins.x), fb)


def estimated_c_n_p(ins: Ins, scale):
    """The INS attitude corrected by the current attitude estimate."""
    phi = ins.x[0:3] * scale[0:3]
    return frames.rotvec_to_dcm(phi) @ strapdown.c_n_p(ins.nav)


def estimate_si(fcfg, ins: Ins, scale):
    """Total estimate of every state, SI (sensor states: compensation + filter state)."""
    return ins.fb + ins.x * scale


def sigma_si(fcfg, P, scale):
    return jnp.sqrt(jnp.clip(jnp.diag(P), 0.0)) * scale


class _Const(NamedTuple):
    """Per-call constants of the INS + filter step."""

    H: jnp.ndarray
    R: jnp.ndarray
    scale: jnp.ndarray
    dt: float


def _consts(fcfg, tuning, fs_hz, dtype):
    return _Const(measurement_matrix(fcfg, dtype), measurement_noise(tuning, fcfg),
                  jnp.asarray(state_scale(fcfg), dtype), 1.0 / fs_hz)


def ins_filter_step(cfg: RunConfig, tuning, site, c: _Const, ins: Ins, P, dtheta, dv, cov_step=None, z_noise=None):
    """One filter step over k raw samples ``dtheta``, ``dv`` (k, 3): compensate, strapdown,
    (computed mode: accumulate Phi, Q from the INS's own attitude), predict, update, feed back.

    ``cov_step`` = (Phi, K) of this step in nominal mode, else None. ``z_noise`` (3,):
    noise added to the velocity measurement, scaled units (default none). Returns
    (ins, P, innovation (3,), S (3, 3)) in scaled units; S (computed mode) is the
    innovation covariance, None in nominal mode (it is in the Covariance).
    """
    fcfg = cfg.filter
    computed = cov_step is None
    open_loop = not fcfg.closed_loop
    n = ins.x.shape[0]
    comp = compensation(fcfg, ins.fb)

    def sample(carry, ys):
        ins, model = carry
        dth, dvk = compensate(comp, ys[0], ys[1], c.dt)
        c_ins = strapdown.c_n_p(ins.nav)
        if open_loop and computed:  # the estimate follows the exact error dynamics; F is relinearised about it
            rates = lambda x_si: error_rates(fcfg, tuning.spec, x_si, c_ins, dth / c.dt, dvk / c.dt, site)  # noqa: E731
            x_si = ins.x * c.scale
            _, Q_s = sample_model(fcfg, tuning.spec, site, c_ins, dth, dvk, c.dt)
            F_s = jax.jacfwd(rates)(x_si) * c.scale[None, :] / c.scale[:, None]
            model = accumulate(model, F_s, Q_s, c.dt)
            ins = ins._replace(x=(x_si + rates(x_si) * c.dt) / c.scale)
        elif computed:
            F_s, Q_s = sample_model(fcfg, tuning.spec, site, c_ins, dth, dvk, c.dt)
            model = accumulate(model, F_s, Q_s, c.dt)
        return (ins._replace(nav=strapdown.step(cfg.strapdown_cfg, ins.nav, dth, dvk, c.dt, site)), model), None

    model0 = empty_step(n, ins.x.dtype) if computed else None
    (ins, model), _ = jax.lax.scan(sample, (ins, model0), (dtheta, dv))
    S = None
    if computed:
        x, P = predict(ins.x, P, model)
        x = ins.x if open_loop else x
        S = innovation_covariance(P, c.H, c.R)
        K = gain(P, c.H, c.R)
        P = update_covariance(P, K, c.H, c.R)
    else:
        x, K = cov_step[0] @ ins.x, cov_step[1]
    z_noise = jnp.zeros(3, x.dtype) if z_noise is None else z_noise
    ins, nu = _update_and_feedback(fcfg, ins._replace(x=x), K, c.H, c.scale, z_noise)
    return ins, P, nu, S
