"""The covariance analysis on a swaying base and from a coarse start, held against a Monte Carlo of the same runs.

    python benchmarks/analysis_moving_base.py [--runs 200] [--rate 20] [--out docs/analysis_moving_base_tables.md]

two-position, 120 s (a coarse window of 60 s included), the paper's IMU and site, the 13-state
filter (measured specific force on the swaying base: 2/3/1 deg in pitch/roll/yaw at 6/8/10 s, lever
arm [0.3, 0.5, 1.0] m). For each case: ``ac.covariance_analysis(..., base=, coarse_window_s=)``'s
final attitude RMS and the filter's sigma, and the RMS of ``--runs`` Monte Carlo runs (seed 3) with
its 95 % interval. The slow test ``tests/studies/test_covariance_analysis.py::
test_swaying_base_and_coarse_start_match_monte_carlo`` asserts the same at 20 Hz.
"""

import argparse
import time
from pathlib import Path

SWAY = dict(amplitude_deg=[2.0, 3.0, 1.0], period_s=[6.0, 8.0, 10.0], phase_deg=[0.0, 30.0, 60.0], lever_arm_m=[0.3, 0.5, 1.0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--rate", type=float, default=20.0, help="IMU sample rate, Hz")
    ap.add_argument("--out", default="docs/analysis_moving_base_tables.md")
    args = ap.parse_args()

    import aligncore as ac

    ac.enable_x64()
    import numpy as np

    from aligncore import filter as kf
    from aligncore.physics import sensor_errors as se
    from aligncore.physics import sway as sw
    from aligncore.studies import covariance_analysis as cv
    from aligncore.studies import montecarlo as mc
    from aligncore.studies import scheme_runs, statistics

    arcsec = ac.units.rad_to_arcsec
    spec, sway = se.preset("paper"), sw.make_sway(**SWAY)
    sch = ac.load_scheme("two-position", 120.0)
    lines = [
        f"two-position, 120 s, paper IMU, {args.rate:g} Hz; analysis (filter sigma) against {args.runs} Monte Carlo runs "
        "[95 %], final attitude error, arcsec. Written by "
        f"`python benchmarks/analysis_moving_base.py --runs {args.runs} --rate {args.rate:g}`.",
        "",
        "| base | start | axis | analysis RMS | filter sigma | Monte Carlo RMS [95 %] |",
        "|---|---|---|---|---|---|",
    ]
    walls = []
    for base_name, base in (("still", None), ("swaying", sway)):
        f = kf.FilterConfig(specific_force="measured") if base is not None else kf.THIRTEEN_STATE
        for start_name, window in (("drawn", None), ("coarse 60 s", 60.0)):
            t0 = time.perf_counter()
            a = ac.covariance_analysis(sch, fs_hz=args.rate, filter=f, base=base, coarse_window_s=window)
            t1 = time.perf_counter()
            cfg = kf.RunConfig(filter=f, time_s=120.0, fs_hz=args.rate, coarse_window_s=window or 0.0)
            tuning = kf.make_tuning(spec, lever_arm_m=None if base is None else base.lever_arm_m.tolist())
            stats = mc.simulate(scheme_runs.make_scheme_setup(sch, spec, None, tuning, cfg, base), cfg, args.runs, seed=3)
            r, lo, hi = (arcsec(np.asarray(x)) for x in statistics.rms_ci(stats.final["phi"]))
            pred, fs = arcsec(np.asarray(cv.rms(a)[-1, :3])), arcsec(np.asarray(a.filter_sigma[-1, :3]))
            for i, axis in enumerate(("phi_E", "phi_N", "phi_U")):
                lines.append(
                    f"| {base_name} | {start_name} | {axis} | {pred[i]:.2f} | {fs[i]:.2f} | "
                    f"{r[i]:.2f} [{lo[i]:.2f}, {hi[i]:.2f}] |"
                )
            walls.append(f"{base_name}/{start_name}: analysis {t1 - t0:.0f} s, Monte Carlo {time.perf_counter() - t1:.0f} s")
            print(walls[-1], flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    Path(args.out).write_text(text)
    print(f"wrote {args.out}; " + "; ".join(walls))


if __name__ == "__main__":
    main()
