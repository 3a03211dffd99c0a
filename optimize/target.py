"""The shortest alignment whose designed scheme meets a target azimuth sigma, and how long each preset needs.

:func:`shortest_time` brackets and bisects over the time with one design per step (each
warm-started from the nearest so far, :func:`optimize.sweep.design_at`): a :class:`Target`.
"""

import math
from collections.abc import Callable
from typing import NamedTuple

from aligncore import filter as kf
from aligncore._base import validate
from aligncore.io import json_files, scheme_files
from aligncore.physics import scheme as scheme_mod
from aligncore.studies import closed_forms
from aligncore.studies import montecarlo as mc

from . import check as check_mod
from . import design, objectives
from . import options as options_mod
from . import sweep as sweep_mod

#: The files :meth:`Target.save` writes.
TARGET_FILES = ("target.json", "target.txt", "scheme.toml")


#: The rotation preset exists at multiples of this time, s.
ROTATION_GRID_S = scheme_mod.ROTATION_LEG_S


#: The two- and three-position presets need more than this total time, s (two 10 s turns and their dwells).
PRESET_MIN_TIME_S = 4 * scheme_mod.PAPER_ROTATION_TIME_S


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
        >>> from aligncore.io import imu_files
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
            (:attr:`sweep_mod.FrontPoint.check`); empty without a check.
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
        return {
            "target_arcsec": self.target_arcsec,
            "time_s": self.time_s,
            "optimized_arcsec": d.best_objective_arcsec,
            "scheme": scheme_files.to_dict(d.scheme),
            "best": d.best._asdict(),
            "stop_reason": d.stop_reason,
            "presets_time_s": self.presets_time_s,
            "noise_limit_time_s": self.noise_limit_time_s,
            "tried": [{"time_s": t, "optimized_arcsec": v} for t, v in self.tried],
            "check_yaw_arcsec": self.check,
            "settings": self.settings,
        }

    def table(self) -> str:
        """Text: how long each scheme needs for the target, and the check of the designed one."""
        lines = [
            f"target: {self.target_arcsec:g} arcsec (filter's final azimuth sigma)",
            f"optimized: {self.time_s:g} s ({self.design.best_objective_arcsec:.2f} arcsec; "
            f"dwells {self.design.best.dwells_s} s, "
            f"turns {self.design.best.angles_deg} deg)",
        ]
        for n, t in self.presets_time_s.items():
            lines.append(
                f"{n}: "
                + (f"{t:g} s ({t / self.time_s:.2f}x)" if t is not None else f"not within {self.settings['max_time_s']:g} s")
            )
        lines.append(f"noise limit reaches it at {self.noise_limit_time_s:.1f} s")
        for n, c in self.check.items():
            lines.append(f"Monte Carlo at {self.time_s:g} s, {c['runs']} runs, {n}: yaw RMS {check_mod.format_check(c)} arcsec")
        return "\n".join(lines) + "\n"

    def render(self) -> dict:
        """The files :meth:`save` writes, rendered in memory: name -> bytes, in the order of :data:`TARGET_FILES`."""
        return {
            "target.json": (json_files.dumps(self.to_dict(), indent=2) + "\n").encode("utf-8"),
            "target.txt": self.table().encode("utf-8"),
            "scheme.toml": scheme_files.dumps(self.design.scheme).encode("utf-8"),
        }

    def save(self, out_dir) -> list:
        """Write target.json, target.txt and scheme.toml into ``out_dir`` as one set; returns the names written."""
        return design.save_set(out_dir, self.render)


def _preset_times(ctx: sweep_mod.Context, target_arcsec, max_time_s, step_s) -> dict:
    """Preset -> the shortest time on its grid meeting the target by the design's objective, or None.

    The bracket doubles from the preset's shortest time (each end a run of its own length); the
    bisection inside it reads every point from the records of one run of the bracket's length.
    """
    of_sigma = objectives.sigma_objective("final", level_weight=ctx.design_options["level_weight"])
    tuning = kf.make_tuning(
        ctx.spec,
        velocity_noise_mps=ctx.design_options["velocity_noise_mps"],
        initial_velocity_sigma_mps=ctx.design_options["initial_velocity_sigma_mps"],
    )
    filter = ctx.design_options["filter"]

    def sigma(name, T, run_s):
        s = scheme_mod.preset(name, T)
        prob = objectives.Problem(
            None, kf.make_setup(s, ctx.spec, site=ctx.site, tuning=tuning), kf.RunConfig(filter=filter, time_s=run_s)
        )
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


def shortest_time(
    target_arcsec: float,
    *,
    start=sweep_mod.DEFAULT_START,
    positions: int | None = None,
    axes=None,
    resolution_s: float = 5.0,
    max_time_s: float = 3600.0,
    level_weight: float = 0.0,
    turntable: options_mod.Turntable = options_mod.Turntable(),
    optimiser: options_mod.Optimiser = options_mod.SWEEP_OPTIMISER,
    imu="paper",
    site=None,
    filter: kf.FilterConfig = kf.THIRTEEN_STATE,
    velocity_noise_mps: float = kf.DEFAULT_VELOCITY_NOISE_MPS,
    initial_velocity_sigma_mps: float = kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
    check_runs: int = check_mod.DEFAULT_CHECK_RUNS,
    preset_check_runs: int | None = check_mod.DEFAULT_PRESET_CHECK_RUNS,
    check_seed: int = 0,
    execution: mc.Execution = mc.Execution(),
    log: Callable | None = None,
) -> Target:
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
        optimiser: each design's optimiser (as in :func:`sweep_mod.sweep_time`).
        imu: the IMU (preset name, TOML path or ImuSpec).
        site: an :class:`~aligncore.physics.earth.Site` or (latitude deg, longitude deg, height m).
        filter: the filter's structure.
        velocity_noise_mps: velocity measurement sigma per update, m/s.
        initial_velocity_sigma_mps: P0 of the velocity error, m/s.
        check_runs: Monte Carlo runs of the designed scheme at the time found (0: no check).
        preset_check_runs: runs of each preset's first look (as in :func:`sweep_mod.sweep_time`).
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
    ctx = sweep_mod.context(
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
    limit_at_max = closed_forms.noise_limit_arcsec(ctx.spec, ctx.site, max_time_s)
    if limit_at_max > target_arcsec:
        raise ValueError(
            f"target_arcsec: {target_arcsec:g} arcsec is below the noise limit of gyrocompassing even at "
            f"max_time_s = {max_time_s:g} s ({limit_at_max:.2f} arcsec)"
        )
    t_nl = noise_limit_time_s(ctx.spec, ctx.site, target_arcsec)
    cap = resolution_s * math.floor(max_time_s / resolution_s + 1e-9)
    try:
        sweep_mod.check_times((cap,), start, positions, axes, ctx.limits)
    except ValueError as e:
        raise ValueError(f"max_time_s: {max_time_s:g} s ({e})") from None
    feasible = lambda T: not sweep_mod.too_short(T, start, positions, axes, ctx.limits)  # noqa: E731
    floor_s = shortest_on_grid(feasible, resolution_s, cap, resolution_s)
    presets = _preset_times(ctx, target_arcsec, max_time_s, resolution_s)
    met = [t for t in presets.values() if t is not None]
    hi = max(min(met) if met else cap, floor_s)
    designs = {}

    def designed_at(T):
        if T not in designs:
            warm = designs[min(designs, key=lambda t: abs(t - T))] if designs else None
            tlog = None if log is None else (lambda it: log(T, it))
            designs[T] = sweep_mod.design_at(ctx, T, start, positions, axes, warm, tlog)
        return designs[T]

    meets = lambda T: designed_at(T).best_objective_arcsec <= target_arcsec  # noqa: E731
    while not meets(hi):
        if hi >= cap:
            raise ValueError(
                f"target_arcsec: no design within max_time_s = {max_time_s:g} s meets {target_arcsec:g} arcsec "
                f"(best {designs[hi].best_objective_arcsec:.2f} arcsec at {hi:g} s)"
            )
        hi = min(resolution_s * math.ceil(2 * hi / resolution_s), cap)
    lo = max(min(resolution_s * math.ceil(t_nl / resolution_s - 1e-9), hi), floor_s)
    while lo > floor_s and meets(lo):  # the closed-form limit is approximate: short designs can beat it
        hi, lo = lo, max(floor_s, resolution_s * math.floor(lo / 2 / resolution_s))
    best_T = shortest_on_grid(meets, lo, hi, resolution_s)
    d = designs[best_T]
    tried = tuple((t, designs[t].best_objective_arcsec) for t in designs)
    settings = {
        **ctx.settings,
        "target_arcsec": target_arcsec,
        "resolution_s": resolution_s,
        "max_time_s": max_time_s,
        "start": start if isinstance(start, str) or start is None else "custom",
    }
    return Target(target_arcsec, best_T, d, tried, presets, t_nl, check_mod.check_design(ctx, d, check_runs), settings)
