"""Cross-check of aligncore's fine alignment against pyins's filter on the same logs, matched tuning.

    .venv/bin/python benchmarks/crosscheck/run.py [--rates 1,2,5,10]
        [--pyins-python /work/pyins-venv/bin/python] [--pyins-json FILE.json ...]
        [--scratch /work/scratch/pyins] [--write-fixture] [--no-cli]

Logs: the pyins-made fixtures ``tests/data/crosscheck_logs_errorfree.npz`` (static,
two_position) and ``tests/data/crosscheck_logs_errors.npz`` (three_position; see
``make_logs.py``), and one aligncore-made log, ``aligncore_two_position``
(``aligncore.filter.measurements`` of ``scheme.preset("two-position")`` with
``sensor_errors.preset("ideal")``, yaw -30 deg), written here in the same .npz layout
(and as CSV) under ``--scratch``.

Each log is aligned at every rate by aligncore's 12-state filter in computed-covariance mode
(``aligncore.filter.align_increments``; for one case also by the CLI ``aligncore align`` on the CSV)
and by ``pyins_align.py`` (run with ``--pyins-python``, or read from ``--pyins-json``), with
the same start error phi0 = (0.5, 0.5, 1) deg (E, N, U), P0 (0.5, 0.5, 1 deg; 0.1 m/s;
0.002 deg/h; 20 ug), process noise (ARW 0.0003 deg/sqrt(h), VRW 5 ug/sqrt(Hz)) and
R = (0.01 m/s sqrt(f / 1 Hz))^2 per update. Printed: the final (600 s) attitude error
phi E, N, U of both and their difference (arcsec); written: ``results.json`` next to this
file; with ``--write-fixture`` also ``tests/data/crosscheck_answers.npz`` (the pyins
answers, aligncore's at the time, and the aligncore-made log), which a test can check
without pyins (see README.md).
"""

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import numpy as np

from aligncore import filter as kf
from aligncore import units
from aligncore.physics import (
    earth,
    frames,
    scheme,
    sensor_errors,
    signals,
)

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DATA = ROOT / "tests" / "data"
PYINS_LOGS = (DATA / "crosscheck_logs_errorfree.npz", DATA / "crosscheck_logs_errors.npz")
ANSWERS = DATA / "crosscheck_answers.npz"

SITE = dict(lat_deg=34.2, lon_deg=108.9, height_m=400.0)
FS_HZ = 100.0
N_SAMPLES = 60000
PHI0_DEG = (0.5, 0.5, 1.0)  # start attitude error, E N U
INITIAL_ATTITUDE_SIGMA_DEG = (0.5, 0.5, 1.0)
INITIAL_VELOCITY_SIGMA_MPS = 0.1
VELOCITY_NOISE_1HZ_MPS = 0.01
SPEC_EDGE = {"gyro_bias_dph": 0.002, "gyro_arw_dpsh": 0.0003, "accel_bias_ug": 20.0, "accel_vrw_ug_rthz": 5.0}
AC_CASE = "aligncore_two_position"
AC_YAW_DEG = -30.0
TOL_LEVEL_ARCSEC = 0.1
TOL_HEADING_ARCSEC = 1.0


def spec():
    return sensor_errors.make_spec(**SPEC_EDGE)


def velocity_noise(rate_hz):
    """sigma_R(f) = 0.01 m/s sqrt(f / 1 Hz): the same information per second at every rate."""
    return VELOCITY_NOISE_1HZ_MPS * math.sqrt(rate_hz)


def tuning(rate_hz):
    return kf.make_tuning(
        spec(),
        initial_attitude_sigma_deg=INITIAL_ATTITUDE_SIGMA_DEG,
        initial_velocity_sigma_mps=INITIAL_VELOCITY_SIGMA_MPS,
        velocity_noise_mps=velocity_noise(rate_hz),
    )


def run_config(rate_hz):
    return kf.RunConfig(
        filter=kf.FilterConfig(
            gyro_sf_axes="", update_hz=rate_hz, covariance="computed", specific_force="gravity", closed_loop=True
        ),
        fs_hz=FS_HZ,
    )


def site():
    return earth.site(**SITE)


# ---------------------------------------------------------------- logs


def load_logs(path):
    """{case: dict(t_s, dtheta, dv, c_truth (601, 3, 3) at 0..600 s, generator)} of one .npz."""
    d = np.load(path)
    meta = json.loads(str(d["meta_json"]))
    return {
        case: {
            "t_s": d["t_s"],
            "dtheta": d[f"{case}_dtheta_rad"],
            "dv": d[f"{case}_dv_mps"],
            "c_truth": d[f"{case}_c_n_p_truth"],
            "generator": meta["generator"],
            "file": str(path),
        }
        for case in meta["cases"]
    }


def make_aligncore_log():
    """The aligncore-made log (arrays in the fixture layout, meta)."""
    setup = kf.make_setup(
        scheme.preset("two-position"),
        sensor_errors.preset("ideal"),
        site=site(),
        body_euler_rad=(0.0, 0.0, math.radians(AC_YAW_DEG)),
    )
    cfg = kf.RunConfig(
        filter=kf.FilterConfig(gyro_sf_axes="", update_hz=10.0, covariance="computed"),
        time_s=N_SAMPLES / FS_HZ,
        fs_hz=FS_HZ,
        noise="per-sample",
    )
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(0), cfg)
    c = np.asarray(signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, jnp.arange(601, dtype=jnp.float64)))
    t = np.asarray(signals.sample_times_s(N_SAMPLES, FS_HZ, jnp.float64))
    arrays = {
        "t_s": t,
        f"{AC_CASE}_dtheta_rad": np.asarray(dth, np.float64),
        f"{AC_CASE}_dv_mps": np.asarray(dv, np.float64),
        f"{AC_CASE}_c_n_p_truth": c,
        f"{AC_CASE}_euler_truth_rad": np.asarray(frames.dcm_to_euler(jnp.asarray(c))),
        f"{AC_CASE}_gyro_bias_radps": np.zeros(3),
        f"{AC_CASE}_accel_bias_mps2": np.zeros(3),
    }
    meta = {
        "generator": "aligncore",
        "site": SITE,
        "fs_hz": FS_HZ,
        "n_samples": N_SAMPLES,
        "frames": "ENU navigation, IMU x right / y forward / z up; C_n_p = Rz(yaw) Rx(pitch) Ry(roll)",
        "increments": "raw integrals over (t_{k-1}, t_k], t_k = k/100 s, k = 1..60000",
        "truth": "<case>_c_n_p_truth: C_n_p at t = 0, 1, ..., 600 s",
        "cases": {
            AC_CASE: {
                "description": "align.measurements(make_setup(scheme.preset('two-position'), "
                "sensor_errors.preset('ideal'), body yaw -30 deg), PRNGKey(0)): "
                "0 +180 deg about IMU z (up) in 10 s, quintic S-curve",
                "final_euler_truth_deg": np.degrees(arrays[f"{AC_CASE}_euler_truth_rad"][-1]).tolist(),
            }
        },
    }
    return arrays, meta


def write_csv(path, t, dtheta, dv):
    """aligncore IMU log CSV from arrays, every value as Python repr (exact float64 round trip)."""
    lines = [
        "# aligncore IMU log: t [s], dtheta [rad], dv [m/s] over (t_prev, t], IMU frame x right y forward z up",
        "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z",
    ]
    lines += [",".join(repr(v) for v in row) for row in np.column_stack([t, dtheta, dv]).tolist()]
    Path(path).write_text("\n".join(lines) + "\n")


# ---------------------------------------------------------------- aligncore


def start_c_n_p(log, phi0_deg=PHI0_DEG):
    """C_est0 = exp(-[phi0 x]) C_true0: the start attitude with error phi0 (E, N, U deg)."""
    return frames.apply_attitude_error(jnp.asarray(log["c_truth"][0]), jnp.radians(jnp.asarray(phi0_deg, jnp.float64)))


def final_errors(c_true, c_est):
    phi = np.asarray(frames.attitude_error(jnp.asarray(c_true), jnp.asarray(c_est)))
    eul = np.asarray(frames.euler_error(jnp.asarray(c_true), jnp.asarray(c_est)))
    return units.rad_to_arcsec(phi), units.rad_to_arcsec(eul)


def aligncore_align(log, rate_hz, phi0_deg=PHI0_DEG):
    tic = time.perf_counter()
    res = kf.align_increments(
        jnp.asarray(log["dtheta"]),
        jnp.asarray(log["dv"]),
        start_c_n_p(log, phi0_deg),
        site(),
        tuning(rate_hz),
        run_config(rate_hz),
    )
    c_est = np.asarray(res.c_n_p[-1])
    wall = time.perf_counter() - tic
    t_end = float(res.t_s[-1])
    assert abs(t_end - 600.0) < 1e-9, t_end
    phi, eul = final_errors(log["c_truth"][-1], c_est)
    est = np.asarray(res.estimate[-1])
    fcfg = run_config(rate_hz).filter
    return {
        "phi_enu_arcsec": phi.tolist(),
        "euler_err_arcsec": eul.tolist(),
        "sigma_pitch_roll_yaw_arcsec": units.rad_to_arcsec(np.asarray(res.euler_sigma_rad[-1])).tolist(),
        "gyro_bias_rfu_dph": units.radps_to_dph(est[kf.states.block(fcfg, "eps")]).tolist(),
        "accel_bias_rfu_ug": units.mps2_to_ug(est[kf.states.block(fcfg, "nabla")]).tolist(),
        "nis_mean": float(np.mean(np.asarray(res.nis))),
        "n_updates": int(res.t_s.shape[0]),
        "velocity_noise_mps": velocity_noise(rate_hz),
        "wall_s": wall,
    }


def aligncore_cli(log, rate_hz, workdir):
    """`aligncore align` on the log's CSV; the final phi from the summary's Euler angles."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    csv = workdir / "cli_log.csv"
    write_csv(csv, log["t_s"], log["dtheta"], log["dv"])
    toml = workdir / "cli_imu.toml"
    toml.write_text("".join(f"{k} = {v!r}\n" for k, v in SPEC_EDGE.items()))
    e0 = np.degrees(np.asarray(frames.dcm_to_euler(start_c_n_p(log))))
    exe = Path(sys.executable).parent / "aligncore"
    cmd = [
        str(exe) if exe.exists() else "aligncore",
        "align",
        str(csv),
        "--filter",
        "12",
        "--initial-attitude=" + ",".join(repr(float(x)) for x in e0),
        "--update-hz",
        repr(float(rate_hz)),
        "--velocity-noise",
        repr(velocity_noise(rate_hz)),
        "--initial-velocity-sigma",
        repr(INITIAL_VELOCITY_SIGMA_MPS),
        "--specific-force",
        "gravity",
        "--imu",
        str(toml),
        "--lat",
        repr(SITE["lat_deg"]),
        "--lon",
        repr(SITE["lon_deg"]),
        "--height",
        repr(SITE["height_m"]),
        "--out",
        str(workdir / "cli_out"),
    ]
    tic = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(f"aligncore align failed ({p.returncode}): {p.stderr.strip()}")
    summary = json.loads((workdir / "cli_out" / "summary.json").read_text())
    f = summary["final"]
    c_est = frames.euler_to_dcm(jnp.radians(jnp.asarray([f["pitch_deg"], f["roll_deg"], f["yaw_deg"]], jnp.float64)))
    phi, eul = final_errors(log["c_truth"][-1], c_est)
    return {
        "command": " ".join(cmd),
        "phi_enu_arcsec": phi.tolist(),
        "euler_err_arcsec": eul.tolist(),
        "sigma_pitch_roll_yaw_arcsec": [summary["final_sigma_arcsec"][a] for a in ("pitch", "roll", "yaw")],
        "wall_s": time.perf_counter() - tic,
    }


# ---------------------------------------------------------------- pyins


VARIANTS = {
    "ned": "pyins NedVelocity (stock: H[:, PHI] = [v_ins x] of its modified phi-angle model)",
    "zero": "pyins ZeroVelocity (NedVelocity linearised at the true zero velocity: H[:, PHI] = 0, as aligncore)",
}


def run_pyins(python, files, rates, out_json, variant):
    cmd = [
        python,
        str(HERE / "pyins_align.py"),
        *map(str, files),
        "--rates",
        ",".join(f"{r:g}" for r in rates),
        "--measurement",
        variant,
        "--out",
        str(out_json),
    ]
    print("running:", " ".join(cmd), file=sys.stderr)
    subprocess.run(cmd, check=True)
    return json.loads(Path(out_json).read_text())


def pyins_table(*docs):
    """{(variant, case, rate): row} of pyins_align.py outputs at the baseline start error (later documents win)."""
    out = {}
    for d in docs:
        if tuple(d.get("phi0_enu_deg", PHI0_DEG)) != tuple(PHI0_DEG):
            continue
        t = d.get("tuning", {})
        if t.get("p0", "exact") != "exact" or t.get("time_step_s", 0.1) != 0.1 or t.get("position_sd_m", 0.0) != 0.0:
            continue
        variant = t.get("measurement", "ned")
        for r in d["results"]:
            out[(variant, r["log"], float(r["rate_hz"]))] = r
    return out


def _agree(d):
    return bool(abs(d[0]) <= TOL_LEVEL_ARCSEC and abs(d[1]) <= TOL_LEVEL_ARCSEC and abs(d[2]) <= TOL_HEADING_ARCSEC)


# ---------------------------------------------------------------- main


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rates", default="1,2,5,10")
    p.add_argument(
        "--pyins-python", default="/work/pyins-venv/bin/python", help="python of the pyins environment ('none': do not run it)"
    )
    p.add_argument(
        "--pyins-json",
        nargs="*",
        default=None,
        help="pyins_align.py outputs to use; pyins is run (with --pyins-python) only for what they lack",
    )
    p.add_argument("--variants", default="ned,zero", help="pyins measurement models to compare (see VARIANTS)")
    p.add_argument("--scratch", default="/work/scratch/pyins")
    p.add_argument("--write-fixture", action="store_true", help=f"write {ANSWERS.relative_to(ROOT)}")
    p.add_argument("--no-cli", action="store_true", help="skip the `aligncore align` CLI case")
    p.add_argument("--cli-case", default="two_position")
    p.add_argument("--cli-rate", type=float, default=1.0)
    p.add_argument("--out", default=str(HERE / "results.json"))
    p.add_argument(
        "--write-csv",
        metavar="DIR",
        default=None,
        help="only write every fixture log as an aligncore CSV (<case>.csv) into DIR, then exit",
    )
    args = p.parse_args(argv)
    if args.write_csv:
        return write_all_csv(Path(args.write_csv))
    rates = [float(r) for r in args.rates.split(",")]
    variants = args.variants.split(",")
    scratch = Path(args.scratch)
    scratch.mkdir(parents=True, exist_ok=True)

    # the aligncore-made log, in the fixture layout
    ac_arrays, ac_meta = make_aligncore_log()
    ac_npz = scratch / f"{AC_CASE}.npz"
    np.savez_compressed(ac_npz, meta_json=np.array(json.dumps(ac_meta)), **ac_arrays)
    write_csv(scratch / f"{AC_CASE}.csv", ac_arrays["t_s"], ac_arrays[f"{AC_CASE}_dtheta_rad"], ac_arrays[f"{AC_CASE}_dv_mps"])
    if ANSWERS.exists():
        old = np.load(ANSWERS)
        same = np.array_equal(old[f"{AC_CASE}_dtheta_rad"], ac_arrays[f"{AC_CASE}_dtheta_rad"]) and np.array_equal(
            old[f"{AC_CASE}_dv_mps"], ac_arrays[f"{AC_CASE}_dv_mps"]
        )
        print(f"aligncore-made log identical to the fixture's copy: {same}", file=sys.stderr)

    logs = {}
    for f in (*PYINS_LOGS, ac_npz):
        logs.update(load_logs(f))

    # pyins: the given outputs of pyins_align.py; run it for the log files and variants they lack
    docs = [json.loads(Path(f).read_text()) for f in (args.pyins_json or [])]
    pyins = pyins_table(*docs)
    files = (*PYINS_LOGS, ac_npz)
    for v in variants:
        missing = [f for f in files if any((v, case, r) not in pyins for case in load_logs(f) for r in rates)]
        if not missing:
            continue
        if args.pyins_python in ("", "none"):
            print(f"no pyins ({v}) results for {', '.join(map(str, missing))} (--pyins-python none)", file=sys.stderr)
            continue
        docs.append(run_pyins(args.pyins_python, missing, rates, scratch / f"pyins_results_{v}.json", v))
        pyins = pyins_table(*docs)

    rows = []
    for case, log in logs.items():
        for r in rates:
            a = aligncore_align(log, r)
            row = {"log": case, "generator": log["generator"], "file": Path(log["file"]).name, "rate_hz": r, "aligncore": a}
            for v in variants:
                q = pyins.get((v, case, r))
                row[f"pyins_{v}"] = q
                if q is not None:
                    d = np.subtract(a["phi_enu_arcsec"], q["phi_enu_arcsec"])
                    row[f"diff_{v}_phi_enu_arcsec"] = d.tolist()
                    row[f"diff_{v}_sigma_pitch_roll_yaw_arcsec"] = np.subtract(
                        a["sigma_pitch_roll_yaw_arcsec"], q["sigma_pitch_roll_yaw_arcsec"]
                    ).tolist()
                    row[f"agree_{v}"] = _agree(d)
            rows.append(row)
            print(f"aligncore {case} {r:g} Hz: {np.round(a['phi_enu_arcsec'], 4)} ({a['wall_s']:.1f} s)", file=sys.stderr)

    cli = None
    if not args.no_cli:
        log = logs[args.cli_case]
        cli = aligncore_cli(log, args.cli_rate, scratch / "cli")
        lib = next(r["aligncore"] for r in rows if r["log"] == args.cli_case and r["rate_hz"] == args.cli_rate)
        cli["diff_vs_library_arcsec"] = np.subtract(cli["phi_enu_arcsec"], lib["phi_enu_arcsec"]).tolist()
        cli.update(log=args.cli_case, rate_hz=args.cli_rate)

    print_table(rows, variants, cli)

    doc = {
        "description": "final (600 s) attitude error phi = rotvec(C_true C_est^T), E N U arcsec; aligncore 12-state "
        "(computed covariance) vs pyins run_feedback_filter, matched tuning",
        "pyins_variants": {v: VARIANTS[v] for v in variants},
        "tolerance_arcsec": {"level": TOL_LEVEL_ARCSEC, "heading": TOL_HEADING_ARCSEC},
        "tuning": {
            "phi0_enu_deg": PHI0_DEG,
            "initial_attitude_sigma_deg": INITIAL_ATTITUDE_SIGMA_DEG,
            "initial_velocity_sigma_mps": INITIAL_VELOCITY_SIGMA_MPS,
            "velocity_noise_mps": "0.01 * sqrt(rate_hz)",
            "spec_edge": SPEC_EDGE,
            "site": SITE,
            "fs_hz": FS_HZ,
            "aligncore_filter": {**run_config(1.0).filter._asdict(), "update_hz": "rate_hz"},
        },
        "rows": rows,
        "cli": cli,
    }
    Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)

    if args.write_fixture:
        write_answers(rows, rates, variants, ac_arrays, ac_meta)


def write_all_csv(out_dir):
    """<case>.csv of every log in the fixtures (the pyins-made ones and the aligncore-made one in the answers)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for f in (*PYINS_LOGS, ANSWERS):
        if not f.exists():
            continue
        for case, log in load_logs(f).items():
            write_csv(out_dir / f"{case}.csv", log["t_s"], log["dtheta"], log["dv"])
            print(f"wrote {out_dir / (case + '.csv')}", file=sys.stderr)
    return 0


def print_table(rows, variants, cli):
    nan3 = [float("nan")] * 3
    for v in variants:
        print(
            f"\n== aligncore vs {VARIANTS[v]}; phi E N U at 600 s, arcsec; ok: |diff| <= {TOL_LEVEL_ARCSEC:g} level, "
            f"{TOL_HEADING_ARCSEC:g} heading"
        )
        hdr = (
            f"{'log':<22} {'generator':<9} {'Hz':>3} | {'aligncore E':>11} {'N':>8} {'U':>9} | {'pyins E':>8} {'N':>8} {'U':>9}"
            f" | {'diff E':>7} {'N':>7} {'U':>7} | {'sigU ac':>7} {'sigU py':>7} ok"
        )
        print(hdr)
        print("-" * len(hdr))
        for row in rows:
            a = row["aligncore"]["phi_enu_arcsec"]
            q = row[f"pyins_{v}"]
            qp = q["phi_enu_arcsec"] if q else nan3
            d = row.get(f"diff_{v}_phi_enu_arcsec", nan3)
            sa = row["aligncore"]["sigma_pitch_roll_yaw_arcsec"][2]
            sq = q["sigma_pitch_roll_yaw_arcsec"][2] if q else float("nan")
            ok = {True: "yes", False: "NO"}.get(row.get(f"agree_{v}"), "-")
            print(
                f"{row['log']:<22} {row['generator']:<9} {row['rate_hz']:3g} | {a[0]:11.4f} {a[1]:8.4f} {a[2]:9.4f} |"
                f" {qp[0]:8.4f} {qp[1]:8.4f} {qp[2]:9.4f} | {d[0]:7.4f} {d[1]:7.4f} {d[2]:7.4f} | {sa:7.3f} {sq:7.3f} {ok}"
            )
    if cli:
        c = cli["phi_enu_arcsec"]
        print(
            f"\nCLI `aligncore align` on {cli['log']}.csv at {cli['rate_hz']:g} Hz: "
            f"phi E N U {c[0]:.4f} {c[1]:.4f} {c[2]:.4f} arcsec; "
            f"minus the library call: {np.array2string(np.asarray(cli['diff_vs_library_arcsec']), precision=9)}"
        )


def write_answers(rows, rates, variants, ac_arrays, ac_meta):
    """tests/data/crosscheck_answers.npz: pyins answers per log, rate and variant, aligncore's at the time,
    and the aligncore-made log."""
    cases = [c for c in dict.fromkeys(r["log"] for r in rows)]
    out = {"rates_hz": np.asarray(rates, np.float64), "cases": np.asarray(cases)}
    for case in cases:
        for who in ("aligncore", *(f"pyins_{v}" for v in variants)):
            for key in ("phi_enu_arcsec", "euler_err_arcsec", "sigma_pitch_roll_yaw_arcsec"):
                vals = []
                for r in rates:
                    row = next(x for x in rows if x["log"] == case and x["rate_hz"] == r)
                    vals.append(row[who][key] if row.get(who) else [np.nan] * 3)
                out[f"{who}__{case}__{key}"] = np.asarray(vals, np.float64)
    out.update(ac_arrays)
    meta = dict(ac_meta)
    meta["answers"] = {
        "keys": "<who>__<case>__<quantity>, shape (len(rates_hz), 3), rows in the order of rates_hz; who = "
        + ", ".join(f"pyins_{v} ({VARIANTS[v]})" for v in variants)
        + ", aligncore (aligncore's own answer when the fixture was made, for drift checks); quantity = "
        "phi_enu_arcsec (final attitude error at 600 s, E N U, phi = rotvec(C_true C_est^T)), euler_err_arcsec "
        "(pitch, roll, yaw of the estimate minus the truth), sigma_pitch_roll_yaw_arcsec (the filter's own sigma)",
        "logs": {
            c: {
                "generator": next(x["generator"] for x in rows if x["log"] == c),
                "file": "this file" if c == AC_CASE else next(x["file"] for x in rows if x["log"] == c),
            }
            for c in cases
        },
        "tuning": {
            "phi0_enu_deg": PHI0_DEG,
            "initial_attitude_sigma_deg": INITIAL_ATTITUDE_SIGMA_DEG,
            "initial_velocity_sigma_mps": INITIAL_VELOCITY_SIGMA_MPS,
            "velocity_noise_mps": "0.01 * sqrt(rate_hz)",
            "spec_edge": SPEC_EDGE,
            "filter": "aligncore 12-state (gyro_sf_axes=''), computed covariance, closed loop, fs 100 Hz",
        },
        "tolerance_arcsec": {"level": TOL_LEVEL_ARCSEC, "heading": TOL_HEADING_ARCSEC},
    }
    out["meta_json"] = np.array(json.dumps(meta))
    np.savez_compressed(ANSWERS, **out)
    print(f"wrote {ANSWERS} ({ANSWERS.stat().st_size / 1e6:.2f} MB)", file=sys.stderr)


if __name__ == "__main__":
    main()
