"""``aligncore SUBCOMMAND``: the parser and the entry point of the console script."""

import os
import sys

from .. import filter as kf
from ..io import compile_cache
from ..io.logs import GAP_MODES
from ..physics import sensor_errors
from ..studies import compare as compare_mod
from ..studies import free_inertial, log_alignment, single_errors
from ..studies import montecarlo as mc
from ..studies.distributed import ProcessLost, joined
from . import characterize as characterize_cli
from .args import (
    Parser,
    add_base,
    add_distributed,
    add_filter,
    add_rate_limit,
    add_site,
    add_start,
    api_default,
    option_message,
    start_devices,
    start_distributed,
)
from .commands import EXIT_INCONSISTENT, cmd_align, cmd_compare, cmd_free_inertial, cmd_merge, cmd_single_errors

#: Entry-point group through which packages on top of aligncore add subcommands: each entry
#: is a function ``add_command(subparsers)``. The core never imports them by name.
COMMANDS_GROUP = "aligncore.commands"


def installed_commands():
    """The ``add_command`` functions of the installed packages' entry points (COMMANDS_GROUP)."""
    from importlib.metadata import entry_points

    return tuple(ep.load() for ep in entry_points(group=COMMANDS_GROUP))


def build_parser(extra_commands=None):
    """The CLI parser: aligncore's subcommands plus ``extra_commands``.

    ``extra_commands`` are ``add_command(subparsers)`` functions; the default is the installed
    entry points (:func:`installed_commands`).
    """
    _runs = api_default(compare_mod.compare, "runs")
    p = Parser(prog="aligncore", description="Command-line front end: ``aligncore SUBCOMMAND``.")
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser("compare", help="Monte Carlo comparison of alignment schemes (the main job)")
    c.add_argument(
        "--schemes", default=",".join(compare_mod.DEFAULT_SCHEMES), help="comma-separated presets or scheme TOML files"
    )
    c.add_argument("--runs", default=str(_runs), help=f"Monte Carlo runs per scheme (default {_runs})")
    c.add_argument(
        "--seed",
        type=int,
        default=api_default(compare_mod.compare, "seed"),
        help="seed of the Monte Carlo, a whole number in [0, 2**32) (default %(default)s)",
    )
    c.add_argument("--imu", default=api_default(compare_mod.compare, "imu"), help="IMU preset (paper, ideal) or IMU TOML file")
    c.add_argument("--time", type=float, default=None, help="alignment time, s (presets are scaled; files must match)")
    c.add_argument(
        "--rate", type=float, default=api_default(compare_mod.compare, "fs_hz"), help="IMU sample rate, Hz (default %(default)g)"
    )
    c.add_argument(
        "--covariance",
        default=kf.FilterConfig().covariance,
        choices=kf.config.COVARIANCE_MODES,
        help="shared nominal covariance (fast) or per run",
    )
    c.add_argument(
        "--noise",
        default=api_default(compare_mod.compare, "noise"),
        choices=sensor_errors.NOISE_MODES,
        help="the truth's sensor noise: drawn as each filter step's statistics (per-step) or every sample (per-sample)",
    )
    c.add_argument(
        "--chunk",
        type=int,
        default=mc.Execution().chunk_size,
        help="runs per chunk (default: the most that fit: 512 per CPU device, 64 per device with --covariance computed, "
        "a quarter of the memory); bounds memory; progress is reported per chunk",
    )
    c.add_argument(
        "--devices",
        default="auto",
        help="local devices to split the runs over, or auto (default): every core on a CPU, every GPU",
    )
    c.add_argument("--run-range", default=None, help="START:STOP subset of run ids (multiples of 100) for split studies")
    c.add_argument("--no-figures", action="store_true", help="write summary.json and curves.npz only, no PNG figures")
    c.add_argument("--resume", action="store_true", help="continue an interrupted study from its finished blocks in OUT/.partial")
    c.add_argument("--out", default="out/compare", help="output folder (default %(default)s; checked before any work)")
    add_base(c)
    c.add_argument(
        "--no-consider",
        action="store_true",
        help="report the filter's own sigma, NEES and NIS, not the consider covariance's that covers the error terms "
        "the filter does not estimate (default: covered)",
    )
    c.add_argument(
        "--no-measurement-noise",
        action="store_true",
        help="measure each run's velocity exactly (default: with white noise of the filter's R, --velocity-noise m/s)",
    )
    add_start(c, "each run's fine filter", "--time")
    add_rate_limit(c)
    add_site(c)
    add_filter(c)
    add_distributed(c)
    c.set_defaults(func=cmd_compare)

    a = sub.add_parser("align", help="align a recorded IMU log (CSV: t,dtheta_x..z,dv_x..z[,table_x..z])")
    a.add_argument("log", help="the IMU log, CSV (dtheta in rad, dv in m/s per sample; t in s)")
    a.add_argument("--initial-attitude", default=None, help="pitch,roll,yaw at the start, deg (e.g. -2,3.5,-99)")
    a.add_argument(
        "--initial-attitude-sigma",
        default=None,
        help="P0 sigma of the given start's attitude error, E,N,U in deg (default "
        + ",".join(f"{x:g}" for x in kf.PAPER_INITIAL_ATTITUDE_ERROR_DEG)
        + "); a coarse start brings its own",
    )
    a.add_argument(
        "--coarse",
        action="store_true",
        help="coarse alignment over the first --coarse-window s, then the fine filter from the window's end "
        "with the coarse covariance as P0",
    )
    a.add_argument(
        "--coarse-window",
        type=float,
        default=kf.DEFAULT_COARSE_WINDOW_S,
        help=f"with --coarse: the coarse window from the log's start, s (default {kf.DEFAULT_COARSE_WINDOW_S:g})",
    )
    a.add_argument(
        "--coarse-method",
        default=api_default(log_alignment.align_log, "coarse_method"),
        choices=kf.coarse.COARSE_METHODS,
        help="inertial (default: the IMU may turn or sway in the window) or triad (a still IMU only: about "
        "three times less heading noise there)",
    )
    a.add_argument(
        "--lever-arm",
        default=None,
        help="x,y,z, m: the IMU's position in the body (= IMU) frame from the centre a swaying base turns "
        "about; its velocity is taken out of the coarse fit and the zero-velocity measurement "
        "(needs --specific-force measured)",
    )
    a.add_argument(
        "--no-consider",
        action="store_true",
        help="report the filter's own sigma; by default every sigma also covers the IMU spec's error terms "
        "that the filter does not estimate (a Schmidt consider covariance; about 3x the time)",
    )
    a.add_argument(
        "--accept-inconsistent",
        action="store_true",
        help=f"exit 0 even when the filter cannot stand behind the result (summary.json's consistent: false; "
        f"else exit {EXIT_INCONSISTENT})",
    )
    a.add_argument("--imu", default=api_default(log_alignment.align_log, "imu"), help="the IMU spec the filter assumes")
    a.add_argument("--out", default="out/align", help="output folder (default %(default)s; checked before any work)")
    a.add_argument(
        "--gaps",
        default=api_default(log_alignment.align_log, "gaps"),
        choices=GAP_MODES,
        help="a gap or timing fault in the log's time stamps (beyond 10%% jitter): refuse it (default) "
        "or align only the rows before the first one (reported in summary.json)",
    )
    a.add_argument(
        "--tuning",
        default=api_default(log_alignment.align_log, "tuning"),
        choices=log_alignment.TUNING_MODES,
        help="velocity noise as given by --velocity-noise (default) or estimated from the log's innovations",
    )
    a.add_argument(
        "--record-hz",
        type=float,
        default=api_default(log_alignment.align_log, "record_hz"),
        help="rows of attitude.csv per second (default 1; a whole fraction of --update-hz), plus the final step",
    )
    add_site(a)
    add_filter(a)
    a.set_defaults(func=cmd_align)

    se_ = sub.add_parser("single-errors", help="the paper's Section 3.1: one error term at a time, free and filtered")
    se_.add_argument("--case", default=None, help="substring of a case name (default: all)")
    se_.add_argument("--schemes", default=",".join(single_errors.SCHEMES), help="comma-separated presets (default %(default)s)")
    add_site(se_)
    se_.set_defaults(func=cmd_single_errors)

    mg = sub.add_parser("merge", help="merge the output folders of split --run-range studies")
    mg.add_argument("dirs", nargs="+", help="the output folders of the parts (each with its manifest.json)")
    mg.add_argument("--no-figures", action="store_true", help="write summary.json and curves.npz only, no PNG figures")
    mg.add_argument("--out", required=True, help="output folder of the merged study (checked before any work)")
    mg.set_defaults(func=cmd_merge)

    s = sub.add_parser("free-inertial", help="one free-inertial run through a scheme, with a printed summary")
    s.add_argument("--scheme", default="three-position", help="preset name or scheme TOML file")
    s.add_argument(
        "--imu", default=api_default(free_inertial.free_inertial, "imu"), help="IMU preset (paper, ideal) or IMU TOML file"
    )
    s.add_argument("--attitude", default="0,0,0", help="body pitch,roll,yaw in deg")
    s.add_argument(
        "--rate",
        type=float,
        default=api_default(free_inertial.free_inertial, "fs_hz"),
        help="IMU sample rate, Hz (default %(default)g)",
    )
    s.add_argument(
        "--seed",
        type=int,
        default=api_default(free_inertial.free_inertial, "seed"),
        help="seed of the sensor errors, a whole number in [0, 2**32) (default %(default)s)",
    )
    add_rate_limit(s)
    add_site(s)
    s.set_defaults(func=cmd_free_inertial)

    characterize_cli.add_command(sub)
    for add in installed_commands() if extra_commands is None else extra_commands:
        add(sub)
    for command in sub.choices.values():
        command.add_argument(
            "--no-cache",
            action="store_true",
            help="do not use the persistent caches of compiled and traced programs (compile_cache: ~/.cache/aligncore)",
        )
    return p


def main(argv=None, parser=None):
    """Run a subcommand in this process (tests, other programs; the executable is :func:`aligncore.cli.console`)."""
    parser = build_parser() if parser is None else parser
    args = parser.parse_args(argv)
    from .. import enable_x64

    enable_x64()
    try:
        if hasattr(args, "distributed"):
            start_distributed(args)  # first: it may pin this process to its share of the host's cores
        if hasattr(args, "devices"):
            start_devices(args.devices)
        with compile_cache.watched(compile_cache.enable(args.no_cache)):
            rc = args.func(args)
            sys.stdout.flush()  # a closed stdout shows here, inside the handlers below
            return rc
    except BrokenPipeError:  # stdout's reader went away (``| head``)
        return _stdout_closed(args)
    except ValueError as e:  # includes CliError
        print(f"aligncore {args.command}: error: {option_message(str(e), args)}", file=sys.stderr)
        return _end(2)
    except ProcessLost as e:
        print(
            f"aligncore {args.command}: error: {e}; finished blocks are checkpointed in the output folder's .partial: "
            "start every process again with --resume",
            file=sys.stderr,
        )
        return _end(1)
    except OSError as e:  # the machine, not the input: a full disk, a folder removed under a study
        print(
            f"aligncore {args.command}: error: {e.strerror or e}" + (f": {e.filename!r}" if e.filename else ""), file=sys.stderr
        )
        return 1


def _stdout_closed(args) -> int:
    """The exit status once stdout's reader has gone: 0 for a command whose results are on disk, else 1.

    Every command that writes an output folder writes it before it prints, so a closed stdout
    there has lost only the printed copy of what is safe in ``--out``.
    """
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # nothing more to write, not even at the interpreter's exit
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # a stdout without a file descriptor (a test's)
        pass
    if getattr(args, "out", None) is not None:
        return 0
    print(f"aligncore {args.command}: error: standard output was closed before the results were printed", file=sys.stderr)
    return 1


def _end(rc: int) -> int:
    """``rc``, or in a study of several processes the end of this one with ``rc`` at once.

    Once a process of a study fails, JAX's runtime would wait at exit for the others and then
    abort (SIGABRT); the message is out, so the process ends here.
    """
    if joined():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    return rc


if __name__ == "__main__":
    sys.exit(main())
