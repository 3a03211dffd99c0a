"""Figures of a scheme comparison (the paper's Figures 8-13), written as PNG.

Uses matplotlib's object API (no pyplot global state); every file is written atomically.
Units at this edge: arcsec, deg/s, deg/h, micro-g, ppm. matplotlib is imported when the first
figure is drawn, not with this module: a study that writes no figure does without its import
(about 1 s on the 2-core CPU).
"""

import io

import numpy as np

from .. import filter as kf
from .. import units
from ..io.atomic import atomic_write_bytes
from ..physics import scheme as scheme_mod


def figure(**kw):
    """A matplotlib ``Figure(**kw)`` (imported here, on first use), drawn with the Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig) -> bytes:
    """The PNG file of a :func:`figure` (110 dpi, tight bounding box)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def _save(fig, path):
    atomic_write_bytes(path, png_bytes(fig))


def z_gyro_input(path, schemes):
    """Figure 8: z-axis turntable rate of each scheme (deg/s) against time."""
    fig = figure(figsize=(8, 2.2 * len(schemes)))
    axes = fig.subplots(len(schemes), 1, sharex=True, squeeze=False)[:, 0]
    for ax, s in zip(axes, schemes):
        p = scheme_mod.to_profile(s)
        t = np.linspace(0.0, scheme_mod.total_time_s(s), 6001)
        w = np.asarray(scheme_mod.turntable_rate_p(p, t))
        for i, a in enumerate("xyz"):
            if np.any(w[:, i] != 0) or a == "z":
                ax.plot(t, units.rad_to_deg(w[:, i]), label=f"{a} axis")
        ax.set_ylabel("rate [deg/s]")
        ax.set_title(s.name, fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(fontsize=8)
    _save(fig, path)


def _curves(path, title, ylabel, series, logy=False):
    """series: list of (label, t, y, style)."""
    fig = figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for label, t, y, style in series:
        ax.plot(t, y, style, label=label, lw=1.2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    if logy:
        ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    _save(fig, path)


def comparison_figures(out_dir, schemes, summaries, fcfg):
    """Figures 8-13 into ``out_dir``; summaries: montecarlo.Summary per scheme (same order)."""
    out = []
    z_gyro_input(out_dir / "fig08_z_gyro_input.png", schemes)
    out.append("fig08_z_gyro_input.png")
    colours = ["C0", "C1", "C2", "C3", "C4", "C5", "C6"]
    a = units.rad_to_arcsec
    lvl = []
    for i, (s, m) in enumerate(zip(schemes, summaries)):
        c = colours[i % len(colours)]
        lvl.append((f"{s.name} pitch", m.t_s, a(m.rms["euler"][:, 0]), c + "-"))
        lvl.append((f"{s.name} roll", m.t_s, a(m.rms["euler"][:, 1]), c + "--"))
    _curves(
        out_dir / "fig09_level_rms.png", "Horizontal attitude error, RMS over runs (Figure 9)", "RMS [arcsec]", lvl, logy=True
    )
    out.append("fig09_level_rms.png")
    az = []
    for i, (s, m) in enumerate(zip(schemes, summaries)):
        c = colours[i % len(colours)]
        az.append((f"{s.name} yaw RMS", m.t_s, a(m.rms["euler"][:, 2]), c + "-"))
        az.append((f"{s.name} filter sigma", m.t_s, a(m.filter_sigma[:, 2]), c + ":"))
    _curves(
        out_dir / "fig10_azimuth_rms.png", "Azimuth error, RMS over runs and filter sigma (Figure 10)", "[arcsec]", az, logy=True
    )
    out.append("fig10_azimuth_rms.png")
    for name, block, fig_no, unit, conv in [
        ("gyro bias", "eps", 11, "deg/h", units.radps_to_dph),
        ("accelerometer bias", "nabla", 12, "ug", units.mps2_to_ug),
        ("z-gyro scale factor", "dkg", 13, "ppm", units.ratio_to_ppm),
    ]:
        sl = kf.states.block(fcfg, block)
        if sl is None:
            continue
        names = kf.state_names(fcfg)[sl]
        ser = []
        for i, (s, m) in enumerate(zip(schemes, summaries)):
            c = colours[i % len(colours)]
            styles = ["-", "--", "-."]
            for j, nm in enumerate(names):
                ser.append((f"{s.name} {nm}", m.t_s, conv(m.std["error"][:, sl][:, j]), c + styles[j % 3]))
        fname = f"fig{fig_no}_{block}_estimation_sigma.png"
        _curves(out_dir / fname, f"Sigma of the {name} estimation error over runs (Figure {fig_no})", f"[{unit}]", ser, logy=True)
        out.append(fname)
    return out
