"""Per-step against per-sample noise draws: the same final statistics, and how much faster.

For each scheme, N runs with each noise mode (the same seed: run i has the same constant
errors and start in both, only the white noise and Markov drive are drawn differently).
Per attitude axis (E, N, U) it prints the final mean and sigma of each mode with their 95 %
intervals, and two paired tests that the modes agree: the mean difference, and the
difference of the variances (from the per-run ``(x - mean)^2`` differences); ``agree`` is
true when zero lies in both 95 % intervals. Usage::

    python benchmarks/noise_modes.py                       # 10,000 runs x 600 s, four presets
    python benchmarks/noise_modes.py --runs 1000 --schemes three-position
"""

import argparse
import json
import time

import jax
import numpy as np

Z95 = 1.959963984540054
AXES = ("E", "N", "U")
ARCSEC = 206264.80624709636


def paired(x, y):
    """(mean difference, its 95 % half-width, variance difference, its 95 % half-width), arcsec and arcsec^2."""
    n = len(x)
    d = x - y
    dv = (x - x.mean()) ** 2 - (y - y.mean()) ** 2
    return d.mean(), Z95 * d.std(ddof=1) / np.sqrt(n), dv.mean() * n / (n - 1), Z95 * dv.std(ddof=1) / np.sqrt(n)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--time", type=float, default=600.0)
    ap.add_argument("--schemes", nargs="+", default=["static", "two-position", "three-position", "rotation"])
    ap.add_argument("--chunk", type=int, default=1000)
    a = ap.parse_args()
    jax.config.update("jax_enable_x64", True)
    from aligncore import filter as kf
    from aligncore.physics import scheme
    from aligncore.physics import sensor_errors as se
    from aligncore.studies import montecarlo as mc
    from aligncore.studies import statistics

    rows = []
    for name in a.schemes:
        setup = kf.make_setup(scheme.preset(name, a.time), se.preset("paper"))
        finals, secs = {}, {}
        for noise in ("per-sample", "per-step"):
            cfg = kf.RunConfig(time_s=a.time, noise=noise)
            mc.simulate(setup, cfg, min(a.chunk, a.runs), seed=1, execution=mc.Execution(a.chunk))  # compile
            t0 = time.perf_counter()
            st = mc.simulate(setup, cfg, a.runs, seed=0, execution=mc.Execution(a.chunk))
            secs[noise] = time.perf_counter() - t0
            finals[noise] = np.asarray(st.final["phi"]) * ARCSEC
        for i, ax in enumerate(AXES):
            x, y = finals["per-sample"][:, i], finals["per-step"][:, i]
            md, mh, vd, vh = paired(x, y)
            sx, sy = statistics.sigma_ci(x), statistics.sigma_ci(y)
            row = {
                "scheme": name,
                "axis": ax,
                "runs": a.runs,
                "mean_per_sample": float(x.mean()),
                "mean_per_step": float(y.mean()),
                "sigma_per_sample": [float(v) for v in sx],
                "sigma_per_step": [float(v) for v in sy],
                "mean_diff": [float(md), float(mh)],
                "var_diff": [float(vd), float(vh)],
                "agree": bool(abs(md) <= mh and abs(vd) <= vh),
                "run_s_per_sample": secs["per-sample"],
                "run_s_per_step": secs["per-step"],
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    print(
        f"{'scheme':>15} {'axis':>4} {'sigma per-sample [95%]':>28} {'sigma per-step [95%]':>28} "
        f"{'mean diff +- 95%':>18} {'var diff +- 95%':>18} {'agree':>5} {'speed-up':>8}"
    )
    for r in rows:
        s, t = r["sigma_per_sample"], r["sigma_per_step"]
        print(
            f"{r['scheme']:>15} {r['axis']:>4} {s[0]:>9.3f} [{s[1]:.3f}, {s[2]:.3f}] {t[0]:>9.3f} [{t[1]:.3f}, {t[2]:.3f}] "
            f"{r['mean_diff'][0]:>+8.3f} +- {r['mean_diff'][1]:.3f} {r['var_diff'][0]:>+8.2f} +- {r['var_diff'][1]:.2f} "
            f"{str(r['agree']):>5} {r['run_s_per_sample'] / r['run_s_per_step']:>7.2f}x"
        )
    print(f"all agree: {all(r['agree'] for r in rows)} ({len(rows)} tests at 95 %: about 1 in 20 may fail by chance)")


if __name__ == "__main__":
    main()
