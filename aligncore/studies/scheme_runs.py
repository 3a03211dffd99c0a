"""Scheme comparison: the Monte Carlo of each scheme, its final figures and the Table-2-like table."""

import math
from typing import NamedTuple

from .. import filter as kf
from .. import units
from .._base import validate
from ..io import base_files
from ..physics import scheme as scheme_mod
from . import consistency, statistics
from . import montecarlo as mc
from .outputs import filter_sigma_final

ANGLES = ("pitch", "roll", "yaw")


PAPER_TABLE_2 = {  # measured standard deviations, arcsec (the paper's Table 2)
    "two-position": {"pitch": 4.59, "roll": 1.32, "yaw": 20.32},
    "rotation": {"pitch": 2.19, "roll": 1.58, "yaw": 14.63},
    "three-position": {"pitch": 3.51, "roll": 2.03, "yaw": 12.83},
}
#: Measurements behind each figure of the paper's Table 2.
PAPER_TABLE_2_SAMPLES = 10
#: The 95 % interval of a sigma from n samples (the Table 2 intervals); defined in :mod:`.statistics`.
sigma_interval_of = statistics.sigma_interval_of


class StudyResult(NamedTuple):
    """One scheme of a comparison: its exact statistics, their summary and the final figures."""

    scheme: scheme_mod.Scheme
    stats: statistics.Stats
    summary: statistics.Summary
    final: dict  # angle -> dict of arcsec figures with 95 % intervals


def final_figures(stats: statistics.Stats) -> dict:
    """Final pitch, roll, yaw error statistics (arcsec) with 95 % confidence intervals."""
    e = units.rad_to_arcsec(stats.final["euler"])
    out = {}
    m, mlo, mhi = statistics.mean_ci(e)
    s, slo, shi = statistics.sigma_ci(e)
    r, rlo, rhi = statistics.rms_ci(e)
    for i, a in enumerate(ANGLES):
        out[a] = {
            "mean": m[i],
            "mean_ci95": [mlo[i], mhi[i]],
            "std": s[i],
            "std_ci95": [slo[i], shi[i]],
            "rms": r[i],
            "rms_ci95": [rlo[i], rhi[i]],
        }
    return {
        a: {k: (float(v) if not isinstance(v, list) else [float(x) for x in v]) for k, v in d.items()} for a, d in out.items()
    }


def run_scheme(
    sch: scheme_mod.Scheme, spec, site, tuning, cfg: kf.RunConfig, runs: int, sway=None, **simulate_options
) -> StudyResult:
    """The Monte Carlo of one scheme on a still base or one that sways (``sway``).

    The other options are those of :func:`aligncore.studies.montecarlo.simulate`.
    """
    stats = mc.simulate(make_scheme_setup(sch, spec, site, tuning, cfg, sway), cfg, runs, **simulate_options)
    return check_finite(StudyResult(sch, stats, statistics.summarize(stats), final_figures(stats)))


def base_and_start(base, coarse_window_s) -> tuple:
    """A study's base and start, validated (compare, covariance analysis and scheme design take them alike).

    Args:
        base: None (a still base), a base TOML path (:mod:`aligncore.io.base_files`) or a
            :class:`~aligncore.physics.sway.Sway`.
        coarse_window_s: None (the drawn start) or the coarse window, s (> 0).

    Returns:
        (the Sway or None, its lever arm as a list (3,) m, which the filter's tuning takes, or None
        when there is none, the window s: 0.0 for the drawn start).

    Raises:
        ValueError: a base file that does not parse (naming the file, key and value) or a window
            that is not a number > 0 (naming ``coarse_window_s``).
    """
    sway = base_files.resolve(base)
    lever = None if sway is None or not any(float(x) for x in sway.lever_arm_m) else sway.lever_arm_m.tolist()
    window = 0.0 if coarse_window_s is None else validate.positive("coarse_window_s", coarse_window_s)
    return sway, lever, window


def make_scheme_setup(sch: scheme_mod.Scheme, spec, site, tuning, cfg: kf.RunConfig, sway=None) -> kf.AlignSetup:
    """The setup of one scheme's runs: :func:`aligncore.filter.make_setup`.

    With a coarse start (``cfg.coarse_window_s``), it holds their shared coarse stage too.
    """
    setup = kf.make_setup(sch, spec, site=site, tuning=tuning, sway=sway)
    return kf.coarse_start(setup, cfg) if cfg.coarse_window_s else setup


def check_finite(result: StudyResult) -> StudyResult:
    """``result`` if its filter sigma and final error figures are finite, else ValueError naming the first that is not.

    Finite inputs can still overflow float64 inside the filter (IMU errors or a velocity noise
    far beyond any instrument's); such a study must not be reported. A sigma from one run is
    undefined and not checked.
    """
    name = result.scheme.name
    sigma = filter_sigma_final(result.summary)
    for k, v in sigma.items():
        if not math.isfinite(v):
            raise ValueError(
                f"scheme {name!r}: the filter's final {k} sigma is {v!r}: its covariance overflowed float64; "
                "check the IMU error sizes and the velocity noise"
            )
    keys = ("mean", "rms", "std") if result.summary.count > 1 else ("mean", "rms")
    for a, figures in result.final.items():
        for k in keys:
            if not math.isfinite(figures[k]):
                raise ValueError(
                    f"scheme {name!r}: the final {a} error {k} is {figures[k]!r} over {result.summary.count} "
                    "runs: the alignment diverged; check the IMU error sizes and the velocity noise"
                )
    return result


def format_table(results) -> str:
    """A table like the paper's Table 2: final sigma (arcsec) with 95 % intervals, per scheme."""
    lines = []
    head = (
        f"{'scheme':<18}{'runs':>7}  " + "  ".join(f"{a + ' sigma [arcsec]':^26}" for a in ANGLES) + f"  {'filter sigma U':>14}"
    )
    lines.append(head)
    lines.append("-" * len(head))
    for r in results:
        cells = []
        for a in ANGLES:
            f = r.final[a]
            cells.append(f"{f['std']:8.2f} [{f['std_ci95'][0]:6.2f},{f['std_ci95'][1]:7.2f}]  ")
        fs = filter_sigma_final(r.summary)["phi_U"]
        lines.append(f"{r.scheme.name:<18}{r.summary.count:>7}  " + "".join(f"{c:^28}" for c in cells) + f"{fs:12.2f}")
    lines.append("")
    lines.append("filter consistency (a consistent filter: mean NEES = dof, inside its 95 % band at ~95 % of records):")
    for r in results:
        c = consistency.report(r.summary)
        h = consistency.health_report(r.stats.health)
        cells = [f"{k} {v['mean_final']:.2f} (dof {v['dof']}, inside {100 * v['fraction_inside']:.0f} %)" for k, v in c.items()]
        lines.append(
            f"  {r.scheme.name}: "
            + "; ".join(cells)
            + f"; P min LDL^T pivot {h['min_pivot']:.2e}, asymmetry {h['max_asymmetry']:.1e}, NaN {h['nan']}"
        )
    paper = [r for r in results if r.scheme.name in PAPER_TABLE_2]
    if paper:
        n = PAPER_TABLE_2_SAMPLES

        def cell(name, a):
            sigma = PAPER_TABLE_2[name][a]
            lo, hi = sigma_interval_of(sigma, n)
            return f"{a} {sigma} [{lo:.2f}, {hi:.2f}]"

        lines.append("")
        lines.append(
            f"paper's measured Table 2 ({n} runs each; 95 % interval of a sigma from {n} samples): "
            + "; ".join(f"{r.scheme.name} " + ", ".join(cell(r.scheme.name, a) for a in ANGLES) for r in paper)
        )
    return "\n".join(lines)
