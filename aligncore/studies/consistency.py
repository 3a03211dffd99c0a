"""Filter consistency: is the filter's own covariance the size of its real errors?

The Monte Carlo averages, at each record, the normalised estimation error squared
(NEES, ``e^T P^-1 e``) and innovation squared (NIS, ``nu^T S^-1 nu``) over N runs. If the
filter's model is the truth's, N times that average is chi-square with N*dof degrees of
freedom, so at any one record it lies in :func:`chi2_band` with probability 95 %. Above the
band the filter is optimistic (its sigma is too small for its errors), below it is pessimistic.

The records of one run are strongly correlated (an attitude error lasts tens of seconds), so
the fraction of records inside the band is a description, not a test: a consistent filter
with 1,000 runs can have 80 % of its 300 records inside one band. :func:`window_scores` tests
the mean over windows of records with the spread of the independent runs themselves.
"""

import numpy as np

from .. import filter as kf
from ..physics import sensor_errors
from . import statistics

NEES_LABELS = ("attitude NEES", "full-state NEES", "NIS")


def chi2_band(dof: int, n_runs: int, prob: float = 0.95):
    """(lo, hi) of the mean of ``n_runs`` chi-square(dof) values, two-sided ``prob``."""
    if not 0.0 < prob < 1.0:
        raise ValueError(f"prob: must be in (0, 1), got {prob!r}")
    from statistics import NormalDist

    z = NormalDist().inv_cdf(0.5 + 0.5 * prob)
    k = dof * n_runs
    return statistics.chi2_quantile(k, -z) / n_runs, statistics.chi2_quantile(k, z) / n_runs


def dofs(n_states: int):
    """Degrees of freedom of the three normalised errors of a record (see :class:`aligncore.filter.Record`)."""
    return (3, n_states, 3)


def modelled_states(summary: statistics.Summary) -> int:
    """States with a non-zero filter sigma at some record: the full-state NEES's degrees of freedom.

    A state whose sigma is zero throughout (the ideal IMU's biases) has no error to normalise
    and is left out of the NEES (:func:`aligncore.filter.kalman.normalized_error`).
    """
    return int(np.sum(np.any(np.asarray(summary.filter_sigma) > 0, axis=0)))


def report(summary: statistics.Summary, prob: float = 0.95) -> dict:
    """Per normalised error: dof, band, fraction of records inside, above, and the final mean."""
    out = {}
    mean = np.asarray(summary.mean["nees"])
    for i, (label, dof) in enumerate(zip(NEES_LABELS, dofs(modelled_states(summary)))):
        lo, hi = chi2_band(dof, summary.count, prob)
        m = mean[:, i]
        out[label] = {
            "dof": dof,
            "band": [lo, hi],
            "fraction_inside": float(np.mean((m >= lo) & (m <= hi))),
            "fraction_above": float(np.mean(m > hi)),
            "mean_final": float(m[-1]),
            "mean_over_records": float(np.mean(m)),
        }
    return out


def window_scores(per_run, dof: float, n_windows: int = 10) -> np.ndarray:
    """z-scores of the mean normalised error in ``n_windows`` equal windows of records.

    Each run's average over a window is one independent value (runs are independent, the
    records within a run are not), so ``(mean over runs - dof) / (std over runs / sqrt(N))``
    is close to a standard normal per window for a consistent filter with N >= a few hundred
    runs; positive means optimistic.

    Args:
        per_run: (N, R) one normalised error (NEES or NIS) of N runs at R records, e.g. one
            column of ``montecarlo.run_chunk(...)["nees"]``.
        dof: its degrees of freedom (:func:`dofs`).
        n_windows: windows; must divide R.

    Returns:
        (n_windows,) z-scores.

    Raises:
        ValueError: fewer than 2 runs, or ``n_windows`` does not divide the records.
    """
    v = np.asarray(per_run, dtype=float)
    if v.ndim != 2 or v.shape[0] < 2:
        raise ValueError(f"per_run: expected (N >= 2 runs, R records), got shape {v.shape}")
    if n_windows < 1 or v.shape[1] % n_windows:
        raise ValueError(f"n_windows: must divide the {v.shape[1]} records, got {n_windows}")
    w = v.reshape(v.shape[0], n_windows, -1).mean(axis=2)
    return (w.mean(axis=0) - dof) / (w.std(axis=0, ddof=1) / np.sqrt(v.shape[0]))


def health_report(health: kf.Health) -> dict:
    """Worst numerical health of the filter's P over the records (scaled units)."""
    me = np.asarray(health.min_pivot)
    return {
        "min_pivot": float(np.min(me)),
        "positive_definite": bool(np.all(me > 0)),
        "max_asymmetry": float(np.max(np.asarray(health.sym_err))),
        "nan": bool(np.any(np.asarray(health.nan))),
    }


def matched_spec(spec: sensor_errors.ImuSpec, fcfg: kf.FilterConfig) -> sensor_errors.ImuSpec:
    """``spec`` without the error terms that ``fcfg`` does not model.

    It is the truth whose errors the filter knows exactly (with
    RunConfig(random_start=True, measurement_noise=True)).
    """
    z = lambda a: a * 0.0  # noqa: E731
    keep_sf = np.asarray(["xyz"[i] in fcfg.gyro_sf_axes for i in range(3)])
    return spec._replace(
        gyro_sf=spec.gyro_sf * keep_sf,
        gyro_misalignment_rad=spec.gyro_misalignment_rad if fcfg.gyro_misalignment else z(spec.gyro_misalignment_rad),
        gyro_markov_radps=spec.gyro_markov_radps if fcfg.gyro_markov else z(spec.gyro_markov_radps),
        accel_sf=spec.accel_sf if fcfg.accel_sf else z(spec.accel_sf),
        accel_misalignment_rad=spec.accel_misalignment_rad if fcfg.accel_misalignment else z(spec.accel_misalignment_rad),
    )
