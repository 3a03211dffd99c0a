"""The coarse stage: its accuracy on pyins's moving-base logs, its sigma against Monte Carlo, and its cost.

    .venv/bin/python benchmarks/coarse.py [--runs 200] [--out docs/coarse_tables.md]

Prints (and with ``--out`` writes) three tables:

1. pyins's logs (``tests/data/crosscheck_logs_moving.npz``), 60 s window at 100 Hz: the coarse error
   against pyins's truth, its sigma and the still-IMU noise limit; then the fine filter (12-state,
   10 Hz, R = 0.0316 m/s) from that start, against the truth and against the same filter started
   at the truth + 0.1 deg (both with the default P0: what the coarse start costs in linearisation).
2. Monte Carlo (``--runs`` runs of the paper's IMU, 60 s, rotation and static schemes, body
   pitch 1, roll -2, yaw 40 deg): RMS error over the derived sigma per axis, inertial and TRIAD.
3. Cost, as ratios measured in this run: the coarse stage (value and covariance; compile and
   run) against one pass of the fine filter over the same 600 s log (13-state, 10 Hz). It is
   measured first, so that each program's compile is its first call's.
"""

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import aligncore as ac

ac.enable_x64()

import jax
import jax.numpy as jnp
import numpy as np

from aligncore import filter as kf
from aligncore.io.logs import ImuLog
from aligncore.physics import earth, frames, signals

A = ac.units.rad_to_arcsec
DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "crosscheck_logs_moving.npz"
PYINS_SPEC = dict(gyro_bias_dph=0.002, gyro_arw_dpsh=0.0003, accel_bias_ug=20.0, accel_vrw_ug_rthz=5.0)


def _fmt(v, nd=1):
    return ", ".join(f"{x:.{nd}f}" for x in np.asarray(v))


def pyins_table():
    import json

    d = np.load(DATA)
    meta = json.loads(str(d["meta_json"]))["cases"]
    spec = ac.make_spec(**PYINS_SPEC)
    cfg = kf.RunConfig(filter=kf.TWELVE_STATE._replace(covariance="computed"), fs_hz=100.0)
    rows = [
        '| log | coarse error E, N, U (") | coarse sigma (") | still limit heading (") | fine error (") | fine sigma (") '
        '| fine vs truth + 0.1 deg start (") | passes |',
        "|" + "---|" * 8,
    ]
    for name in ("turning", "turning_errors", "sway_centre", "sway"):
        site = earth.site(float(d[f"{name}_lat_deg"]), float(d[f"{name}_lon_deg"]), float(d[f"{name}_height_m"]))
        dth, dv, truth = d[f"{name}_dtheta_rad"], d[f"{name}_dv_mps"], d[f"{name}_c_n_p_truth"]
        arm = meta[name].get("lever_arm_m")
        arm = arm if arm and any(arm) else None
        fc = cfg._replace(filter=cfg.filter._replace(specific_force="measured" if arm else "gravity"))
        tun = kf.make_tuning(spec, velocity_noise_mps=0.01 * np.sqrt(10.0), lever_arm_m=arm)
        n = dth.shape[0]
        res = kf.align_recorded(
            ImuLog(np.arange(1, n + 1) / 100.0, dth, dv, None, 0.01, 0.0), site, tun, fc, coarse_window_s=60.0
        )
        ca = res.coarse
        phi_c = np.asarray(frames.attitude_error(jnp.asarray(truth[60]), ca.c_n_p))
        sig_c = np.sqrt(np.diag(np.asarray(ca.cov_phi_rad2)))
        limit = kf.coarse.noise_limit_rad(spec, site, 60.0)[1]
        phi = np.asarray(frames.attitude_error(jnp.asarray(truth[-1]), res.c_n_p[-1]))
        tail = (jnp.asarray(dth[6000:]), jnp.asarray(dv[6000:]))
        near = frames.apply_attitude_error(jnp.asarray(truth[60]), jnp.radians(jnp.full(3, 0.1)))
        a, b = (kf.align_increments(*tail, c0, site, tun, fc, None, 60.0).c_n_p[-1] for c0 in (ca.c_n_p, near))
        diff = np.asarray(frames.attitude_error(b, a))
        label = name + (" (lever arm (0, 0.5, 1) m)" if arm else "")
        rows.append(
            f"| {label} | {_fmt(A(phi_c))} | {_fmt(A(sig_c))} | {A(limit):.0f} | {_fmt(A(phi), 2)} | "
            f"{_fmt(A(np.asarray(res.sigma[-1, :3])), 2)} | {_fmt(A(diff), 3)} | {len(res.passes.corrections_rad)} |"
        )
    return rows


def _sim(scheme):
    setup = ac.make_setup(
        ac.load_scheme(scheme, 60.0 if scheme == "rotation" else 120.0),
        ac.load_imu("paper"),
        body_euler_rad=np.radians([1.0, -2.0, 40.0]),
    )
    return setup, ac.RunConfig(time_s=60.0, noise="per-sample")


def monte_carlo_table(runs):
    rows = ['| scheme | method | runs | RMS / sigma E, N, U | RMS error (") | sigma (") |', "|" + "---|" * 6]
    for scheme, method in (("rotation", "inertial"), ("static", "inertial"), ("static", "triad")):
        setup, cfg = _sim(scheme)
        meas = jax.jit(lambda k, setup=setup, cfg=cfg: kf.measurements(setup, k, cfg))
        truth = signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, 60.0)
        phi, sig = [], []
        for seed in range(runs):
            dth, dv = meas(jax.random.PRNGKey(1000 + seed))
            ca = kf.coarse_align(dth, dv, 0.01, setup.truth.site, setup.truth_spec, method)
            phi.append(np.asarray(frames.attitude_error(truth, ca.c_n_p)))
            sig.append(np.sqrt(np.diag(np.asarray(ca.cov_phi_rad2))))
        rms, s = np.sqrt(np.mean(np.square(phi), 0)), np.sqrt(np.mean(np.square(sig), 0))
        rows.append(f"| {scheme} | {method} | {runs} | {_fmt(rms / s, 2)} | {_fmt(A(rms))} | {_fmt(A(s))} |")
    return rows


def cost_table():
    setup = ac.make_setup(ac.load_scheme("rotation", 600.0), ac.load_imu("paper"), body_euler_rad=np.radians([1.0, -2.0, 40.0]))
    cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed"), time_s=600.0, noise="per-sample")
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(0), cfg)
    site, spec, tun = setup.truth.site, setup.truth_spec, setup.tuning

    def timed(f):
        t0 = time.perf_counter()
        jax.block_until_ready(f())
        first = time.perf_counter() - t0
        best = 1e9
        for _ in range(2):
            t0 = time.perf_counter()
            jax.block_until_ready(f())
            best = min(best, time.perf_counter() - t0)
        return first - best, best

    c0 = frames.euler_to_dcm(jnp.radians(jnp.asarray([1.0, -2.0, 40.0])))
    fine = timed(lambda: kf.align_increments(dth, dv, c0, site, tun, cfg).c_n_p)
    rows = [
        "| stage | compile (s) | run (s) | run / fine pass |",
        "|---|---|---|---|",
        f"| fine filter, one pass, 600 s at 100 Hz (13-state, 10 Hz) | {fine[0]:.2f} | {fine[1]:.3f} | 1 |",
    ]
    for method in kf.coarse.COARSE_METHODS:
        for window_s in (60.0, 120.0):
            w = int(window_s * 100)
            c = timed(lambda: kf.coarse_align(dth[:w], dv[:w], 0.01, site, spec, method).cov_phi_rad2)
            rows.append(
                f"| coarse {method}, {window_s:g} s window (value and covariance) | "
                f"{c[0]:.2f} | {c[1]:.3f} | {c[1] / fine[1]:.2f} |"
            )
    return rows


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--out", default=None, help="also write the tables (Markdown) to this file")
    args = p.parse_args()
    cost = cost_table()  # first: each window's compile is then its first call's
    parts = [
        ("pyins's moving-base logs", pyins_table()),
        (f"Monte Carlo, {args.runs} runs", monte_carlo_table(args.runs)),
        ("Cost (this machine, this run; compile = first call less the faster of two later ones)", cost),
    ]
    text = "\n\n".join(f"### {title}\n\n" + "\n".join(rows) for title, rows in parts) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(
            f"<!-- written by: python benchmarks/coarse.py --runs {args.runs} --out {args.out} -->\n\n" + text
        )


if __name__ == "__main__":
    main()
