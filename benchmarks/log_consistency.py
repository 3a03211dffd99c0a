"""Monte Carlo of the whole log path: coarse start, fine filter with the consider covariance, its sigma against its error.

    .venv/bin/python benchmarks/log_consistency.py [--logs 100] [--time 300] [--out docs/log_consistency.md]

Simulated logs of the paper's IMU (Table 1, every error term; per-sample noise; 100 Hz), body pitch
1, roll -2, yaw 40 deg, each through ``kf.align_recorded`` with ``--coarse`` (60 s, inertial) and the
13-state filter at 10 Hz:

- ``rotation``: the paper's reciprocating rotation scheme from t = 0;
- ``three-position``: the paper's three-position scheme (still during the window);
- ``sway``: a still turntable on a base swaying by 2, 3, 1 deg (pitch, roll, yaw; periods 6, 8,
  10 s) with the IMU at the lever arm (0.3, 0.5, 1) m (``--lever-arm``, measured specific force).

Per scheme and axis (E, N, U): the RMS error over the RMS sigma at the coarse window's end and at the
log's end, with consider (the default) and without, and the share of logs whose final attitude NEES
(from the per-axis sigmas) is inside the 95 % band of chi^2(3). A consistent sigma gives ratios
near 1 and 95 %.
"""

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import aligncore as ac

ac.enable_x64()

import jax
import numpy as np

from aligncore import filter as kf
from aligncore.io.logs import ImuLog
from aligncore.physics import frames, signals
from aligncore.physics import sway as sway_mod

BAND_95 = (0.2158, 9.3484)  # chi^2(3) 2.5 % and 97.5 % quantiles
LEVER = (0.3, 0.5, 1.0)


def setups(time_s):
    body = np.radians([1.0, -2.0, 40.0])
    imu = ac.load_imu("paper")
    sway = sway_mod.make_sway((2.0, 3.0, 1.0), (6.0, 8.0, 10.0), (0.0, 30.0, 60.0), LEVER)
    return {
        "rotation": (ac.make_setup(ac.load_scheme("rotation", time_s), imu, body_euler_rad=body), None),
        "three-position": (ac.make_setup(ac.load_scheme("three-position", time_s), imu, body_euler_rad=body), None),
        "sway": (ac.make_setup(ac.load_scheme("static", time_s), imu, body_euler_rad=body, sway=sway), LEVER),
    }


def run(name, setup, lever, logs, time_s):
    n = int(round(time_s * 100))
    sim_cfg = kf.RunConfig(time_s=time_s, noise="per-sample")
    meas = jax.jit(lambda k: kf.measurements(setup, k, sim_cfg))
    fcfg = kf.FilterConfig(covariance="computed", specific_force="measured" if lever else "gravity")
    cfg = kf.RunConfig(filter=fcfg, time_s=time_s)
    tun = kf.make_tuning(setup.truth_spec, lever_arm_m=lever)
    truth = setup.truth
    c_w = signals.true_c_n_p(truth.profile, truth.c_n_b, 60.0, truth.sway)
    c_end = signals.true_c_n_p(truth.profile, truth.c_n_b, time_s, truth.sway)
    out = {"coarse": ([], []), "consider": ([], []), "own": ([], [])}
    t0 = time.perf_counter()
    for i in range(logs):
        dth, dv = meas(jax.random.PRNGKey(5000 + i))
        log = ImuLog(np.arange(1, n + 1) / 100.0, np.asarray(dth), np.asarray(dv), None, 0.01, 0.0)
        for consider in (True, False):
            res = kf.align_recorded(log, truth.site, tun, cfg, coarse_window_s=60.0, consider=consider)
            key = "consider" if consider else "own"
            out[key][0].append(np.asarray(frames.attitude_error(c_end, res.c_n_p[-1])))
            out[key][1].append(np.asarray(res.sigma[-1, :3]))
        out["coarse"][0].append(np.asarray(frames.attitude_error(c_w, res.coarse.c_n_p)))
        out["coarse"][1].append(np.sqrt(np.diag(np.asarray(res.coarse.cov_phi_rad2))))
    rows = []
    for key, (err, sig) in out.items():
        err, sig = np.asarray(err), np.asarray(sig)
        ratio = np.sqrt(np.mean(err**2, 0)) / np.sqrt(np.mean(sig**2, 0))
        nees = np.sum((err / sig) ** 2, 1)
        inside = np.mean((nees > BAND_95[0]) & (nees < BAND_95[1]))
        where = (
            "coarse, at 60 s"
            if key == "coarse"
            else f"fine ({'consider' if key == 'consider' else 'own sigma'}), at {time_s:g} s"
        )
        rows.append(
            f"| {name} | {where} | {', '.join(f'{x:.2f}' for x in ratio)} | "
            f"{', '.join(f'{x:.1f}' for x in ac.units.rad_to_arcsec(np.sqrt(np.mean(sig**2, 0))))} | {inside:.0%} |"
        )
    return rows, time.perf_counter() - t0


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--logs", type=int, default=100)
    p.add_argument("--time", type=float, default=300.0)
    p.add_argument("--out", default=None)
    args = p.parse_args()
    rows = [
        '| log | stage | RMS error / RMS sigma E, N, U | RMS sigma E, N, U (") | final NEES in its 95 % band |',
        "|" + "---|" * 5,
    ]
    spent = []
    for name, (setup, lever) in setups(args.time).items():
        r, s = run(name, setup, lever, args.logs, args.time)
        rows += r
        spent.append(f"{name}: {s:.0f} s")
    text = (
        f"{args.logs} logs per scheme, {args.time:g} s each, paper's IMU, coarse 60 s, 13-state at 10 Hz "
        f"({'; '.join(spent)} on this machine)\n\n" + "\n".join(rows) + "\n"
    )
    print(text)
    if args.out:
        Path(args.out).write_text(
            f"<!-- written by: python benchmarks/log_consistency.py --logs {args.logs} --time {args.time:g} "
            f"--out {args.out} -->\n\n" + text
        )


if __name__ == "__main__":
    main()
