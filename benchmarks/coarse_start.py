"""The coarse start inside Monte Carlo studies (``compare --start coarse[:WINDOW_S]``): consistency, figures and cost.

    .venv/bin/python benchmarks/coarse_start.py [--runs 1000] [--figure-runs 200] [--out docs/coarse_start_tables.md]

Prints (and with ``--out`` writes) three tables:

1. Consistency: ``--runs`` runs of the rotation scheme, 180 s with a 60 s coarse window, the paper's IMU
   without the terms the 13-state filter does not model and the measurement noise of its R (the
   consistency setting), on a still base and on a base swaying by 2/3/1 deg with a lever arm of
   (0.3, 0.5, 1) m: the fraction of records whose mean NEES and NIS lie in their 95 % band.
2. Figures: ``--figure-runs`` runs of each of the paper's schemes (paper IMU, 600 s): the final heading
   error std and the filter's sigma, drawn start (the paper's 0.5/0.5/1 deg, fine filter from t = 0)
   against the coarse start (60 s window inside the 600 s).
3. Cost, as a ratio measured in this run: one chunk of the coarse-start study against the drawn
   start's, both compiled first (the coarse stage's shared setup, once per scheme, apart).
"""

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import aligncore as ac

ac.enable_x64()

import numpy as np

from aligncore import filter as kf
from aligncore.physics import sway as sway_mod
from aligncore.studies import consistency, statistics
from aligncore.studies import montecarlo as mc

A = ac.units.rad_to_arcsec
BODY_DEG = (0.5, -1.0, 40.0)
LEVER_M = (0.3, 0.5, 1.0)


def _setup(scheme, time_s, window_s, spec, fcfg, lever, measurement_noise):
    sway = None
    if lever:
        sway = sway_mod.make_sway((2.0, 3.0, 1.0), (8.0, 10.0, 12.0), (0.0, 30.0, 60.0), LEVER_M)
        fcfg = fcfg._replace(specific_force="measured")
    tuning = kf.make_tuning(spec, lever_arm_m=list(LEVER_M) if lever else None)
    cfg = kf.RunConfig(filter=fcfg, time_s=time_s, coarse_window_s=window_s, measurement_noise=measurement_noise)
    setup = kf.make_setup(ac.load_scheme(scheme, time_s), spec, tuning=tuning, sway=sway, body_euler_rad=np.radians(BODY_DEG))
    return (kf.coarse_start(setup, cfg) if window_s else setup), cfg


def consistency_table(runs):
    spec = consistency.matched_spec(ac.load_imu("paper"), kf.THIRTEEN_STATE)
    rows = [
        "| base | runs | attitude NEES in band | full-state NEES in band | NIS in band | mean attitude NEES (dof 3) |",
        "|---|---|---|---|---|---|",
    ]
    for name, lever in (("still", False), ("swaying, lever arm (0.3, 0.5, 1) m", True)):
        setup, cfg = _setup("rotation", 180.0, 60.0, spec, kf.THIRTEEN_STATE, lever, True)
        rep = consistency.report(statistics.summarize(mc.simulate(setup, cfg, runs)))
        f = [rep[k]["fraction_inside"] for k in consistency.NEES_LABELS]
        rows.append(
            f"| {name} | {runs} | {f[0]:.0%} | {f[1]:.0%} | {f[2]:.0%} | {rep['attitude NEES']['mean_over_records']:.2f} |"
        )
    return rows


def figures_table(runs):
    spec = ac.load_imu("paper")
    rows = ['| scheme | start | final heading std (") | filter sigma U (") | final level std E, N (") |', "|---|---|---|---|---|"]
    for scheme in ("two-position", "rotation", "three-position"):
        for label, window in (("drawn (0.5/0.5/1 deg at t = 0)", 0.0), ("coarse, 60 s window", 60.0)):
            setup, cfg = _setup(scheme, 600.0, window, spec, kf.THIRTEEN_STATE, False, False)
            s = statistics.summarize(mc.simulate(setup, cfg, runs))
            std = A(np.asarray(s.std["phi"])[-1])
            sig = A(np.asarray(s.filter_sigma)[-1, 2])
            rows.append(f"| {scheme} | {label} | {std[2]:.1f} | {sig:.1f} | {std[0]:.2f}, {std[1]:.2f} |")
    return rows


def cost_table(runs=256):
    spec = ac.load_imu("paper")
    times = {}
    for label, window in (("drawn", 0.0), ("coarse", 60.0)):
        t0 = time.perf_counter()
        setup, cfg = _setup("rotation", 600.0, window, spec, kf.THIRTEEN_STATE, False, False)
        t_setup = time.perf_counter() - t0
        mc.simulate(setup, cfg, mc.LANES)  # compile
        t0 = time.perf_counter()
        mc.simulate(setup, cfg, runs)
        times[label] = (t_setup, time.perf_counter() - t0)
    ratio = times["coarse"][1] / times["drawn"][1]
    return [
        "| start | setup (s) | study of %d runs, compiled (s) | ratio to drawn |" % runs,
        "|---|---|---|---|",
        f"| drawn | {times['drawn'][0]:.1f} | {times['drawn'][1]:.2f} | 1.00 |",
        f"| coarse, 60 s | {times['coarse'][0]:.1f} | {times['coarse'][1]:.2f} | {ratio:.2f} |",
    ]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=1000)
    p.add_argument("--figure-runs", type=int, default=200)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    cmd = f".venv/bin/python benchmarks/coarse_start.py --runs {a.runs} --figure-runs {a.figure_runs}"
    parts = [f"Made by `{cmd}`.", "", "Consistency (rotation, 180 s, 60 s window, the consistency setting):", ""]
    parts += consistency_table(a.runs)
    parts += ["", "Final figures (paper IMU, 600 s, the paper's 13-state filter; the coarse start counts its window):", ""]
    parts += figures_table(a.figure_runs)
    parts += ["", "Cost (rotation, 600 s, paper IMU; one process, 2 cores, measured in the same run):", ""]
    parts += cost_table()
    text = "\n".join(parts) + "\n"
    print(text)
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
