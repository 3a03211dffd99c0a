"""The Monte Carlo check of a design: the designed scheme and the presets over the same runs, compared run by run.

:func:`check_design` runs it for :func:`~optimize.sweep_time` and :func:`~optimize.shortest_time`;
:func:`paired_comparison` is its statistic (common random numbers).
"""

import numpy as np

import aligncore
from aligncore import units
from aligncore.physics import scheme as scheme_mod
from aligncore.studies import scheme_runs, statistics

from . import design

DEFAULT_CHECK_RUNS = 2000


#: Runs of each preset's first look in a check: a preset that the paired comparison tells from the
#: designed scheme within them stops there; the others run ``check_runs`` like the designed scheme.
DEFAULT_PRESET_CHECK_RUNS = 500


def interval_verdict(ours, theirs):
    """True: interval ``ours`` lies wholly below interval ``theirs``; False: wholly above; None: they overlap."""
    if ours[1] < theirs[0]:
        return True
    if ours[0] > theirs[1]:
        return False
    return None


def format_check(c) -> str:
    """A check's entry ``c`` as ``RMS [lo, hi]``, arcsec (the final yaw RMS with its 95 % interval)."""
    return f"{c['rms']:.2f} [{c['rms_ci95'][0]:.2f}, {c['rms_ci95'][1]:.2f}]"


def paired_comparison(ours_rad, theirs_rad) -> dict:
    """Paired Monte Carlo comparison of two schemes' final yaw errors over the same runs (common random numbers).

    Run i of both schemes draws the same sensor errors and noise, so the difference of the
    squared errors, ``d_i = e_ours,i^2 - e_theirs,i^2``, cancels much of the run-to-run spread
    that two independent intervals carry.

    Args:
        ours_rad: (N,) final yaw errors of one scheme, rad.
        theirs_rad: (N,) those of the other, the same run ids in the same order, rad.

    Returns:
        ``ms_diff_arcsec2``: the mean of ``d``, arcsec^2, with its 95 % normal interval
        ``ms_diff_ci95``; ``rms_ratio``: RMS ours / RMS theirs.

    Example:
        >>> import numpy as np
        >>> e = np.random.default_rng(0).normal(0.0, 1e-4, 4000)
        >>> c = paired_comparison(0.9 * e, e)
        >>> round(c["rms_ratio"], 3), c["ms_diff_ci95"][1] < 0
        (0.9, True)
    """
    a, b = units.rad_to_arcsec(np.asarray(ours_rad)), units.rad_to_arcsec(np.asarray(theirs_rad))
    m, lo, hi = statistics.mean_ci(a**2 - b**2)
    return {
        "ms_diff_arcsec2": float(m),
        "ms_diff_ci95": [float(lo), float(hi)],
        "rms_ratio": float(np.sqrt(np.mean(a**2) / np.mean(b**2))),
    }


def check_design(ctx, d: design.Design, runs: int) -> dict:
    """Scheme name -> final yaw figures (arcsec) of a Monte Carlo of ``d``'s scheme and the presets at its time.

    ``ctx`` is the sweep's or search's :class:`optimize.sweep.Context` (its ``compare_options`` and
    ``settings["preset_check_runs"]``). The designed scheme runs ``runs`` runs. Each preset first runs the first
    ``ctx.settings["preset_check_runs"]`` of the same run ids; its entry holds ``paired``
    (:func:`paired_comparison` of the designed scheme against it over those runs) and ``runs``.
    A preset whose paired interval still holds zero runs all ``runs`` and is compared over them,
    so a verdict is final at the first look that decides it (two looks at 95 % each). Without
    a chunk size of its own (``execution``), every chunk of the check has the first look's size,
    so the check compiles one chunk program per time.
    """
    if runs == 0:
        return {}
    T = d.template.total_s
    presets = [scheme_mod.preset(n, T) for n in design.PRESETS if n in d.presets_objective_arcsec]
    first = ctx.settings["preset_check_runs"]
    options = dict(ctx.compare_options)
    if first < runs and options["execution"].chunk_size is None:
        options["execution"] = options["execution"]._replace(chunk_size=first)
    yaw = scheme_runs.ANGLES.index("yaw")
    study = aligncore.compare([d.scheme] + (presets if first == runs else []), runs=int(runs), time_s=T, **options)
    ours = study.results[0].stats
    out = {d.scheme.name: {**study.results[0].final["yaw"], "runs": int(runs)}}

    def compared(results, n):
        for r in results:
            if not np.array_equal(r.stats.final_ids, ours.final_ids[:n]):
                raise AssertionError("the check's schemes ran different run ids")
            out[r.scheme.name] = {
                **r.final["yaw"],
                "runs": int(n),
                "paired": paired_comparison(ours.final["euler"][:n, yaw], r.stats.final["euler"][:, yaw]),
            }

    if first == runs:
        compared(study.results[1:], runs)
        return out
    compared(aligncore.compare(presets, runs=first, time_s=T, **options).results, first)
    undecided = [s for s in presets if interval_verdict(out[s.name]["paired"]["ms_diff_ci95"], (0.0, 0.0)) is None]
    if undecided:  # their entries are replaced in place, so the order stays the design's, then the presets'
        compared(aligncore.compare(undecided, runs=int(runs), time_s=T, **options).results, runs)
    return out
