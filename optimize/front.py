"""How accuracy buys time: a designed scheme per alignment time, and the shortest alignment for a target sigma.

* :func:`sweep_time` designs a scheme (:func:`~optimize.design.optimize_scheme`) at each of a
  list of total times, scores every preset scaled to that time with the same objective, puts
  the noise limit of gyrocompassing beside them and checks each time by a Monte Carlo of the
  designed scheme and the presets (:func:`aligncore.compare`): a :class:`Front`.
* :func:`shortest_time` finds, by bisection over the time, the shortest alignment whose
  designed scheme meets a target azimuth sigma, and how long each preset needs for the same
  target: a :class:`Target`.

Each design is warm-started from the design of the time before it (the same dwell shares and
turn angles), so the front follows one family of schemes and converges in a few iterations.
"""

import math
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

import aligncore
from aligncore import filter as kf
from aligncore import units, validate
from aligncore.io import imu_files, json_files, scheme_files
from aligncore.physics import scheme as scheme_mod
from aligncore.physics import sensor_errors
from aligncore.studies import closed_forms, scheme_runs, statistics
from aligncore.studies import montecarlo as mc

from . import design, minimizer, objectives, parametrize, plots
from . import options as options_mod

#: The files :meth:`Front.save` writes.
FRONT_FILES = ("front.json", "front.txt", "fig_front.png")
#: The files :meth:`Target.save` writes.
TARGET_FILES = ("target.json", "target.txt", "scheme.toml")
DEFAULT_CHECK_RUNS = 2000
#: Runs of each preset's first look in a check: a preset that the paired comparison tells from the
#: designed scheme within them stops there; the others run ``check_runs`` like the designed scheme.
DEFAULT_PRESET_CHECK_RUNS = 500
#: The first design's start of a sweep or a search (scaled to its time).
DEFAULT_START = "three-position"
#: The rotation preset exists at multiples of this time, s.
ROTATION_GRID_S = scheme_mod.ROTATION_LEG_S
#: The two- and three-position presets need more than this total time, s (two 10 s turns and their dwells).
PRESET_MIN_TIME_S = 4 * scheme_mod.PAPER_ROTATION_TIME_S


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


def _interval_verdict(ours, theirs):
    """True: interval ``ours`` lies wholly below interval ``theirs``; False: wholly above; None: they overlap."""
    if ours[1] < theirs[0]:
        return True
    if ours[0] > theirs[1]:
        return False
    return None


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
            (:func:`paired_comparison`); empty without a check.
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
        (:func:`paired_comparison`) lies below zero, False when above, None when it holds zero;
        empty without a check.
        """
        return {n: _interval_verdict(c["paired"]["ms_diff_ci95"], (0.0, 0.0)) for n, c in self.check.items() if "paired" in c}

    def to_dict(self) -> dict:
        """JSON-ready: the figures of this time (arcsec, s, deg), the designed scheme and the check."""
        d = self.design
        return {"time_s": self.time_s, "optimized_arcsec": self.optimized_arcsec, "presets_arcsec": d.presets_objective_arcsec,
                "presets_outside_limits": d.settings.get("presets_outside_limits", {}), "noise_limit_arcsec": d.noise_limit_arcsec, "gap_to_noise_limit_pct": self.gap_to_noise_limit_pct,
                "stop_reason": d.stop_reason, "iterations": len(d.history) - 1, "best": d.best._asdict(),
                "scheme": scheme_files.to_dict(d.scheme), "check_runs": self.check_runs, "check_yaw_arcsec": self.check,
                "beats_presets_by_mc": self.beats_presets_by_mc, "design_s": self.design_s, "check_s": self.check_s}


def _fmt_check(c) -> str:
    return f"{c['rms']:.2f} [{c['rms_ci95'][0]:.2f}, {c['rms_ci95'][1]:.2f}]"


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
                (f"{pre[n]:.2f}" + ("*" if n in unfit else "")) if n in pre else "-" for n in names]
            row += [f"{p.design.noise_limit_arcsec:.2f}", f"{p.gap_to_noise_limit_pct:.1f}"]
            if checked:
                own = p.check.get(p.design.scheme.name)
                others = {n: c for n, c in p.check.items() if n != p.design.scheme.name}
                best = min(others, key=lambda n: others[n]["rms"]) if others else None
                verdicts = list(p.beats_presets_by_mc.values())
                fewer = best and others[best].get("runs", p.check_runs) < p.check_runs
                row += [_fmt_check(own) if own else "-",
                        f"{best} {_fmt_check(others[best])}" + (f" ({others[best]['runs']} runs)" if fewer else "") if best else "-",
                        "-" if not verdicts else "yes" if all(v is True for v in verdicts) else
                        "no" if any(v is False for v in verdicts) else "unresolved"]
            rows.append(row)
        width = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
        line = lambda r: "  ".join(x.rjust(w) for x, w in zip(r, width))  # noqa: E731
        note = ["* this preset does not fit the turntable's limits (report: presets_outside_limits)"] if marked else []
        return "\n".join([line(head)] + [line(r) for r in rows] + note) + "\n"

    def render(self) -> dict:
        """The files :meth:`save` writes, rendered in memory: name -> bytes, in the order of :data:`FRONT_FILES`."""
        return {"front.json": (json_files.dumps(self.to_dict(), indent=2) + "\n").encode("utf-8"),
                "front.txt": self.table().encode("utf-8"), "fig_front.png": plots.front_png(self)}

    def save(self, out_dir) -> list:
        """Write front.json, front.txt and fig_front.png into ``out_dir`` as one set (manifest last, under its lock).

        Every file is rendered before the first is written; earlier files stay as they were if
        rendering fails. Returns the names written.
        """
        return design.save_set(out_dir, self.render)


class _Context(NamedTuple):
    """What every design and check of a sweep shares, validated once."""

    spec: object
    site: object
    design_options: dict
    compare_options: dict
    settings: dict
    limits: dict  # the template's turntable fields (Turntable.template_fields)


def _context(imu, site, filter, turntable, optimiser, level_weight, velocity_noise_mps, initial_velocity_sigma_mps, check_runs,
             check_seed, execution, preset_check_runs=None) -> _Context:
    spec = imu_files.resolve(imu) if isinstance(imu, str) else imu
    if not isinstance(spec, sensor_errors.ImuSpec):
        raise ValueError(f"imu: expected a preset name, a TOML path or an ImuSpec, got {imu!r}")
    site_obj, site_deg_m = design._site(site)
    if not isinstance(filter, kf.FilterConfig):
        raise ValueError(f"filter: expected a FilterConfig, got {filter!r}")
    if not validate.is_whole(check_runs) or check_runs < 0 or check_runs == 1:
        raise ValueError(f"check_runs: must be 0 (no Monte Carlo check) or a whole number >= 2, got {check_runs!r}")
    if preset_check_runs is not None and (not validate.is_whole(preset_check_runs) or preset_check_runs < 2):
        raise ValueError("preset_check_runs: must be a whole number >= 2 or None (every preset runs check_runs), "
                         f"got {preset_check_runs!r}")
    preset_check_runs = int(check_runs) if preset_check_runs is None else min(int(preset_check_runs), int(check_runs))
    check_seed = validate.seed("check_seed", check_seed)
    mc.check_execution(execution)
    options_mod.check_turntable(turntable)
    options_mod.check_optimiser(optimiser)
    limits = turntable.template_fields()
    tuning = {"velocity_noise_mps": velocity_noise_mps, "initial_velocity_sigma_mps": initial_velocity_sigma_mps}
    design_options = dict(imu=spec, site=site_obj, filter=filter, turntable=turntable, optimiser=optimiser,
                          level_weight=level_weight, execution=mc.Execution(n_devices=execution.n_devices), **tuning)
    compare_options = dict(imu=spec, site=site_obj, filter=filter, rate_limit_dps=turntable.rate_limit_dps, seed=check_seed,
                           execution=execution, figures=False, **tuning)
    settings = {"imu": imu if isinstance(imu, str) else "custom", "site_deg_m": site_deg_m, "filter_states": kf.state_names(filter),
                "rate_limit_dps": turntable.rate_limit_dps, "min_dwell_s": turntable.min_dwell_s, "level_weight": level_weight,
                "method": optimiser.method, "iterations": optimiser.iterations, "tol_arcsec": optimiser.tol_arcsec,
                "check_runs": int(check_runs), "preset_check_runs": preset_check_runs, "check_seed": check_seed, "objective": "final",
                "accel_limit_dps2": turntable.accel_limit_dps2, "angle_range_deg": turntable.angle_range_deg, **tuning}
    return _Context(spec, site_obj, design_options, compare_options, settings, limits)


def _design_at(ctx: _Context, time_s, start, positions, axes, warm, log):
    """The :class:`~optimize.design.Design` at ``time_s``: warm-started from design ``warm``, else from ``start`` scaled to it.

    Without a start or a warm design, from ``positions`` equal dwells turning about ``axes``.
    """
    if warm is not None:
        t = warm.template._replace(total_s=float(time_s))
        start, positions, axes = parametrize.to_scheme(parametrize.check_template(t), warm.params, "warm start"), None, None
    d = design.optimize_scheme(start, positions=positions, axes=axes, total_time_s=float(time_s), log=log, on_failure="stop",
                            **ctx.design_options)
    if d.stop_reason == minimizer.INTERRUPTED:  # a Ctrl-C ends the whole sweep or search, not one design
        raise KeyboardInterrupt
    return d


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
    return {"ms_diff_arcsec2": float(m), "ms_diff_ci95": [float(lo), float(hi)],
            "rms_ratio": float(np.sqrt(np.mean(a**2) / np.mean(b**2)))}


def _check(ctx: _Context, d: design.Design, runs: int) -> dict:
    """Scheme name -> final yaw figures (arcsec) of a Monte Carlo of ``d``'s scheme and the presets at its time.

    The designed scheme runs ``runs`` runs. Each preset first runs the first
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
            out[r.scheme.name] = {**r.final["yaw"], "runs": int(n),
                                  "paired": paired_comparison(ours.final["euler"][:n, yaw], r.stats.final["euler"][:, yaw])}

    if first == runs:
        compared(study.results[1:], runs)
        return out
    compared(aligncore.compare(presets, runs=first, time_s=T, **options).results, first)
    undecided = [s for s in presets if _interval_verdict(out[s.name]["paired"]["ms_diff_ci95"], (0.0, 0.0)) is None]
    if undecided:  # their entries are replaced in place, so the order stays the design's, then the presets'
        compared(aligncore.compare(undecided, runs=int(runs), time_s=T, **options).results, runs)
    return out


def _check_times(times, start, positions, axes, limits):
    """Refuse, before any design, a time that the start or the template (turntable ``limits``) cannot take."""
    for i, T in enumerate(times):
        try:
            s, ax, total = design._start(start, positions, axes, T)
            t = parametrize.check_template(parametrize.Template(axes=ax, total_s=total, **limits))
            if s is not None:
                parametrize.from_scheme(t, s)  # a start outside the angle range
        except ValueError as e:
            raise ValueError(f"sweep_time[{i}] = {T:g} s: {e}") from None


def sweep_time(times_s, *, start=DEFAULT_START, positions: int | None = None, axes=None, level_weight: float = 0.0,
               turntable: options_mod.Turntable = options_mod.Turntable(),
               optimiser: options_mod.Optimiser = options_mod.SWEEP_OPTIMISER, imu="paper", site=None, filter: kf.FilterConfig = kf.THIRTEEN_STATE,
               velocity_noise_mps: float = kf.DEFAULT_VELOCITY_NOISE_MPS,
               initial_velocity_sigma_mps: float = kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS, warm_start: bool = True,
               check_runs: int = DEFAULT_CHECK_RUNS, preset_check_runs: int | None = DEFAULT_PRESET_CHECK_RUNS,
               check_seed: int = 0, execution: mc.Execution = mc.Execution(), log: Callable | None = None) -> Front:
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
            within them stops there; the others run ``check_runs`` (:func:`_check`).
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
    ctx = _context(imu, site, filter, turntable, optimiser, level_weight, velocity_noise_mps, initial_velocity_sigma_mps,
                   check_runs, check_seed, execution, preset_check_runs)
    _check_times(times, start, positions, axes, ctx.limits)
    points, warm = [], None
    for T in times:
        tlog = None if log is None else (lambda it, T=T: log(T, it))
        t0 = time.perf_counter()
        d = _design_at(ctx, T, start, positions, axes, warm, tlog)
        t1 = time.perf_counter()
        check = _check(ctx, d, check_runs)
        points.append(FrontPoint(T, d, check, int(check_runs), t1 - t0, time.perf_counter() - t1))
        warm = d if warm_start else None
    return Front(tuple(points), {**ctx.settings, "times_s": list(times), "warm_start": warm_start,
                                 "start": start if isinstance(start, str) or start is None else "custom"})


def shortest_on_grid(meets: Callable[[float], bool], lo_s: float, hi_s: float, step_s: float) -> float:
    """The smallest time on the grid ``lo_s + k step_s`` in [lo_s, hi_s] at which ``meets`` holds, by bisection.

    ``meets`` must hold at ``hi_s`` and be monotone (false, then true); ``lo_s`` is returned
    when it holds there.

    Example:
        >>> calls = []
        >>> shortest_on_grid(lambda t: calls.append(t) or t >= 437.0, 300.0, 900.0, 5.0), len(calls)
        (440.0, 8)
    """
    if meets(lo_s):
        return lo_s
    k_lo, k_hi = 0, max(1, math.ceil((hi_s - lo_s) / step_s - 1e-9))  # meets fails at k_lo and holds at k_hi
    while k_hi - k_lo > 1:
        k = (k_lo + k_hi) // 2
        if meets(min(lo_s + k * step_s, hi_s)):
            k_hi = k
        else:
            k_lo = k
    return min(lo_s + k_hi * step_s, hi_s)


def noise_limit_time_s(spec, site, target_arcsec: float) -> float:
    """The alignment time at which the noise limit of gyrocompassing equals ``target_arcsec``, s (to 0.01 s).

    Args:
        spec: the IMU (:class:`~aligncore.physics.sensor_errors.ImuSpec`).
        site: the :class:`~aligncore.physics.earth.Site`.
        target_arcsec: the azimuth sigma, arcsec (> 0).

    Example:
        >>> from aligncore.physics import earth
        >>> round(noise_limit_time_s(imu_files.resolve("paper"), earth.site(), 13.04))
        600
    """
    f = lambda T: closed_forms.noise_limit_arcsec(spec, site, T) - target_arcsec  # noqa: E731  falls with T
    lo, hi = 1e-3, 1.0
    while f(hi) > 0:
        lo, hi = hi, 2 * hi
        if hi > 1e9:
            raise ValueError(f"target_arcsec: {target_arcsec:g} arcsec is not reached by the noise limit in 1e9 s")
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) > 0 else (lo, mid)
    return hi


class Target(NamedTuple):
    """The shortest alignment for a target azimuth sigma (:func:`shortest_time`).

    Attributes:
        target_arcsec: the target, arcsec (the filter's final azimuth sigma).
        time_s: the shortest time on the search grid at which the designed scheme meets it, s.
        design: the :class:`~optimize.design.Design` at ``time_s``.
        tried: ``(time_s, designed sigma arcsec)`` of every design of the search, in order.
        presets_time_s: preset -> the shortest time on the grid at which it meets the target by
            the same objective, s (None: not within ``max_time_s``).
        noise_limit_time_s: the time at which the noise limit equals the target, s.
        check: scheme name -> the Monte Carlo's final yaw figures at ``time_s``, arcsec
            (:attr:`FrontPoint.check`); empty without a check.
        settings: the search's settings, JSON-ready.
    """

    target_arcsec: float
    time_s: float
    design: design.Design
    tried: tuple
    presets_time_s: dict
    noise_limit_time_s: float
    check: dict
    settings: dict

    def to_dict(self) -> dict:
        """JSON-ready: the shortest time, its design and scheme, every preset's time and the check."""
        d = self.design
        return {"target_arcsec": self.target_arcsec, "time_s": self.time_s, "optimized_arcsec": d.best_objective_arcsec,
                "scheme": scheme_files.to_dict(d.scheme), "best": d.best._asdict(), "stop_reason": d.stop_reason,
                "presets_time_s": self.presets_time_s, "noise_limit_time_s": self.noise_limit_time_s,
                "tried": [{"time_s": t, "optimized_arcsec": v} for t, v in self.tried], "check_yaw_arcsec": self.check,
                "settings": self.settings}

    def table(self) -> str:
        """Text: how long each scheme needs for the target, and the check of the designed one."""
        lines = [f"target: {self.target_arcsec:g} arcsec (filter's final azimuth sigma)",
                 f"optimized: {self.time_s:g} s ({self.design.best_objective_arcsec:.2f} arcsec; dwells {self.design.best.dwells_s} s, "
                 f"turns {self.design.best.angles_deg} deg)"]
        for n, t in self.presets_time_s.items():
            lines.append(f"{n}: " + (f"{t:g} s ({t / self.time_s:.2f}x)" if t is not None else
                                     f"not within {self.settings['max_time_s']:g} s"))
        lines.append(f"noise limit reaches it at {self.noise_limit_time_s:.1f} s")
        for n, c in self.check.items():
            lines.append(f"Monte Carlo at {self.time_s:g} s, {c['runs']} runs, {n}: yaw RMS {_fmt_check(c)} arcsec")
        return "\n".join(lines) + "\n"

    def render(self) -> dict:
        """The files :meth:`save` writes, rendered in memory: name -> bytes, in the order of :data:`TARGET_FILES`."""
        return {"target.json": (json_files.dumps(self.to_dict(), indent=2) + "\n").encode("utf-8"),
                "target.txt": self.table().encode("utf-8"), "scheme.toml": scheme_files.dumps(self.design.scheme).encode("utf-8")}

    def save(self, out_dir) -> list:
        """Write target.json, target.txt and scheme.toml into ``out_dir`` as one set; returns the names written."""
        return design.save_set(out_dir, self.render)


def _preset_times(ctx: _Context, target_arcsec, max_time_s, step_s) -> dict:
    """Preset -> the shortest time on its grid meeting the target by the design's objective, or None.

    The bracket doubles from the preset's shortest time (each end a run of its own length); the
    bisection inside it reads every point from the records of one run of the bracket's length.
    """
    of_sigma = objectives.sigma_objective("final", level_weight=ctx.design_options["level_weight"])
    tuning = kf.make_tuning(ctx.spec, velocity_noise_mps=ctx.design_options["velocity_noise_mps"],
                            initial_velocity_sigma_mps=ctx.design_options["initial_velocity_sigma_mps"])
    filter = ctx.design_options["filter"]

    def sigma(name, T, run_s):
        s = scheme_mod.preset(name, T)
        prob = objectives.Problem(None, kf.make_setup(s, ctx.spec, site=ctx.site, tuning=tuning), kf.RunConfig(filter=filter, time_s=run_s))
        return objectives.scheme_objective(prob, s, of_sigma, time_s=T)

    out = {}
    for name in design.PRESETS:
        grid = ROTATION_GRID_S if name == "rotation" else step_s
        first = grid if name == "rotation" else grid * math.floor(PRESET_MIN_TIME_S / grid + 1e-9) + grid
        cap = grid * math.floor(max_time_s / grid + 1e-9)
        lo, hi = first, min(first, cap)
        while sigma(name, hi, hi) > target_arcsec:
            if hi >= cap:
                hi = None
                break
            lo, hi = hi, min(grid * math.ceil(2 * hi / grid), cap)
        out[name] = None if hi is None else shortest_on_grid(lambda T, hi=hi: sigma(name, T, hi) <= target_arcsec, lo, hi, grid)
    return out


def shortest_time(target_arcsec: float, *, start=DEFAULT_START, positions: int | None = None, axes=None,
                  resolution_s: float = 5.0, max_time_s: float = 3600.0, level_weight: float = 0.0,
                  turntable: options_mod.Turntable = options_mod.Turntable(),
                  optimiser: options_mod.Optimiser = options_mod.SWEEP_OPTIMISER, imu="paper", site=None, filter: kf.FilterConfig = kf.THIRTEEN_STATE,
                  velocity_noise_mps: float = kf.DEFAULT_VELOCITY_NOISE_MPS,
                  initial_velocity_sigma_mps: float = kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
                  check_runs: int = DEFAULT_CHECK_RUNS, preset_check_runs: int | None = DEFAULT_PRESET_CHECK_RUNS,
                  check_seed: int = 0, execution: mc.Execution = mc.Execution(), log: Callable | None = None) -> Target:
    """The shortest alignment whose designed scheme meets ``target_arcsec``, and how long each preset needs.

    The search brackets the time between the noise limit's time and the shortest preset's,
    then bisects on the grid of ``resolution_s`` with one design per step (each warm-started
    from the nearest design so far). The closed-form noise limit is approximate (at 120 s the
    13-state filter's designs and presets beat it), so a design that meets the target at the
    noise limit's time moves the bracket down, halving, to the shortest time the template takes. A preset's
    time is found by bisection over its filter sigma (the rotation preset on its 60 s grid).
    Both assume the sigma falls with the time; the bracket ends are checked.

    Args:
        target_arcsec: the target: the filter's final azimuth sigma, arcsec (> 0).
        start: the designs' first start (a preset name, scaled to each time; or None).
        positions: the number of dwell positions without a start.
        axes: the turn axes (default: the start's, or z for every turn).
        resolution_s: the time grid of the search, s.
        max_time_s: the longest alignment considered, s.
        level_weight: weight of the level errors' variance in the objective (>= 0).
        turntable: the turntable's limits (:class:`~optimize.options.Turntable`).
        optimiser: each design's optimiser (as in :func:`sweep_time`).
        imu: the IMU (preset name, TOML path or ImuSpec).
        site: an :class:`~aligncore.physics.earth.Site` or (latitude deg, longitude deg, height m).
        filter: the filter's structure.
        velocity_noise_mps: velocity measurement sigma per update, m/s.
        initial_velocity_sigma_mps: P0 of the velocity error, m/s.
        check_runs: Monte Carlo runs of the designed scheme at the time found (0: no check).
        preset_check_runs: runs of each preset's first look (as in :func:`sweep_time`).
        check_seed: the Monte Carlo's seed.
        execution: the Monte Carlo's chunking and devices.
        log: called as ``log(time_s, iterate)`` with each finite iterate of every design.

    Returns:
        The :class:`Target`.

    Raises:
        ValueError: an option is not valid, the target is below the noise limit at
            ``max_time_s``, or no design within ``max_time_s`` meets it.
    """
    target_arcsec = validate.positive("target_arcsec", target_arcsec)
    resolution_s = validate.positive("resolution_s", resolution_s)
    max_time_s = validate.number("max_time_s", max_time_s, lo=0.0, lo_open=True, hi=scheme_mod.MAX_RUN_TIME_S)
    if log is not None and not callable(log):
        raise ValueError(f"log: expected a function of (time_s, iterate) or None, got {log!r}")
    ctx = _context(imu, site, filter, turntable, optimiser, level_weight, velocity_noise_mps, initial_velocity_sigma_mps,
                   check_runs, check_seed, execution, preset_check_runs)
    limit_at_max = closed_forms.noise_limit_arcsec(ctx.spec, ctx.site, max_time_s)
    if limit_at_max > target_arcsec:
        raise ValueError(f"target_arcsec: {target_arcsec:g} arcsec is below the noise limit of gyrocompassing even at "
                         f"max_time_s = {max_time_s:g} s ({limit_at_max:.2f} arcsec)")
    t_nl = noise_limit_time_s(ctx.spec, ctx.site, target_arcsec)
    cap = resolution_s * math.floor(max_time_s / resolution_s + 1e-9)
    try:
        _check_times((cap,), start, positions, axes, ctx.limits)
    except ValueError as e:
        raise ValueError(f"max_time_s: {max_time_s:g} s ({e})") from None
    feasible = lambda T: not _too_short(T, start, positions, axes, ctx.limits)  # noqa: E731
    floor_s = shortest_on_grid(feasible, resolution_s, cap, resolution_s)
    presets = _preset_times(ctx, target_arcsec, max_time_s, resolution_s)
    met = [t for t in presets.values() if t is not None]
    hi = max(min(met) if met else cap, floor_s)
    designs = {}

    def designed_at(T):
        if T not in designs:
            warm = designs[min(designs, key=lambda t: abs(t - T))] if designs else None
            tlog = None if log is None else (lambda it: log(T, it))
            designs[T] = _design_at(ctx, T, start, positions, axes, warm, tlog)
        return designs[T]

    meets = lambda T: designed_at(T).best_objective_arcsec <= target_arcsec  # noqa: E731
    while not meets(hi):
        if hi >= cap:
            raise ValueError(f"target_arcsec: no design within max_time_s = {max_time_s:g} s meets {target_arcsec:g} arcsec "
                             f"(best {designs[hi].best_objective_arcsec:.2f} arcsec at {hi:g} s)")
        hi = min(resolution_s * math.ceil(2 * hi / resolution_s), cap)
    lo = max(min(resolution_s * math.ceil(t_nl / resolution_s - 1e-9), hi), floor_s)
    while lo > floor_s and meets(lo):  # the closed-form limit is approximate: short designs can beat it
        hi, lo = lo, max(floor_s, resolution_s * math.floor(lo / 2 / resolution_s))
    best_T = shortest_on_grid(meets, lo, hi, resolution_s)
    d = designs[best_T]
    tried = tuple((t, designs[t].best_objective_arcsec) for t in designs)
    settings = {**ctx.settings, "target_arcsec": target_arcsec, "resolution_s": resolution_s, "max_time_s": max_time_s,
                "start": start if isinstance(start, str) or start is None else "custom"}
    return Target(target_arcsec, best_T, d, tried, presets, t_nl, _check(ctx, d, check_runs), settings)


def _too_short(T, start, positions, axes, limits) -> bool:
    """Whether the start or the template cannot take the total time ``T``."""
    try:
        _check_times((T,), start, positions, axes, limits)
        return False
    except ValueError:
        return True
