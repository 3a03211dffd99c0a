"""What an aligned log's innovations say about the filter: can it stand behind its result, and if not, why.

A filter whose model fits the log has white innovations with NIS ~ chi^2(3) per update. After the
settling time the mean NIS of N updates then lies, with probability 99.9 %, inside the band of
chi^2(3 N_eff) / N_eff, where N_eff = N / tau is the number of independent updates (tau, the
integrated autocorrelation time of the NIS series, widens the band for a log whose disturbances are
not white). Above the band the filter is too sure of itself: its sigma is too small for this log.
Below it the filter is conservative (its sigma overbounds the error), which is no reason to distrust
the result.

The likely cause of a mean NIS above its band comes from the innovations' structure
(:func:`likely_cause`): a start error that has not decayed (the NIS falls through the settled
updates), a periodic base motion (one spectral line holds much of the innovations' power), or
excess white noise (neither: R is too small for the log's velocity disturbances).
"""

import math
from typing import NamedTuple

import numpy as np

#: The NIS band's probability: a consistent filter's mean NIS lies outside it once in 1000 logs.
NIS_BAND_PROBABILITY = 0.999
#: The NIS of the first third of the settled updates this many times that of the last third: a decaying start error.
DECAY_RATIO = 4.0
#: One spectral line holding at least this share of the innovations' power (any axis): a periodic base motion.
PERIODIC_POWER_SHARE = 0.25

CAUSES = {
    "start": "a decaying start error (the NIS falls through the settled updates): the start is outside the filter's "
    "range or its P0 is too small; give a closer start or a larger --initial-attitude-sigma",
    "periodic": "a periodic base motion (period {period:.3g} s holds {share:.0%} of the innovations' power): a swaying "
    "base, or an IMU off the rotation centre (a lever arm); raise --velocity-noise or use --tuning auto",
    "white": "excess white noise (the innovations are larger than R and the state predict, with no decay and no "
    "period): R is too small for this log's velocity disturbances; use --tuning auto or a larger --velocity-noise",
}


def _normal_quantile(p: float) -> float:
    """The standard normal quantile of ``p`` (Acklam's rational approximation, |error| < 1.2e-9)."""
    a = (
        -3.969683028665376e01,
        2.209460984245205e02,
        -2.759285104469687e02,
        1.383577518672690e02,
        -3.066479806614716e01,
        2.506628277459239e00,
    )
    b = (-5.447609879822406e01, 1.615858368580409e02, -1.556989798598866e02, 6.680131188771972e01, -1.328068155288572e01)
    c = (
        -7.784894002430293e-03,
        -3.223964580411365e-01,
        -2.400758277161838e00,
        -2.549732539343734e00,
        4.374664141464968e00,
        2.938163982698783e00,
    )
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00, 3.754408661907416e00)
    q = min(p, 1.0 - p)
    if q >= 0.02425:
        u = p - 0.5
        r = u * u
        return (
            (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5])
            * u
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1)
        )
    r = math.sqrt(-2.0 * math.log(q))
    x = (((((c[0] * r + c[1]) * r + c[2]) * r + c[3]) * r + c[4]) * r + c[5]) / (
        (((d[0] * r + d[1]) * r + d[2]) * r + d[3]) * r + 1
    )
    return x if p < 0.5 else -x


def nis_band(n_updates: float, dof: int = 3, probability: float = NIS_BAND_PROBABILITY) -> tuple:
    """(low, high) of the mean of ``n_updates`` independent chi^2(dof) values, two-sided ``probability``.

    Wilson-Hilferty: chi^2_p(k) ~ k (1 - 2/(9k) + z_p sqrt(2/(9k)))^3, k = dof n (relative error
    below 1e-3 for k >= 3).

    Example:
        >>> [round(x, 3) for x in nis_band(1000)]
        [2.752, 3.261]
    """
    k = dof * n_updates
    z = _normal_quantile(0.5 + probability / 2.0)
    h = 2.0 / (9.0 * k)
    return tuple(k * max(1.0 - h + s * z * math.sqrt(h), 0.0) ** 3 / n_updates for s in (-1.0, 1.0))


def autocorrelation_time(x: np.ndarray) -> float:
    """Integrated autocorrelation time (>= 1) of the series ``x`` (N,).

    1 + 2 sum of its autocorrelations, up to the first below zero.
    """
    x = np.asarray(x, float) - np.mean(x)
    n = x.size
    if n < 4 or not np.any(x):
        return 1.0
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    acf = acf / acf[0]
    neg = np.nonzero(acf[1:] < 0.0)[0]
    stop = neg[0] + 1 if neg.size else n
    return float(max(1.0, 1.0 + 2.0 * np.sum(acf[1:stop])))


def likely_cause(nis: np.ndarray, innovation: np.ndarray, dt_s: float) -> tuple:
    """(key of :data:`CAUSES`, its text) from the settled NIS (N,) and innovations (N, 3) at interval ``dt_s`` s."""
    nis = np.asarray(nis, float)
    third = max(1, nis.size // 3)
    if np.mean(nis[:third]) > DECAY_RATIO * max(np.mean(nis[-third:]), 1e-300):
        return "start", CAUSES["start"]
    nu = np.asarray(innovation, float) - np.mean(innovation, axis=0)
    power = np.abs(np.fft.rfft(nu, axis=0)) ** 2
    power[0] = 0.0
    total = np.sum(power, axis=0)
    best = None
    for axis in range(nu.shape[1]):
        if total[axis] <= 0:
            continue
        p = power[:, axis]
        line = np.convolve(p, np.ones(3), mode="same")  # a line falls between bins: count its neighbours
        j = int(np.argmax(line[2:])) + 2
        bins = np.arange(j - 1, min(j + 2, p.size))
        share = line[j] / total[axis]
        if best is None or share > best[0]:
            best = (share, nu.shape[0] * dt_s / (np.sum(p[bins] * bins) / np.sum(p[bins])))
    if best is not None and best[0] >= PERIODIC_POWER_SHARE:
        return "periodic", CAUSES["periodic"].format(period=best[1], share=best[0])
    return "white", CAUSES["white"]


class Verdict(NamedTuple):
    """Whether the filter can stand behind an aligned log's result.

    Attributes:
        consistent: no reason below.
        reasons: why not, one text each (empty when consistent).
        cause: the likely cause of a NIS above its band (a key of :data:`CAUSES`), or None.
        mean_nis: mean NIS after the settling time.
        nis_band: its 99.9 % band (low, high) for ``effective_updates`` independent updates.
        effective_updates: settled updates over the NIS's autocorrelation time.
    """

    consistent: bool
    reasons: list
    cause: str | None
    mean_nis: float
    nis_band: tuple
    effective_updates: float


def assess(nis, innovation, t_s, settle_s: float, passes=None, auto=None) -> Verdict:
    """The :class:`Verdict` of one aligned log.

    Args:
        nis: each update's NIS (S,).
        innovation: each update's innovation (S, 3), m/s.
        t_s: each update's time (S,), s.
        settle_s: updates in the first ``settle_s`` s are left out of the NIS test.
        passes: the fine filter's :class:`~aligncore.filter.recorded.StartPasses`, or None.
        auto: what the automatic tuning did (:class:`~aligncore.filter.auto_tuning.AutoTuning`), or None.

    Returns:
        The verdict: not consistent when the mean NIS after ``settle_s`` is above its band, when
        the passes did not converge (the start is outside the filter's range), or when the
        automatic tuning did not converge or raised R on a start error (whose innovations decay).
    """
    nis, t = np.asarray(nis, float), np.asarray(t_s, float)
    keep = t - t[0] >= settle_s
    if keep.sum() < 3:
        keep = np.ones_like(keep)
    settled, nu = nis[keep], np.asarray(innovation, float)[keep]
    mean = float(np.mean(settled))
    n_eff = settled.size / autocorrelation_time(settled)
    band = nis_band(n_eff)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    reasons, cause = [], None
    if mean > band[1]:
        cause, text = likely_cause(settled, nu, dt)
        reasons.append(
            f"mean NIS {mean:.3g} after {settle_s:g} s is above its 99.9 % band "
            f"[{band[0]:.3g}, {band[1]:.3g}] (the filter's sigma is too small for this log); likely cause: {text}"
        )
    if passes is not None and not passes.converged:
        worst = float(np.degrees(np.max(np.abs(passes.corrections_rad[-1]))))
        reasons.append(
            f"the start is outside the filter's range: after {len(passes.corrections_rad)} passes the start the "
            f"result implies is still {worst:.3g} deg from the last pass's own start"
        )
    if auto is not None:
        if not auto.converged:
            reasons.append(
                f"the automatic tuning did not converge in {len(auto.mean_nis)} passes "
                f"(velocity noise {auto.velocity_noise_mps[-1]} m/s in the last)"
            )
        elif cause is None and likely_cause(settled, nu, dt)[0] == "start":
            cause = "start"
            reasons.append(
                "the automatic tuning raised R on innovations that decay: it would absorb a start error into R; "
                f"likely cause: {CAUSES['start']}"
            )
    return Verdict(not reasons, reasons, cause, mean, band, float(n_eff))
