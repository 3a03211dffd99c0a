"""Alignment of a recorded IMU log file: read, tune, align, summarise, write.

:func:`align_log` is what ``aligncore align`` calls; the arrays-level filter is
:func:`aligncore.filter.align_log`.
"""

from typing import NamedTuple

import numpy as np

from .. import filter as kf
from .. import units, validate
from ..io import imu_files, json_files, log_writers, logs, output_sets
from ..io.atomic import atomic_write_text
from ..physics import earth, sensor_errors
from . import consistency, outputs

TUNING_MODES = ("given", "auto")


class AlignedLog(NamedTuple):
    """An aligned log (:func:`align_log`).

    Attributes:
        result: the filter's output per update (:class:`aligncore.filter.LogResult`).
        log: the log as read.
        tuning: the tuning of the (last) pass.
        auto: what the automatic tuning did (:class:`aligncore.filter.AutoTuning`), or None.
        rows: indices of the updates written to attitude.csv (``record_hz`` plus the last one).
        summary: summary.json's content.
        warning: the warnings in one line ("; " between them), or None: the still-base ones
            (summary.json's ``still_base.warnings``: mean specific force more than 1 % off
            local gravity, an angular rate faster than a turntable's) and the consistency
            one (``nis.warning``: mean NIS far from 3).
    """

    result: kf.LogResult
    log: logs.ImuLog
    tuning: kf.FilterTuning
    auto: kf.AutoTuning | None
    rows: np.ndarray
    summary: dict
    warning: str | None

    def save(self, out_dir) -> list:
        """Write attitude.csv, summary.json and manifest.json into ``out_dir`` as one set; returns their names."""
        out = outputs.check_out_dir(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        r, k = self.result, self.rows
        with output_sets.locked(out, wait_s=outputs.SAVE_WAIT_S), output_sets.writing(out) as written:
            log_writers.write_attitude_csv(out / "attitude.csv", np.asarray(r.t_s)[k], np.asarray(r.euler_rad)[k],
                                           np.asarray(r.euler_sigma_rad)[k])
            atomic_write_text(out / "summary.json", json_files.dumps(self.summary, indent=2) + "\n")
            written += ["summary.json", "attitude.csv"]
        return written


def align_log(log, *, initial_attitude_deg=None, coarse_window_s: float | None = None, imu="paper",
              site: earth.Site | None = None, filter: kf.FilterConfig = kf.THIRTEEN_STATE, tuning: str = "given",
              velocity_noise_mps: float = kf.DEFAULT_VELOCITY_NOISE_MPS,
              initial_velocity_sigma_mps: float = kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
              gaps: str = "refuse", record_hz: float = 1.0) -> AlignedLog:
    """Align a recorded log with the computed-covariance filter.

    Args:
        log: a CSV path (``t,dtheta_x..z,dv_x..z[,table_x..z]``, see :mod:`aligncore.io.logs`)
            or an :class:`~aligncore.io.logs.ImuLog`.
        initial_attitude_deg: [pitch, roll, yaw] at the start, deg (of the body when the log has
            table angles, else of the IMU); give this or ``coarse_window_s``.
        coarse_window_s: analytic coarse alignment over the first seconds of the log (the IMU
            must stand still there).
        imu: the IMU spec the filter believes (preset name, TOML path or ImuSpec).
        site: the site (default the paper's).
        filter: the filter's structure (its covariance mode is always "computed" here).
        tuning: "given" (``velocity_noise_mps``) or "auto" (estimated from the innovations).
        velocity_noise_mps: velocity measurement sigma per update, m/s.
        initial_velocity_sigma_mps: P0 of the velocity error, m/s.
        gaps: a timing fault in the stamps: "refuse" it or align only the "first-segment".
        record_hz: rows of attitude.csv per second (a whole fraction of the update rate).

    Returns:
        The :class:`AlignedLog` (nothing is written until :meth:`AlignedLog.save`). Its
        times (attitude.csv's t) keep the log's time base: ``t0_s`` plus whole filter steps,
        epoch times for an epoch-stamped log.

    Raises:
        ValueError: a bad option; a log the reader refuses (:func:`aligncore.io.logs.read_imu_csv`),
        or one no still base records (:func:`aligncore.io.logs.still_base_check`: a sample
        beyond a sensor's range, a mean specific force more than 50 % off local gravity,
        no gyro data in the coarse window), each naming the file, the column and the line;
        or what :func:`aligncore.filter.align_log` refuses.

    Example:
        A simulated 60 s two-position log of the paper IMU (100 Hz), aligned from a known start:

        >>> import os, tempfile
        >>> import jax
        >>> import numpy as np
        >>> import aligncore as ac
        >>> ac.enable_x64()
        >>> setup = ac.make_setup(ac.load_scheme("two-position", 60.0), ac.load_imu("paper"))
        >>> dtheta, dv = ac.filter.measurements(setup, jax.random.PRNGKey(0), ac.RunConfig(time_s=60.0, noise="per-sample"))
        >>> with tempfile.TemporaryDirectory() as d:
        ...     path = os.path.join(d, "log.csv")
        ...     ac.write_imu_csv(path, np.arange(1, 6001) / 100.0, dtheta, dv)
        ...     aligned = ac.align_log(path, initial_attitude_deg=(0.0, 0.0, 0.0))
        >>> aligned.summary["rows"], aligned.summary["frame"], len(aligned.rows)
        (6000, 'imu', 60)
        >>> round(aligned.summary["final"]["yaw_deg"])  # the IMU turned 180 deg
        180
    """
    if (initial_attitude_deg is None) == (coarse_window_s is None):
        raise ValueError("initial-attitude: give exactly one of initial_attitude_deg (pitch, roll, yaw) or coarse_window_s")
    validate.one_of("tuning", tuning, TUNING_MODES)
    spec = imu_files.resolve(imu) if isinstance(imu, str) else imu
    if not isinstance(spec, sensor_errors.ImuSpec):
        raise ValueError(f"imu: expected a preset name, a TOML path or an ImuSpec, got {imu!r}")
    site = earth.check_alignment_latitude(earth.site() if site is None else site)
    fcfg = filter._replace(covariance="computed")
    per_record = kf.steps_per_record(fcfg.update_hz, record_hz)
    source = "ImuLog" if isinstance(log, logs.ImuLog) else str(log)
    if not isinstance(log, logs.ImuLog):
        log = logs.read_imu_csv(log, gaps=gaps)
    tun = kf.make_tuning(spec, velocity_noise_mps=velocity_noise_mps, initial_velocity_sigma_mps=initial_velocity_sigma_mps)
    cfg = kf.RunConfig(filter=fcfg)
    init = None if initial_attitude_deg is None else np.radians(validate.attitude_deg("initial_attitude_deg", initial_attitude_deg))
    window = kf.DEFAULT_COARSE_WINDOW_S if coarse_window_s is None else coarse_window_s
    # the log's content, after the rates (a configuration error first); kf.align_log refuses a log shorter than one step
    if log.t_s.shape[0] >= kf.log_step_samples(log, fcfg.update_hz):
        coarse = None if init is not None else kf.window_samples(window, float(log.dt_s), log.t_s.shape[0])
        still = logs.still_base_check(log, float(earth.gravity(site.lat_rad, site.height_m)), coarse)
    auto = None
    if tuning == "auto":
        res, tun, auto = kf.align_log_auto(log, site, tun, cfg, initial_euler_rad=init, coarse_window_s=window)
    else:
        res = kf.align_log(log, site, tun, cfg, initial_euler_rad=init, coarse_window_s=window)
    mean_nis, nis_warning = kf.nis_warning(res, tun)
    warning = "; ".join([*still.warnings, *([nis_warning] if nis_warning else [])]) or None
    rows = kf.record_rows(len(res.t_s), per_record)
    eul, sig = np.asarray(res.euler_rad), np.asarray(res.euler_sigma_rad)
    timing = logs.timing_summary(log)
    timing.update(gaps_mode=gaps, record_hz=record_hz, attitude_rows=int(rows.size))
    summary = {
        "log": source,
        "rows": int(len(log.t_s)),
        "frame": "body" if log.table_rad is not None else "imu",
        "final": {a: float(np.degrees(eul[-1, i])) for i, a in enumerate(("pitch_deg", "roll_deg", "yaw_deg"))},
        "final_sigma_arcsec": {a: float(units.rad_to_arcsec(sig[-1, i])) for i, a in enumerate(("pitch", "roll", "yaw"))},
        "start": "coarse" if init is None else "given",
        "timing": timing,
        "still_base": still.summary,
        "filter": {"states": kf.state_names(fcfg), "update_hz": fcfg.update_hz, "closed_loop": fcfg.closed_loop,
                   "specific_force": fcfg.specific_force,
                   "velocity_noise_mps": np.asarray(tun.velocity_noise_mps).tolist(),
                   "initial_velocity_sigma_mps": np.asarray(tun.initial_velocity_sigma_mps).tolist()},
        "covariance_health": consistency.health_report(res.health),
        "nis": {"mean": float(np.mean(np.asarray(res.nis))), "mean_after_settling": mean_nis,
                "settling_s": kf.AUTO_TUNING_SETTLE_S, "consistent_mean": 3.0, "warning": nis_warning,
                "note": "mean over the updates; well above 3: the IMU spec or the velocity noise is too optimistic for this log"},
        "tuning": {"mode": tuning} if auto is None else {
            "mode": "auto", "velocity_noise_mps_per_pass": auto.velocity_noise_mps, "mean_nis_per_pass": auto.mean_nis,
            "converged": auto.converged, "method": "innovation covariance matching over the updates after the settling time"},
    }
    return AlignedLog(res, log, tun, auto, rows, summary, warning)
