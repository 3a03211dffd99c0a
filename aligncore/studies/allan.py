"""Overlapping Allan variance of sensor increments, its confidence intervals and the fitted noise terms (NumPy only).

The overlapping Allan variance of one axis at averaging time ``tau = m dt`` (NIST SP 1065,
eq. 11), from its increments ``d_k`` (rad or m/s per sample; the rate is ``d_k / dt``)::

    x_j = sum_{k < j} d_k                    (j = 0..n; x_0 = 0: the angle, or the velocity)
    avar(tau) = sum_{j=0}^{n-2m} (x_{j+2m} - 2 x_{j+m} + x_j)^2 / (2 tau^2 (n - 2m + 1))

with ``n`` increments (``n + 1`` phase points). The mean increment is taken out before the sum
(a constant rate does not change the variance; it would only cost digits: a still
accelerometer integrates gravity to 3.5e5 m/s over 10 hours). This is allantools' ``oadev``
with ``data_type="freq"`` (its tests check it to 1e-12).

Averaging times are octaves, ``m = 1, 2, 4, ...`` up to a tenth of the log (:func:`octave_factors`).

**Intervals.** Each ``avar(tau)`` is taken as ``sigma^2 chi2(edf) / edf``, with the equivalent
degrees of freedom of the overlapping estimator for the noise type that dominates at that tau
(NIST SP 1065 Table 5, after Howe, Allan and Barnes 1981; :func:`edf`): 95 % per tau in
:class:`AllanCurve`. The noise type is read from the local log-log slope of the fitted model.

**The noise model** of a rate (gyro rad/s, accelerometer m/s^2), each term with its IEEE
Std 952 Allan variance::

    quantisation Q        3 Q^2 / tau^2                       (slope -1 of the deviation)
    white noise N         N^2 / tau            (ARW, VRW: the -1/2 line's value at tau = 1 s)
    Gauss-Markov s, T     s^2 g(tau / T)       (the flat bottom: s the stationary sigma, T the
                                                correlation time; g below)
    rate random walk K    K^2 tau / 3                         (slope +1/2)

``g(u) = (2u - 3 + 4 exp(-u) - exp(-2u)) / u^2`` (the Allan variance of a first-order
Gauss-Markov process, from its structure function; 2u/3 for u << 1: a rate random walk,
2/u for u >> 1: white noise). Its deviation peaks at 0.6174 s near u = 1.89. The bias
instability ``B`` is read at the flat bottom of the fitted deviation: ``B = sigma(tau_B) / 0.6643``
(the flat floor of flicker noise, ``sqrt(2 ln 2 / pi)``).

**The fit** (:func:`fit_terms`): the four coefficients (Q^2, N^2, s^2, K^2), all >= 0, by least
squares weighted by each tau's degrees of freedom (relative errors), over a grid of T.

**The term intervals** are simultaneous: a value of a term is in its 95 % interval when the
model with that value (the other terms fitted again) lies within every tau's interval at the
Bonferroni level ``1 - 0.05 / n_tau``. The true model lies inside them all with probability at
least 95 %, whatever the correlation between the taus (overlapping estimates at octaves are
correlated), so the intervals cover the true terms at least that often (the seed sweep in
benchmarks/allan_coverage.py measures it). A term whose interval reaches zero is not resolved
by the log: only its upper bound is known.
"""

import math
from typing import NamedTuple

import numpy as np

from .statistics import chi2_quantile

#: The terms of the noise model, in the order of their coefficients.
TERMS = ("quantization", "white", "markov", "rate_random_walk")

#: The longest averaging time as a fraction of the log.
MAX_TAU_FRACTION = 0.1

#: sigma(tau) / B on the flat floor of flicker noise, sqrt(2 ln 2 / pi).
FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)

#: The Gauss-Markov deviation's peak: u = tau / T where it is highest, and its height over s.
MARKOV_PEAK_U = 1.8926
MARKOV_PEAK_HEIGHT = 0.6174

#: The confidence level of every interval.
CONFIDENCE = 0.95

#: The shortest correlation time the fit tries, in shortest taus.
_MARKOV_MIN_TAUS = 4.0

#: Correlation times tried by the fit, per octave of the tau range.
_T_PER_OCTAVE = 8


def octave_factors(n: int, max_fraction: float = MAX_TAU_FRACTION) -> np.ndarray:
    """Averaging factors ``m = 1, 2, 4, ...`` with ``m <= max_fraction * n`` (int64; empty if none).

    Args:
        n: increments in the log.
        max_fraction: the longest averaging time as a fraction of the log.
    """
    top = int(math.floor(max_fraction * n))
    if top < 1:
        return np.zeros(0, dtype=np.int64)
    return 2 ** np.arange(int(math.floor(math.log2(top))) + 1, dtype=np.int64)


def overlapping_avar(increments, dt_s: float, factors) -> np.ndarray:
    """The overlapping Allan variance of each column of ``increments`` at ``tau = m dt`` (module docstring).

    Args:
        increments: (n,) or (n, k) increments per sample (rad, m/s, ...).
        dt_s: the sample interval, s.
        factors: (t,) averaging factors m, each in 1..n // 2.

    Returns:
        (t, k) float64 (or (t,) for 1-D input): the variance of the rate, (unit/s)^2.
    """
    d = np.asarray(increments, dtype=np.float64)
    flat = d.ndim == 1
    d = d[:, None] if flat else d
    n = d.shape[0]
    ms = [int(m) for m in np.asarray(factors)]
    if any(m < 1 or 2 * m > n for m in ms):
        raise ValueError(f"factors: each averaging factor must be in 1..{n // 2} for {n} increments, got {ms}")
    out = np.empty((len(ms), d.shape[1]))
    x = np.empty(n + 1)
    buf = np.empty(n)  # two arrays of the log's length per axis, whatever the taus
    for j in range(d.shape[1]):
        x[0] = 0.0
        col = np.ascontiguousarray(d[:, j])
        np.subtract(col, np.mean(col), out=buf)
        np.cumsum(buf, out=x[1:])
        for i, m in enumerate(ms):
            k = n + 1 - 2 * m
            v = buf[:k]
            np.subtract(x[2 * m :], x[m:-m], out=v)
            v -= x[m:-m]
            v += x[:k]
            out[i, j] = np.dot(v, v) / (2.0 * (m * dt_s) ** 2 * k)
    return out[:, 0] if flat else out


def edf(n_phase: int, m: int, alpha: int) -> float:
    """Equivalent degrees of freedom of the overlapping Allan variance (NIST SP 1065, Table 5).

    Args:
        n_phase: phase points (increments + 1).
        m: the averaging factor.
        alpha: the noise type, the exponent of the rate's power spectrum: 2 white phase
            (quantisation), 1 flicker phase, 0 white rate (ARW, VRW), -1 flicker rate (the
            flat bottom), -2 random-walk rate.
    """
    n, m = float(n_phase), float(m)
    if alpha == 2:
        return (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m))
    if alpha == 1:
        return math.exp(math.sqrt(math.log((n - 1.0) / (2.0 * m)) * math.log((2.0 * m + 1.0) * (n - 1.0) / 4.0)))
    if alpha == 0:
        return (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * 4.0 * m * m / (4.0 * m * m + 5.0)
    if alpha == -1:
        return 2.0 * (n - 2.0) / (2.3 * n - 4.9) if m == 1 else 5.0 * n * n / (4.0 * m * (n + 3.0 * m))
    if alpha == -2:
        return (n - 2.0) / (m * (n - 3.0) ** 2) * ((n - 1.0) ** 2 - 3.0 * m * (n - 1.0) + 4.0 * m * m)
    raise ValueError(f"alpha: expected one of 2, 1, 0, -1, -2, got {alpha!r}")


def normal_quantile(p: float) -> float:
    """The standard normal quantile at probability ``p`` in (0, 1) (bisection on ``erfc``, to 1e-12)."""
    lo, hi = -40.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * math.erfc(-mid / math.sqrt(2.0)) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-13:
            break
    return 0.5 * (lo + hi)


def variance_interval(avar, dof, prob: float = CONFIDENCE):
    """The ``prob`` interval (lo, hi) of a variance from an estimate ``avar`` with ``dof`` degrees of freedom (arrays)."""
    z = normal_quantile(0.5 + 0.5 * prob)
    a = np.asarray(avar, dtype=np.float64)
    k = np.broadcast_to(np.asarray(dof, dtype=np.float64), a.shape)
    lo = np.array([v * d / chi2_quantile(d, z) for v, d in zip(a.ravel(), k.ravel())]).reshape(a.shape)
    hi = np.array([v * d / chi2_quantile(d, -z) for v, d in zip(a.ravel(), k.ravel())]).reshape(a.shape)
    return lo, hi


def markov_avar_shape(u):
    """``g(u)``: the Allan variance of a unit Gauss-Markov rate at ``tau = u T`` (module docstring); series below u = 0.5."""
    u = np.asarray(u, dtype=np.float64)
    out = np.empty_like(u)
    small = u < 0.5
    us = u[small]
    s = np.zeros_like(us)
    for k in range(23, 2, -1):  # sum_{k>=3} (-1)^k (4 - 2^k) u^(k-2) / k!, Horner
        s = s * us + (-1.0) ** k * (4.0 - 2.0**k) / math.factorial(k)
    out[small] = s * us
    ub = u[~small]
    out[~small] = (2.0 * ub - 3.0 + 4.0 * np.exp(-ub) - np.exp(-2.0 * ub)) / (ub * ub)
    return out


def basis(tau_s, markov_tau_s) -> np.ndarray:
    """(t, 4) Allan variance of each term of :data:`TERMS` at unit coefficient; ``markov_tau_s`` is T, s."""
    tau = np.asarray(tau_s, dtype=np.float64)
    return np.stack([3.0 / tau**2, 1.0 / tau, markov_avar_shape(tau / markov_tau_s), tau / 3.0], axis=1)


def noise_type(tau_s, model_avar) -> np.ndarray:
    """The noise type alpha (:func:`edf`) at each tau from the local log-log slope of ``model_avar`` (int, (t,))."""
    tau = np.asarray(tau_s, dtype=np.float64)
    y = np.asarray(model_avar, dtype=np.float64)
    if tau.size < 2:
        return np.zeros(tau.shape, dtype=np.int64)
    slope = np.gradient(np.log(y), np.log(tau))
    return np.where(slope <= -1.5, 2, np.where(slope <= -0.5, 0, np.where(slope <= 0.5, -1, -2))).astype(np.int64)


def _subsets(free):
    """Every subset of the column indices ``free`` (tuples), the empty one included."""
    out = [()]
    for c in free:
        out += [s + (c,) for s in out]
    return out


def nnls_batch(F, w, targets, free):
    """Least squares with coefficients >= 0 of each of ``targets`` (b, t) on the columns ``free`` of ``F``.

    Exact by enumeration of the active sets (c is at most 4): the best fit among those whose
    coefficients are all >= 0. Each column is scaled to unit weighted norm before the normal
    equations are solved (the columns span many decades).

    Args:
        F: (t, c) or (b, t, c) columns (one set per problem, or one for all).
        w: (t,) weights.
        targets: (b, t) or (t,) what to fit.
        free: the column indices that may be non-zero.

    Returns:
        (coefficients (b, c), zero off ``free``; weighted sums of squares (b,)).
    """
    r = np.atleast_2d(np.asarray(targets, dtype=np.float64))
    F = np.asarray(F, dtype=np.float64)
    F = np.broadcast_to(F, (r.shape[0],) + F.shape[-2:]) if F.ndim == 2 else F
    b, c = r.shape[0], F.shape[2]
    sw = np.sqrt(w)
    A = F * sw[None, :, None]
    norm = np.sqrt(np.sum(A * A, axis=1))  # (b, c)
    norm = np.where(norm > 0, norm, 1.0)
    A = A / norm[:, None, :]
    rw = r * sw
    best = np.full(b, np.inf)
    coef = np.zeros((b, c))
    for s in _subsets(tuple(free)):
        x = np.zeros((b, c))
        if s:
            As = A[:, :, s]
            G = np.einsum("bti,btj->bij", As, As)
            g = np.einsum("bti,bt->bi", As, rw)
            try:
                x[:, s] = np.linalg.solve(G, g[..., None])[..., 0]
            except np.linalg.LinAlgError:
                continue
        x = x / norm
        ok = np.all(x >= 0.0, axis=1)
        sse = np.sum(w * (r - np.einsum("btc,bc->bt", F, x)) ** 2, axis=1)
        take = ok & (sse < best)
        best[take], coef[take] = sse[take], x[take]
    return coef, best


class AllanCurve(NamedTuple):
    """The overlapping Allan deviation of one axis with its 95 % intervals.

    Attributes:
        tau_s: (t,) averaging times, s.
        factors: (t,) averaging factors m.
        sigma: (t,) the deviation of the rate (unit/s).
        lo, hi: (t,) its 95 % interval (unit/s).
        edf: (t,) equivalent degrees of freedom.
        alpha: (t,) the noise type the edf is taken for.
        n: increments in the log.
    """

    tau_s: np.ndarray
    factors: np.ndarray
    sigma: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    edf: np.ndarray
    alpha: np.ndarray
    n: int


class Term(NamedTuple):
    """One fitted noise term of an axis (units of the rate: ``unit`` in its docstring field).

    Attributes:
        name: a key of :data:`TERMS`.
        value: the fitted value: Q (unit s), N (unit/sqrt(s)), the Markov sigma (unit), K
            (unit/s^1.5); for "markov" also ``tau_s``.
        lo, hi: its 95 % simultaneous interval (lo 0: not resolved).
        tau_s, tau_lo_s, tau_hi_s: the Markov correlation time and its interval, s (None else).
        resolved: the interval excludes zero (and, for the Markov term, T lies inside the taus).
        note: why not, or None.
    """

    name: str
    value: float
    lo: float
    hi: float
    tau_s: float | None = None
    tau_lo_s: float | None = None
    tau_hi_s: float | None = None
    resolved: bool = True
    note: str | None = None


class AxisFit(NamedTuple):
    """The fit of one axis (:func:`fit_terms`).

    Attributes:
        curve: the measured :class:`AllanCurve` (its edf and intervals from the fit's noise types).
        terms: {name: :class:`Term`}.
        coefficients: (4,) the fitted variance coefficients (Q^2, N^2, s^2, K^2).
        markov_tau_s: the fitted T, s.
        model_sigma: (t,) the fitted deviation at the curve's taus.
        bias_instability: (value, lo, hi): B = sigma(tau_B) / 0.6643 at the flat bottom
            (:func:`bottom_index`), with that tau's simultaneous (Bonferroni) interval: tau_B is
            chosen from the data.
        bias_instability_tau_s: tau_B, s.
        consistent: the fitted model lies inside every tau's Bonferroni interval.
        bias_instability_note: why the bias instability is not resolved (value NaN), or None.
    """

    curve: AllanCurve
    terms: dict
    coefficients: np.ndarray
    markov_tau_s: float
    model_sigma: np.ndarray
    bias_instability: tuple
    bias_instability_tau_s: float
    consistent: bool
    bias_instability_note: str | None = None


def curve(increments, dt_s: float, factors=None) -> AllanCurve:
    """The :class:`AllanCurve` of one axis, its edf taken for white rate noise (the fit refines it).

    Args:
        increments: (n,) increments per sample.
        dt_s: sample interval, s.
        factors: averaging factors (default :func:`octave_factors`).
    """
    d = np.asarray(increments, dtype=np.float64)
    ms = octave_factors(d.shape[0]) if factors is None else np.asarray(factors, dtype=np.int64)
    tau = ms * float(dt_s)
    av = overlapping_avar(d, dt_s, ms)
    return _with_types(
        AllanCurve(tau, ms, np.sqrt(av), av, av, av, np.zeros(ms.shape, np.int64), d.shape[0]), np.zeros(ms.shape, np.int64)
    )


def _with_types(c: AllanCurve, alpha) -> AllanCurve:
    dof = np.array([edf(c.n + 1, int(m), int(a)) for m, a in zip(c.factors, alpha)])
    lo, hi = variance_interval(c.sigma**2, dof)
    return c._replace(lo=np.sqrt(lo), hi=np.sqrt(hi), edf=dof, alpha=np.asarray(alpha, np.int64))


def _bands(c: AllanCurve):
    """(lo, hi) Allan variance bands at the Bonferroni level of the simultaneous intervals."""
    return variance_interval(c.sigma**2, c.edf, 1.0 - (1.0 - CONFIDENCE) / len(c.tau_s))


def _inside(model, lo, hi):
    return np.all((model >= lo) & (model <= hi), axis=-1)


def _markov_grid(tau):
    """Correlation times tried: from four shortest taus to the longest over the peak's u.

    A shorter one than the first looks like white noise at every tau.
    """
    a, b = math.log2(_MARKOV_MIN_TAUS * tau[0]), math.log2(tau[-1] / MARKOV_PEAK_U)
    if b <= a:
        return np.zeros(0)
    return 2.0 ** np.linspace(a, b, max(2, int(round((b - a) * _T_PER_OCTAVE)) + 1))


class _Grid(NamedTuple):
    """The correlation times the fit tries and the model's columns at each: (G,) s, (G, t, 4)."""

    T: np.ndarray
    F: np.ndarray


def _grid(tau) -> _Grid:
    T = _markov_grid(tau)
    return _Grid(T, np.stack([basis(tau, t) for t in (T if T.size else [1.0])]))


def _fit(grid: _Grid, y, w, fixed=None):
    """Best (coefficients (4,), T, sse) over the correlation times of ``grid``; ``fixed`` {column: coefficient} held."""
    fixed = fixed or {}
    if grid.T.size:
        Ts, free = grid.T, [c for c in range(4) if c not in fixed]
    else:  # no Markov term: no tau past the peak of any T
        Ts, free = np.array([1.0]), [c for c in range(4) if c not in fixed and c != 2]
    F = grid.F
    r = y[None, :] - sum(v * F[:, :, k] for k, v in fixed.items()) if fixed else np.broadcast_to(y, (Ts.size, y.size))
    c, sse = nnls_batch(F, w, r, free)
    i = int(np.argmin(sse))
    if not np.isfinite(sse[i]):
        return None, None, np.inf
    coef = c[i].copy()
    for k, v in fixed.items():
        coef[k] = v
    return coef, float(Ts[i]) if grid.T.size else float("inf"), float(sse[i])


def fit_terms(increments, dt_s: float, factors=None, iterations: int = 3) -> AxisFit:
    """Fit the noise model of the module docstring to one axis's overlapping Allan variance.

    Args:
        increments: (n,) increments per sample (rad or m/s).
        dt_s: sample interval, s.
        factors: averaging factors (default octaves up to a tenth of the log).
        iterations: refits with the weights and noise types of the previous fit.

    Returns:
        :class:`AxisFit`.

    Raises:
        ValueError: fewer than 3 averaging times (a log of fewer than 40 samples).
    """
    c = curve(increments, dt_s, factors)
    if len(c.tau_s) < 3:
        raise ValueError(
            f"a log of {c.n} samples gives {len(c.tau_s)} averaging time(s) up to a tenth of it; "
            "the fit needs 3 (at least 40 samples)"
        )
    tau, y = c.tau_s, c.sigma**2
    grid = _grid(tau)
    w = c.edf / y**2
    for _ in range(iterations):
        coef, T, _ = _fit(grid, y, w)
        model = basis(tau, T) @ coef
        c = _with_types(c, noise_type(tau, model))
        w = c.edf / model**2
    coef, T, _ = _fit(grid, y, w)
    model = basis(tau, T) @ coef
    lo, hi = _bands(c)
    consistent = bool(_inside(model, lo, hi))
    terms = {}
    for k, name in enumerate(TERMS):
        terms[name] = _term(k, name, tau, y, w, grid, coef, T, lo, hi, consistent)
    sig = np.sqrt(model)
    i = bottom_index(tau, coef, T)
    b = (float(c.sigma[i] / FLICKER_FLOOR), float(math.sqrt(lo[i]) / FLICKER_FLOOR), float(math.sqrt(hi[i]) / FLICKER_FLOOR))
    note = None
    if i < 0:
        i = int(np.argmin(model))
        b = (float("nan"), 0.0, float(math.sqrt(hi[i]) / FLICKER_FLOOR))
        note = (
            f"not resolved by this log: the fitted deviation has no flat bottom up to tau = {tau[-1]:g} s (a tenth of the "
            f"log); at most {b[2]:.4g}"
        )
    return AxisFit(c, terms, coef, T, sig, b, float(tau[i]), consistent, note)


def bottom_index(tau, coef, markov_tau_s) -> int:
    """The index of the tau nearest the flat bottom of the fitted deviation: its first local minimum.

    Past a Gauss-Markov drift's peak the deviation falls again (as white noise), so the least
    value over the taus may lie at the end of the log, not on the bottom; with no local minimum
    (a curve that only falls or only rises) -1: the log shows no bottom.
    """
    tt = np.geomspace(tau[0], tau[-1], 64 * len(tau))
    s = basis(tt, markov_tau_s if math.isfinite(markov_tau_s) else 1.0) @ coef
    k = np.flatnonzero((s[1:-1] < s[:-2]) & (s[1:-1] <= s[2:]))
    if k.size == 0:
        return -1
    return int(np.argmin(np.abs(np.log(tau / tt[k[0] + 1]))))


def _feasible(tau, y, w, grid, lo, hi, fixed):
    c, T, _ = _fit(grid, y, w, fixed)
    return c is not None and bool(_inside(basis(tau, T) @ c, lo, hi))


def _edge(ok, inside, outside, steps=40, log=False):
    """Bisection between a feasible ``inside`` and an infeasible ``outside`` value; the last feasible one."""
    for _ in range(steps):
        mid = math.sqrt(inside * outside) if log else 0.5 * (inside + outside)
        if ok(mid):
            inside = mid
        else:
            outside = mid
    return inside


def _term(k, name, tau, y, w, grid, coef, T, lo, hi, consistent):
    value = math.sqrt(coef[k])
    if not consistent:
        note = "the noise model does not lie within every tau's interval: no interval"
        return Term(name, value, float("nan"), float("nan"), T if k == 2 else None, None, None, False, note)
    F = basis(tau, T if np.isfinite(T) else 1.0)
    col = F[:, k]
    top = math.sqrt(float(np.min(hi / col)))  # the term alone reaches the upper band somewhere
    ok = lambda v: _feasible(tau, y, w, grid, lo, hi, {k: v * v})  # noqa: E731
    v_hi = _edge(ok, value, top * 1.000001 + 1e-300) if top > value else value
    v_lo = 0.0 if ok(0.0) else _edge(ok, value, 0.0)
    if k != 2:
        resolved = v_lo > 0.0
        return Term(
            name, value, v_lo, v_hi, resolved=resolved, note=None if resolved else f"not resolved by this log: at most {v_hi:.4g}"
        )
    # the Markov term: its correlation time's interval, the other terms and its sigma fitted again
    if grid.T.size == 0 or coef[2] == 0.0:
        return Term(
            name,
            value,
            v_lo,
            v_hi,
            None if coef[2] == 0.0 else T,
            None,
            None,
            False,
            f"not resolved by this log: sigma at most {v_hi:.4g}",
        )

    def ok_t(t):
        c, sse = nnls_batch(basis(tau, t), w, y, range(4))
        return c[0][2] > 0 and bool(_inside(basis(tau, t) @ c[0], lo, hi))

    t_lo = _edge(ok_t, T, grid.T[0] / 4.0, 30, log=True)
    t_hi = _edge(ok_t, T, grid.T[-1] * 4.0, 30, log=True)
    need = 2.0 * MARKOV_PEAK_U * T / MAX_TAU_FRACTION
    if v_lo == 0.0:
        note = f"not resolved by this log: sigma at most {v_hi:.4g}"
    elif t_hi >= grid.T[-1]:
        note = (
            f"the log is too short for the Markov correlation time: its deviation peaks near {MARKOV_PEAK_U * T:.4g} s, "
            f"which needs a log of at least {need:.4g} s (the peak an octave inside a tenth of the log)"
        )
    else:
        note = None
    return Term(name, value, v_lo, v_hi, T, t_lo, t_hi, note is None, note)
