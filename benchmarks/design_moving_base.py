"""Scheme design and covariance analysis on a swaying base and from a coarse start, against a still base and the drawn start.

    python benchmarks/design_moving_base.py [--time 300] [--iterations 8] [--out docs/design_moving_base_tables.md]

For each base (still; swaying by 2/3/1 deg in pitch/roll/yaw at 6/8/10 s with a lever arm of
[0.3, 0.5, 1.0] m) and each start (drawn at t = 0; coarse over the first 60 s) it designs a scheme
from three-position (``optimize_scheme(..., base=, coarse_window_s=)``, L-BFGS) and scores it and the
presets by the filter's final azimuth sigma and the true-error RMS of the covariance analysis
(one midpoint per filter step, as a design's objective), each from its own start.

The design's objective holds the coarse start's P0 at the start scheme's. The check of that: for
the design and every preset, the final sigma with that P0 against the one from its own window.
The table is written as Markdown to ``--out`` and printed; wall times beside it.
"""

import argparse
import time
from pathlib import Path

SWAY = dict(amplitude_deg=[2.0, 3.0, 1.0], period_s=[6.0, 8.0, 10.0], phase_deg=[0.0, 30.0, 60.0], lever_arm_m=[0.3, 0.5, 1.0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time", type=float, default=300.0, help="alignment time, s (window included)")
    ap.add_argument("--window", type=float, default=60.0, help="coarse window, s")
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--out", default="docs/design_moving_base_tables.md")
    args = ap.parse_args()

    import aligncore as ac

    ac.enable_x64()
    import optimize
    from aligncore import filter as kf
    from aligncore.physics import scheme as scheme_mod
    from aligncore.physics import sensor_errors as se
    from aligncore.physics import sway as sw
    from aligncore.studies import scheme_runs
    from optimize import objectives

    spec = se.preset("paper")
    sway = sw.make_sway(**SWAY)
    rows, checks = [], []
    for base_name, base in (("still", None), ("swaying", sway)):
        f = kf.FilterConfig(specific_force="measured") if base is not None else kf.THIRTEEN_STATE
        for start_name, window in (("drawn", None), (f"coarse {args.window:g} s", args.window)):
            t0 = time.perf_counter()
            d = optimize.optimize_scheme(
                "three-position",
                total_time_s=args.time,
                optimiser=optimize.Optimiser(iterations=args.iterations),
                filter=f,
                base=base,
                coarse_window_s=window,
                name="design",
            )
            cfg = kf.RunConfig(filter=f, time_s=args.time, coarse_window_s=window or 0.0)
            lever = None if base is None else base.lever_arm_m.tolist()
            tuning = kf.make_tuning(spec, lever_arm_m=lever)
            held = scheme_runs.make_scheme_setup(scheme_mod.preset("three-position", args.time), spec, None, tuning, cfg, base)
            of = objectives.sigma_objective("final")
            schemes = {"design": d.scheme, **{n: scheme_mod.preset(n, args.time) for n in d.presets_objective_arcsec}}
            sigma, true = {}, {}
            for n, s in schemes.items():  # every scheme from its own window's coarse stage
                own = scheme_runs.make_scheme_setup(s, spec, None, tuning, cfg, base)
                sigma[n] = objectives.scheme_objective(objectives.Problem(None, own, cfg), s, of)
                true[n] = objectives.scheme_objective(objectives.Problem(None, own, cfg, source="true"), s, of)
                if window:  # the start scheme's P0, as the design's objective holds it
                    checks.append(
                        (base_name, n, objectives.scheme_objective(objectives.Problem(None, held, cfg), s, of), sigma[n])
                    )
            wall = time.perf_counter() - t0
            rows.append((base_name, start_name, d.best_objective_arcsec, sigma, true, d.noise_limit_arcsec, wall, d.best))
            print(f"{base_name}, {start_name}: {wall:.0f} s", flush=True)

    names = ["design", "two-position", "rotation", "three-position"]
    lines = [
        f"Final azimuth sigma of the filter / true-error RMS of the covariance analysis, arcsec, each scheme from its own "
        f"start (a coarse start: its own window's coarse stage); {args.time:g} s in all (window included), paper IMU, 100 Hz, "
        f"the paper's site, one midpoint per filter step. Written by "
        f"`python benchmarks/design_moving_base.py --time {args.time:g} --window {args.window:g} "
        f"--iterations {args.iterations}`.",
        "",
        "| base | start | design's objective | " + " | ".join(names) + " | noise limit | design's dwells (s) / turns (deg) |",
        "|---|---|---|" + "---|" * (len(names) + 2),
    ]
    for base_name, start_name, objective, sigma, true, limit, _, best in rows:
        cells = " | ".join(f"{sigma[n]:.2f} / {true[n]:.2f}" for n in names)
        lines.append(
            f"| {base_name} | {start_name} | {objective:.2f} | {cells} | {limit:.2f} | {best.dwells_s} / {best.angles_deg} |"
        )
    lines += [
        "",
        "The coarse P0 held at the start scheme's (three-position's window, as the design's objective holds it) against "
        "each scheme's own window's coarse stage: the final azimuth sigma of the filter, arcsec.",
        "",
        "| base | scheme | held P0 | own P0 | difference |",
        "|---|---|---|---|---|",
    ]
    for base_name, n, held_sigma, own_sigma in checks:
        lines.append(f"| {base_name} | {n} | {held_sigma:.3f} | {own_sigma:.3f} | {held_sigma - own_sigma:+.3f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    Path(args.out).write_text(text)
    print(f"wrote {args.out}; wall times: " + ", ".join(f"{r[0]}/{r[1]} {r[6]:.0f} s" for r in rows))


if __name__ == "__main__":
    main()
