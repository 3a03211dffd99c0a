"""Fine alignment of recorded increments and IMU logs with the computed-covariance filter.

A log has no nominal attitude, so the filter propagates its own P with F from its
computed attitude and compensated increments (:func:`align_increments`).
:func:`align_recorded` adds the start attitude (given, or a coarse alignment over a window
at its start) and the turntable angles of a log; results come one row per filter step
(:func:`record_rows` picks the rows of a record rate).
"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._base import validate
from ..io import log_timing
from ..physics import earth, frames, strapdown
from . import coarse as coarse_mod
from .coarse import DEFAULT_COARSE_WINDOW_S, CoarseAlignment
from .config import FilterTuning, RunConfig, _ratio, _whole_ratio, check_lever_arm
from .ins import Ins, consider_config, consider_index, estimate_si, estimated_c_n_p, ins_filter_step, sigma_si, step_constants
from .kalman import Health, health, normalized_error_fused
from .model import compensation
from .states import initial_covariance, n_states


class LogResult(NamedTuple):
    """Alignment of recorded increments, one row per filter step (S steps).

    Attributes:
        t_s: time (S,) of each step's end, s.
        c_n_p: estimated IMU attitude (S, 3, 3).
        euler_rad: pitch, roll, yaw (S, 3) of the estimated IMU (or body, with table
            angles) attitude, rad.
        euler_sigma_rad: their filter sigma (S, 3), rad.
        estimate: estimate (S, n) of every state, SI.
        sigma: filter sigma (S, n) of every state, SI.
        health: :class:`Health` of P, (S,) each.
        nis: normalised innovation squared (S,) of each update (3 dof: averages 3 when the
            filter's model fits the log; much larger means the IMU spec or R is too optimistic).
        innovation_mps: each update's velocity innovation (S, 3), m/s.
        predicted_var_mps2: its variance (S, 3) predicted from the state alone
            (diag H P- H^T, R excluded), (m/s)^2.
        coarse: the coarse alignment the filter started from (:class:`~aligncore.filter.coarse.CoarseAlignment`),
            or None for a given start.
        passes: the filter's passes over the log (:class:`StartPasses`), or None.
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
    coarse: CoarseAlignment | None = None
    passes: "StartPasses | None" = None


class StartPasses(NamedTuple):
    """The passes of :func:`align_recorded` over a log, each from the start attitude the previous one implies.

    Attributes:
        corrections_rad: per pass, the rotation vector (3,) rad (E N U) from the pass's start
            attitude to the start attitude its result implies (:func:`aligncore.filter.coarse.carried_back`).
        converged: the last pass's correction is below ``tolerance_rad`` on every axis, so its
            answer is that of a start within the filter's linear range.
        tolerance_rad: the largest correction, rad, at which a pass is taken as final.
    """

    corrections_rad: list
    converged: bool
    tolerance_rad: float


#: A pass of the fine filter is final when the start its result implies is within this of its own
#: start on every axis, deg: its answer is then that of a start inside the linear range. Measured
#: (13-state, 10 Hz, 300 s three-position and rotation logs of the paper's IMU): a 0.5 deg start
#: error moves the final attitude by at most 0.005 sigma from a 0.001 deg start's, 1 deg by 0.011
#: (``python benchmarks/start_linearity.py``).
START_TOLERANCE_DEG = 0.5
#: Most passes of the fine filter over a log (each from the start the previous one implies).
MAX_START_PASSES = 4


def euler_sigma(c_n_b, P_phi):
    """The sigma (3,) rad of [pitch, roll, yaw] at attitude ``c_n_b`` (3, 3).

    ``P_phi`` (3, 3) rad^2 is the attitude-error covariance.
    """
    J = jax.jacfwd(lambda phi: frames.dcm_to_euler(frames.apply_attitude_error(c_n_b, phi)))(jnp.zeros(3, c_n_b.dtype))
    return jnp.sqrt(jnp.clip(jnp.diag(J @ P_phi @ J.T), 0.0))


@partial(jax.jit, static_argnames=("cfg",))
def align_increments(
    dtheta, dv, c_n_p0, site, tuning: FilterTuning, cfg: RunConfig, c_p_b=None, t0_s=0.0, P0=None, P0_consider=None
) -> LogResult:
    """Fine alignment of raw increments with the computed-covariance filter.

    Args:
        dtheta: raw angle increments (N, 3), rad, IMU frame; float64.
        dv: raw velocity increments (N, 3), m/s, IMU frame.
        c_n_p0: start attitude C_n_p (3, 3); float64.
        site: the still base.
        tuning: the filter's beliefs.
        cfg: the run's settings (static; its ``fs_hz`` is the log's rate, its covariance
            mode is ignored: there is no nominal attitude in a log).
        c_p_b: turntable attitude (S, 3, 3) at the end of each filter step, to report the
            body attitude (default: the IMU's).
        t0_s: start time of the increments, s.
        P0: the filter's initial covariance (n, n), scaled units (default
            :func:`aligncore.filter.states.initial_covariance` of ``tuning``; a coarse start's is
            :func:`aligncore.filter.coarse.initial_covariance`).
        P0_consider: with it, the Schmidt consider covariance (m, m), scaled, of
            :func:`aligncore.filter.ins.consider_config` is carried too and gives every reported
            sigma, the NIS and the predicted innovation variance: they then cover the error terms
            of ``tuning.spec`` that the filter does not estimate (the estimate is unchanged).

    Returns:
        :class:`LogResult`, one row per whole filter step (later samples are not used).
    """
    validate.require_float64("dtheta", dtheta)
    validate.require_float64("c_n_p0", c_n_p0)
    fcfg = cfg.filter._replace(covariance="computed")
    cfg = cfg._replace(filter=fcfg)
    k = _ratio("filter.update_hz", cfg.fs_hz, fcfg.update_hz)
    n_steps = dtheta.shape[0] // k
    dtype = c_n_p0.dtype
    c = step_constants(fcfg, tuning, cfg.fs_hz, dtype)
    n = n_states(fcfg)
    ins0 = Ins(strapdown.init(c_n_p0, site), jnp.zeros(n, dtype), jnp.zeros(n, dtype))
    blocks = lambda a: a[: n_steps * k].reshape(n_steps, k, 3)  # noqa: E731
    cpb = jnp.broadcast_to(jnp.eye(3, dtype=dtype), (n_steps, 3, 3)) if c_p_b is None else c_p_b

    idx = consider_index(fcfg)

    def step(carry, xs):
        ins, P = carry
        dth, dvb, c_pb = xs
        ins, P, nu, S = ins_filter_step(cfg, tuning, site, c, ins, P, dth, dvb)
        c_est = estimated_c_n_p(ins, c.scale)
        c_nb = c_est @ c_pb
        P_own = P if P0_consider is None else P[0]
        P_rep = P_own if P0_consider is None else P[1][np.ix_(idx, idx)]  # what the sigmas cover
        # P is the pair (P, P_consider) only with P0_consider; S is set, as every step here is computed
        out = (
            c_est,
            frames.dcm_to_euler(c_nb),
            euler_sigma(c_nb, P_rep[0:3, 0:3] * c.scale[0] ** 2),  # pyright: ignore[reportArgumentType, reportCallIssue]
            estimate_si(ins, c.scale),
            sigma_si(P_rep, c.scale),  # pyright: ignore[reportArgumentType]
            health(P_own),  # pyright: ignore[reportArgumentType]
            normalized_error_fused(S, nu),  # pyright: ignore[reportArgumentType]
            nu * c.scale[3:6],
            jnp.diag(S - c.R) * c.scale[3:6] ** 2,  # pyright: ignore[reportOptionalOperand]
        )
        return (ins, P), out

    P0 = initial_covariance(fcfg, tuning) if P0 is None else P0
    _, out = jax.lax.scan(step, (ins0, P0 if P0_consider is None else (P0, P0_consider)), (blocks(dtheta), blocks(dv), cpb))
    t = t0_s + (jnp.arange(1, n_steps + 1, dtype=dtype) * k) * c.dt
    return LogResult(t, *out)


def table_c_b_p(table_rad):
    """C_b_p (..., 3, 3) from turntable angles [x, y, z] (..., 3) rad.

    ``Rz(z) Rx(x) Ry(y)``: outer azimuth axis, then the x axis, then the inner y axis (the
    order of the Euler convention).
    """
    return frames.euler_to_dcm(table_rad)


def log_step_samples(log, update_hz) -> int:
    """Samples of ``log`` per filter step at ``update_hz`` Hz.

    Raises:
        ValueError: naming both rates (and the nearest update rates that fit) when the
            update rate does not divide the log's rate.
    """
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
    whole = "" if fs == round(fs) else f", more than {log_timing.RATE_SNAP_REL_TOL * 1e6:g} ppm from a whole number of Hz"
    raise ValueError(
        f"filter.update_hz: {update_hz:g} Hz does not divide the log's sample rate {fs:g} Hz "
        f"(read from its time stamps{whole})" + (f"; update rates near it that do: {tries} Hz" if tries else "")
    )


def steps_per_record(update_hz, record_hz) -> int:
    """Filter steps per output record.

    Raises:
        ValueError: ``record_hz`` is not a whole fraction of ``update_hz``.
    """
    r = _whole_ratio(update_hz, validate.positive("record_hz", record_hz))
    if r is None:
        raise ValueError(
            f"record_hz: {record_hz:g} Hz is not a whole fraction of the update rate {update_hz:g} Hz "
            "(update rate / record rate must be a whole number)"
        )
    return r


def record_rows(n_steps, per_record) -> np.ndarray:
    """Indices of the rows (filter steps) to report: every ``per_record``-th of ``n_steps``, plus the final one."""
    keep = np.arange(per_record - 1, n_steps, per_record)
    if keep.size == 0 or keep[-1] != n_steps - 1:
        keep = np.append(keep, n_steps - 1)
    return keep


@partial(jax.jit, static_argnames=("fcfg",))
def carried_back_start(fcfg, estimate_si, c_n_p_end, dtheta, dt_s, site):
    """The start attitude C_n_p (3, 3) that a pass's end implies (:func:`aligncore.filter.coarse.carried_back`).

    Its raw angle increments ``dtheta`` (N, 3) rad are corrected by the pass's sensor estimates
    ``estimate_si`` (n,) SI one sample at a time inside the scan: a 10-hour 200 Hz log's corrected
    copy would be 173 MB.
    """
    return coarse_mod.carried_back(c_n_p_end, dtheta, dt_s, site, compensation(fcfg, estimate_si))


def align_recorded(
    log,
    site,
    tuning: FilterTuning,
    cfg: RunConfig,
    initial_euler_rad=None,
    coarse_window_s=DEFAULT_COARSE_WINDOW_S,
    coarse_method: str = "inertial",
    max_passes: int = MAX_START_PASSES,
    consider: bool = False,
) -> LogResult:
    """Align a recorded log: start attitude, then the fine filter, in passes until the start is inside its range.

    Args:
        log: the log (:class:`aligncore.io.logs.ImuLog`); its rate sets ``cfg.fs_hz``.
        site: where it was recorded (earth-fixed).
        tuning: the filter's beliefs (its P0 of the attitude serves a given start).
        cfg: the run's settings (its ``filter`` and ``strapdown_cfg``).
        initial_euler_rad: [pitch, roll, yaw] rad of the IMU at the start (of the body when
            the log has table angles); default: coarse alignment over the first
            ``coarse_window_s`` seconds (:func:`aligncore.filter.coarse.coarse_align`), after
            which the fine filter starts from the coarse attitude, with the coarse stage's
            covariance (and its correlation with the sensor states) as P0.
        coarse_window_s: length of the coarse window, s.
        coarse_method: "inertial" (any angular motion of the IMU) or "triad" (a still IMU).
        max_passes: most passes of the fine filter. Each pass after the first starts at the start
            attitude the previous pass implies (carried back through the gyros,
            :func:`aligncore.filter.coarse.carried_back`), with the same P0; passes stop once that
            start is within :data:`START_TOLERANCE_DEG` of the pass's own. (A later pass's start
            comes from the log itself, so its P0 counts some of the log twice; the weight of that
            is (final sigma / P0 sigma)^2, 5e-5 for a 25" heading from a 1 deg P0. A coarse start
            is within the tolerance, so it takes one pass.)
        consider: carry the Schmidt consider covariance (:func:`align_increments`'s
            ``P0_consider``), so that every sigma covers the spec's error terms the filter does not
            estimate.

    Returns:
        :class:`LogResult` of the last pass, one row per filter step from the start (the
        coarse window's end, or the log's first sample); with table angles the reported
        attitude is the body's, else the IMU frame's. Its ``passes`` says whether the start
        was inside the filter's range (``converged``).

    Raises:
        ValueError: the update rate does not divide the log's, the log is shorter than one
            filter step after the start, the site is too close to a pole, or the coarse window is
            not inside it.

    Example:
        >>> import jax, numpy as np, aligncore
        >>> aligncore.enable_x64()
        >>> from aligncore import filter as kf
        >>> from aligncore.io.logs import ImuLog
        >>> from aligncore.physics import scheme, sensor_errors
        >>> setup = kf.make_setup(scheme.preset("static", 60.0), sensor_errors.preset("paper"))
        >>> cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed"), time_s=60.0, noise="per-sample")
        >>> dth, dv = kf.measurements(setup, jax.random.PRNGKey(0), cfg)   # a simulated log
        >>> log = ImuLog(np.arange(1, 6001) / 100.0, np.asarray(dth), np.asarray(dv), None, 0.01, 0.0)
        >>> res = kf.align_recorded(log, setup.truth.site, setup.tuning, cfg, coarse_window_s=30.0)
        >>> res.euler_rad.shape                                          # 300 filter steps after the window
        (300, 3)
        >>> bool(res.euler_sigma_rad[-1, 2] < res.euler_sigma_rad[0, 2]), res.passes.converged
        (True, True)
    """
    dt = float(log.dt_s)
    cfg = cfg._replace(fs_hz=round(1.0 / dt, 6))
    k = log_step_samples(log, cfg.filter.update_hz)
    n_rows = log.t_s.shape[0]
    if n_rows // k < 1:
        raise ValueError(f"log: {n_rows} rows are fewer than one filter step of {k} samples")
    earth.check_alignment_latitude(site)
    validate.one_of("coarse_method", coarse_method, coarse_mod.COARSE_METHODS)
    # host views: only the rows each stage uses become device arrays, once (a 10-hour 200 Hz log holds 7.2 M rows)
    dtheta, dv = np.asarray(log.dtheta_rad), np.asarray(log.dv_mps)
    table = None if log.table_rad is None else np.asarray(log.table_rad)
    coarse, P0 = None, None
    if tuning.lever_arm_m is not None and table is not None:
        raise ValueError(
            "filter.lever_arm_m: a log with table angles and a lever arm is not supported (the IMU frame "
            "turns against the body; give the lever arm of a log without table columns)"
        )
    check_lever_arm(tuning, cfg.filter)
    if initial_euler_rad is not None:
        start = 0
        c0 = frames.euler_to_dcm(jnp.asarray(initial_euler_rad, dtype=dtheta.dtype))
        c_n_p0 = c0 if table is None else c0 @ table_c_b_p(jnp.asarray(table[0]))
    else:
        start = coarse_mod.window_samples(coarse_window_s, dt, n_rows)
        if (n_rows - start) // k < 1:
            raise ValueError(
                f"coarse_window_s: the log has {n_rows - start} rows after the coarse window of "
                f"{start * dt:g} s, fewer than one filter step of {k} samples"
            )
        coarse = coarse_mod.coarse_align(
            jnp.asarray(dtheta[:start]),
            jnp.asarray(dv[:start]),
            dt,
            site,
            tuning.spec,
            coarse_method,
            lever_arm_m=tuning.lever_arm_m,
        )
        c_n_p0 = coarse.c_n_p
        P0 = coarse_mod.initial_covariance(cfg.filter, tuning, coarse)
    P0_consider = None
    if consider:  # its block of the filter's own states is the filter's P0 (the same tuning, the same coarse stage)
        ccfg = consider_config(cfg.filter)
        P0_consider = initial_covariance(ccfg, tuning) if coarse is None else coarse_mod.initial_covariance(ccfg, tuning, coarse)
    n_steps = (n_rows - start) // k
    # the whole steps after the window; device_put shares a reader's aligned rows (io.logs.SHARED_ALIGNMENT_BYTES), else copies
    dth, dvs = (jax.device_put(a[start : start + n_steps * k]) for a in (dtheta, dv))
    c_p_b = None
    if table is not None:
        ends = start + np.arange(1, n_steps + 1) * k - 1
        c_p_b = jnp.swapaxes(table_c_b_p(jnp.asarray(table[ends])), -1, -2)
    t0 = float(log.t0_s) + start * dt
    tol = float(np.radians(START_TOLERANCE_DEG))
    corrections = []
    if not validate.is_whole(max_passes) or max_passes < 1:
        raise ValueError(f"max_passes: must be a whole number >= 1, got {max_passes!r}")
    for _ in range(max_passes):
        res = align_increments(dth, dvs, c_n_p0, site, tuning, cfg, c_p_b, t0, P0, P0_consider)
        c_back = carried_back_start(cfg.filter, res.estimate[-1], res.c_n_p[-1], dth, dt, site)
        corr = np.asarray(frames.dcm_to_rotvec(c_back @ c_n_p0.T))
        corrections.append(corr)
        if np.all(np.abs(corr) < tol):
            break
        c_n_p0 = c_back
    return res._replace(coarse=coarse, passes=StartPasses(corrections, bool(np.all(np.abs(corrections[-1]) < tol)), tol))
