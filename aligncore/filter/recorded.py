"""TODO"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import validate
from ..physics import earth, frames, strapdown
from .config import FilterTuning, RunConfig, _ratio, _whole_ratio
from .ins import Ins, _consts, estimate_si, estimated_c_n_p, ins_filter_step, sigma_si
from .kalman import Health, health, normalized_error
from .states import initial_covariance, n_states


class LogResult(NamedTuple):
    """Alignment of recorded increments, one row per filter step.

    t_s (S,) s; c_n_p (S, 3, 3) estimated IMU attitude; euler_rad (S, 3) pitch, roll, yaw of
    the estimated IMU (or body, with table angles) attitude; euler_sigma_rad (S, 3) their
    filter sigma; estimate (S, n) and sigma (S, n) of every state, SI; health (kf.Health of (S,));
    nis (S,): normalised innovation squared of each update (3 dof: averages 3 when the
    filter's model fits the log; much larger means the IMU spec or R is too optimistic).
    innovation_mps (S, 3): each update's velocity innovation; predicted_var_mps2 (S, 3):
    its variance predicted from the state alone (diag H P- H^T, R excluded).
    """

    t_s: jnp.ndarray
    c_n_p: jnp.ndarray
    euler_rad: jnp.ndarray
    euler_sigma_rad: jnp.ndarray
    estimate: jnp.ndarray
    sigma: jnp.ndarray
    health: Health
    nis: jnp.ndarray
    innovation_mps: jnp.ndarray
    predicted_var_mps2: jnp.ndarray


def euler_sigma(c_n_b, P_phi):
    """sigma (3,) of [pitch, roll, yaw] for attitude-error covariance P_phi (3, 3) rad^2."""
    J = jax.jacfwd(lambda phi: frames.dcm_to_euler(frames.apply_attitude_error(c_n_b, phi)))(jnp.zeros(3, c_n_b.dtype))
    return jnp.sqrt(jnp.clip(jnp.diag(J @ P_phi @ J.T), 0.0))


@partial(jax.jit, static_argnames=("cfg",))
def align_increments(dtheta, dv, c_n_p0, site, tuning: FilterTuning, cfg: RunConfig, c_p_b=None, t0_s=0.0) -> LogResult:
    """Fine alignment of raw increments (N, 3) (rad, m/s; IMU frame) from the start attitude
    ``c_n_p0`` with the computed-covariance filter (there is no nominal attitude in a log).

    ``c_p_b`` (S, 3, 3), optional: turntable attitude at the end of each filter step, to
    report the body attitude. Samples after the last whole filter step are not used.
    """
    validate.require_float64("dtheta", dtheta)
    validate.require_float64("c_n_p0", c_n_p0)
    fcfg = cfg.filter._replace(covariance="computed")
    cfg = cfg._replace(filter=fcfg)
    k = _ratio("filter.update_hz", cfg.fs_hz, fcfg.update_hz)
    n_steps = dtheta.shape[0] // k
    dtype = c_n_p0.dtype
    c = _consts(fcfg, tuning, cfg.fs_hz, dtype)
    n = n_states(fcfg)
    ins0 = Ins(strapdown.init(c_n_p0, site), jnp.zeros(n, dtype), jnp.zeros(n, dtype))
    blocks = lambda a: a[: n_steps * k].reshape(n_steps, k, 3)  # noqa: E731
    cpb = jnp.broadcast_to(jnp.eye(3, dtype=dtype), (n_steps, 3, 3)) if c_p_b is None else c_p_b

    def step(carry, xs):
        ins, P = carry
        dth, dvb, c_pb = xs
        ins, P, nu, S = ins_filter_step(cfg, tuning, site, c, ins, P, dth, dvb)
        c_est = estimated_c_n_p(ins, c.scale)
        c_nb = c_est @ c_pb
        out = (c_est, frames.dcm_to_euler(c_nb), euler_sigma(c_nb, P[0:3, 0:3] * c.scale[0] ** 2),
               estimate_si(fcfg, ins, c.scale), sigma_si(fcfg, P, c.scale), health(P), normalized_error(S, nu),
               nu * c.scale[3:6], jnp.diag(S - c.R) * c.scale[3:6] ** 2)
        return (ins, P), out

    _, out = jax.lax.scan(step, (ins0, initial_covariance(fcfg, tuning)), (blocks(dtheta), blocks(dv), cpb))
    t = t0_s + (jnp.arange(1, n_steps + 1, dtype=dtype) * k) * c.dt
    return LogResult(t, *out)


def table_c_b_p(table_rad):
    """C_b_p from turntable angles [x, y, z] (rad): ``Rz(z) Rx(x) Ry(y)`` (outer azimuth axis,
    then the x axis, then the inner y axis; the order of the Euler convention)."""
    return frames.euler_to_dcm(table_rad)


def log_step_samples(log, update_hz) -> int:
    """Samples of ``log`` per filter step at ``update_hz``; ValueError naming both rates (and
    the nearest update rates that fit) when the update rate does not divide the log's rate."""
    from ..io import logs

    fs = round(1.0 / float(log.dt_s), 6)
    if (k := _whole_ratio(fs, update_hz)) is not None:
        return k
    below = above = None  # the update rates near it that divide fs (whole samples, at most 3 decimals)
    for n in range(1, int(fs) + 2):
        u = fs / n
        if abs(u * 1000 - round(u * 1000)) <= 1e-6 * u * 1000:
            if u > update_hz:
                above = u
            elif below is None:
                below = u
    tries = " or ".join(f"{u:g}" for u in (below, above) if u is not None)
    whole = "" if fs == round(fs) else f", more than {logs.RATE_SNAP_REL_TOL * 1e6:g} ppm from a whole number of Hz"
    raise ValueError(f"filter.update_hz: {update_hz:g} Hz does not divide the log's sample rate {fs:g} Hz "
                     f"(read from its time stamps{whole})" + (f"; update rates near it that do: {tries} Hz" if tries else ""))


def steps_per_record(update_hz, record_hz) -> int:
    """Filter steps per output record; ValueError unless ``record_hz`` is a whole fraction of ``update_hz``."""
    r = _whole_ratio(update_hz, validate.positive("record_hz", record_hz))
    if r is None:
        raise ValueError(f"record_hz: {record_hz:g} Hz is not a whole fraction of the update rate {update_hz:g} Hz "
                         "(update rate / record rate must be a whole number)")
    return r


def record_rows(n_steps, per_record) -> np.ndarray:
    """Indices of the filter steps at t0 + j / record_hz, plus the final step."""
    keep = np.arange(per_record - 1, n_steps, per_record)
    if keep.size == 0 or keep[-1] != n_steps - 1:
        keep = np.append(keep, n_steps - 1)
    return keep


def align_log(log, site, tuning: FilterTuning, cfg: RunConfig, initial_euler_rad=None, coarse_window_s=60.0) -> LogResult:
    """Align a recorded log (:class:`aligncore.logs.ImuLog`).

    Start attitude: ``initial_euler_rad`` ([pitch, roll, yaw] of the IMU at the start,
    or of the body when the log has table angles), else analytic coarse alignment over
    the first ``coarse_window_s`` seconds (the IMU must stand still there); the fine
    filter then runs over the whole record from its start. With table angles the
    reported attitude is the body's, else the IMU frame's.
    """
    import numpy as np

    dt = float(log.dt_s)
    cfg = cfg._replace(fs_hz=round(1.0 / dt, 6))
    k = log_step_samples(log, cfg.filter.update_hz)
    n_steps = log.t_s.shape[0] // k
    if n_steps < 1:
        raise ValueError(f"log: {log.t_s.shape[0]} rows are fewer than one filter step of {k} samples")
    earth.check_alignment_latitude(site)
    dtheta = jnp.asarray(log.dtheta_rad)
    dv = jnp.asarray(log.dv_mps)
    c_b_p0 = None if log.table_rad is None else table_c_b_p(jnp.asarray(log.table_rad[0]))
    if initial_euler_rad is not None:
        c0 = frames.euler_to_dcm(jnp.asarray(initial_euler_rad, dtype=dtheta.dtype))
        c_n_p0 = c0 if c_b_p0 is None else c0 @ c_b_p0
    else:
        from .coarse import coarse_c_n_p, window_samples

        w = window_samples(coarse_window_s, dt, log.t_s.shape[0])
        c_n_p0 = coarse_c_n_p(dtheta[:w], dv[:w], dt, site)
    c_p_b = None
    if log.table_rad is not None:
        ends = np.arange(1, n_steps + 1) * k - 1
        c_p_b = jnp.swapaxes(table_c_b_p(jnp.asarray(log.table_rad[ends])), -1, -2)
    return align_increments(dtheta, dv, c_n_p0, site, tuning, cfg, c_p_b, float(log.t0_s))
