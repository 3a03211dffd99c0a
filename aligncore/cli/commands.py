"""The subcommands: each parses its options and makes one call of the public Python API."""

import sys

import numpy as np

from .. import filter as kf
from ..io import scheme_files
from ..physics import scheme
from ..studies import compare as compare_mod
from ..studies import free_inertial, log_alignment, merge, outputs, single_errors
from ..studies import montecarlo as mc
from .args import (
    CliError,
    LiveLine,
    filter_config,
    floats,
    is_writer,
    n_devices,
    positive_int,
    run_range,
    site,
    tuning_options,
)


def cmd_compare(args):
    """Monte Carlo of several schemes with the same IMU; Table-2-like summary and figures."""
    out = outputs.check_out_dir(args.out)
    runs = positive_int("runs", args.runs)
    names = [n.strip() for n in args.schemes.split(",") if n.strip()]
    if not names:
        raise CliError(f"schemes: expected a comma-separated list, got {args.schemes!r}")
    try:
        study = compare_mod.compare(
            names,
            imu=args.imu,
            runs=runs,
            time_s=args.time,
            seed=args.seed,
            fs_hz=args.rate,
            site=site(args),
            filter=filter_config(args, args.covariance),
            rate_limit_dps=args.rate_limit,
            noise=args.noise,
            run_range=run_range(args.run_range),
            execution=mc.Execution(args.chunk, n_devices(args.devices)),
            out=out,
            resume=args.resume,
            figures=not args.no_figures,
            progress=LiveLine() if is_writer() else None,
            base=args.base,
            coarse_window_s=start_window(args.start),
            consider=not args.no_consider,
            measurement_noise=not args.no_measurement_noise,
            **tuning_options(args),
        )
    except ValueError as e:
        raise start_error(e, args.start) from None
    except KeyboardInterrupt:
        print(
            f"\naligncore compare: interrupted; finished blocks are kept in {compare_mod.checkpoint_folder(out)}; "
            "run again with --resume",
            file=sys.stderr,
        )
        return 130
    if not is_writer():
        return 0
    print(study.table())
    print(f"wrote {', '.join(study.files)} to {out}")
    return 0


def start_error(e: ValueError, text: str) -> ValueError:
    """The API's ``coarse_window_s: ...`` error as what ``--start TEXT`` gave (a :class:`CliError`); any other error as it is."""
    if str(e).startswith("coarse_window_s:"):
        return CliError(f"--start: {str(e).partition(':')[2].strip()} (--start {text})")
    return e


def start_window(text: str) -> float | None:
    """``--start``: None for ``drawn``, the coarse window (s) for ``coarse`` or ``coarse:WINDOW_S``."""
    mode, _, window = text.strip().partition(":")
    if mode == "drawn" and not window:
        return None
    if mode != "coarse":
        raise CliError(f"--start: expected drawn, coarse or coarse:WINDOW_S, got {text!r}")
    if not window:
        return kf.DEFAULT_COARSE_WINDOW_S
    try:
        value = float(window)
    except ValueError:
        raise CliError(f"--start: the coarse window must be a number of seconds (coarse:60), got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise CliError(f"--start: the coarse window must be a finite number of seconds > 0, got {text!r}")
    return value


#: ``aligncore align``'s exit code when it wrote a result that the filter cannot stand behind
#: (summary.json's ``consistent`` is false; ``--accept-inconsistent`` exits 0 instead).
EXIT_INCONSISTENT = 3


def cmd_align(args):
    """Align a recorded IMU log (CSV) and write its attitude."""
    out = outputs.check_out_dir(args.out)
    if args.coarse == (args.initial_attitude is not None):
        raise CliError("initial-attitude: give exactly one of --initial-attitude pitch,roll,yaw or --coarse")
    init = None if args.coarse else floats("initial-attitude", args.initial_attitude, 3)
    extra = {}
    if args.initial_attitude_sigma is not None:
        if args.coarse:
            raise CliError("initial-attitude-sigma: a coarse start brings its own covariance; give it with --initial-attitude")
        extra["initial_attitude_sigma_deg"] = floats("initial-attitude-sigma", args.initial_attitude_sigma, 3)
    if args.lever_arm is not None:
        extra["lever_arm_m"] = floats("lever-arm", args.lever_arm, 3)
    res = log_alignment.align_log(
        args.log,
        initial_attitude_deg=init,
        coarse_window_s=args.coarse_window if args.coarse else None,
        coarse_method=args.coarse_method,
        imu=args.imu,
        site=site(args),
        filter=filter_config(args, "computed"),
        tuning=args.tuning,
        gaps=args.gaps,
        record_hz=args.record_hz,
        consider=not args.no_consider,
        **tuning_options(args),
        **extra,
    )
    written = res.save(out)
    s = res.summary
    for w in res.summary["still_base"].get("warnings", []):
        print(f"aligncore align: warning: {w}", file=sys.stderr)
    if not res.consistent:
        accepted = " (accepted with --accept-inconsistent)" if args.accept_inconsistent else f"; exit {EXIT_INCONSISTENT}"
        print(f"aligncore align: not consistent: the filter cannot stand behind this result{accepted}:", file=sys.stderr)
        for r in res.verdict.reasons:
            print(f"  - {r}", file=sys.stderr)
    if res.auto is not None:
        print(
            "tuning auto: velocity noise "
            f"{', '.join(f'{v:.3g}' for v in np.asarray(res.tuning.velocity_noise_mps))} m/s per update "
            f"after {len(res.auto.mean_nis)} passes" + ("" if res.auto.converged else " (not converged)")
        )
    if res.log.rows_dropped:
        d = s["timing"]["dropped"]
        print(
            f"used the {len(res.log.t_s)} rows before the first timing fault ({d['reason']}); dropped {d['rows']} rows "
            f"from line {d['from_line']} on"
        )
    f, sg = s["final"], s["final_sigma_arcsec"]
    t_end = float(np.asarray(res.result.t_s)[-1]) - float(res.log.t0_s)
    if not s["filter"]["sigma_covers_unestimated"]:
        print(
            f"aligncore align: note: the sigma does not cover the IMU spec's {', '.join(s['filter']['unestimated_terms'])}, "
            "which this filter does not estimate (--no-consider)",
            file=sys.stderr,
        )
    if s["coarse"] is not None:
        c, cs = s["coarse"]["attitude_at_window_end"], s["coarse"]["sigma_arcsec"]
        print(
            f"coarse ({s['coarse']['method']}, {s['coarse']['window_s']:g} s): "
            f'pitch {c["pitch_deg"]:.4f} deg (+-{cs["pitch"]:.1f}"), '
            f'roll {c["roll_deg"]:.4f} deg (+-{cs["roll"]:.1f}"), yaw {c["yaw_deg"]:.4f} deg (+-{cs["yaw"]:.1f}")'
        )
    print(
        f'{s["frame"]} attitude after {t_end:g} s: pitch {f["pitch_deg"]:.6f} deg (+-{sg["pitch"]:.2f}"), '
        f'roll {f["roll_deg"]:.6f} deg (+-{sg["roll"]:.2f}"), yaw {f["yaw_deg"]:.6f} deg (+-{sg["yaw"]:.2f}")'
    )
    print(f"wrote {', '.join(written)} to {out}")
    return 0 if res.consistent or args.accept_inconsistent else EXIT_INCONSISTENT


def cmd_merge(args):
    """Merge the outputs of split --run-range studies into the single-study result."""
    out = outputs.check_out_dir(args.out)
    study = merge.merge_studies(args.dirs)
    written = study.save(out, figures=not args.no_figures)  # first: what is printed then is safe on disk
    print(study.table())
    missing = study.settings["missing_runs"]
    if missing:
        n = sum(b - a for a, b in missing)
        print(
            f"note: {n} of the study's {study.settings['runs']} runs are in none of the parts (run ids "
            + ", ".join(f"{a}:{b}" for a, b in missing)
            + "); the merged figures hold the others only"
        )
    print(f"wrote {', '.join(written)} to {out}")
    return 0


def cmd_single_errors(args):
    """The paper's Section 3.1: each error term alone, free strapdown and filtered."""
    cases = None
    if args.case:
        cases = [c for c in single_errors.CASES if args.case.lower() in c.lower()]
        if not cases:
            raise CliError(f"case: {args.case!r} matches none of: {'; '.join(single_errors.CASES)}")
    schemes = [s.strip() for s in args.schemes.split(",")]
    for s in schemes:
        scheme.preset(s)
    print(single_errors.format_rows(single_errors.study(cases, schemes, site(args))))
    return 0


def cmd_free_inertial(args):
    """One free-inertial run through a scheme: how far the attitude drifts from the truth."""
    sch = scheme.check_rate_limit(scheme_files.resolve(args.scheme), args.rate_limit)
    att = floats("attitude", args.attitude, 3)
    run = free_inertial.free_inertial(
        sch, imu=args.imu, site=site(args, alignment=False), body_attitude_deg=att, fs_hz=args.rate, seed=args.seed
    )
    print(
        f"scheme {sch.name}: {len(sch.segments)} segments, {scheme.total_time_s(sch):g} s at {args.rate:g} Hz; "
        f"imu {args.imu}; seed {args.seed}"
    )
    print(free_inertial.format_summary(run))
    return 0
