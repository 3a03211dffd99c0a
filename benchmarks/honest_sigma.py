"""compare's default sigma against its errors: the consider covariance and the measurement noise (issue 37, item 5).

    .venv/bin/python benchmarks/honest_sigma.py [--runs 1000] [--out docs/honest_sigma.md]

For each of the paper's schemes (paper IMU, 600 s, the 13-state filter, nominal covariance, drawn
start), the Monte Carlo of ``compare``'s defaults (``consider=True, measurement_noise=True``)
against the earlier defaults (neither), over the same runs: the fraction of records whose mean
attitude NEES, full-state NEES and NIS lie in their 95 % band, the final heading and level error
std against the filter's sigma, and the wall time of each study after its compile, as a ratio.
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
from aligncore.studies import consistency, statistics
from aligncore.studies import montecarlo as mc

A = ac.units.rad_to_arcsec
SETTINGS = (("consider + measurement noise (default)", True, True), ("own covariance, exact measurement (before)", False, False))


def table(runs):
    rows = [
        "| scheme | sigma from, truth measured | attitude NEES in band | full-state NEES in band | NIS in band "
        '| heading std / sigma (") | level std / sigma E, N (") | study time (s) | time ratio |',
        "|" + "---|" * 9,
    ]
    for scheme in ("two-position", "rotation", "three-position"):
        setup = kf.make_setup(ac.load_scheme(scheme, 600.0), ac.load_imu("paper"))
        base = None
        for label, consider, noise in SETTINGS:
            cfg = kf.RunConfig(filter=kf.THIRTEEN_STATE._replace(consider=consider), time_s=600.0, measurement_noise=noise)
            mc.simulate(setup, cfg, mc.LANES)  # compile
            t0 = time.perf_counter()
            s = statistics.summarize(mc.simulate(setup, cfg, runs))
            el = time.perf_counter() - t0
            base = el if base is None else base
            rep = consistency.report(s)
            f = [rep[k]["fraction_inside"] for k in consistency.NEES_LABELS]
            std, sig = A(np.asarray(s.std["phi"])[-1]), A(np.asarray(s.filter_sigma)[-1, :3])
            rows.append(
                f"| {scheme} | {label} | {f[0]:.0%} | {f[1]:.0%} | {f[2]:.0%} | {std[2]:.2f} / {sig[2]:.2f} "
                f"| {std[0]:.2f}, {std[1]:.2f} / {sig[0]:.2f}, {sig[1]:.2f} | {el:.1f} | {el / base:.2f} |"
            )
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=1000)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    text = (
        "\n".join(
            [
                f"Made by `.venv/bin/python benchmarks/honest_sigma.py --runs {a.runs}` (time ratio: to the first "
                "row of the same scheme, measured in the same run).",
                "",
                *table(a.runs),
            ]
        )
        + "\n"
    )
    print(text)
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
