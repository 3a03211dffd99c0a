"""TODO"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import validate
from ..physics import motion, signals
from .config import AlignSetup, RunConfig, steps
from .ins import sigma_si
from .kalman import (
    Health,
    accumulate,
    empty_step,
    health,
    innovation_covariance,
    riccati_update,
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

    phi (S, n, n), gain (S, n, 3): per filter step, scaled units. sigma (R, n): filter
    sigma of each state at the records, SI. health: kf.Health at the records.
    P (R, n, n): the updated covariance at the records and S (R, 3, 3): the innovation
    covariance of each record's last update, both in scaled units (for NEES and NIS).
    """

    phi: jnp.ndarray
    gain: jnp.ndarray
    sigma: jnp.ndarray
    health: Health
    P: jnp.ndarray
    S: jnp.ndarray


def nominal_sample(truth: motion.Truth, j, dt):
    """Nominal signals of sample j (1-based): mid-sample C_n_p and ideal increments (rad, m/s)."""
    t = j * dt
    dth, dv = signals.ideal_increments(truth.profile, truth.site, truth.c_n_b, t, dt)
    return signals.true_c_n_p(truth.profile, truth.c_n_b, t - 0.5 * dt), dth, dv


def riccati_step(setup: AlignSetup, cfg: RunConfig, substeps: int | None = None):
    """The nominal Riccati recursion's step ``(P, s) -> (P+, (Phi, K, P-))`` for filter step s.

    By default the model is evaluated at every IMU sample, as in the runs. ``substeps``
    (an objective for scheme design) evaluates it instead at that many midpoints per
    filter step from the closed-form rates, with a fourth-order transition: about
    k/substeps times cheaper.
    """
    fcfg = cfg.filter
    k, _, _ = steps(cfg)
    dt = 1.0 / cfg.fs_hz
    truth, tuning = setup.truth, setup.tuning
    dtype = truth.c_n_b.dtype
    n = n_states(fcfg)
    H = measurement_matrix(fcfg, dtype)
    R = measurement_noise(tuning, fcfg)

    def sample(model, j):
        c, dth, dv = nominal_sample(truth, j, dt)
        F_s, Q_s = sample_model(fcfg, tuning.spec, truth.site, c, dth, dv, dt)
        return accumulate(model, F_s, Q_s, dt), None

    def substep(model, t_mid):
        h = k * dt / substeps
        w, f = signals.ideal_rates(truth.profile, truth.site, truth.c_n_b, t_mid)
        c = signals.true_c_n_p(truth.profile, truth.c_n_b, t_mid)
        F_s, Q_s = sample_model(fcfg, tuning.spec, truth.site, c, w * h, f * h, h)
        return accumulate(model, F_s, Q_s, h, order=4), None

    def filter_step(P, s):
        if substeps is None:
            model, _ = jax.lax.scan(sample, empty_step(n, dtype), s * k + 1 + jnp.arange(k))
        else:
            t_mid = (s * k + (jnp.arange(substeps) + 0.5) * k / substeps) * dt
            model, _ = jax.lax.scan(substep, empty_step(n, dtype), t_mid)
        P, K, Pp = riccati_update(P, model, H, R)
        return P, (model.phi, K, Pp)

    return filter_step


@partial(jax.jit, static_argnames=("cfg", "substeps", "checkpoint"))
def nominal_covariance(setup: AlignSetup, cfg: RunConfig, substeps: int | None = None, checkpoint: bool = False) -> Covariance:
    """Riccati recursion from the nominal attitude (the truth's profile and body attitude);
    ``substeps``: see :func:`riccati_step`. ``checkpoint`` recomputes each record and each
    filter step in reverse mode (nested), so gradient memory holds one carry per record.
    """
    fcfg = cfg.filter
    validate.require_float64("setup", setup.truth.c_n_b)
    k, m, n_rec = steps(cfg)
    dtype = setup.truth.c_n_b.dtype
    scale = jnp.asarray(state_scale(fcfg), dtype)
    H, R = measurement_matrix(fcfg, dtype), measurement_noise(setup.tuning, fcfg)
    step = riccati_step(setup, cfg, substeps)

    def filter_step(P, s):
        P, (phi, K, Pp) = step(P, s)
        return P, (phi, K, innovation_covariance(Pp, H, R))

    fs = jax.checkpoint(filter_step) if checkpoint else filter_step

    def record(P, b):
        P, (phis, Ks, Ss) = jax.lax.scan(fs, P, b * (m // k) + jnp.arange(m // k))
        return P, (phis, Ks, sigma_si(fcfg, P, scale), health(P), P, Ss[-1])

    rec = jax.checkpoint(record) if checkpoint else record
    _, (phis, Ks, sig, hl, Ps, Ss) = jax.lax.scan(rec, initial_covariance(fcfg, setup.tuning), jnp.arange(n_rec))
    flat = lambda a: a.reshape((-1,) + a.shape[2:])  # noqa: E731
    return Covariance(flat(phis), flat(Ks), sig, hl, Ps, Ss)
