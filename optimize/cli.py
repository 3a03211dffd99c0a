"""The ``aligncore`` command: aligncore's subcommands plus ``optimize``.

This package sits on top of aligncore, which never imports it. ``aligncore optimize`` parses
its options and makes one call of :func:`optimize.optimize_scheme`.
"""

import inspect
import sys

import aligncore.cli as aligncore_cli
from aligncore.cli import args as core_cli

from . import api, design, objectives

#: The defaults of :func:`optimize.optimize_scheme`'s keywords: the CLI keeps no copy of them.
_API_DEFAULTS = {k: p.default for k, p in inspect.signature(api.optimize_scheme).parameters.items()}


def _default(name):
    return _API_DEFAULTS[name]


def _log(it):
    print(f"  iter {it.iteration:3d}: {it.objective_arcsec:8.3f} arcsec  dwells {it.dwells_s} s  angles {it.angles_deg} deg  "
          f"({it.elapsed_s:.0f} s)", file=sys.stderr, flush=True)


def _log_start(k, it):
    print(f"  start {k:2d} iter {it.iteration:3d}: {it.objective_arcsec:8.3f} arcsec  dwells {it.dwells_s} s  "
          f"angles {it.angles_deg} deg", file=sys.stderr, flush=True)


def cmd_optimize(args):
    """Design a scheme by the gradient of its azimuth covariance (:func:`optimize.optimize_scheme`).

    Args:
        args: the parsed options of :func:`add_command`.

    Returns:
        The exit code: 0, or 130 when interrupted (nothing written, earlier files untouched).
        A bad option raises ValueError (the CLI prints it on one line, exit code 2).
    """
    from aligncore.studies import outputs

    out = outputs.check_out_dir(args.out)
    iters = core_cli.positive_int("iterations", args.iterations)
    positions = None if args.positions is None else core_cli.positive_int("positions", args.positions)
    starts = core_cli.positive_int("starts", args.starts)
    interrupted = f"aligncore optimize: interrupted; nothing written, earlier files in {out} are untouched"
    try:
        d = api.optimize_scheme(
            args.start, positions=positions, axes=args.axes, objective=args.objective, t_min_s=args.t_min,
            anytime_mode=args.anytime_mode, level_weight=args.level_weight, total_time_s=args.total_time,
            rate_limit_dps=args.rate_limit, min_dwell_s=args.min_dwell, method=args.method, learning_rate=args.learning_rate,
            iterations=iters, imu=args.imu, site=(args.lat, args.lon, args.height), filter=core_cli.filter_config(args, "nominal"),
            name=args.name, on_failure="stop", log=None if not core_cli.is_writer() else _log if starts == 1 else _log_start,
            starts=starts, starts_seed=args.starts_seed,
            n_devices=core_cli.n_devices(args.devices), **core_cli.tuning_options(args))
        if d.stop_reason == design.INTERRUPTED:
            print(interrupted, file=sys.stderr)
            return 130
        if not d.healthy:
            raise ValueError(f"optimize: the filter covariance of the designed scheme is unhealthy ({d.covariance_health})")
        if not core_cli.is_writer():
            return 0
        written = d.save(out)
    except KeyboardInterrupt:
        print(interrupted, file=sys.stderr)
        return 130
    print(f"optimized {d.objective} objective: {d.best_objective_arcsec:.3f} arcsec (start {d.start_objective_arcsec:.3f}); "
          "presets: " + ", ".join(f"{k} {v:.3f}" for k, v in d.presets_objective_arcsec.items())
          + f"; noise limit {d.noise_limit_arcsec:.2f}")
    for r in d.starts:
        print(f"  start {r.index:2d}: {r.start.objective_arcsec:8.3f} -> {r.best.objective_arcsec:8.3f} arcsec  dwells "
              f"{r.best.dwells_s} s  angles {r.best.angles_deg} deg  ({r.stop_reason})" + ("  <- best" if r.best == d.best else ""))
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
    g.add_argument("--from", dest="start", default=None, help="start from a preset or scheme TOML (its turn axes make the template)")
    g.add_argument("--positions", default=None, help="number of dwell positions (default 3, or one more than --axes)")
    o.add_argument("--axes", default=None, help="turn axes, comma-separated (default z,z,...)")
    o.add_argument("--objective", default=_default("objective"), choices=objectives.OBJECTIVES)
    o.add_argument("--t-min", type=float, default=_default("t_min_s"), help="anytime: earliest stop time, s")
    o.add_argument("--anytime-mode", default=_default("anytime_mode"), choices=objectives.ANYTIME_MODES)
    o.add_argument("--level-weight", type=float, default=_default("level_weight"))
    o.add_argument("--total-time", type=float, default=None, help="s (default: the start scheme's, or 600)")
    core_cli.add_rate_limit(o)
    o.add_argument("--min-dwell", type=float, default=_default("min_dwell_s"), help="s")
    o.add_argument("--method", default=_default("method"), choices=design.METHODS)
    o.add_argument("--learning-rate", type=float, default=_default("learning_rate"), help="adam only")
    o.add_argument("--iterations", default=str(_default("iterations")))
    o.add_argument("--starts", default=str(_default("starts")),
                   help="starts optimised together as one vmapped batch: the given one and drawn ones (random turn signs "
                        "and dwells); the best is the design, every start is reported (default 1); with --distributed "
                        "the starts are shared out over the processes")
    o.add_argument("--starts-seed", type=int, default=_default("starts_seed"), help="seed of the drawn starts")
    o.add_argument("--devices", default="auto", help="local devices to shard the starts over, or auto (default): every core")
    core_cli.add_distributed(o)
    o.add_argument("--imu", default=_default("imu"))
    o.add_argument("--name", default=_default("name"))
    o.add_argument("--out", default="out/optimize")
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


if __name__ == "__main__":
    sys.exit(main())
