"""Coverage of characterize's 95 % intervals over seeds of aligncore's own simulated static log.

    .venv/bin/python benchmarks/allan_coverage.py [--seeds 100] [--time 2000] [--rate 50] [--out docs/allan_coverage.md]

Each seed is one static log of aligncore's truth (per-sample noise, :func:`aligncore.filter.measurements`)
of a unit with known terms (tests/studies/test_characterize.py's UNIT: ARW 0.001 deg/sqrt(h), gyro Markov
drift 0.05 deg/h with a 20 s correlation time, VRW 50 ug/sqrt(Hz)), fitted by
:func:`aligncore.studies.allan.fit_terms` on gyro x, y, z and accelerometer x. Printed (and written to
``--out``): per term the share of fits whose interval holds the true value, the share of fits that
resolve the term, and the median relative width of the interval. The intervals are simultaneous
(Bonferroni over the taus), so >= 95 % is the target; far above it means they are wide. An unresolved
term's interval is [0, its upper bound]; the Markov time and the bias instability have none then
(their coverage counts the resolved fits).
"""

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import aligncore as ac

ac.enable_x64()

import jax
import numpy as np

from aligncore import filter as kf
from aligncore.studies import allan

UNIT = dict(
    gyro_arw_dpsh=0.001,
    gyro_markov_dph=0.05,
    gyro_markov_tau_s=20.0,
    accel_vrw_ug_rthz=50.0,
    gyro_bias_dph=0.01,
    accel_bias_ug=50.0,
)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=100)
    p.add_argument("--time", type=float, default=2000.0)
    p.add_argument("--rate", type=float, default=50.0)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    spec = ac.make_spec(**UNIT)
    setup = ac.make_setup(ac.load_scheme("static", a.time), spec)
    cfg = ac.RunConfig(time_s=a.time, fs_hz=a.rate, noise="per-sample")
    sim = jax.jit(lambda k: kf.measurements(setup, k, cfg))
    dt = 1.0 / a.rate
    truth = {
        "white_gyro": float(spec.gyro_arw_radpsrs[0]),
        "white_accel": float(spec.accel_vrw_mpsrs[0]),
        "markov": float(spec.gyro_markov_radps[0]),
        "markov_tau": float(spec.gyro_markov_tau_s[0]),
    }
    rows = {k: [] for k in ("gyro ARW", "accel VRW", "gyro Markov sigma", "gyro Markov tau", "gyro bias instability")}
    t0 = time.perf_counter()
    for seed in range(a.seeds):
        d, v = (np.asarray(x) for x in sim(jax.random.PRNGKey(1000 + seed)))
        for j in range(3):
            f = allan.fit_terms(d[:, j], dt)
            w, m = f.terms["white"], f.terms["markov"]
            rows["gyro ARW"].append((w.lo <= truth["white_gyro"] <= w.hi, w.resolved, (w.hi - w.lo) / truth["white_gyro"]))
            rows["gyro Markov sigma"].append((m.lo <= truth["markov"] <= m.hi, m.resolved, (m.hi - m.lo) / truth["markov"]))
            ok_t = m.tau_lo_s is not None and m.tau_lo_s <= truth["markov_tau"] <= m.tau_hi_s
            rows["gyro Markov tau"].append(
                (ok_t, m.resolved, (m.tau_hi_s - m.tau_lo_s) / truth["markov_tau"] if m.tau_lo_s else math.nan)
            )
            if f.bias_instability_note is None:
                tb = f.bias_instability_tau_s
                true_b = (
                    math.sqrt(
                        truth["white_gyro"] ** 2 / tb
                        + truth["markov"] ** 2 * allan.markov_avar_shape(np.array([tb / truth["markov_tau"]]))[0]
                    )
                    / allan.FLICKER_FLOOR
                )
                lo, hi = f.bias_instability[1:]
                rows["gyro bias instability"].append((lo <= true_b <= hi, True, (hi - lo) / true_b))
            else:
                rows["gyro bias instability"].append((True, False, math.nan))
        f = allan.fit_terms(v[:, 0], dt)
        w = f.terms["white"]
        rows["accel VRW"].append((w.lo <= truth["white_accel"] <= w.hi, w.resolved, (w.hi - w.lo) / truth["white_accel"]))
        if (seed + 1) % 10 == 0:
            print(f"{seed + 1} seeds, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    lines = [
        f"Coverage of the 95 % intervals over {a.seeds} seeds of a {a.time:g} s static log at {a.rate:g} Hz "
        "(aligncore's truth, per-sample noise)",
        "",
        "| term | fits | interval holds the truth: all fits | of the resolved | resolved | median width / truth (resolved) |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        arr = np.array(r, dtype=float)
        res = arr[:, 1] > 0
        cover = float(np.mean(arr[res, 0])) if res.any() else math.nan
        every = "n/a" if name in ("gyro Markov tau", "gyro bias instability") else f"{np.mean(arr[:, 0]):.1%}"
        lines.append(f"| {name} | {len(r)} | {every} | {cover:.1%} | {np.mean(res):.0%} | {np.nanmedian(arr[res, 2]):.3g} |")
    lines += [
        "",
        f"`python benchmarks/allan_coverage.py --seeds {a.seeds} --time {a.time:g} --rate {a.rate:g}` "
        f"({time.perf_counter() - t0:.0f} s on this machine)",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
