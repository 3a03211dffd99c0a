"""Argument parsing shared by the subcommands (and by packages that add their own).

Units at this edge: degrees, arcseconds, seconds, Hz. Bad input exits with code 2 and a
one-line message naming the field and the value, never a traceback.
"""

import argparse
import inspect
import os
import re
import sys
import time

from .. import filter as kf
from .._base import validate
from ..physics import earth
from ..physics.scheme import DEFAULT_RATE_LIMIT_DPS


class CliError(ValueError):
    """A bad command-line value; printed as one line, exit code 2."""


#: A value that starts with '-' but is a number or a comma list of numbers (``-2,3.5,-99``, ``-1e-3``):
#: an option's value, not an option.
NEGATIVE_NUMBERS = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)*$")


class Parser(argparse.ArgumentParser):
    """argparse with its refusals on one line (exit code 2), like every other bad input.

    A value such as ``-2,3.5,-99`` (a comma list that starts with a negative number) is taken as
    the value of the option before it, as a single negative number is (:data:`NEGATIVE_NUMBERS`).
    Options are matched by their exact names only: argparse's abbreviations would take
    ``optimize --rate 200`` silently as ``--rate-limit 200``. Every subparser is one of these.
    """

    def __init__(self, *args, **kwargs):
        """An ``argparse.ArgumentParser`` that reads negative comma lists as values and takes no abbreviations."""
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBERS

    def error(self, message):
        """Print ``message`` on one line with a pointer to ``--help`` and exit with code 2."""
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


#: The command-line option behind each field that the library names in its messages: a refusal
#: names what the user typed (``--rate``), not the keyword it became (``fs_hz``). A field maps
#: only where the subcommand has that option; an entry with a pattern maps only messages whose
#: text after the field matches it (``sample_rate_hz: total time ...`` is about ``--time`` too).
OPTION_OF_FIELD = {
    "fs_hz": ("--rate", "rate", None),
    "sample_rate_hz": ("--rate", "rate", r"must be"),
    "time_s": ("--time", "time", None),
    "alignment_time_s": ("--time", "time", None),
    "latitude_deg": ("--lat", "lat", None),
    "longitude_deg": ("--lon", "lon", None),
    "height_m": ("--height", "height", None),
    "rate_limit_dps": ("--rate-limit", "rate_limit", None),
    "chunk_size": ("--chunk", "chunk", None),
    "n_devices": ("--devices", "devices", None),
    "run_range": ("--run-range", "run_range", None),
    "runs": ("--runs", "runs", None),
    "seed": ("--seed", "seed", None),
    "out": ("--out", "out", None),
    "schemes": ("--schemes", "schemes", None),
    "filter.update_hz": ("--update-hz", "update_hz", None),
    "filter.model_rate": ("--model-rate", "model_rate", None),
    "filter.velocity_noise_mps": ("--velocity-noise", "velocity_noise", None),
    "filter.initial_velocity_sigma_mps": ("--initial-velocity-sigma", "initial_velocity_sigma", None),
    "coarse_window_s": ("--coarse-window", "coarse_window", None),
    "record_hz": ("--record-hz", "record_hz", None),
    "lever_arm_m": ("--lever-arm", "lever_arm", None),
    "initial_attitude_deg": ("--initial-attitude", "initial_attitude", None),
    "initial_attitude_sigma_deg": ("--initial-attitude-sigma", "initial_attitude_sigma", None),
    "body_attitude_deg": ("--attitude", "attitude", None),
    # optimize
    "start": ("--from", "start", None),
    "positions": ("--positions", "positions", None),
    "axes": ("--axes", "axes", None),
    "total_time_s": ("--total-time", "total_time", None),
    "t_min_s": ("--t-min", "t_min", None),
    "max_time_s": ("--max-time", "max_time", None),
    "resolution_s": ("--resolution", "resolution", None),
    "target_arcsec": ("--target-arcsec", "target_arcsec", None),
    "level_weight": ("--level-weight", "level_weight", None),
    "min_dwell_s": ("--min-dwell", "min_dwell", None),
    "accel_limit_dps2": ("--accel-limit", "accel_limit", None),
    "angle_range_deg": ("--angle-range", "angle_range", None),
    "learning_rate": ("--learning-rate", "learning_rate", None),
    "tol_arcsec": ("--tol", "tol", None),
    "starts": ("--starts", "starts", None),
    "starts_seed": ("--starts-seed", "starts_seed", None),
    "iterations": ("--iterations", "iterations", None),
    "latitudes_deg": ("--latitudes", "latitudes", None),
    "imu_scales": ("--imu-scales", "imu_scales", None),
    "check_runs": ("--check-runs", "check_runs", None),
}

#: Fields that mean another option in one subcommand: ``compare``'s ``--start`` is not ``optimize``'s ``--from``.
OPTION_OF_FIELD_IN = {"compare": {"start": ("--start", "start", None)}}

#: Attributes of the parsed options that are not options: the positionals and the parser's own.
_NOT_OPTIONS = frozenset({"command", "func", "log", "dirs"})

_FIELD = re.compile(r"^([A-Za-z_][\w.-]*?)((?:\[\d+\])?(?: \([^)]*\))?): (.*)$", re.DOTALL)


def option_message(message: str, args) -> str:
    """``message`` with its leading field (``fs_hz: ...``) replaced by the option of ``args`` it came from (``--rate: ...``).

    A message whose field is no option of the subcommand (a file's key, a column) is kept as it is.
    """
    m = _FIELD.match(message)
    if m is None:
        return message
    field = m.group(1)
    if field not in OPTION_OF_FIELD:  # the option's own name ("runs", "initial-attitude"): written as typed
        dest = field.replace("-", "_")
        if dest in _NOT_OPTIONS or not hasattr(args, dest):
            return message
        return f"--{dest.replace('_', '-')}{m.group(2)}: {m.group(3)}"
    option, dest, pattern = OPTION_OF_FIELD_IN.get(getattr(args, "command", None), {}).get(field, OPTION_OF_FIELD[field])
    if not hasattr(args, dest) or (pattern is not None and re.match(pattern, m.group(3)) is None):
        return message
    return f"{option}{m.group(2)}: {m.group(3)}"


def api_default(fn, name):
    """The default of the keyword ``name`` of the API function ``fn``: the CLI keeps no copy of it."""
    return inspect.signature(fn).parameters[name].default


def floats(field, text, n):
    """``n`` comma-separated finite numbers of option ``field``."""
    parts = text.split(",")
    if len(parts) != n:
        raise CliError(f"{field}: expected {n} comma-separated numbers, got {text!r}")
    out = []
    for i, p in enumerate(parts):
        try:
            x = float(p)
        except ValueError:
            raise CliError(f"{field}[{i}]: expected a number, got {p!r}") from None
        out.append(validate.number(f"{field}[{i}]", x))
    return out


def positive_int(field, value):
    """A whole number >= 1 written as one (``"10"``, not ``"1e1"`` or ``"10.5"``)."""
    try:
        v = int(value)
    except (TypeError, ValueError):
        raise CliError(f"{field}: expected a whole number, got {value!r}") from None
    if v < 1 or str(v) != str(value).strip():
        raise CliError(f"{field}: must be a whole number >= 1, got {value!r}")
    return v


def devices_requested(text) -> int | str:
    """``--devices``: ``"auto"`` or the number as an int (the Execution checks its range)."""
    if str(text).strip() == "auto":
        return "auto"
    try:
        return int(text)
    except (TypeError, ValueError):
        raise CliError(f"devices: expected a whole number or 'auto', got {text!r}") from None


def cpu_cores() -> int:
    """The CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def start_devices(text) -> None:
    """Before JAX's backend starts: emulate one CPU device per core for ``auto`` (or the number asked).

    A backend that has started already (a test, a notebook) keeps its devices.
    """
    want = devices_requested(text)
    n = cpu_cores() if want == "auto" else want
    if isinstance(n, int) and n > 1:
        import jax

        try:
            jax.config.update("jax_num_cpu_devices", n)
        except RuntimeError:
            pass


def n_devices(text) -> int:
    """The devices a study splits its runs over: all local ones for ``auto`` (the cores on a CPU, the GPUs), else the number."""
    want = devices_requested(text)
    if want == "auto":
        import jax

        return len(jax.local_devices())
    return want


def add_distributed(p):
    """Add the options of a study over several processes to parser ``p`` (:mod:`aligncore.studies.distributed`)."""
    from ..studies import distributed

    g = p.add_argument_group("more than one process (JAX's distributed runtime; every process runs the same command)")
    g.add_argument(
        "--distributed",
        action="store_true",
        help="join a study of several processes: from SLURM, Open MPI, or JAX_COORDINATOR_ADDRESS, "
        "JAX_NUM_PROCESSES and JAX_PROCESS_ID (implied by the three options below)",
    )
    g.add_argument("--coordinator", default=None, help="HOST:PORT of process 0's coordinator")
    g.add_argument("--num-processes", default=None, help="processes in the study")
    g.add_argument("--process-id", default=None, help="this process's id, 0 .. num-processes - 1 (0 writes the files)")
    g.add_argument(
        "--distributed-timeout",
        type=float,
        default=distributed.DEFAULT_TIMEOUT_S,
        help=f"how long to wait for every process to join, and before a silent process counts as dead, s "
        f"(default {distributed.DEFAULT_TIMEOUT_S:g})",
    )


def start_distributed(args) -> None:
    """Before JAX computes: join the study of the options of :func:`add_distributed`, if asked."""
    from ..studies import distributed

    explicit = (args.coordinator, args.num_processes, args.process_id)
    if not args.distributed and all(v is None for v in explicit):
        return
    c = distributed.cluster(*explicit)
    distributed.initialize(c, timeout_s=args.distributed_timeout, command=f"aligncore {args.command}")


def is_writer() -> bool:
    """Whether this process prints and writes: process 0 of a study of several, else always."""
    from ..studies import distributed

    return distributed.is_writer()


def run_range(text):
    """(start, stop) of ``--run-range START:STOP``, or None."""
    if text is None:
        return None
    parts = text.split(":")
    if len(parts) != 2:
        raise CliError(f"run-range: expected START:STOP, got {text!r}")
    try:
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise CliError(f"run-range: expected whole numbers START:STOP, got {text!r}") from None


def add_site(p):
    """Add the site options to parser ``p``: ``--lat``, ``--lon`` (deg) and ``--height`` (m)."""
    p.add_argument("--lat", type=float, default=34.2, help="latitude, deg (default 34.2)")
    p.add_argument("--lon", type=float, default=108.9, help="longitude, deg (default 108.9)")
    p.add_argument("--height", type=float, default=400.0, help="height, m (default 400)")


def site(args, alignment=True):
    """The validated site; for an alignment also checked against the pole distance."""
    s = earth.site(args.lat, args.lon, args.height)
    return earth.check_alignment_latitude(s) if alignment else s


def add_rate_limit(p):
    """Add ``--rate-limit`` (turntable peak rate limit, deg/s) to parser ``p``."""
    p.add_argument(
        "--rate-limit",
        type=float,
        default=DEFAULT_RATE_LIMIT_DPS,
        help=f"turntable peak rate limit, deg/s (default {DEFAULT_RATE_LIMIT_DPS:g}: the paper's 180 deg in 10 s); "
        "faster turns are refused",
    )


FILTERS = {"12": "", "13": "z", "full": "xyz"}


def add_filter(p):
    """Add the filter options to parser ``p``: structure, update rate (Hz), noise and P0 (m/s), f^n model, open loop."""
    p.add_argument(
        "--filter",
        default="13",
        choices=tuple(FILTERS),
        help="12-state, the paper's 13-state (z-gyro scale factor), or full (all gyro scale factors and misalignments)",
    )
    p.add_argument("--update-hz", type=float, default=kf.FilterConfig().update_hz, help="filter update rate, Hz (default 10)")
    p.add_argument(
        "--velocity-noise",
        type=float,
        default=kf.DEFAULT_VELOCITY_NOISE_MPS,
        help=f"velocity measurement sigma per update, m/s (default {kf.DEFAULT_VELOCITY_NOISE_MPS:g}: a simulated still "
        "base; a real base: about 0.01 x sqrt(update rate / 1 Hz))",
    )
    p.add_argument(
        "--initial-velocity-sigma",
        type=float,
        default=kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
        help=f"P0 of the velocity error, m/s (default {kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS:g}; not below --velocity-noise)",
    )
    p.add_argument(
        "--specific-force",
        default=kf.FilterConfig().specific_force,
        choices=kf.config.SPECIFIC_FORCE_MODELS,
        help="f^n in the filter's velocity-attitude coupling: gravity (still base, default) or measured (moving base)",
    )
    p.add_argument("--open-loop", action="store_true", help="estimate only, no feedback into the INS")
    p.add_argument(
        "--model-rate",
        default=kf.FilterConfig().model_rate,
        choices=kf.config.MODEL_RATES,
        help="where the error model F, Q is formed: once per filter step (step, default) or at every IMU sample "
        "(sample: the reference; 1.6x slower with --covariance computed; sigmas within 4e-5 on a still base)",
    )


def filter_config(args, covariance="nominal"):
    """The FilterConfig of the options of :func:`add_filter`."""
    full = args.filter == "full"
    return kf.FilterConfig(
        gyro_sf_axes=FILTERS[args.filter],
        gyro_misalignment=full,
        update_hz=args.update_hz,
        closed_loop=not args.open_loop,
        covariance=covariance,
        specific_force=args.specific_force,
        model_rate=args.model_rate,
    )


def tuning_options(args):
    """The tuning keywords of the options of :func:`add_filter` (``velocity_noise_mps``, ...)."""
    return {"velocity_noise_mps": args.velocity_noise, "initial_velocity_sigma_mps": args.initial_velocity_sigma}


def tuning(args, spec):
    """The filter tuning of the options of :func:`add_filter` for the IMU spec ``spec``."""
    return kf.make_tuning(spec, **tuning_options(args))


class LiveLine:
    """Progress of a comparison on stderr: one live line on a terminal, else a line per report.

    Off a terminal a line is printed at most every ``every_s`` seconds (and at each scheme's
    start and end).
    """

    def __init__(self, stream=None, every_s=5.0):
        """A progress reporter printing to ``stream``.

        Args:
            stream: where to print (default ``sys.stderr``).
            every_s: least time between two lines off a terminal, s.
        """
        self.stream = sys.stderr if stream is None else stream
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.every_s = every_s
        self.last = -1e9

    def __call__(self, p):
        """Report ``p``, a :class:`~aligncore.studies.compare.StudyProgress` (done = 0: a scheme starts)."""
        if p.done == 0:
            self._end()
            resumed = f" ({p.resumed} resumed)" if p.resumed else ""
            print(f"{p.scheme}: {p.total + p.resumed} runs{resumed}", file=self.stream, flush=True)
            return
        text = f"  [{p.scheme}] {p.done}/{p.total} runs, {p.runs_per_s:.1f} runs/s, {p.remaining_s:.0f} s left"
        now = time.monotonic()
        if self.tty:
            print("\r" + text + "\x1b[K", end="", file=self.stream, flush=True)
            self.open = p.done < p.total
            if not self.open:
                print(file=self.stream, flush=True)
        elif p.done == p.total or now - self.last >= self.every_s:
            print(text, file=self.stream, flush=True)
            self.last = now

    def _end(self):
        if getattr(self, "open", False):
            print(file=self.stream, flush=True)
            self.open = False


def add_base(p) -> None:
    """``--base FILE``: a swaying base (compare, optimize).

    The API parses it (:func:`aligncore.studies.scheme_runs.base_and_start`).
    """
    p.add_argument(
        "--base",
        default=None,
        help="base TOML file of a swaying base ([sway]: amplitude_deg, period_s, phase_deg, lever_arm_m); "
        "a lever arm needs --specific-force measured (default: a still base)",
    )


def add_start(p, what: str, time_option: str, dest: str = "start") -> None:
    """``--start drawn|coarse[:WINDOW_S]`` into ``dest`` (compare, optimize).

    :func:`aligncore.cli.commands.start_window` parses it.
    """
    p.add_argument(
        "--start",
        dest=dest,
        default="drawn",
        metavar="drawn|coarse[:WINDOW_S]",
        help=f"how {what} starts: drawn (default: at t = 0 from the paper's start error) or coarse "
        f"(the inertial-frame coarse stage on the first WINDOW_S s, default {kf.DEFAULT_COARSE_WINDOW_S:g} s; "
        f"{time_option} is then the whole alignment, window included)",
    )
