"""The time stamps of an IMU log: the jitter band, timing faults (gaps, repeats, backward steps) and the rate.

A log's rows are increments over (t_prev, t]; an interval within ``JITTER_REL_TOL`` of the
median is jitter (the increments are integrals, so it does not change them); anything
outside is a fault that the alignment never integrates across.

Large stamps (Unix epoch seconds, ~1.7e9 s, where float64 resolves only 2.4e-7 s) are
judged on their offsets from the first stamp, computed exactly from the text
(:func:`precise_stamps`): the timing of a log does not depend on its time origin.
"""

import decimal
from typing import NamedTuple

import numpy as np

#: Largest accepted deviation of one sample interval from the median, relative to the
#: median (time-stamp jitter); beyond it an interval is a gap or timing fault.
JITTER_REL_TOL = 0.1


#: A rate fitted to the stamps within this (relative) of a whole number of Hz is that rate.
RATE_SNAP_REL_TOL = 1e-4


#: The timing is judged on float64 stamps while their resolution (ulp) is at most this
#: fraction of the mean interval; beyond it on the exact offsets from the first stamp.
STAMP_RESOLUTION_REL_TOL = 1e-10


_EXACT = decimal.Context(prec=80)  # exact differences of decimal stamps (any file's digits fit)


def precise_stamps(t, texts):
    """The stamps to judge the timing on: ``t`` itself, or ``t - t[0]`` computed exactly from the text.

    Float64 resolves a stamp to about 2.2e-16 of its size: 2.4e-7 s at Unix epoch times
    (1.7e9 s), 2.4e-5 of a 10 ms interval. When that resolution is more than
    ``STAMP_RESOLUTION_REL_TOL`` of the mean interval, each stamp's offset from the first
    one is computed in decimal from the file's text and then rounded once to float64
    (``1700000000.01 - 1700000000.00`` is the float64 nearest 0.01). Small stamps are
    returned as they are, so their intervals are the float differences of the file's values.

    Args:
        t: (N,) float64 stamps as read, s.
        texts: (N,) their text in the file (plain decimal numbers, whitespace allowed).

    Returns:
        (N,) float64, s: ``t``, or the exact offsets from the first stamp.
    """
    if not needs_exact_stamps(t):
        return t
    return exact_offsets(texts, texts[0])


def needs_exact_stamps(t, mean_interval_s=None) -> bool:
    """Whether float64 resolves the stamps ``t`` (N,) s too coarsely for their mean interval (:func:`precise_stamps`).

    ``mean_interval_s``: the mean interval to judge by, s (default ``t``'s own).
    """
    n = t.shape[0]
    mean = abs(float(t[-1]) - float(t[0])) / max(n - 1, 1) if mean_interval_s is None else mean_interval_s
    return float(np.max(np.spacing(np.abs(t)))) > STAMP_RESOLUTION_REL_TOL * mean


def exact_offsets(texts, first_text):
    """(N,) float64, s: each stamp's text minus ``first_text``, computed in decimal and rounded once."""
    first = decimal.Decimal(first_text)
    return np.array([float(_EXACT.subtract(decimal.Decimal(s), first)) for s in texts], dtype=np.float64)


def format_time(t_s):
    """A stamp for a message: 10 significant digits, and at least microseconds for large (epoch) stamps."""
    v = float(t_s)
    digits = int(np.floor(np.log10(abs(v)))) + 1 if v else 1
    return f"{v:.{max(10, digits + 6)}g}"


class Gap(NamedTuple):
    """A timing fault between two rows of a log.

    The interval ``t_after_s - t_before_s`` lies outside the jitter band around the median
    interval.

    Attributes:
        line: 1-based file line of the row after the fault.
        row: index of that row among the file's data rows (0-based).
        t_before_s: t of the row before (s).
        t_after_s: t of the row after (s).
        interval_s: ``t_after_s - t_before_s`` (s).
        missing: about how many samples are missing, ``round(interval / median) - 1``
            (0 for a fault that is not a whole missing sample).
        kind: ``"gap"`` (too long), ``"short"`` (too short) or ``"order"`` (t not increasing).
    """

    line: int
    row: int
    t_before_s: float
    t_after_s: float
    interval_s: float
    missing: int
    kind: str


def time_faults(t, row_lines, t_timing=None):
    """(every :class:`Gap` of the time column, median interval or None if it is not > 0).

    ``t`` (N,) are the stamps as read (s), ``row_lines`` their file lines; the intervals
    are measured on ``t_timing`` (default ``t``), e.g. :func:`precise_stamps`.
    """
    d = np.diff(t if t_timing is None else t_timing)
    med = float(np.median(d))
    if not med > 0:
        k = int(np.flatnonzero(~(d > 0))[0]) + 1
        return [Gap(int(row_lines[k]), k, float(t[k - 1]), float(t[k]), float(d[k - 1]), 0, "order")], None
    bad = np.flatnonzero(~(np.abs(d - med) <= JITTER_REL_TOL * med) | ~(d > 0)) + 1
    out = []
    for k in bad.tolist():
        di = float(d[k - 1])
        kind = "order" if not di > 0 else ("gap" if di > med else "short")
        missing = max(int(round(di / med)) - 1, 0) if kind == "gap" else 0
        out.append(Gap(int(row_lines[k]), k, float(t[k - 1]), float(t[k]), di, missing, kind))
    return out, med


def fault_message(name, g: Gap, med, row_lines, t, hint=True):
    """The one-line refusal of timing fault ``g`` of file ``name`` (median interval ``med`` s).

    ``row_lines`` (N,) are the file lines of the rows, ``t`` (N,) their stamps (s); ``hint``
    adds how to align the rows before the fault.
    """
    k = g.row
    where = f"{name}: line {g.line}, column 't'"
    if g.kind == "order":
        msg = (
            f"{where}: t = {float(t[k])!r} s is not greater than t = {float(t[k - 1])!r} s at line {row_lines[k - 1]} "
            f"(t must be strictly increasing)"
        )
    elif g.kind == "gap" and g.missing >= 1:
        msg = (
            f"{where}: gap of {g.interval_s:.6g} s from t = {format_time(g.t_before_s)} s (line {row_lines[k - 1]}) "
            f"to t = {format_time(g.t_after_s)} s: {g.interval_s / med:.4g} x the median sample interval {med:.6g} s, "
            f"about {g.missing} missing sample(s) (jitter tolerance +-{JITTER_REL_TOL:.0%}); "
            f"increments are never integrated across a gap"
        )
    else:
        msg = (
            f"{where}: sample interval {g.interval_s:.6g} s (from t = {format_time(g.t_before_s)} s at line "
            f"{row_lines[k - 1]}) is {g.interval_s / med - 1:+.2%} off the median interval {med:.6g} s, "
            f"beyond the jitter tolerance +-{JITTER_REL_TOL:.0%} (a timing fault, not jitter)"
        )
    if hint:
        msg += f"; to use only the {k} row(s) before it: gaps='first-segment' (aligncore align --gaps first-segment)"
    return msg


def fitted_interval(t):
    """Least-squares slope of t over the row index (s): the jitter of the stamps averages out.

    ``t``: (N,) stamps (s), best :func:`precise_stamps` (the slope does not depend on the origin).
    """
    k = np.arange(t.shape[0], dtype=np.float64)
    kc = k - k.mean()
    return float(np.dot(kc, t - t.mean()) / np.dot(kc, kc))


def nominal_interval(fitted):
    """1/round(rate) when the fitted rate is within RATE_SNAP_REL_TOL of a whole number of Hz."""
    rate = 1.0 / fitted
    whole = round(rate)
    if whole >= 1 and abs(rate - whole) <= RATE_SNAP_REL_TOL * rate:
        return 1.0 / whole
    return fitted
