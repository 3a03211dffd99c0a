"""From a static log to an IMU spec: the Allan deviation of every axis, its noise terms, imu.toml.

:func:`characterize` is what ``aligncore characterize`` calls. It reads a log of a still IMU
(:mod:`aligncore.io.logs`), refuses one that turns or tilts (:func:`static_check`), computes the
overlapping Allan deviation of each gyro and accelerometer axis and fits its noise terms with
their 95 % intervals (:mod:`aligncore.studies.allan`). :meth:`Characterization.save` writes:

* ``imu.toml``: an IMU spec that ``compare``, ``align`` and ``optimize`` read as it is
  (:mod:`aligncore.io.imu_files`). Measured: the ARW, the VRW and the gyro Markov drift (the
  flat bottom) with its correlation time, per axis. What a static log cannot give (turn-on
  biases, scale factors, misalignments) is the base spec's (``base_spec``), or zero; the
  comments say which value is measured and which is given.
* ``allan.json``: every tau, sigma, interval and edf per axis, the fitted terms (quantisation,
  white noise, Markov drift, rate random walk, bias instability) with their intervals, and why
  a term is not resolved (the length of log it needs).
* ``fig_allan.png``: the deviations (log-log) with their intervals, the fitted model and its terms.
"""

import math
from typing import NamedTuple

import numpy as np

from .. import units
from ..filter import still_base
from ..io import imu_files, json_files, logs, output_sets
from ..io.atomic import atomic_write_bytes, atomic_write_text
from ..physics import earth, sensor_errors
from . import allan, outputs, plots

#: The axes in the order of the files: gyro x, y, z, then accelerometer x, y, z.
AXES = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")

#: The window over which :func:`static_check` averages the rate and the specific force, s.
STATIC_WINDOW_S = 10.0

#: A window whose rate, less the log's median rate, turns the IMU by more than this is a turn, deg.
TURN_LIMIT_DEG = 1.0

#: A window whose specific force points more than this away from the log's median direction is a tilt, deg.
TILT_LIMIT_DEG = 1.0

#: The white noise is read at tau = 1 s: the log must reach it at a tenth of its length, s.
MIN_DURATION_S = 1.0 / allan.MAX_TAU_FRACTION

#: Edge units of each sensor: (rate unit, its conversion from SI, per-term units and conversions).
_UNITS = {
    "gyro": {
        "rate": ("deg/h", units.radps_to_dph),
        "quantization": ("arcsec", units.rad_to_arcsec),
        "white": ("deg/sqrt(h)", units.radpsrs_to_dpsh),
        "markov": ("deg/h", units.radps_to_dph),
        "rate_random_walk": ("deg/h/sqrt(h)", lambda k: units.radps_to_dph(k) * math.sqrt(units.HOUR)),
        "bias_instability": ("deg/h", units.radps_to_dph),
    },
    "accel": {
        "rate": ("ug", units.mps2_to_ug),
        "quantization": ("m/s", lambda q: q),
        "white": ("ug/sqrt(Hz)", units.mpsrs_to_ugrthz),
        "markov": ("ug", units.mps2_to_ug),
        "rate_random_walk": ("ug/sqrt(s)", units.mps2_to_ug),
        "bias_instability": ("ug", units.mps2_to_ug),
    },
}

#: The spec keys a static log measures (ImuSpec fields), and the term each comes from.
MEASURED_KEYS = {
    "gyro_arw_dpsh": ("gyro", "white"),
    "accel_vrw_ug_rthz": ("accel", "white"),
    "gyro_markov_dph": ("gyro", "markov"),
    "gyro_markov_tau_s": ("gyro", "markov"),
}


class Characterization(NamedTuple):
    """What :func:`characterize` measured.

    Attributes:
        log: the log (:class:`~aligncore.io.logs.ImuLog`).
        fits: {axis (:data:`AXES`): :class:`~aligncore.studies.allan.AxisFit`}, SI.
        spec: the :class:`~aligncore.physics.sensor_errors.ImuSpec` of imu.toml.
        sources: {spec key: "measured", "given" (the base spec) or "default" (zero)}.
        notes: what the log did not resolve, and why (str each).
        summary: allan.json's content.
        base: what the given values came from ("--base-spec FILE", a preset, or None).
    """

    log: logs.ImuLog
    fits: dict
    spec: sensor_errors.ImuSpec
    sources: dict
    notes: tuple
    summary: dict
    base: str | None

    def imu_toml(self) -> str:
        """The text of imu.toml: the spec in edge units, each line saying whether it is measured or given."""
        return imu_toml(self)

    def save(self, out_dir, figure: bool = True) -> list:
        """Write imu.toml, allan.json, fig_allan.png and manifest.json into ``out_dir`` as one set; returns their names."""
        out = outputs.check_out_dir(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        with output_sets.locked(out, wait_s=outputs.SAVE_WAIT_S), output_sets.writing(out) as written:
            atomic_write_text(out / "imu.toml", self.imu_toml())
            atomic_write_text(out / "allan.json", json_files.dumps(self.summary, indent=1) + "\n")
            written += ["imu.toml", "allan.json"]
            if figure:
                atomic_write_bytes(out / "fig_allan.png", plots.png_bytes(allan_figure(self)))
                written.append("fig_allan.png")
        return written


def _where(log, a, b):
    name = "ImuLog" if log.path is None else log.path
    t = f"t = {float(log.t_s[a]):.6g}-{float(log.t_s[b]):.6g} s"
    if log.lines is not None:
        return f"{name}: lines {int(log.lines[a])}-{int(log.lines[b])} ({t})"
    return f"{name}: rows {a}-{b} ({t})"


def static_check(log: logs.ImuLog) -> None:
    """Refuse a log whose IMU turns or tilts (ValueError naming the lines and the times).

    The rate and the specific force are averaged over windows of ``STATIC_WINDOW_S`` (a tenth
    of the log if that is shorter). A window turns when its rate, less the log's median rate
    (earth rate and gyro bias), turns the IMU by more than ``TURN_LIMIT_DEG`` over the window;
    it tilts when its specific force points more than ``TILT_LIMIT_DEG`` away from the log's
    median direction. Noise is far below either: a MEMS gyro of 0.3 deg/sqrt(h) drifts 0.016 deg
    in 10 s.
    """
    dt = float(log.dt_s)
    n = log.t_s.shape[0]
    b = max(1, min(int(round(STATIC_WINDOW_S / dt)), n // 10 or 1))
    nb = n // b
    rate = np.asarray(log.dtheta_rad[: nb * b]).reshape(nb, b, 3).sum(1) / (b * dt)
    force = np.asarray(log.dv_mps[: nb * b]).reshape(nb, b, 3).sum(1) / (b * dt)
    turn = np.degrees(np.linalg.norm(rate - np.median(rate, axis=0), axis=1) * b * dt)
    ref = np.median(force, axis=0)
    cos = force @ ref / (np.linalg.norm(force, axis=1) * np.linalg.norm(ref) + 1e-300)
    tilt = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    for bad, what, limit, cols in (
        (turn > TURN_LIMIT_DEG, turn, TURN_LIMIT_DEG, "dtheta_x,dtheta_y,dtheta_z"),
        (tilt > TILT_LIMIT_DEG, tilt, TILT_LIMIT_DEG, "dv_x,dv_y,dv_z"),
    ):
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            kind = (
                f"the IMU turns by {what[k]:.3g} deg over {b * dt:g} s beyond the log's median rate"
                if cols.startswith("dtheta")
                else f"the specific force tilts by {what[k]:.3g} deg from the log's median direction over {b * dt:g} s"
            )
            raise ValueError(
                f"{_where(log, k * b, k * b + b - 1)}, columns {cols}: {kind} (limit {limit:g} deg): "
                "characterize needs a static log (a still IMU on a still base)"
            )


def characterize(log, *, base_spec=None, site: earth.Site | None = None, gaps: str = "refuse") -> Characterization:
    """The noise terms of a still IMU from its log, and the IMU spec they make.

    Args:
        log: a CSV path (:mod:`aligncore.io.logs`) or an :class:`~aligncore.io.logs.ImuLog`
            of a still IMU on a still base.
        base_spec: where the terms a static log cannot measure come from (turn-on biases,
            scale factors, misalignments, and any noise term the log does not resolve): a
            preset name, an IMU TOML path or an ImuSpec; None: zero, stated in imu.toml.
        site: the site, for the still-base check of the specific force against gravity
            (default the paper's; the check allows 50 %).
        gaps: a timing fault in the stamps: "refuse" it or use only the "first-segment".

    Returns:
        :class:`Characterization` (nothing written until :meth:`Characterization.save`).

    Raises:
        ValueError: what the log reader refuses (file, line, column); a log that turns or tilts
            (:func:`static_check`, naming the lines and the times); a log shorter than
            ``MIN_DURATION_S`` (too short for the ARW and VRW at tau = 1 s, naming the length it
            needs); a bad ``base_spec``.

    Example:
        >>> import numpy as np, aligncore as ac
        >>> rng = np.random.default_rng(0)
        >>> n, dt = 20000, 0.01
        >>> dth = 1e-4 * np.sqrt(dt) * rng.standard_normal((n, 3))
        >>> dv = np.array([0.0, 0.0, 9.79 * dt]) + 1e-4 * np.sqrt(dt) * rng.standard_normal((n, 3))
        >>> log = ac.ImuLog(np.arange(1, n + 1) * dt, dth, dv, None, dt, 0.0)
        >>> c = ac.characterize(log)
        >>> round(c.summary["axes"]["gyro_x"]["terms"]["white"]["value"], 2)  # deg/sqrt(h): 1e-4 rad/sqrt(s)
        0.34
    """
    source = "ImuLog" if isinstance(log, logs.ImuLog) else str(log)
    base_name = None
    if base_spec is None:
        base = sensor_errors.make_spec(where="base_spec")
    elif isinstance(base_spec, sensor_errors.ImuSpec):
        base, base_name = base_spec, "ImuSpec"
    elif isinstance(base_spec, str):
        base, base_name = imu_files.resolve(base_spec), base_spec
    else:
        raise ValueError(f"base_spec: expected a preset name, a TOML path or an ImuSpec, got {base_spec!r}")
    if not isinstance(log, logs.ImuLog):
        log = logs.read_imu_csv(log, gaps=gaps)
    site = earth.site() if site is None else site
    dt = float(log.dt_s)
    n = int(log.t_s.shape[0])
    duration = n * dt
    if duration < MIN_DURATION_S:
        raise ValueError(
            f"{source}: the log lasts {duration:g} s ({n} rows at {dt:g} s): too short for the ARW and the VRW, "
            f"read at tau = 1 s on taus up to a tenth of the log: it needs at least {MIN_DURATION_S:g} s"
        )
    still_base.still_base_check(log, float(earth.gravity(site.lat_rad, site.height_m)))
    static_check(log)

    fits = {}
    for i, axis in enumerate(AXES):
        d = (log.dtheta_rad if i < 3 else log.dv_mps)[:, i % 3]
        fits[axis] = allan.fit_terms(d, dt)

    edge = imu_files.spec_to_dict(base)
    sources = {k: ("given" if base_name is not None else "default") for k in sensor_errors.SPEC_KEYS}
    notes = []
    for key, (sensor, term) in MEASURED_KEYS.items():
        axes = [a for a in AXES if a.startswith(sensor)]
        ts = [fits[a].terms[term] for a in axes]
        missing = [a for a, t in zip(axes, ts) if not t.resolved]
        if missing:
            if key != "gyro_markov_tau_s":
                notes.append(
                    f"{key}: not measured on {', '.join(missing)} ("
                    + "; ".join(f"{a}: {t.note}" for a, t in zip(axes, ts) if not t.resolved)
                    + f"); imu.toml keeps the {'given' if base_name else 'default'} value"
                )
            continue
        conv = _UNITS[sensor][term][1]
        if key == "gyro_markov_tau_s":
            edge[key] = [float(t.tau_s) for t in ts]
        elif key == "accel_vrw_ug_rthz":
            edge[key] = [float(units.mpsrs_to_ugrthz(t.value)) for t in ts]
        else:
            edge[key] = [float(conv(t.value)) for t in ts]
        sources[key] = "measured"
    if sources["gyro_markov_dph"] != "measured":
        sources["gyro_markov_tau_s"] = sources["gyro_markov_dph"]
    fixed = edge.pop("fixed")
    spec = sensor_errors.make_spec(where="imu.toml", fixed=fixed, **edge)
    summary = _summary(source, log, fits, spec, sources, notes, base_name)
    return Characterization(log, fits, spec, sources, tuple(notes), summary, base_name)


def _term_dict(sensor, term: allan.Term) -> dict:
    unit, conv = _UNITS[sensor][term.name]
    f = lambda v: None if v is None or not math.isfinite(v) else float(conv(v))  # noqa: E731
    out = {"value": f(term.value), "lo": f(term.lo), "hi": f(term.hi), "unit": unit, "resolved": term.resolved, "note": term.note}
    if term.name == "markov":
        out.update(tau_s=term.tau_s, tau_lo_s=term.tau_lo_s, tau_hi_s=term.tau_hi_s)
    return out


def _summary(source, log, fits, spec, sources, notes, base_name) -> dict:
    axes = {}
    for axis, fit in fits.items():
        sensor = axis.split("_")[0]
        unit, conv = _UNITS[sensor]["rate"]
        c = fit.curve
        b_unit, b_conv = _UNITS[sensor]["bias_instability"]
        axes[axis] = {
            "unit": unit,
            "tau_s": c.tau_s.tolist(),
            "factor": c.factors.tolist(),
            "sigma": [float(conv(v)) for v in c.sigma],
            "lo": [float(conv(v)) for v in c.lo],
            "hi": [float(conv(v)) for v in c.hi],
            "edf": c.edf.tolist(),
            "noise_type_alpha": c.alpha.tolist(),
            "model_sigma": [float(conv(v)) for v in fit.model_sigma],
            "terms": {name: _term_dict(sensor, t) for name, t in fit.terms.items()},
            "bias_instability": {
                "value": None if fit.bias_instability_note else float(b_conv(fit.bias_instability[0])),
                "lo": float(b_conv(fit.bias_instability[1])),
                "hi": float(b_conv(fit.bias_instability[2])),
                "unit": b_unit,
                "tau_s": None if fit.bias_instability_note else fit.bias_instability_tau_s,
                "resolved": fit.bias_instability_note is None,
                "not_resolved": fit.bias_instability_note,
                "note": "sigma at the flat bottom (the fitted deviation's first local minimum) over "
                "sqrt(2 ln 2 / pi); its interval is that tau's simultaneous (Bonferroni) one",
            },
            "model_consistent": fit.consistent,
        }
    return {
        "log": source,
        "rows": int(log.t_s.shape[0]),
        "sample_interval_s": float(log.dt_s),
        "duration_s": float(log.t_s.shape[0] * log.dt_s),
        "confidence": allan.CONFIDENCE,
        "method": {
            "deviation": "overlapping Allan deviation of the rate (increments / dt), octave taus up to a tenth of the log",
            "interval_per_tau": "chi-square with the equivalent degrees of freedom of the overlapping estimator "
            "(NIST SP 1065 Table 5) for the noise type of the fitted model's local slope",
            "terms": "sigma^2 = 3 Q^2 / tau^2 + N^2 / tau + s^2 g(tau / T) + K^2 tau / 3 (g: a Gauss-Markov rate), "
            "least squares >= 0 weighted by the edf; term intervals simultaneous: the model with that value "
            "(the others fitted again) within every tau's Bonferroni interval",
            "noise_type_alpha": "2 white phase (quantisation), 0 white rate, -1 flicker rate, -2 random-walk rate",
        },
        "axes": axes,
        "spec": {k: {"value": v, "source": sources[k]} for k, v in imu_files.spec_to_dict(spec).items() if k != "fixed"},
        "base_spec": base_name,
        "notes": list(notes),
    }


def imu_toml(c: Characterization) -> str:
    """The text of imu.toml (:meth:`Characterization.save`): TOML that :func:`aligncore.io.imu_files.loads` reads."""
    s = c.summary
    base = {
        "given": f"given (base spec {c.base})",
        "default": "default: zero (not measurable from a static log; give --base-spec)",
        "measured": "measured",
    }
    lines = [
        f"# IMU spec from `aligncore characterize` of {s['log']} ({s['rows']} rows, {s['sample_interval_s']:g} s, "
        f"{s['duration_s']:g} s)",
        "# measured: the Allan deviation's white noise (ARW, VRW at tau = 1 s) and the gyro Markov drift (flat bottom,",
        "# correlation time); 95 % intervals, quantisation, rate random walk and bias instability are in allan.json.",
        "# A static log cannot measure turn-on biases, scale factors or misalignments: they are "
        + ("the base spec's." if c.base else "zero (no --base-spec)."),
    ]
    for axis in AXES:
        f = c.fits[axis]
        sensor = axis.split("_")[0]
        q, k = f.terms["quantization"], f.terms["rate_random_walk"]
        bu, bc = _UNITS[sensor]["bias_instability"]
        parts = [
            f"bias instability {bc(f.bias_instability[0]):.4g} {bu} at tau {f.bias_instability_tau_s:g} s"
            if f.bias_instability_note is None
            else f"bias instability not resolved (<= {bc(f.bias_instability[2]):.4g} {bu})"
        ]
        for t in (q, k):
            u, cv = _UNITS[sensor][t.name]
            parts.append(
                f"{t.name.replace('_', ' ')} {cv(t.value):.4g} {u}"
                if t.resolved
                else f"{t.name.replace('_', ' ')} not resolved (<= {cv(t.hi):.4g} {u})"
                if math.isfinite(t.hi)
                else f"{t.name.replace('_', ' ')} not resolved"
            )
        lines.append(f"# {axis}: " + "; ".join(parts) + " (not in the spec model)")
    for note in c.notes:
        lines.append(f"# note: {note}")
    body = imu_files.dumps(c.spec).splitlines()
    for line in body:
        key = line.split("=")[0].strip()
        lines.append(line if key == "fixed" else f"{line}  # {base[c.sources[key]]}")
    return "\n".join(lines) + "\n"


def allan_figure(c: Characterization):
    """The figure of fig_allan.png: per sensor the deviation of each axis with its intervals, the fit and its terms."""
    fig = plots.figure(figsize=(11, 4.8))
    axes = fig.subplots(1, 2)
    colours = ("C0", "C1", "C2")
    for ax, sensor in zip(axes, ("gyro", "accel")):
        unit, conv = _UNITS[sensor]["rate"]
        for j, axis in enumerate(a for a in AXES if a.startswith(sensor)):
            f = c.fits[axis]
            cu = f.curve
            s = conv(cu.sigma)
            ax.errorbar(
                cu.tau_s,
                s,
                yerr=[s - conv(cu.lo), conv(cu.hi) - s],
                fmt="o",
                ms=3,
                color=colours[j],
                lw=0.8,
                label=f"{axis[-1]} measured (95 %)",
            )
            tt = np.geomspace(cu.tau_s[0], cu.tau_s[-1], 200)
            F = allan.basis(tt, f.markov_tau_s if math.isfinite(f.markov_tau_s) else 1.0)
            ax.plot(tt, conv(np.sqrt(F @ f.coefficients)), "-", color=colours[j], lw=1.2, label=f"{axis[-1]} fit")
            for k, (name, style) in enumerate(zip(allan.TERMS, (":", "--", "-.", (0, (1, 3))))):
                if f.coefficients[k] > 0 and f.terms[name].resolved:
                    ax.plot(tt, conv(np.sqrt(F[:, k] * f.coefficients[k])), linestyle=style, color=colours[j], lw=0.8, alpha=0.7)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("tau [s]")
        ax.set_ylabel(f"Allan deviation [{unit}]")
        ax.set_title(
            f"{'gyros' if sensor == 'gyro' else 'accelerometers'}: fit (solid), terms: white --, Markov -., "
            "quantisation :, rate random walk dotted",
            fontsize=7,
        )
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, ncol=2)
    return fig
