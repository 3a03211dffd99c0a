"""Alignment of a recorded IMU log file: read, tune, align, summarise, write.

:func:`align_log` is what ``aligncore align`` calls; the arrays-level filter is
:func:`aligncore.filter.align_recorded`.
"""

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .. import filter as kf
from .. import units
from .._base import validate
from ..io import imu_files, json_files, log_writers, logs, output_sets
from ..io.atomic import atomic_write_text
from ..physics import earth, frames, sensor_errors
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
            local gravity, an angular rate faster than a turntable's) and the reasons the
            result is not consistent (``verdict.reasons``).
        verdict: whether the filter can stand behind the result
            (:class:`aligncore.filter.innovations.Verdict`; summary.json's ``consistent`` and
            ``consistency``).
    """

    result: kf.LogResult
    log: logs.ImuLog
    tuning: kf.FilterTuning
    auto: kf.AutoTuning | None
    rows: np.ndarray
    summary: dict
    warning: str | None
    verdict: kf.Verdict

    @property
    def consistent(self) -> bool:
        """Whether the filter can stand behind the result (no reason in ``verdict.reasons``)."""
        return self.verdict.consistent

    def save(self, out_dir) -> list:
        """Write attitude.csv, summary.json and manifest.json into ``out_dir`` as one set; returns their names."""
        out = outputs.check_out_dir(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        r, k = self.result, self.rows
        with output_sets.locked(out, wait_s=outputs.SAVE_WAIT_S), output_sets.writing(out) as written:
            log_writers.write_attitude_csv(
                out / "attitude.csv", np.asarray(r.t_s)[k], np.asarray(r.euler_rad)[k], np.asarray(r.euler_sigma_rad)[k]
            )
            atomic_write_text(out / "summary.json", json_files.dumps(self.summary, indent=2) + "\n")
            written += ["summary.json", "attitude.csv"]
        return written


def align_log(
    log,
    *,
    initial_attitude_deg=None,
    coarse_window_s: float | None = None,
    coarse_method: str = "inertial",
    imu="paper",
    site: earth.Site | tuple | None = None,
    filter: kf.FilterConfig = kf.THIRTEEN_STATE,
    tuning: str = "given",
    velocity_noise_mps: float = kf.DEFAULT_VELOCITY_NOISE_MPS,
    initial_velocity_sigma_mps: float = kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
    initial_attitude_sigma_deg=kf.PAPER_INITIAL_ATTITUDE_ERROR_DEG,
    lever_arm_m=None,
    consider: bool = True,
    gaps: str = "refuse",
    record_hz: float = 1.0,
) -> AlignedLog:
    """Align a recorded log with the computed-covariance filter.

    Args:
        log: a CSV path (``t,dtheta_x..z,dv_x..z[,table_x..z]``, see :mod:`aligncore.io.logs`)
            or an :class:`~aligncore.io.logs.ImuLog`.
        initial_attitude_deg: [pitch, roll, yaw] at the start, deg (of the body when the log has
            table angles, else of the IMU); give this or ``coarse_window_s``.
        coarse_window_s: coarse alignment over the first seconds of the log
            (:func:`aligncore.filter.coarse.coarse_align`); the fine filter then starts at the
            window's end from the coarse attitude, with the coarse covariance as P0.
        coarse_method: "inertial" (the IMU may turn or sway; the default) or "triad" (a still IMU:
            about three times less heading noise there, wrong once it turns).
        imu: the IMU spec the filter believes (preset name, TOML path or ImuSpec).
        site: the site: an earth.Site or (latitude deg, longitude deg, height m) (default the paper's).
        filter: the filter's structure (its covariance mode is always "computed" here).
        tuning: "given" (``velocity_noise_mps``) or "auto" (estimated from the innovations).
        velocity_noise_mps: velocity measurement sigma per update, m/s.
        initial_velocity_sigma_mps: P0 of the velocity error, m/s.
        initial_attitude_sigma_deg: P0 sigma (3,) deg of the attitude error (E, N, U) of a given
            start (a coarse start brings its own).
        lever_arm_m: the IMU's position (3,) m (body = IMU frame: a log without table angles)
            from the earth-fixed centre a swaying base turns about; the coarse stage and the
            zero-velocity measurement take its velocity out (needs ``filter.specific_force =
            "measured"``). None (default): the IMU sits at the centre.
        consider: every sigma covers the error terms of the IMU spec that the filter does not
            estimate (a Schmidt consider covariance, :func:`aligncore.filter.align_recorded`; the estimate
            is the same). Measured on aligncore's rotation-scheme log of the paper's IMU (600 s): the
            13-state level sigma 0.15" without it against errors of 2" (the gyro misalignments), 2.0"
            with it; the heading sigma 23.7" and 23.7"; 2.7x the time (three-position: 1.9 s
            against 0.7 s). Off, or a spec with no such term: the filter's own covariance.
        gaps: a timing fault in the stamps: "refuse" it or align only the "first-segment".
        record_hz: rows of attitude.csv per second (a whole fraction of the update rate).

    Returns:
        The :class:`AlignedLog` (nothing is written until :meth:`AlignedLog.save`). Its
        times (attitude.csv's t) keep the log's time base: ``t0_s`` plus whole filter steps,
        epoch times for an epoch-stamped log. Its ``consistent`` is False when the filter
        cannot stand behind the result (:func:`aligncore.filter.innovations.assess`); the
        result is returned all the same, with the reasons.

    Raises:
        ValueError: a bad option; a log the reader refuses (:func:`aligncore.io.logs.read_imu_csv`),
            or one no still base records (:func:`aligncore.filter.still_base.still_base_check`: a sample
            beyond a sensor's range, a mean specific force more than 50 % off local gravity,
            no gyro data in the coarse window), each naming the file, the column and the line;
            or what :func:`aligncore.filter.align_recorded` refuses.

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
    site = earth.check_alignment_latitude(earth.as_site(site))
    fcfg = filter._replace(covariance="computed")
    per_record = kf.recorded.steps_per_record(fcfg.update_hz, record_hz)
    source = "ImuLog" if isinstance(log, logs.ImuLog) else str(log)
    if not isinstance(log, logs.ImuLog):
        log = logs.read_imu_csv(log, gaps=gaps)
    tun = kf.make_tuning(
        spec,
        initial_attitude_sigma_deg=initial_attitude_sigma_deg,
        velocity_noise_mps=velocity_noise_mps,
        initial_velocity_sigma_mps=initial_velocity_sigma_mps,
        lever_arm_m=lever_arm_m,
    )
    validate.one_of("coarse_method", coarse_method, kf.coarse.COARSE_METHODS)
    cfg = kf.RunConfig(filter=fcfg)
    init = (
        None if initial_attitude_deg is None else np.radians(validate.attitude_deg("initial_attitude_deg", initial_attitude_deg))
    )
    window = kf.DEFAULT_COARSE_WINDOW_S if coarse_window_s is None else coarse_window_s
    # the log's content, after the rates (a configuration error first); kf.align_recorded refuses a log shorter than one step
    coarse_samples = None if init is not None else kf.coarse.window_samples(window, float(log.dt_s), log.t_s.shape[0])
    if log.t_s.shape[0] >= kf.recorded.log_step_samples(log, fcfg.update_hz):
        still = kf.still_base.still_base_check(log, float(earth.gravity(site.lat_rad, site.height_m)), coarse_samples)
    auto = None
    unestimated = kf.states.unestimated_terms(fcfg, tun.spec)
    if not isinstance(consider, bool):
        raise ValueError(f"consider: expected True or False, got {consider!r}")
    covered = consider and bool(unestimated)
    if tuning == "auto":
        res, tun, auto = kf.align_recorded_auto(
            log, site, tun, cfg, initial_euler_rad=init, coarse_window_s=window, coarse_method=coarse_method, consider=covered
        )
    else:
        res = kf.align_recorded(
            log, site, tun, cfg, initial_euler_rad=init, coarse_window_s=window, coarse_method=coarse_method, consider=covered
        )
    verdict = kf.assess(res.nis, res.innovation_mps, res.t_s, kf.auto_tuning.AUTO_TUNING_SETTLE_S, res.passes, auto)
    mean_nis = verdict.mean_nis
    warning = "; ".join([*still.warnings, *verdict.reasons]) or None
    rows = kf.recorded.record_rows(len(res.t_s), per_record)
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
        "fine_start_s": 0.0 if coarse_samples is None else coarse_samples * float(log.dt_s),
        "coarse": None
        if res.coarse is None
        else coarse_summary(
            res.coarse, tun.spec, site, coarse_method, None if log.table_rad is None else log.table_rad[coarse_samples - 1]
        ),
        "passes": passes_summary(res.passes),
        "consistent": verdict.consistent,
        "consistency": {
            "reasons": verdict.reasons,
            "likely_cause": verdict.cause,
            "mean_nis_after_settling": mean_nis,
            "nis_band_99_9": list(verdict.nis_band),
            "effective_updates": verdict.effective_updates,
            "note": "consistent: the NIS after the settling time is not above its 99.9 % band, the passes "
            "converged and the automatic tuning (if any) converged without absorbing a start error; "
            "a NIS below the band means a conservative sigma",
        },
        "timing": timing,
        "still_base": still.summary,
        "filter": {
            "states": kf.state_names(fcfg),
            "update_hz": fcfg.update_hz,
            "closed_loop": fcfg.closed_loop,
            "specific_force": fcfg.specific_force,
            "lever_arm_m": None if tun.lever_arm_m is None else np.asarray(tun.lever_arm_m).tolist(),
            "unestimated_terms": unestimated,
            "sigma_covers_unestimated": covered or not unestimated,
            "unestimated_note": "error terms of the IMU spec that this filter does not estimate; with consider (the "
            "default) every sigma covers them through a Schmidt consider covariance, else it does not",
            "velocity_noise_mps": np.asarray(tun.velocity_noise_mps).tolist(),
            "initial_velocity_sigma_mps": np.asarray(tun.initial_velocity_sigma_mps).tolist(),
        },
        "covariance_health": consistency.health_report(res.health),
        "nis": {
            "mean": float(np.mean(np.asarray(res.nis))),
            "mean_after_settling": mean_nis,
            "settling_s": kf.auto_tuning.AUTO_TUNING_SETTLE_S,
            "consistent_mean": 3.0,
            "note": "mean over the updates; above its band: the IMU spec or the velocity noise is too optimistic for this log",
        },
        "tuning": {"mode": tuning}
        if auto is None
        else {
            "mode": "auto",
            "velocity_noise_mps_per_pass": auto.velocity_noise_mps,
            "mean_nis_per_pass": auto.mean_nis,
            "converged": auto.converged,
            "method": "innovation covariance matching over the updates after the settling time",
        },
    }
    return AlignedLog(res, log, tun, auto, rows, summary, warning, verdict)


def _euler_deg(c):
    return dict(zip(("pitch_deg", "roll_deg", "yaw_deg"), np.degrees(np.asarray(frames.dcm_to_euler(c))).tolist()))


def coarse_summary(coarse: kf.CoarseAlignment, spec, site, method: str, table_rad=None) -> dict:
    """summary.json's ``coarse``: the coarse attitude at the window's end, its sigma and its error terms (arcsec)."""
    c_n_p = jnp.asarray(coarse.c_n_p)
    c = c_n_p if table_rad is None else c_n_p @ jnp.swapaxes(kf.recorded.table_c_b_p(jnp.asarray(table_rad)), -1, -2)
    sig = np.asarray(kf.recorded.euler_sigma(c, coarse.cov_phi_rad2))
    level, heading = kf.coarse.noise_limit_rad(spec, site, float(coarse.window_s))
    terms = kf.coarse.term_covariances(coarse, spec)
    arcsec = lambda x: [float(units.rad_to_arcsec(v)) for v in np.asarray(x)]  # noqa: E731
    return {
        "method": method,
        "window_s": float(coarse.window_s),
        "attitude_at_window_end": _euler_deg(c),
        "sigma_arcsec": dict(zip(("pitch", "roll", "yaw"), arcsec(sig))),
        "phi_sigma_arcsec": arcsec(np.sqrt(np.diag(np.asarray(coarse.cov_phi_rad2)))),
        "terms_phi_sigma_arcsec": {k: arcsec(np.sqrt(np.clip(np.diag(np.asarray(v)), 0.0, None))) for k, v in terms.items()},
        "still_noise_limit_arcsec": {"level": float(units.rad_to_arcsec(level)), "heading": float(units.rad_to_arcsec(heading))},
        "note": "phi: E, N, U attitude error at the window's end; terms: each error term's share of its sigma; the fine "
        "filter starts there with this covariance (and its correlation with the sensor states) as P0",
    }


def passes_summary(passes) -> dict | None:
    """summary.json's ``passes``: each pass's correction of its start (deg, E N U) and whether they converged."""
    if passes is None:
        return None
    return {
        "count": len(passes.corrections_rad),
        "converged": passes.converged,
        "start_corrections_deg": [np.degrees(np.asarray(c)).tolist() for c in passes.corrections_rad],
        "tolerance_deg": float(np.degrees(passes.tolerance_rad)),
        "note": "each pass after the first starts from the start attitude the previous one implies (carried back "
        "through the gyros); converged: the last correction is within the tolerance on every axis",
    }
