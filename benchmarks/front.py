"""Wall time of a time-accuracy front (``optimize.sweep.sweep_time``) on this machine, with and without its check.

    python benchmarks/front.py [--times 120:960:8] [--check-runs 2000] [--preset-check-runs 500]

It first designs one 600 s scheme from three-position (the same optimiser settings, cold) as
the baseline of this machine's speed, then sweeps the times; it prints, per time, the design's
and the Monte Carlo check's wall time (compile included), the front's table, and the totals as
seconds and as multiples of the baseline. The designed scheme runs ``--check-runs`` runs; each
preset first runs ``--preset-check-runs`` of the same runs and all of them only if the paired
comparison cannot tell it from the design by then (give ``--preset-check-runs 2000`` for every
preset at 2,000). The issue-15 target is a sweep of 8 times within 10 minutes on 2 cores.
"""

import argparse
import resource
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--times", default="120:960:8")
    ap.add_argument("--check-runs", type=int, default=2000)
    ap.add_argument("--preset-check-runs", type=int, default=None, help="default: optimize.check.DEFAULT_PRESET_CHECK_RUNS")
    ap.add_argument("--devices", default="auto")
    args = ap.parse_args()

    from aligncore.cli import args as cli_args

    cli_args.start_devices(args.devices)
    import aligncore

    aligncore.enable_x64()
    import jax

    import optimize
    from aligncore.studies import montecarlo as mc
    from optimize import check, sweep

    n_dev = len(jax.local_devices()) if args.devices == "auto" else int(args.devices)
    t0 = time.perf_counter()
    base = optimize.optimize_scheme("three-position", total_time_s=600.0, optimiser=optimize.SWEEP_OPTIMISER)
    base_s = time.perf_counter() - t0
    print(
        f"baseline: one 600 s design, {len(base.history) - 1} iterations, {base_s:.1f} s "
        f"({base.best_objective_arcsec:.3f} arcsec)"
    )
    t0 = time.perf_counter()
    first = check.DEFAULT_PRESET_CHECK_RUNS if args.preset_check_runs is None else args.preset_check_runs
    f = sweep.sweep_time(args.times, check_runs=args.check_runs, preset_check_runs=first, execution=mc.Execution(None, n_dev))
    total = time.perf_counter() - t0
    print(f"devices: {n_dev} ({jax.devices()[0].platform})")
    for p in f.points:
        print(
            f"  {p.time_s:6g} s: design {p.design_s:6.1f} s ({len(p.design.history) - 1} iterations, {p.design.stop_reason}), "
            f"check {p.check_s:6.1f} s; preset runs " + ", ".join(f"{n} {c['runs']}" for n, c in p.check.items() if "paired" in c)
        )
    print(f.table(), end="")
    d = sum(p.design_s for p in f.points)
    c = sum(p.check_s for p in f.points)
    print(
        f"sweep of {len(f.points)} times: {total:.1f} s in all ({total / base_s:.1f} x the baseline); designs {d:.1f} s "
        f"({d / base_s:.1f} x), checks ({args.check_runs} runs of the design, presets from {first}) "
        f"{c:.1f} s ({c / base_s:.1f} x); "
        f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB"
    )


if __name__ == "__main__":
    main()
