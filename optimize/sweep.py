"""How accuracy buys time: a designed scheme per alignment time, beside every preset and the noise limit.

:func:`sweep_time` designs a scheme (:func:`~optimize.design.optimize_scheme`) at each of a
list of total times, scores every preset scaled to that time with the same objective, puts
the noise limit of gyrocompassing beside them and checks each time by a Monte Carlo of the
designed scheme and the presets (:mod:`optimize.check`): a :class:`Front`. Each design is
warm-started from the design of the time before it (the same dwell shares and turn angles), so
the front follows one family of schemes and converges in a few iterations. :class:`Context`
and :func:`design_at` are shared with the target search (:mod:`optimize.target`).
"""

import math
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from aligncore import filter as kf
from aligncore._base import validate
from aligncore.io import imu_files, json_files, scheme_files
from aligncore.physics import sensor_errors
from aligncore.studies import montecarlo as mc

from . import check as check_mod
from . import design, minimizer, parametrize, plots
from . import options as options_mod

#: The files :meth:`Front.save` writes.
FRONT_FILES = ("front.json", "front.txt", "fig_front.png")


#: The first design's start of a sweep or a search (scaled to its time).
DEFAULT_START = "three-position"


def parse_times(spec) -> tuple:
    """The alignment times of a sweep: ``"START:STOP:N"`` (N times evenly spaced, whole seconds) or ``"T1,T2,..."``.

    Args:
        spec: the text, or a sequence of times, s.

    Returns:
        The times, s, increasing, as floats.

    Raises:
        ValueError: naming ``sweep_time`` and the value: not of either form, N < 2, a time that is
            not positive and finite, or times that are not increasing.

    Example:
        >>> parse_times("120:960:8")
        (120.0, 240.0, 360.0, 480.0, 600.0, 720.0, 840.0, 960.0)
        >>> parse_times("600,300")
        Traceback (most recent call last):
        ValueError: sweep_time: the times must increase, got (600.0, 300.0)
    """
    bad = ValueError(f"sweep_time: expected START:STOP:N (s, s, count >= 2) or T1,T2,... (s), got {spec!r}")
    if isinstance(spec, str):
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise bad
            try:
                a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            except ValueError:
                raise bad from None
            if n < 2 or not (math.isfinite(a) and math.isfinite(b)) or b <= a:
                raise bad
            times = tuple(float(round(x)) for x in np.linspace(a, b, n))
        else:
            try:
                times = tuple(float(x) for x in spec.split(","))
            except ValueError:
                raise bad from None
    elif isinstance(spec, (tuple, list, np.ndarray)):
        times = tuple(float(x) for x in spec)
    else:
        raise bad
    if not times:
        raise bad
    for i, x in enumerate(times):
        validate.positive(f"sweep_time[{i}]", x)
    if any(b <= a for a, b in zip(times, times[1:])):
        raise ValueError(f"sweep_time: the times must increase, got {times}")
    return times


class FrontPoint(NamedTuple):
    """One alignment time of a :class:`Front`.

    Attributes:
        time_s: the total alignment time, s.
        design: the :class:`~optimize.design.Design` at that time (its presets' objectives and
            the noise limit included).
        check: scheme name -> the Monte Carlo's final yaw figures, arcsec (``rms``,
            ``rms_ci95``, ``std``, ``std_ci95``, ``mean``, ``mean_ci95``; see
            :func:`aligncore.studies.scheme_runs.final_figures`) and its ``runs``; each preset's
            with ``paired``, the designed scheme against it run by run over the preset's runs
            (:func:`check_mod.paired_comparison`); empty without a check.
        check_runs: the Monte Carlo's runs of the designed scheme (0: no check).
        design_s: wall time of the design, s (compile included).
        check_s: wall time of the Monte Carlo check, s (compile included).
    """

    time_s: float
    design: design.Design
    check: dict
    check_runs: int
    design_s: float = math.nan
    check_s: float = math.nan

    @property
    def optimized_arcsec(self) -> float:
        """The designed scheme's objective (the filter's azimuth sigma at the end), arcsec."""
        return self.design.best_objective_arcsec

    @property
    def gap_to_noise_limit_pct(self) -> float:
        """How far the designed scheme sits above the noise limit, percent of the limit."""
        return 100.0 * (self.optimized_arcsec / self.design.noise_limit_arcsec - 1.0)

    @property
    def beats_presets_by_mc(self) -> dict:
        """Preset -> whether the designed scheme's final yaw error is smaller, by the paired Monte Carlo comparison.

        True when the 95 % interval of the mean difference of squared errors over the same runs
        (:func:`check_mod.paired_comparison`) lies below zero, False when above, None when it holds zero;
        empty without a check.
        """
        return {
            n: check_mod.interval_verdict(c["paired"]["ms_diff_ci95"], (0.0, 0.0)) for n, c in self.check.items() if "paired" in c
        }

    def to_dict(self) -> dict:
        """JSON-ready: the figures of this time (arcsec, s, deg), the designed scheme and the check."""
        d = self.design
        return {
            "time_s": self.time_s,
            "optimized_arcsec": self.optimized_arcsec,
            "presets_arcsec": d.presets_objective_arcsec,
            "presets_outside_limits": d.settings.get("presets_outside_limits", {}),
            "noise_limit_arcsec": d.noise_limit_arcsec,
            "gap_to_noise_limit_pct": self.gap_to_noise_limit_pct,
            "stop_reason": d.stop_reason,
            "iterations": len(d.history) - 1,
            "best": d.best._asdict(),
            "scheme": scheme_files.to_dict(d.scheme),
            "check_runs": self.check_runs,
            "check_yaw_arcsec": self.check,
            "beats_presets_by_mc": self.beats_presets_by_mc,
            "design_s": self.design_s,
            "check_s": self.check_s,
        }


class Front(NamedTuple):
    """A designed scheme per alignment time beside the presets and the noise limit (:func:`sweep_time`).

    Attributes:
        points: one :class:`FrontPoint` per time, in increasing time.
        settings: the sweep's settings, JSON-ready.
    """

    points: tuple
    settings: dict

    @property
    def times_s(self) -> tuple:
        """The alignment times, s."""
        return tuple(p.time_s for p in self.points)

    def to_dict(self) -> dict:
        """JSON-ready: every point (:meth:`FrontPoint.to_dict`) and the settings."""
        return {"points": [p.to_dict() for p in self.points], "settings": self.settings}

    def table(self) -> str:
        """A text table: per time the designed sigma, each preset's, the noise limit, the gap and the Monte Carlo check.

        Every figure is the filter's final azimuth sigma (the design's objective), arcsec; a preset
        that does not exist at a time (rotation off its 60 s grid) shows as ``-``. The check columns
        are the Monte Carlo's final yaw RMS with its 95 % interval, and whether the designed
        scheme beats every preset by the paired comparison (:attr:`FrontPoint.beats_presets_by_mc`),
        with the best preset's runs where they are fewer than the designed scheme's. A preset
        marked ``*`` breaks the turntable's limits (acceleration, angle range).
        """
        names = list(design.PRESETS)
        head = ["time s", "optimized"] + names + ["noise limit", "gap %"]
        checked = any(p.check for p in self.points)
        if checked:
            head += ["MC optimized", "MC best preset", "MC beats all"]
        rows, marked = [], False
        for p in self.points:
            pre = p.design.presets_objective_arcsec
            unfit = p.design.settings.get("presets_outside_limits", {})
            marked |= any(n in unfit for n in pre)
            row = [f"{p.time_s:g}", f"{p.optimized_arcsec:.2f}"] + [
                (f"{pre[n]:.2f}" + ("*" if n in unfit else "")) if n in pre else "-" for n in names
            ]
            row += [f"{p.design.noise_limit_arcsec:.2f}", f"{p.gap_to_noise_limit_pct:.1f}"]
            if checked:
                own = p.check.get(p.design.scheme.name)
                others = {n: c for n, c in p.check.items() if n != p.design.scheme.name}
                best = min(others, key=lambda n: others[n]["rms"]) if others else None
                verdicts = list(p.beats_presets_by_mc.values())
                fewer = best and others[best].get("runs", p.check_runs) < p.check_runs
                row += [
                    check_mod.format_check(own) if own else "-",
                    f"{best} {check_mod.format_check(others[best])}" + (f" ({others[best]['runs']} runs)" if fewer else "")
                    if best
                    else "-",
                    "-"
                    if not verdicts
                    else "yes"
                    if all(v is True for v in verdicts)
                    else "no"
                    if any(v is False for v in verdicts)
                    else "unresolved",
                ]
            rows.append(row)
        width = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
        line = lambda r: "  ".join(x.rjust(w) for x, w in zip(r, width))  # noqa: E731
        note = ["* this preset does not fit the turntable's limits (report: presets_outside_limits)"] if marked else []
        return "\n".join([line(head)] + [line(r) for r in rows] + note) + "\n"

    def render(self) -> dict:
        """The files :meth:`save` writes, rendered in memory: name -> bytes, in the order of :data:`FRONT_FILES`."""
        return {
            "front.json": (json_files.dumps(self.to_dict(), indent=2) + "\n").encode("utf-8"),
            "front.txt": self.table().encode("utf-8"),
            "fig_front.png": plots.front_png(self),
        }

    def save(self, out_dir) -> list:
        """Write front.json, front.txt and fig_front.png into ``out_dir`` as one set (manifest last, under its lock).

        Every file is rendered before the first is written; earlier files stay as they were if
        rendering fails. Returns the names written.
        """
        return design.save_set(out_dir, self.render)


class Context(NamedTuple):
    """What every design and check of a sweep shares, validated once."""

    spec: object
    site: object
    design_options: dict
    compare_options: dict
    settings: dict
    limits: dict  # the template's turntable fields (Turntable.template_fields)


def context(
    *,
    imu,
    site,
    filter,
    turntable,
    optimiser,
    level_weight,
    velocity_noise_mps,
    initial_velocity_sigma_mps,
    check_runs,
    check_seed,
    execution,
    preset_check_runs=None,
) -> Context:
    """The :class:`Context` of a sweep or a target search: every option validated once (ValueError naming it)."""
    spec = imu_files.resolve(imu) if isinstance(imu, str) else imu
    if not isinstance(spec, sensor_errors.ImuSpec):
        raise ValueError(f"imu: expected a preset name, a TOML path or an ImuSpec, got {imu!r}")
    site_obj, site_deg_m = design._site(site)
    if not isinstance(filter, kf.FilterConfig):
        raise ValueError(f"filter: expected a FilterConfig, got {filter!r}")
    if not validate.is_whole(check_runs) or check_runs < 0 or check_runs == 1:
        raise ValueError(f"check_runs: must be 0 (no Monte Carlo check) or a whole number >= 2, got {check_runs!r}")
    if preset_check_runs is not None and (not validate.is_whole(preset_check_runs) or preset_check_runs < 2):
        raise ValueError(
            f"preset_check_runs: must be a whole number >= 2 or None (every preset runs check_runs), got {preset_check_runs!r}"
        )
    preset_check_runs = int(check_runs) if preset_check_runs is None else min(int(preset_check_runs), int(check_runs))
    check_seed = validate.seed("check_seed", check_seed)
    mc.check_execution(execution)
    options_mod.check_turntable(turntable)
    options_mod.check_optimiser(optimiser)
    limits = turntable.template_fields()
    tuning = {"velocity_noise_mps": velocity_noise_mps, "initial_velocity_sigma_mps": initial_velocity_sigma_mps}
    design_options = dict(
        imu=spec,
        site=site_obj,
        filter=filter,
        turntable=turntable,
        optimiser=optimiser,
        level_weight=level_weight,
        execution=mc.Execution(n_devices=execution.n_devices),
        **tuning,
    )
    compare_options = dict(
        imu=spec,
        site=site_obj,
        filter=filter,
        rate_limit_dps=turntable.rate_limit_dps,
        seed=check_seed,
        execution=execution,
        figures=False,
        **tuning,
    )
    settings = {
        "imu": imu if isinstance(imu, str) else "custom",
        "site_deg_m": site_deg_m,
        "filter_states": kf.state_names(filter),
        "rate_limit_dps": turntable.rate_limit_dps,
        "min_dwell_s": turntable.min_dwell_s,
        "level_weight": level_weight,
        "method": optimiser.method,
        "iterations": optimiser.iterations,
        "tol_arcsec": optimiser.tol_arcsec,
        "check_runs": int(check_runs),
        "preset_check_runs": preset_check_runs,
        "check_seed": check_seed,
        "objective": "final",
        "accel_limit_dps2": turntable.accel_limit_dps2,
        "angle_range_deg": turntable.angle_range_deg,
        **tuning,
    }
    return Context(spec, site_obj, design_options, compare_options, settings, limits)


def design_at(ctx: Context, time_s, start, positions, axes, warm, log):
    """The :class:`~optimize.design.Design` at ``time_s``: warm-started from design ``warm``, else from ``start`` scaled to it.

    Without a start or a warm design, from ``positions`` equal dwells turning about ``axes``.
    """
    if warm is not None:
        t = warm.template._replace(total_s=float(time_s))
        start, positions, axes = parametrize.to_scheme(parametrize.check_template(t), warm.params, "warm start"), None, None
    d = design.optimize_scheme(
        start, positions=positions, axes=axes, total_time_s=float(time_s), log=log, on_failure="stop", **ctx.design_options
    )
    if d.stop_reason == minimizer.INTERRUPTED:  # a Ctrl-C ends the whole sweep or search, not one design
        raise KeyboardInterrupt
    return d


def check_times(times, start, positions, axes, limits):
    """Refuse, before any design, a time that the start or the template (turntable ``limits``) cannot take."""
    for i, T in enumerate(times):
        try:
            s, ax, total = design._start(start, positions, axes, T)
            t = parametrize.check_template(parametrize.Template(axes=ax, total_s=total, **limits))
            if s is not None:
                parametrize.from_scheme(t, s)  # a start outside the angle range
        except ValueError as e:
            raise ValueError(f"sweep_time[{i}] = {T:g} s: {e}") from None


def sweep_time(
    times_s,
    *,
    start=DEFAULT_START,
    positions: int | None = None,
    axes=None,
    level_weight: float = 0.0,
    turntable: options_mod.Turntable = options_mod.Turntable(),
    optimiser: options_mod.Optimiser = options_mod.SWEEP_OPTIMISER,
    imu="paper",
    site=None,
    filter: kf.FilterConfig = kf.THIRTEEN_STATE,
    velocity_noise_mps: float = kf.DEFAULT_VELOCITY_NOISE_MPS,
    initial_velocity_sigma_mps: float = kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
    warm_start: bool = True,
    check_runs: int = check_mod.DEFAULT_CHECK_RUNS,
    preset_check_runs: int | None = check_mod.DEFAULT_PRESET_CHECK_RUNS,
    check_seed: int = 0,
    execution: mc.Execution = mc.Execution(),
    log: Callable | None = None,
) -> Front:
    """Design a scheme at each alignment time, beside every preset at that time and the noise limit.

    The objective is the filter's final azimuth sigma (plus ``level_weight`` times the level
    variance), the same for the designs and the presets.

    Args:
        times_s: the total times, s: a sequence or a :func:`parse_times` text (``"120:960:8"``).
        start: the first time's start (a preset scaled to it, or None for ``positions``
            dwells); later times warm-start from the design before (``warm_start``).
        positions: the number of dwell positions without a start (see :func:`~optimize.design.optimize_scheme`).
        axes: the turn axes (default: the start's, or z for every turn).
        level_weight: weight of the level errors' variance in the objective (>= 0).
        turntable: the turntable's limits (:class:`~optimize.options.Turntable`).
        optimiser: each design's optimiser (:class:`~optimize.options.Optimiser`; default
            :data:`~optimize.options.SWEEP_OPTIMISER`: 40 iterations at most, stopped once the
            best objective improves by less than 0.001 arcsec over the last
            :data:`~optimize.minimizer.PATIENCE` iterations).
        imu: the IMU (preset name, TOML path or ImuSpec); the truth and the filter's belief.
        site: an :class:`~aligncore.physics.earth.Site` or (latitude deg, longitude deg, height m).
        filter: the filter's structure.
        velocity_noise_mps: velocity measurement sigma per update, m/s.
        initial_velocity_sigma_mps: P0 of the velocity error, m/s.
        warm_start: start each later time from the design before it (its dwell shares and
            angles); else every time from ``start``.
        check_runs: Monte Carlo runs of the designed scheme at each time (0: no check; else
            >= 2). The check runs it and every preset at that time (:func:`aligncore.compare`).
        preset_check_runs: runs of each preset's first look (>= 2; None: every preset runs
            ``check_runs``). A preset that the paired comparison tells from the designed scheme
            within them stops there; the others run ``check_runs`` (:func:`check_mod.check_design`).
        check_seed: the Monte Carlo's seed (the same runs for every scheme).
        execution: the Monte Carlo's chunking and devices; its ``n_devices`` also shards the
            designs.
        log: called as ``log(time_s, iterate)`` with each finite
            :class:`~optimize.minimizer.Iterate`.

    Returns:
        The :class:`Front`. Every option and every time is validated before the first design.

    Raises:
        ValueError: an option or a time is not valid (the message names it and the value).

    Example:
        >>> import aligncore
        >>> aligncore.enable_x64()
        >>> from optimize import Optimiser
        >>> f = sweep_time("120", optimiser=Optimiser(iterations=1, tol_arcsec=1e-3), check_runs=0)
        >>> f.times_s, f.points[0].optimized_arcsec < f.points[0].design.presets_objective_arcsec["three-position"]
        ((120.0,), True)
    """
    times = parse_times(times_s)
    if not isinstance(warm_start, bool):
        raise ValueError(f"warm_start: expected True or False, got {warm_start!r}")
    if log is not None and not callable(log):
        raise ValueError(f"log: expected a function of (time_s, iterate) or None, got {log!r}")
    ctx = context(
        imu=imu,
        site=site,
        filter=filter,
        turntable=turntable,
        optimiser=optimiser,
        level_weight=level_weight,
        velocity_noise_mps=velocity_noise_mps,
        initial_velocity_sigma_mps=initial_velocity_sigma_mps,
        check_runs=check_runs,
        check_seed=check_seed,
        execution=execution,
        preset_check_runs=preset_check_runs,
    )
    check_times(times, start, positions, axes, ctx.limits)
    points, warm = [], None
    for T in times:
        tlog = None if log is None else (lambda it, T=T: log(T, it))
        t0 = time.perf_counter()
        d = design_at(ctx, T, start, positions, axes, warm, tlog)
        t1 = time.perf_counter()
        check = check_mod.check_design(ctx, d, check_runs)
        points.append(FrontPoint(T, d, check, int(check_runs), t1 - t0, time.perf_counter() - t1))
        warm = d if warm_start else None
    return Front(
        tuple(points),
        {
            **ctx.settings,
            "times_s": list(times),
            "warm_start": warm_start,
            "start": start if isinstance(start, str) or start is None else "custom",
        },
    )


def too_short(T, start, positions, axes, limits) -> bool:
    """Whether the start or the template cannot take the total time ``T``."""
    try:
        check_times((T,), start, positions, axes, limits)
        return False
    except ValueError:
        return True
