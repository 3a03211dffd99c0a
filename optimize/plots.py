"""The figures of a design, rendered to PNG bytes (written by :meth:`optimize.Design.save`)."""

import numpy as np

from aligncore import units
from aligncore.physics import scheme
from aligncore.studies.plots import figure as _figure
from aligncore.studies.plots import png_bytes as _png


def objective_history_png(history) -> bytes:
    """The objective against the iteration (fig_objective_history.png).

    Args:
        history: the iterates (:class:`~optimize.minimizer.Iterate`).

    Returns:
        The PNG file's bytes.
    """
    fig = _figure(figsize=(7, 4))
    ax = fig.subplots()
    ax.plot([h.iteration for h in history], [h.objective_arcsec for h in history], "o-")
    ax.set_xlabel("iteration")
    ax.set_ylabel("objective [arcsec]")
    ax.grid(alpha=0.3)
    return _png(fig)


def profile_png(best_scheme, paper_scheme=None) -> bytes:
    """The turntable angle against time (fig_profile.png).

    The designed scheme is drawn solid, the reference dashed.

    Args:
        best_scheme: the designed :class:`~aligncore.physics.scheme.Scheme`.
        paper_scheme: the reference scheme, or None.

    Returns:
        The PNG file's bytes.
    """
    fig = _figure(figsize=(8, 4))
    ax = fig.subplots()
    for s, style in ((best_scheme, "-"), (paper_scheme, "--")):
        if s is None:
            continue
        p = scheme.to_profile(s)
        tt = np.linspace(0, scheme.total_time_s(s), 6001)
        ax.plot(tt, units.rad_to_deg(np.asarray(scheme.table_angles(p, tt))).sum(-1), style, label=s.name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("turntable angle [deg]")
    ax.grid(alpha=0.3)
    ax.legend()
    return _png(fig)


def front_png(front) -> bytes:
    """The azimuth sigma against the alignment time (fig_front.png, :class:`~optimize.sweep.Front`).

    The designed schemes and every preset by the filter's final sigma (lines), the noise limit
    (dashed) and, where the front was checked, each scheme's Monte Carlo yaw RMS with its 95 %
    interval (error bars).

    Returns:
        The PNG file's bytes.
    """
    fig = _figure(figsize=(8, 5))
    ax = fig.subplots()
    t = np.asarray(front.times_s)
    ax.plot(t, [p.optimized_arcsec for p in front.points], "o-", color="k", label="optimized")
    names = sorted({n for p in front.points for n in p.design.presets_objective_arcsec})
    colors = dict(zip(names, ("C0", "C1", "C2", "C3", "C4")))
    for n in names:
        pts = [(p.time_s, p.design.presets_objective_arcsec[n]) for p in front.points if n in p.design.presets_objective_arcsec]
        ax.plot(*zip(*pts), "s-", color=colors[n], ms=4, label=n)
    ax.plot(t, [p.design.noise_limit_arcsec for p in front.points], "--", color="0.5", label="noise limit")
    shift = 0.006 * (t[-1] - t[0] if len(t) > 1 else t[0])
    for k, n in enumerate(["optimized"] + names):
        rows = [
            (p.time_s, p.check[p.design.scheme.name if n == "optimized" else n])
            for p in front.points
            if (p.design.scheme.name if n == "optimized" else n) in p.check
        ]
        if rows:
            tt = np.asarray([r[0] for r in rows]) + (k - len(names) / 2) * shift
            rms = np.asarray([r[1]["rms"] for r in rows])
            ci = np.asarray([r[1]["rms_ci95"] for r in rows])
            ax.errorbar(
                tt,
                rms,
                yerr=[rms - ci[:, 0], ci[:, 1] - rms],
                fmt="none",
                capsize=3,
                color="k" if n == "optimized" else colors[n],
            )
    if any(p.check for p in front.points):
        ax.plot([], [], "|", color="k", label="Monte Carlo yaw RMS, 95 %")
    ax.set_xlabel("alignment time [s]")
    ax.set_ylabel("azimuth sigma [arcsec]")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return _png(fig)
