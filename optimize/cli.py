"""The ``aligncore`` command: aligncore's subcommands plus ``optimize``.

This package sits on top of aligncore, which never imports it. ``aligncore optimize`` parses
its options and makes one call of :func:`optimize.optimize_scheme`.
"""

import inspect
import sys

import numpy as np

import aligncore.cli as aligncore_cli
from aligncore.cli import args as core_cli
from aligncore.cli import commands as core_commands

from . import check, design, minimizer, objectives, options, sweep, target

#: The defaults of :func:`optimize.optimize_scheme`'s keywords and of its parameter objects: the CLI keeps no copy of them.
_API_DEFAULTS = {k: p.default for k, p in inspect.signature(design.optimize_scheme).parameters.items()}
_TABLE, _OPTIMISER, _SWEEP = options.Turntable(), options.Optimiser(), options.SWEEP_OPTIMISER


def _turntable(args) -> options.Turntable:
    """The :class:`~optimize.options.Turntable` of ``--rate-limit``, ``--accel-limit``, ``--angle-range`` and ``--min-dwell``."""
    return options.Turntable(args.rate_limit, args.accel_limit, args.angle_range, args.min_dwell)


def _optimiser(args, default: options.Optimiser) -> options.Optimiser:
    """The :class:`~optimize.options.Optimiser` of the optimiser options over ``default``.

    The options are ``--method``, ``--learning-rate``, ``--iterations`` and ``--tol``.
    """
    iters = default.iterations if args.iterations is None else core_cli.positive_int("iterations", args.iterations)
    return options.Optimiser(args.method, args.learning_rate, iters, default.tol_arcsec if args.tol is None else args.tol)


def _default(name):
    return _API_DEFAULTS[name]


def _log(it):
    print(
        f"  iter {it.iteration:3d}: {it.objective_arcsec:8.3f} arcsec  dwells {it.dwells_s} s  angles {it.angles_deg} deg  "
        f"({it.elapsed_s:.0f} s)",
        file=sys.stderr,
        flush=True,
    )


def _log_start(k, it):
    print(
        f"  start {k:2d} iter {it.iteration:3d}: {it.objective_arcsec:8.3f} arcsec  dwells {it.dwells_s} s  "
        f"angles {it.angles_deg} deg",
        file=sys.stderr,
        flush=True,
    )


def _log_time(time_s, it):
    print(
        f"  {time_s:6g} s iter {it.iteration:3d}: {it.objective_arcsec:8.3f} arcsec  "
        f"dwells {it.dwells_s} s  angles {it.angles_deg} deg",
        file=sys.stderr,
        flush=True,
    )


def _float_list(field, text, expected, ranges=False):
    """A comma list ``V1,V2,...`` of floats (with ``ranges``, also ``START:STOP:N``, N >= 2, evenly spaced), or None.

    A text that is neither is a :class:`aligncore.cli.args.CliError` naming ``field``, ``expected`` and the text.
    """
    if text is None:
        return None
    try:
        if ranges and ":" in text:
            a, b, n = text.split(":")
            if int(n) < 2:
                raise ValueError
            return [float(x) for x in np.linspace(float(a), float(b), int(n))]
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise core_cli.CliError(f"{field}: expected {expected}, got {text!r}") from None


def _latitudes(text):
    """``--latitudes``: ``START:STOP:N`` (N evenly spaced, deg) or ``L1,L2,...`` (deg), or None."""
    return _float_list("latitudes", text, "START:STOP:N (deg, deg, count >= 2) or L1,L2,... (deg)", ranges=True)


def _imu_scales(text):
    """``--imu-scales``: ``F1,F2,...`` (factors of the IMU's constant-error sizes), or None."""
    return _float_list("imu_scales", text, "F1,F2,... (factors >= 0)")


def _anytime_only(args) -> None:
    """Refuse ``--t-min`` and ``--anytime-mode`` unless the objective is anytime.

    Given and silently ignored, a user would trust them.
    """
    for flag, given in (("--t-min", args.t_min), ("--anytime-mode", args.anytime_mode)):
        if given is not None and args.objective != "anytime":
            raise core_cli.CliError(
                f"{flag}: applies to --objective anytime only, not --objective {args.objective} (got {given!r})"
            )


def _sweep_options(args) -> dict:
    """The options :func:`optimize.sweep.sweep_time` and :func:`~optimize.target.shortest_time` share.

    Each is refused where it does not apply.
    """
    from aligncore.studies import montecarlo as mc

    mode = "--sweep-time" if args.sweep_time is not None else "--target-arcsec"
    for flag, given in (
        ("--total-time", args.total_time is not None),
        ("--starts", args.starts != str(_default("starts"))),
        ("--objective", args.objective != "final"),
        ("--latitudes", args.latitudes is not None),
        ("--source", args.source != "filter"),
        ("--source-runs", args.source_runs is not None),
        ("--source-seed", args.source_seed != _default("source_seed")),
        ("--imu-scales", args.imu_scales is not None),
        ("--t-min", args.t_min is not None),
        ("--anytime-mode", args.anytime_mode is not None),
        ("--base", args.base is not None),
        ("--start", args.start_mode != "drawn"),
    ):
        if given:
            raise ValueError(f"{flag}: not with {mode} (it designs one start per time for the final sigma)")
    start = args.start if args.start is not None or args.positions is not None or args.axes is not None else sweep.DEFAULT_START
    positions = None if args.positions is None else core_cli.positive_int("positions", args.positions)
    return dict(
        start=start,
        positions=positions,
        axes=args.axes,
        level_weight=args.level_weight,
        turntable=_turntable(args),
        optimiser=_optimiser(args, _SWEEP),
        imu=args.imu,
        site=(args.lat, args.lon, args.height),
        filter=core_cli.filter_config(args, "nominal"),
        check_runs=int(args.check_runs),
        preset_check_runs=int(args.preset_check_runs),
        check_seed=args.check_seed,
        execution=mc.Execution(None, core_cli.n_devices(args.devices)),
        log=_log_time if core_cli.is_writer() else None,
        **core_cli.tuning_options(args),
    )


def cmd_front(args, out):
    """``--sweep-time`` / ``--target-arcsec``: one call of the API.

    :func:`optimize.sweep.sweep_time` or :func:`~optimize.target.shortest_time`.
    """
    opts = _sweep_options(args)
    if args.sweep_time is not None:
        result = sweep.sweep_time(args.sweep_time, **opts)
    else:
        result = target.shortest_time(args.target_arcsec, resolution_s=args.resolution, max_time_s=args.max_time, **opts)
    if not core_cli.is_writer():
        return 0
    written = result.save(out)
    print(result.table(), end="")
    print(f"wrote {', '.join(written)} to {out}")
    return 0


def cmd_optimize(args):
    """Design a scheme by the gradient of its azimuth covariance (:func:`optimize.optimize_scheme`).

    With ``--sweep-time`` a scheme per alignment time (:func:`optimize.sweep.sweep_time`), with
    ``--target-arcsec`` the shortest alignment for a target sigma (:func:`optimize.target.shortest_time`).

    Args:
        args: the parsed options of :func:`add_command`.

    Returns:
        The exit code: 0, or 130 when interrupted (nothing written, earlier files untouched).
        A bad option raises ValueError (the CLI prints it on one line, exit code 2).
    """
    from aligncore.studies import montecarlo as mc
    from aligncore.studies import outputs

    out = outputs.check_out_dir(args.out)
    interrupted = f"aligncore optimize: interrupted; nothing written, earlier files in {out} are untouched"
    if args.sweep_time is not None or args.target_arcsec is not None:
        try:
            return cmd_front(args, out)
        except KeyboardInterrupt:
            print(interrupted, file=sys.stderr)
            return 130
    _anytime_only(args)
    positions = None if args.positions is None else core_cli.positive_int("positions", args.positions)
    starts = core_cli.positive_int("starts", args.starts)
    try:
        d = design.optimize_scheme(
            args.start,
            positions=positions,
            axes=args.axes,
            objective=args.objective,
            t_min_s=_default("t_min_s") if args.t_min is None else args.t_min,
            anytime_mode=_default("anytime_mode") if args.anytime_mode is None else args.anytime_mode,
            level_weight=args.level_weight,
            total_time_s=args.total_time,
            turntable=_turntable(args),
            optimiser=_optimiser(args, _OPTIMISER),
            imu=args.imu,
            site=(args.lat, args.lon, args.height),
            filter=core_cli.filter_config(args, "nominal"),
            name=args.name,
            on_failure="stop",
            log=None if not core_cli.is_writer() else _log if starts == 1 else _log_start,
            starts=starts,
            starts_seed=args.starts_seed,
            execution=mc.Execution(n_devices=core_cli.n_devices(args.devices)),
            latitudes_deg=_latitudes(args.latitudes),
            robust=args.robust,
            source=args.source,
            source_runs=args.source_runs,
            source_seed=args.source_seed,
            imu_scales=_imu_scales(args.imu_scales),
            base=args.base,
            coarse_window_s=core_commands.start_window(args.start_mode),
            **core_cli.tuning_options(args),
        )
        if d.stop_reason == minimizer.INTERRUPTED:
            print(interrupted, file=sys.stderr)
            return 130
        if not d.healthy:
            raise ValueError(f"optimize: the filter covariance of the designed scheme is unhealthy ({d.covariance_health})")
        if not core_cli.is_writer():
            return 0
        written = d.save(out)
    except ValueError as e:
        raise core_commands.start_error(e, args.start_mode) from None
    except KeyboardInterrupt:
        print(interrupted, file=sys.stderr)
        return 130
    print(
        f"optimized {d.objective} objective: {d.best_objective_arcsec:.3f} arcsec (start {d.start_objective_arcsec:.3f}); "
        "presets: "
        + ", ".join(f"{k} {v:.3f}" for k, v in d.presets_objective_arcsec.items())
        + f"; noise limit {d.noise_limit_arcsec:.2f}"
    )
    if "start" in d.settings:
        print(
            f"  from a coarse start over {d.settings['start']['coarse_window_s']:g} s: the presets each from their own window's "
            "coarse stage, the design from the start scheme's "
            f"(its own: {d.settings['start']['objective_own_coarse_arcsec']:.3f} arcsec)"
        )
    for n, why in d.settings["presets_outside_limits"].items():
        print(f"  preset {n} does not fit the turntable: {why}")
    for r in d.starts:
        print(
            f"  start {r.index:2d}: {r.start.objective_arcsec:8.3f} -> {r.best.objective_arcsec:8.3f} arcsec  dwells "
            f"{r.best.dwells_s} s  angles {r.best.angles_deg} deg  ({r.stop_reason})" + ("  <- best" if r.best == d.best else "")
        )
    print(f"wrote {', '.join(written)} to {out}")
    print(f"stop reason: {d.stop_reason}")
    return 0


def add_command(sub):
    """Add the ``optimize`` subcommand to aligncore's subparsers.

    This is the entry point ``aligncore.commands: optimize`` through which the core CLI finds it.

    Args:
        sub: the subparsers of aligncore's parser (``parser.add_subparsers()``).
    """
    o = sub.add_parser("optimize", help="design a scheme by the gradient of its azimuth covariance")
    g = o.add_mutually_exclusive_group()
    g.add_argument(
        "--from", dest="start", default=None, help="start from a preset or scheme TOML (its turn axes make the template)"
    )
    g.add_argument("--positions", default=None, help="number of dwell positions (default 3, or one more than --axes)")
    o.add_argument("--axes", default=None, help="turn axes, comma-separated (default z,z,...)")
    o.add_argument(
        "--objective",
        default=_default("objective"),
        choices=objectives.OBJECTIVES,
        help="final: the azimuth sigma at the end, arcsec (default); anytime: over every stop time from --t-min on",
    )
    o.add_argument(
        "--t-min",
        type=float,
        default=None,
        help=f"with --objective anytime only: earliest stop time, s (default {_default('t_min_s'):g})",
    )
    o.add_argument(
        "--anytime-mode",
        default=None,
        choices=objectives.ANYTIME_MODES,
        help=f"with --objective anytime only: how the stop times are combined (default {_default('anytime_mode')})",
    )
    o.add_argument(
        "--level-weight",
        type=float,
        default=_default("level_weight"),
        help="weight of the level errors' variance in the objective, no unit, >= 0 (default %(default)g)",
    )
    o.add_argument("--total-time", type=float, default=None, help="alignment time, s (default: the start scheme's, or 600)")
    core_cli.add_rate_limit(o)
    o.add_argument(
        "--accel-limit", type=float, default=None, help="the turntable's peak acceleration limit, deg/s^2 (default: none)"
    )
    o.add_argument(
        "--angle-range",
        type=float,
        default=None,
        help="the turntable's angle range about each axis, +-deg from the start (cable wrap; default: none)",
    )
    o.add_argument("--min-dwell", type=float, default=_TABLE.min_dwell_s, help="the shortest dwell, s (default %(default)g)")
    o.add_argument(
        "--method",
        default=_OPTIMISER.method,
        choices=minimizer.METHODS,
        help="lbfgs (optax L-BFGS with a line search; default) or adam",
    )
    o.add_argument(
        "--learning-rate",
        type=float,
        default=_OPTIMISER.learning_rate,
        help="adam only: the step size, no unit (default %(default)g)",
    )
    o.add_argument(
        "--iterations",
        default=None,
        help=f"most optimiser steps (default {_OPTIMISER.iterations}; {_SWEEP.iterations} per time with "
        "--sweep-time or --target-arcsec)",
    )
    o.add_argument(
        "--tol",
        type=float,
        default=None,
        help="stop once the best objective improved by less than this over 3 iterations, arcsec (default "
        f"{_OPTIMISER.tol_arcsec:g}: every iteration; {_SWEEP.tol_arcsec:g} with --sweep-time or --target-arcsec)",
    )
    f = o.add_mutually_exclusive_group()
    f.add_argument(
        "--sweep-time",
        default=None,
        metavar="START:STOP:N",
        help="design a scheme for each of N alignment times (or T1,T2,...; s) and write front.json, front.txt "
        "and fig_front.png: the designed sigma, every preset at that time and the noise limit",
    )
    f.add_argument(
        "--target-arcsec",
        type=float,
        default=None,
        help="find the shortest alignment whose designed scheme meets this final azimuth sigma, arcsec, and how long "
        "each preset needs (target.json, target.txt, scheme.toml)",
    )
    o.add_argument(
        "--latitudes",
        default=None,
        metavar="START:STOP:N",
        help="a robust design over these latitudes (or L1,L2,...; deg; the site's longitude and height), "
        "each evaluated in one vmapped pass",
    )
    o.add_argument(
        "--imu-scales",
        default=None,
        metavar="F1,F2,...",
        help="with --source true: a robust design over true IMUs whose constant errors are the IMU's times "
        "each factor (the filter still believes the IMU); with --latitudes, every pair",
    )
    o.add_argument(
        "--robust",
        default=_default("robust"),
        choices=objectives.ROBUST_MODES,
        help="with --latitudes / --imu-scales: minimise the (smooth) maximum or the RMS over the scenarios",
    )
    o.add_argument(
        "--source",
        default=_default("source"),
        choices=objectives.SOURCES,
        help="the objective's records: the filter's own sigma (default), the true error's RMS from the "
        "covariance analysis (every unmodelled term; about 6x slower), or the RMS over --source-runs Monte Carlo "
        "runs of each run's own filter sigma (per-run covariance, differentiated through the runs)",
    )
    o.add_argument(
        "--source-runs",
        type=int,
        default=None,
        metavar="N",
        help=f"with --source per-run: the Monte Carlo runs (default {objectives.DEFAULT_PER_RUN_RUNS})",
    )
    o.add_argument(
        "--source-seed", type=int, default=_default("source_seed"), help="with --source per-run: the seed of those runs"
    )
    core_cli.add_base(o)
    core_cli.add_start(o, "the fine filter of the design's objective", "--total-time", dest="start_mode")
    o.add_argument(
        "--check-runs",
        type=int,
        default=check.DEFAULT_CHECK_RUNS,
        help="with --sweep-time / --target-arcsec: Monte Carlo runs of the designed scheme at each time, checking "
        f"it against the presets (0: none; default {check.DEFAULT_CHECK_RUNS})",
    )
    o.add_argument(
        "--preset-check-runs",
        type=int,
        default=check.DEFAULT_PRESET_CHECK_RUNS,
        help="runs of each preset's first look in that check; a preset the paired comparison cannot tell from the "
        f"design by then runs --check-runs (default {check.DEFAULT_PRESET_CHECK_RUNS}; give --check-runs's value "
        "to run every preset with it)",
    )
    o.add_argument("--check-seed", type=int, default=0, help="seed of the check's Monte Carlo")
    o.add_argument("--resolution", type=float, default=5.0, help="--target-arcsec: the time grid of the search, s")
    o.add_argument("--max-time", type=float, default=3600.0, help="--target-arcsec: the longest alignment considered, s")
    o.add_argument(
        "--starts",
        default=str(_default("starts")),
        help="starts optimised together as one vmapped batch: the given one and drawn ones (random turn signs "
        "and dwells); the best is the design, every start is reported (default 1); with --distributed "
        "the starts are shared out over the processes",
    )
    o.add_argument("--starts-seed", type=int, default=_default("starts_seed"), help="seed of the drawn starts")
    o.add_argument("--devices", default="auto", help="local devices to shard the starts over, or auto (default): every core")
    core_cli.add_distributed(o)
    o.add_argument("--imu", default=_default("imu"), help="IMU preset (paper, ideal) or IMU TOML file (default %(default)s)")
    o.add_argument("--name", default=_default("name"), help="the designed scheme's name (default %(default)s)")
    o.add_argument("--out", default="out/optimize", help="output folder (default %(default)s; checked before any work)")
    core_cli.add_site(o)
    core_cli.add_filter(o)
    o.set_defaults(func=cmd_optimize)


def main(argv=None):
    """Run the aligncore CLI with this package's command, whether or not its entry point is installed.

    Args:
        argv: the arguments (default: ``sys.argv[1:]``).

    Returns:
        The exit code.
    """
    return aligncore_cli.main(argv, parser=aligncore_cli.build_parser(extra_commands=(add_command,)))


if __name__ == "__main__":  # as the installed ``aligncore optimize``: with the console's handling of Ctrl-C
    sys.exit(aligncore_cli.console(parser=aligncore_cli.build_parser(extra_commands=(add_command,))))
