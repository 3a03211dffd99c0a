"""Exact, mergeable Monte Carlo statistics: per-block sums, their assembly, summaries and intervals.

Per-record sums are formed over fixed blocks of ``BLOCK`` consecutive run ids (one ``np.sum``
per block) and block partials are added in block order, so the statistics of a study are
bit-identical however it was chunked, sharded or split over processes.
"""

import math
from typing import NamedTuple

import numpy as np

from .. import filter as kf

BLOCK = 100
FIELDS = ("phi", "euler", "error", "nees")


class BlockPartial(NamedTuple):
    """Exact sums over one block of consecutive runs: the unit of checkpoints and merges (NumPy, SI).

    Attributes:
        ids: (B,) run ids of the block, ascending.
        count: B.
        sum, sumsq: field f of FIELDS -> (R, q_f) sum and sum of squares over the block's runs.
        final: field f -> (B, q_f) each run's final record (a copy: a view would keep the block's
            whole (B, R, q_f) records alive, 1 GB at 10,000 runs x 600 s).
        sigma2: (R, n) sum of the runs' filter variances (per-run covariance mode; else None).
        health: the worst filter health over the block (kf.Health of (R,) arrays; per-run
            covariance mode, else None).
    """

    ids: np.ndarray
    count: int
    sum: dict
    sumsq: dict
    final: dict
    sigma2: np.ndarray | None
    health: kf.Health | None

    @classmethod
    def of_runs(cls, ids, runs: dict) -> "BlockPartial":
        """The partial of the runs ``ids`` (B,) whose per-run records are ``runs[f]`` (B, R, q_f).

        In the per-run covariance mode ``runs`` also holds ``runs["sigma2"]`` and
        ``runs["health_<field>"]``.
        """
        sigma2 = health = None
        if "sigma2" in runs:
            sigma2 = np.sum(runs["sigma2"], axis=0)
            health = worst_health(kf.Health(*(runs[f"health_{h}"] for h in kf.Health._fields)))
        return cls(
            ids,
            len(ids),
            {f: np.sum(runs[f], axis=0) for f in FIELDS},
            {f: np.sum(runs[f] ** 2, axis=0) for f in FIELDS},
            {f: runs[f][:, -1].copy() for f in FIELDS},
            sigma2,
            health,
        )

    def to_npz(self) -> dict:
        """Flat named arrays (for ``np.savez``); :meth:`from_npz` reads them back bit for bit."""
        out = {"ids": np.asarray(self.ids), "count": np.asarray(self.count)}
        for f in FIELDS:
            out.update({f"sum_{f}": self.sum[f], f"sumsq_{f}": self.sumsq[f], f"final_{f}": self.final[f]})
        if self.sigma2 is not None:
            out["sigma2"] = self.sigma2
            out.update({f"health_{h}": getattr(self.health, h) for h in kf.Health._fields})
        return out

    @classmethod
    def from_npz(cls, z) -> "BlockPartial":
        """The partial of :meth:`to_npz`'s arrays (a mapping or an open ``np.load``)."""
        computed = "sigma2" in z
        return cls(
            np.asarray(z["ids"]),
            int(z["count"]),
            {f: np.asarray(z[f"sum_{f}"]) for f in FIELDS},
            {f: np.asarray(z[f"sumsq_{f}"]) for f in FIELDS},
            {f: np.asarray(z[f"final_{f}"]) for f in FIELDS},
            np.asarray(z["sigma2"]) if computed else None,
            kf.Health(*(np.asarray(z[f"health_{h}"]) for h in kf.Health._fields)) if computed else None,
        )


class Stats(NamedTuple):
    """Exact, mergeable statistics of a study (NumPy, SI).

    t_s (R,); block_ids (B,) ids of the blocks held; block_count (B,) runs per block;
    block_sum[f], block_sumsq[f] (B, R, q_f) per field f in FIELDS; final_ids (N,) run
    ids; final[f] (N, q_f) each run's final record; filter_sigma (R, n) the filter's own
    sigma (nominal mode: shared; computed mode: RMS over runs, from block sums
    of sigma^2 in block_sigma2 (B, R, n)). health: kf.Health of (R,) arrays, the worst
    over the runs held (lowest LDL^T pivot, largest asymmetry, any NaN) of the filter's P;
    block_health (computed mode): the same per block, kf.Health of (B, R) arrays.
    """

    t_s: np.ndarray
    block_ids: np.ndarray
    block_count: np.ndarray
    block_sum: dict
    block_sumsq: dict
    final_ids: np.ndarray
    final: dict
    filter_sigma: np.ndarray | None
    block_sigma2: np.ndarray | None
    health: kf.Health
    block_health: kf.Health | None

    def to_npz(self, prefix: str = "") -> dict:
        """Flat named arrays, each name starting with ``prefix``; :meth:`from_npz` reads them back."""
        out = {"t_s": self.t_s, "block_ids": self.block_ids, "block_count": self.block_count, "final_ids": self.final_ids}
        for f in FIELDS:
            out.update(
                {f"block_sum_{f}": self.block_sum[f], f"block_sumsq_{f}": self.block_sumsq[f], f"final_{f}": self.final[f]}
            )
        if self.filter_sigma is not None:
            out["filter_sigma"] = self.filter_sigma
        if self.block_sigma2 is not None:
            out["block_sigma2"] = self.block_sigma2
        for h in kf.Health._fields:
            out[f"health_{h}"] = getattr(self.health, h)
            if self.block_health is not None:
                out[f"block_health_{h}"] = getattr(self.block_health, h)
        return {prefix + k: v for k, v in out.items()}

    @classmethod
    def from_npz(cls, z, prefix: str = "") -> "Stats":
        """The Stats of :meth:`to_npz`'s arrays (a mapping or an open ``np.load``); KeyError if one is missing."""
        p = prefix
        computed = (p + "block_sigma2") in z
        return cls(
            z[p + "t_s"],
            z[p + "block_ids"],
            z[p + "block_count"],
            {f: z[p + f"block_sum_{f}"] for f in FIELDS},
            {f: z[p + f"block_sumsq_{f}"] for f in FIELDS},
            z[p + "final_ids"],
            {f: z[p + f"final_{f}"] for f in FIELDS},
            None if computed else z[p + "filter_sigma"],
            z[p + "block_sigma2"] if computed else None,
            kf.Health(*(z[p + f"health_{h}"] for h in kf.Health._fields)),
            kf.Health(*(z[p + f"block_health_{h}"] for h in kf.Health._fields)) if computed else None,
        )


class Summary(NamedTuple):
    """Per-record mean, std (ddof=1) and RMS of each field, (R, q_f) SI; count N."""

    t_s: np.ndarray
    count: int
    mean: dict
    std: dict
    rms: dict
    filter_sigma: np.ndarray


def stats_of_blocks(t_s, blocks: dict, shared_sigma=None, shared_health=None) -> "Stats":
    """The Stats of ``blocks`` (block id -> BlockPartial), in block order.

    ``shared_sigma`` and ``shared_health`` are the nominal covariance's (without them they are
    assembled from the blocks).
    """
    ids = np.asarray(sorted(blocks))
    bl = [blocks[b] for b in ids]
    sig2 = np.stack([b.sigma2 for b in bl]) if bl[0].sigma2 is not None else None
    block_health = None
    if shared_health is None:
        block_health = kf.Health(*(np.stack([getattr(b.health, h) for b in bl]) for h in kf.Health._fields))
        shared_health = worst_health(block_health)
    return Stats(
        t_s,
        ids,
        np.asarray([b.count for b in bl]),
        {f: np.stack([b.sum[f] for b in bl]) for f in FIELDS},
        {f: np.stack([b.sumsq[f] for b in bl]) for f in FIELDS},
        np.concatenate([b.ids for b in bl]),
        {f: np.concatenate([b.final[f] for b in bl]) for f in FIELDS},
        shared_sigma,
        sig2,
        shared_health,
        block_health,
    )


def worst_health(h: kf.Health) -> kf.Health:
    """Worst over the leading axis: lowest LDL^T pivot, largest asymmetry, any NaN."""
    return kf.Health(np.min(h.min_pivot, axis=0), np.max(h.sym_err, axis=0), np.any(h.nan, axis=0))


def blocks_of(stats: Stats) -> dict:
    """The block partials of ``stats`` (inverse of :func:`stats_of_blocks`)."""
    out = {}
    offs = np.concatenate([[0], np.cumsum(stats.block_count)])
    for j, b in enumerate(stats.block_ids):
        rows = slice(offs[j], offs[j + 1])
        computed = stats.block_sigma2 is not None
        out[int(b)] = BlockPartial(
            stats.final_ids[rows],
            int(stats.block_count[j]),
            {f: stats.block_sum[f][j] for f in FIELDS},
            {f: stats.block_sumsq[f][j] for f in FIELDS},
            {f: stats.final[f][rows] for f in FIELDS},
            stats.block_sigma2[j] if computed else None,
            kf.Health(*(getattr(stats.block_health, h)[j] for h in kf.Health._fields)) if computed else None,
        )
    return out


def merge(parts) -> Stats:
    """Exact union of the Stats of disjoint run ranges of one study."""
    parts = list(parts)
    blocks = {}
    for s in parts:
        for b, p in blocks_of(s).items():
            if b in blocks:
                raise ValueError(f"merge: block {b} (runs {b * BLOCK}..) appears in two parts")
            blocks[b] = p
    nominal = parts[0].block_health is None
    return stats_of_blocks(parts[0].t_s, blocks, parts[0].filter_sigma, parts[0].health if nominal else None)


def summarize(stats: Stats) -> Summary:
    """Per-record mean, std and RMS from the block sums, added in block order."""
    n = int(np.sum(stats.block_count))
    mean, std, rms = {}, {}, {}
    for f in FIELDS:
        s1 = _ordered_sum(stats.block_sum[f])
        s2 = _ordered_sum(stats.block_sumsq[f])
        mean[f] = s1 / n
        rms[f] = np.sqrt(s2 / n)
        std[f] = np.sqrt(np.clip((s2 - n * mean[f] ** 2) / max(n - 1, 1), 0.0, None))
    if stats.filter_sigma is not None:
        fs = stats.filter_sigma
    else:
        fs = np.sqrt(_ordered_sum(stats.block_sigma2) / n)
    return Summary(stats.t_s, n, mean, std, rms, fs)


def _ordered_sum(a):
    acc = np.zeros_like(a[0])
    for x in a:
        acc = acc + x
    return acc


#: The standard normal's 97.5 % quantile: the half-width of a 95 % interval in sigmas.
Z975 = 1.959963984540054


#: Below this many degrees of freedom the chi-square quantile is solved exactly; above, the
#: Wilson-Hilferty approximation is good to 1e-4 relative (and it goes negative near k = 1).
EXACT_CHI2_BELOW_DOF = 100


def _gamma_p(a, x):
    """Regularised lower incomplete gamma P(a, x): series below a + 1, Lentz's continued fraction above."""
    if x <= 0.0:
        return 0.0
    log_front = -x + a * math.log(x) - math.lgamma(a)
    if x < a + 1.0:
        term = total = 1.0 / a
        n = 0
        while abs(term) > 1e-16 * abs(total) and n < 10_000:
            n += 1
            term *= x / (a + n)
            total += term
        return total * math.exp(log_front)
    tiny = 1e-300
    b = x + 1.0 - a
    c, d = 1.0 / tiny, 1.0 / b
    h = d
    for i in range(1, 10_000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        h *= d * c
        if abs(d * c - 1.0) < 1e-16:
            break
    return 1.0 - math.exp(log_front) * h


def chi2_quantile(k, z):
    """The chi-square quantile with k dof at the probability of the normal quantile z.

    Exact (bisection on the CDF) below :data:`EXACT_CHI2_BELOW_DOF` dof, Wilson-Hilferty above.

    Example:
        >>> round(chi2_quantile(1, -1.959963984540054), 6)  # 2.5 % point of chi-square(1)
        0.000982
    """
    if k >= EXACT_CHI2_BELOW_DOF:
        a = 2.0 / (9.0 * k)
        return k * (1.0 - a + z * math.sqrt(a)) ** 3
    p = 0.5 * math.erfc(-z / math.sqrt(2.0))
    lo, hi = 0.0, k + 20.0 * math.sqrt(2.0 * k) + 50.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _gamma_p(0.5 * k, 0.5 * mid) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-13 * hi:
            break
    return 0.5 * (lo + hi)


def sigma_interval_of(sigma, n: int) -> tuple:
    """The 95 % chi-square interval (lo, hi) of a standard deviation ``sigma`` estimated from ``n`` >= 2 samples (ddof=1).

    Example:
        >>> [round(x, 2) for x in sigma_interval_of(12.83, 10)]  # three-position yaw of the paper's Table 2
        [8.82, 23.42]
    """
    k = n - 1
    return sigma * math.sqrt(k / chi2_quantile(k, Z975)), sigma * math.sqrt(k / chi2_quantile(k, -Z975))


def sigma_ci(values, axis=0):
    """(std, lo, hi): sample sigma (ddof=1) with its 95 % chi-square confidence interval."""
    x = np.asarray(values)
    n = x.shape[axis]
    if n < 2:
        nan = np.full_like(np.mean(x, axis=axis), np.nan)
        return nan, nan, nan
    s = np.std(x, axis=axis, ddof=1)
    return (s, *sigma_interval_of(s, n))


def rms_ci(values, axis=0):
    """(rms, lo, hi) with the 95 % interval of a zero-mean normal's RMS (N dof)."""
    x = np.asarray(values)
    n = x.shape[axis]
    r = np.sqrt(np.mean(x**2, axis=axis))
    return r, r * math.sqrt(n / chi2_quantile(n, Z975)), r * math.sqrt(n / chi2_quantile(n, -Z975))


def mean_ci(values, axis=0):
    """(mean, lo, hi): sample mean with its 95 % normal confidence interval (NaN bounds for one value)."""
    x = np.asarray(values)
    n = x.shape[axis]
    m = np.mean(x, axis=axis)
    h = Z975 * np.std(x, axis=axis, ddof=1) / math.sqrt(n) if n > 1 else np.full_like(m, np.nan)
    return m, m - h, m + h
