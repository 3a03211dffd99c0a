"""Command-line front end: ``aligncore SUBCOMMAND``.

Units at this edge: degrees, arcseconds, seconds, Hz. Bad input exits with code 2 and
a one-line message naming the field and the value, never a traceback.
"""

import argparse
import sys


class CliError(ValueError):
    """A bad command-line value; printed as one line, exit code 2."""


def _floats(field, text, n):
    parts = text.split(",")
    if len(parts) != n:
        raise CliError(f"{field}: expected {n} comma-separated numbers, got {text!r}")
    from .. import validate

    return [validate.number(f"{field}[{i}]", p) for i, p in enumerate(parts)]


def _add_site(p):
    p.add_argument("--lat", type=float, default=34.2, help="latitude, deg (default 34.2)")
    p.add_argument("--lon", type=float, default=108.9, help="longitude, deg (default 108.9)")
    p.add_argument("--height", type=float, default=400.0, help="height, m (default 400)")


def _site(args, alignment=True):
    """The validated site; for an alignment also checked against the pole distance."""
    from ..physics import earth

    s = earth.site(args.lat, args.lon, args.height)
    return earth.check_alignment_latitude(s) if alignment else s


def cmd_simulate(args):
    """One free-inertial run through a scheme: how far the attitude drifts from the truth."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from .. import units
    from ..io import imu_files, scheme_files
    from ..physics import frames, motion, scheme, signals

    sch = scheme.check_rate_limit(scheme_files.resolve(args.scheme), args.rate_limit)
    spec = imu_files.resolve(args.imu)
    site = _site(args, alignment=False)
    att = np.radians(_floats("attitude", args.attitude, 3))
    n = signals.num_samples(scheme.total_time_s(sch), args.rate)
    truth = motion.Truth(scheme.to_profile(sch), site, frames.euler_to_dcm(jnp.asarray(att)))
    rec = motion.free_run(truth, spec, jax.random.PRNGKey(args.seed), jnp.zeros(3), n_samples=n, fs_hz=args.rate)
    phi = units.rad_to_arcsec(np.asarray(rec.phi_rad))
    eul = units.rad_to_arcsec(np.asarray(rec.euler_err_rad))
    v = np.asarray(rec.v_n_mps)
    print(f"scheme {sch.name}: {len(sch.segments)} segments, {scheme.total_time_s(sch):g} s at {args.rate:g} Hz; "
          f"imu {args.imu}; seed {args.seed}")
    print("free inertial attitude from a perfect start (no filter):")
    print(f"  final phi E, N, U      [arcsec]: {phi[-1, 0]:10.3f} {phi[-1, 1]:10.3f} {phi[-1, 2]:10.3f}")
    print(f"  final pitch, roll, yaw [arcsec]: {eul[-1, 0]:10.3f} {eul[-1, 1]:10.3f} {eul[-1, 2]:10.3f}")
    print(f"  max |phi|              [arcsec]: {np.abs(phi).max(0)[0]:10.3f} {np.abs(phi).max(0)[1]:10.3f} {np.abs(phi).max(0)[2]:10.3f}")
    print(f"  final v E, N, U           [m/s]: {v[-1, 0]:10.4f} {v[-1, 1]:10.4f} {v[-1, 2]:10.4f}")
    return 0


def _add_rate_limit(p):
    from ..physics.scheme import DEFAULT_RATE_LIMIT_DPS

    p.add_argument("--rate-limit", type=float, default=DEFAULT_RATE_LIMIT_DPS,
                   help="turntable peak rate limit, deg/s (default 36: the paper's 180 deg in 10 s); faster turns are refused")


FILTERS = {"12": "", "13": "z", "full": "xyz"}


def _add_filter(p):
    p.add_argument("--filter", default="13", choices=tuple(FILTERS),
                   help="12-state, the paper's 13-state (z-gyro scale factor), or full (all gyro scale factors and misalignments)")
    p.add_argument("--update-hz", type=float, default=10.0, help="filter update rate, Hz (default 10)")
    from ..filter import (
        DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
        DEFAULT_VELOCITY_NOISE_MPS,
        SPECIFIC_FORCE_MODELS,
    )

    p.add_argument("--velocity-noise", type=float, default=DEFAULT_VELOCITY_NOISE_MPS,
                   help=f"velocity measurement sigma per update, m/s (default {DEFAULT_VELOCITY_NOISE_MPS:g}: a simulated still base; "
                        "a real base: about 0.01 x sqrt(update rate / 1 Hz))")
    p.add_argument("--initial-velocity-sigma", type=float, default=DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
                   help=f"P0 of the velocity error, m/s (default {DEFAULT_INITIAL_VELOCITY_SIGMA_MPS:g}; not below --velocity-noise)")
    p.add_argument("--specific-force", default="gravity", choices=SPECIFIC_FORCE_MODELS,
                   help="f^n in the filter's velocity-attitude coupling: gravity (still base, default) or measured (moving base)")
    p.add_argument("--open-loop", action="store_true", help="estimate only, no feedback into the INS")


def _filter_config(args, covariance="nominal"):
    from .. import filter as kf

    full = args.filter == "full"
    return kf.check_config(kf.FilterConfig(gyro_sf_axes=FILTERS[args.filter], gyro_misalignment=full,
                                           update_hz=args.update_hz, closed_loop=not args.open_loop, covariance=covariance,
                                           specific_force=args.specific_force))


def _tuning(args, spec):
    """The filter tuning of the options of :func:`_add_filter` for the IMU spec ``spec``."""
    from .. import filter as kf

    return kf.make_tuning(spec, velocity_noise_mps=args.velocity_noise, initial_velocity_sigma_mps=args.initial_velocity_sigma)


def _positive_int(field, value):
    try:
        v = int(value)
    except (TypeError, ValueError):
        raise CliError(f"{field}: expected a whole number, got {value!r}") from None
    if v < 1 or str(v) != str(value).strip():
        raise CliError(f"{field}: must be a whole number >= 1, got {value!r}")
    return v


def _run_range(text, runs):
    if text is None:
        return None, None
    parts = text.split(":")
    if len(parts) != 2:
        raise CliError(f"run-range: expected START:STOP, got {text!r}")
    try:
        a, b = int(parts[0]), int(parts[1])
    except ValueError:
        raise CliError(f"run-range: expected whole numbers START:STOP, got {text!r}") from None
    return a, b


def _progress(name):
    def show(p):
        print(f"  [{name}] {p.done}/{p.total} runs, {p.runs_per_s:.1f} runs/s, {p.remaining_s:.0f} s left", file=sys.stderr, flush=True)

    return show


def cmd_compare(args):
    """Monte Carlo of several schemes with the same IMU; Table-2-like summary and figures."""
    import json
    from pathlib import Path

    from .. import filter as kf
    from ..io import checkpoints, imu_files, outputs, scheme_files
    from ..physics import scheme, signals
    from ..studies import comparison

    out = outputs.check_out_dir(args.out)
    runs = _positive_int("runs", args.runs)
    start, stop = _run_range(args.run_range, runs)
    names = [n.strip() for n in args.schemes.split(",") if n.strip()]
    if not names:
        raise CliError(f"schemes: expected a comma-separated list, got {args.schemes!r}")
    t_align = None if args.time is None else float(args.time)
    schemes = [scheme.check_rate_limit(scheme_files.resolve(n, t_align), args.rate_limit) for n in names]
    totals = sorted(scheme.total_time_s(s) for s in schemes)
    if totals[-1] - totals[0] > 1e-6 * totals[-1]:
        raise CliError(f"schemes: all schemes must last the same time, got {totals} s")
    totals = {totals[-1]}
    spec = imu_files.resolve(args.imu)
    site = _site(args)
    fcfg = _filter_config(args, args.covariance)
    tuning = _tuning(args, spec)
    n = signals.num_samples(totals.pop(), args.rate)
    cfg = kf.RunConfig(filter=fcfg, n_samples=n, fs_hz=args.rate)
    kf.steps(cfg)
    kf.check_start(kf.make_setup(schemes[0], spec, site=site, tuning=tuning), cfg)  # before the output folder is touched
    settings = outputs.settings_dict(spec, site, tuning, cfg, runs, args.seed, args.chunk, args.devices, args.imu)
    study = {k: v for k, v in settings.items() if k not in ("chunk_size", "devices")}
    study.update(schemes=[scheme_files.to_dict(s) for s in schemes], run_range=[start, stop])
    out.mkdir(parents=True, exist_ok=True)
    root = checkpoints.start(out, json.loads(json.dumps(study)), args.resume)
    results = []
    try:
        for i, s in enumerate(schemes):
            done = checkpoints.load(root, i)
            print(f"{s.name}: {runs if start is None else stop - start} runs"
                  + (f" ({sum(p['count'] for p in done.values())} resumed)" if done else ""), file=sys.stderr, flush=True)
            results.append(comparison.run_study(s, spec, site, tuning, cfg, runs, args.seed, args.chunk, args.devices, start, stop,
                                            progress=_progress(s.name), on_block=checkpoints.saver(root, i), done_blocks=done))
    except KeyboardInterrupt:
        print(f"aligncore compare: interrupted; finished blocks are kept in {root}; run again with --resume", file=sys.stderr)
        return 130
    print(comparison.format_table(results))
    written = outputs.write_outputs(Path(out), results, settings, fcfg, figures=not args.no_figures)
    checkpoints.finish(root)
    print(f"wrote {', '.join(written)} to {out}")
    return 0


def cmd_align(args):
    """Align a recorded IMU log (CSV) and write its attitude."""
    import json

    import numpy as np

    from .. import filter as kf
    from .. import units
    from ..io import imu_files, log_writers, logs, outputs
    from ..io.atomic import atomic_write_text
    from ..studies import consistency

    out = outputs.check_out_dir(args.out)
    if args.coarse == (args.initial_attitude is not None):
        raise CliError("initial-attitude: give exactly one of --initial-attitude pitch,roll,yaw or --coarse")
    spec = imu_files.resolve(args.imu)
    site = _site(args)
    fcfg = _filter_config(args, "computed")
    per_record = kf.steps_per_record(fcfg.update_hz, args.record_hz)
    log = logs.read_imu_csv(args.log, gaps=args.gaps)
    tuning = _tuning(args, spec)
    cfg = kf.RunConfig(filter=fcfg)
    init = None if args.coarse else np.radians(_floats("initial-attitude", args.initial_attitude, 3))
    auto = None
    if args.tuning == "auto":
        res, tuning, auto = kf.align_log_auto(log, site, tuning, cfg, initial_euler_rad=init, coarse_window_s=args.coarse_window)
    else:
        res = kf.align_log(log, site, tuning, cfg, initial_euler_rad=init, coarse_window_s=args.coarse_window)
    mean_nis, nis_warning = kf.nis_warning(res, tuning)
    t = np.asarray(res.t_s)
    eul = np.asarray(res.euler_rad)
    sig = np.asarray(res.euler_sigma_rad)
    keep = kf.record_rows(len(t), per_record)
    out.mkdir(parents=True, exist_ok=True)
    log_writers.write_attitude_csv(out / "attitude.csv", t[keep], eul[keep], sig[keep])
    frame = "body" if log.table_rad is not None else "imu"
    timing = logs.timing_summary(log)
    timing.update(gaps_mode=args.gaps, record_hz=args.record_hz, attitude_rows=int(keep.size))
    summary = {
        "log": str(args.log),
        "rows": int(len(log.t_s)),
        "frame": frame,
        "final": {a: float(np.degrees(eul[-1, i])) for i, a in enumerate(("pitch_deg", "roll_deg", "yaw_deg"))},
        "final_sigma_arcsec": {a: float(units.rad_to_arcsec(sig[-1, i])) for i, a in enumerate(("pitch", "roll", "yaw"))},
        "start": "coarse" if args.coarse else "given",
        "timing": timing,
        "filter": {"states": kf.state_names(fcfg), "update_hz": fcfg.update_hz, "closed_loop": fcfg.closed_loop,
                   "specific_force": fcfg.specific_force,
                   "velocity_noise_mps": np.asarray(tuning.velocity_noise_mps).tolist(),
                   "initial_velocity_sigma_mps": np.asarray(tuning.initial_velocity_sigma_mps).tolist()},
        "covariance_health": consistency.health_report(res.health),
        "nis": {"mean": float(np.mean(np.asarray(res.nis))), "mean_after_settling": mean_nis,
                "settling_s": kf.AUTO_TUNING_SETTLE_S, "consistent_mean": 3.0, "warning": nis_warning,
                "note": "mean over the updates; well above 3: the IMU spec or the velocity noise is too optimistic for this log"},
        "tuning": {"mode": args.tuning} if auto is None else {
            "mode": "auto", "velocity_noise_mps_per_pass": auto.velocity_noise_mps, "mean_nis_per_pass": auto.mean_nis,
            "converged": auto.converged, "method": "innovation covariance matching over the updates after the settling time"},
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    f = summary["final"]
    sg = summary["final_sigma_arcsec"]
    if nis_warning:
        print(f"aligncore align: warning: {nis_warning}", file=sys.stderr)
    if auto is not None:
        print(f"tuning auto: velocity noise {', '.join(f'{v:.3g}' for v in np.asarray(tuning.velocity_noise_mps))} m/s per update "
              f"after {len(auto.mean_nis)} passes" + ("" if auto.converged else " (not converged)"))
    if log.rows_dropped:
        d = timing["dropped"]
        print(f"used the {len(log.t_s)} rows before the first timing fault ({d['reason']}); dropped {d['rows']} rows "
              f"from line {d['from_line']} on")
    print(f"{frame} attitude after {t[-1] - float(log.t0_s):g} s: pitch {f['pitch_deg']:.6f} deg (+-{sg['pitch']:.2f}\"), "
          f"roll {f['roll_deg']:.6f} deg (+-{sg['roll']:.2f}\"), yaw {f['yaw_deg']:.6f} deg (+-{sg['yaw']:.2f}\")")
    print(f"wrote summary.json, attitude.csv to {out}")
    return 0


def cmd_merge(args):
    """Merge the outputs of split --run-range studies into the single-study result."""
    import json
    from pathlib import Path

    from ..io import outputs, scheme_files
    from ..studies import comparison
    from ..studies import montecarlo as mc

    out = outputs.check_out_dir(args.out)
    parts = [Path(d) for d in args.dirs]
    summaries, curves = [], []
    for d in parts:
        f = d / "summary.json"
        try:
            summaries.append(json.loads(f.read_text()))
        except (OSError, json.JSONDecodeError) as e:
            raise CliError(f"merge: {str(f)!r}: cannot read ({e})") from None
        curves.append(outputs.read_curves(d / "curves.npz"))
    free = ("noise_limit_yaw_sigma_arcsec", "chunk_size", "devices")  # do not change any run
    settings = dict(summaries[0]["settings"])
    for d, s in zip(parts[1:], summaries[1:]):
        a = {k: v for k, v in s["settings"].items() if k not in free}
        b = {k: v for k, v in settings.items() if k not in free}
        if a != b:
            diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            raise CliError(f"merge: {str(d)!r} was run with other settings ({', '.join(diff)})")
    settings.pop("noise_limit_yaw_sigma_arcsec", None)
    settings.update(chunk_size=None, devices=None, merged_from=[str(d) for d in parts])
    results = []
    for name, entry in summaries[0]["schemes"].items():
        stats = mc.merge([c[name] for c in curves])
        sch = scheme_files.from_dict(entry["scheme"])
        results.append(comparison.StudyResult(sch, stats, mc.summarize(stats), comparison.final_figures(stats)))
    from .. import filter as kf

    states = settings["filter"]["states"]
    fcfg = kf.FilterConfig(gyro_sf_axes="".join(n[-1] for n in states if n.startswith("dkg_")),
                           gyro_misalignment=any(n.startswith("gmis") for n in states))
    out.mkdir(parents=True, exist_ok=True)
    print(comparison.format_table(results))
    written = outputs.write_outputs(out, results, settings, fcfg, figures=not args.no_figures)
    print(f"wrote {', '.join(written)} to {out}")
    return 0


def cmd_single_errors(args):
    """The paper's Section 3.1: each error term alone, free strapdown and filtered."""
    from ..studies import single_errors

    cases = None
    if args.case:
        cases = [c for c in single_errors.CASES if args.case.lower() in c.lower()]
        if not cases:
            raise CliError(f"case: {args.case!r} matches none of: {'; '.join(single_errors.CASES)}")
    schemes = [s.strip() for s in args.schemes.split(",")]
    for s in schemes:
        from ..physics import scheme

        scheme.preset(s)
    print(single_errors.format_rows(single_errors.study(cases, schemes, _site(args))))
    return 0


class Parser(argparse.ArgumentParser):
    """argparse with its refusals on one line (exit code 2), like every other bad input."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


#: Entry-point group through which packages on top of aligncore add subcommands: each entry
#: is a function ``add_command(subparsers)``. The core never imports them by name.
COMMANDS_GROUP = "aligncore.commands"


def installed_commands():
    """The ``add_command`` functions of the installed packages' entry points (COMMANDS_GROUP)."""
    from importlib.metadata import entry_points

    return tuple(ep.load() for ep in entry_points(group=COMMANDS_GROUP))


def build_parser(extra_commands=None):
    """The CLI parser: aligncore's subcommands plus ``extra_commands`` (default: the
    installed entry points, :func:`installed_commands`)."""
    p = Parser(prog="aligncore", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser("compare", help="Monte Carlo comparison of alignment schemes (the main job)")
    c.add_argument("--schemes", default="two-position,rotation,three-position", help="comma-separated presets or scheme TOML files")
    c.add_argument("--runs", default="500", help="Monte Carlo runs per scheme (default 500)")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--imu", default="paper", help="IMU preset (paper, ideal) or IMU TOML file")
    c.add_argument("--time", type=float, default=None, help="alignment time, s (presets are scaled; files must match)")
    c.add_argument("--rate", type=float, default=100.0, help="IMU sample rate, Hz")
    c.add_argument("--covariance", default="nominal", choices=("nominal", "computed"), help="shared nominal covariance (fast) or per run")
    c.add_argument("--chunk", type=int, default=1000, help="runs per chunk (bounds memory)")
    c.add_argument("--devices", type=int, default=1, help="local devices to shard the runs over (CPU: emulated devices)")
    c.add_argument("--run-range", default=None, help="START:STOP subset of run ids (multiples of 100) for split studies")
    c.add_argument("--no-figures", action="store_true")
    c.add_argument("--resume", action="store_true", help="continue an interrupted study from its finished blocks in OUT/.partial")
    c.add_argument("--out", default="out/compare", help="output directory")
    _add_rate_limit(c)
    _add_site(c)
    _add_filter(c)
    c.set_defaults(func=cmd_compare)

    a = sub.add_parser("align", help="align a recorded IMU log (CSV: t,dtheta_x..z,dv_x..z[,table_x..z])")
    a.add_argument("log")
    a.add_argument("--initial-attitude", default=None, help="pitch,roll,yaw at the start, deg")
    a.add_argument("--coarse", action="store_true", help="analytic coarse alignment over the first --coarse-window s")
    a.add_argument("--coarse-window", type=float, default=60.0, help="s (default 60)")
    a.add_argument("--imu", default="paper", help="the IMU spec the filter assumes")
    a.add_argument("--out", default="out/align")
    a.add_argument("--gaps", default="refuse", choices=("refuse", "first-segment"),
                   help="a gap or timing fault in the log's time stamps (beyond 10%% jitter): refuse it (default) "
                        "or align only the rows before the first one (reported in summary.json)")
    a.add_argument("--tuning", default="given", choices=("given", "auto"),
                   help="velocity noise as given by --velocity-noise (default) or estimated from the log's innovations")
    a.add_argument("--record-hz", type=float, default=1.0,
                   help="rows of attitude.csv per second (default 1; a whole fraction of --update-hz), plus the final step")
    _add_site(a)
    _add_filter(a)
    a.set_defaults(func=cmd_align)

    se_ = sub.add_parser("single-errors", help="the paper's Section 3.1: one error term at a time, free and filtered")
    se_.add_argument("--case", default=None, help="substring of a case name (default: all)")
    se_.add_argument("--schemes", default="static,two-position,three-position,rotation")
    _add_site(se_)
    se_.set_defaults(func=cmd_single_errors)

    mg = sub.add_parser("merge", help="merge the output folders of split --run-range studies")
    mg.add_argument("dirs", nargs="+")
    mg.add_argument("--no-figures", action="store_true")
    mg.add_argument("--out", required=True)
    mg.set_defaults(func=cmd_merge)

    s = sub.add_parser("simulate", help="one free-inertial run through a scheme, with a printed summary")
    s.add_argument("--scheme", default="three-position", help="preset name or scheme TOML file")
    s.add_argument("--imu", default="paper", help="IMU preset (paper, ideal) or IMU TOML file")
    s.add_argument("--attitude", default="0,0,0", help="body pitch,roll,yaw in deg")
    s.add_argument("--rate", type=float, default=100.0, help="IMU sample rate, Hz")
    s.add_argument("--seed", type=int, default=0)
    _add_rate_limit(s)
    _add_site(s)
    s.set_defaults(func=cmd_simulate)
    for add in installed_commands() if extra_commands is None else extra_commands:
        add(sub)
    return p


def main(argv=None, parser=None):
    """Run a subcommand (the ``aligncore`` console script); ``parser``: default :func:`build_parser`."""
    parser = build_parser() if parser is None else parser
    args = parser.parse_args(argv)
    import jax

    from . import enable_x64

    enable_x64()
    devices = getattr(args, "devices", 1)
    if devices > 1:
        try:
            jax.config.update("jax_num_cpu_devices", devices)
        except RuntimeError:
            pass  # backend already started (e.g. called from a test); use what is there
    try:
        return args.func(args)
    except ValueError as e:  # includes CliError
        print(f"aligncore {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
