"""The time stamps of an IMU log: the jitter band, timing faults (gaps, repeats, backward steps) and the rate.

A log's rows are increments over (t_prev, t]; an interval within ``JITTER_REL_TOL`` of the
median is jitter (the increments are integrals, so it does not change them); anything
outside is a fault that the alignment never integrates across.
"""

from typing import NamedTuple

import numpy as np

#: Largest accepted deviation of one sample interval from the median, relative to the
#: median (time-stamp jitter); beyond it an interval is a gap or timing fault.
JITTER_REL_TOL = 0.1


#: A rate fitted to the stamps within this (relative) of a whole number of Hz is that rate.
RATE_SNAP_REL_TOL = 1e-4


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


def time_faults(t, row_lines):
    """(every :class:`Gap` of the time column, median interval or None if it is not > 0)."""
    d = np.diff(t)
    med = float(np.median(d))
    if not med > 0:
        k = int(np.flatnonzero(~(d > 0))[0]) + 1
        return [Gap(row_lines[k], k, float(t[k - 1]), float(t[k]), float(d[k - 1]), 0, "order")], None
    bad = np.flatnonzero(~(np.abs(d - med) <= JITTER_REL_TOL * med) | ~(d > 0)) + 1
    out = []
    for k in bad.tolist():
        di = float(d[k - 1])
        kind = "order" if not di > 0 else ("gap" if di > med else "short")
        missing = max(int(round(di / med)) - 1, 0) if kind == "gap" else 0
        out.append(Gap(row_lines[k], k, float(t[k - 1]), float(t[k]), di, missing, kind))
    return out, med


def fault_message(name, g: Gap, med, row_lines, t, hint=True):
    """The one-line refusal of timing fault ``g`` of file ``name`` (median interval ``med`` s).

    ``row_lines`` (N,) are the file lines of the rows, ``t`` (N,) their stamps (s); ``hint``
    adds how to align the rows before the fault.
    """
    k = g.row
    where = f"{name}: line {g.line}, column 't'"
    if g.kind == "order":
        msg = (f"{where}: t = {float(t[k])!r} s is not greater than t = {float(t[k - 1])!r} s at line {row_lines[k - 1]} "
               f"(t must be strictly increasing)")
    elif g.kind == "gap" and g.missing >= 1:
        msg = (f"{where}: gap of {g.interval_s:.6g} s from t = {g.t_before_s:.10g} s (line {row_lines[k - 1]}) "
               f"to t = {g.t_after_s:.10g} s: {g.interval_s / med:.4g} x the median sample interval {med:.6g} s, "
               f"about {g.missing} missing sample(s) (jitter tolerance +-{JITTER_REL_TOL:.0%}); "
               f"increments are never integrated across a gap")
    else:
        msg = (f"{where}: sample interval {g.interval_s:.6g} s (from t = {g.t_before_s:.10g} s at line "
               f"{row_lines[k - 1]}) is {g.interval_s / med - 1:+.2%} off the median interval {med:.6g} s, "
               f"beyond the jitter tolerance +-{JITTER_REL_TOL:.0%} (a timing fault, not jitter)")
    if hint:
        msg += f"; to use only the {k} row(s) before it: gaps='first-segment' (aligncore align --gaps first-segment)"
    return msg


def fitted_interval(t):
    """Least-squares slope of t over the row index (s): the jitter of the stamps averages out."""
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
