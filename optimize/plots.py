"""The figures of a design, rendered to PNG bytes (written by :meth:`optimize.Design.save`)."""

import io

import numpy as np

from aligncore import units
from aligncore.physics import scheme


def _figure(**kw):
    from matplotlib.figure import Figure  # imported when drawn: the CLI starts without matplotlib

    return Figure(**kw)


def _png(fig) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def objective_history_png(history) -> bytes:
    """The objective against the iteration (fig_objective_history.png).

    Args:
        history: the iterates (:class:`~optimize.design.Iterate`).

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
