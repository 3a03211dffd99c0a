"""Where the remaining aligncore/pyins differences come from: controlled variations of one setting.

    .venv/bin/python benchmarks/crosscheck/diagnostics.py [--pyins-python /work/pyins-venv/bin/python]
        [--scratch /work/scratch/pyins] [--only NAME,...]

Each experiment changes one thing against the matched baseline of ``run.py`` and runs
``pyins_align.py`` (its JSON is kept under ``--scratch/diag_<name>.json`` and reused when
present, so a rerun costs only the missing parts) and, where the change applies to both,
aligncore. Printed and written to ``diagnostics.json`` next to this file:

``start_error_x0.1``
    phi0 = (0.05, 0.05, 0.1) deg instead of (0.5, 0.5, 1) deg (P0 unchanged), error-free
    logs. The final error of an error-free log is the filter's leftover of the start error:
    a difference linear in phi0 scales by 0.1, one of second order (a linearisation
    effect) by 0.01.
``zero_velocity_H``
    pyins with ``ZeroVelocity``: its NedVelocity linearised at the true (zero) velocity,
    ``H[:, PHI] = 0`` instead of ``[v_ins x]`` (aligncore's H = [0 I 0]).
``pyins_p0``
    pyins's own attitude P0 (level_sd, azimuth_sd as roll/pitch/heading sigmas mapped at the
    erroneous start attitude) instead of diag(0.5, 0.5, 1) deg in phi.
``time_step_0.02``
    pyins's covariance step 0.02 s instead of 0.1 s.
``position_sd_10m``
    pyins's position P0 10 m instead of 0.
``gravity_matched`` (aligncore only)
    aligncore on the pyins-made logs with each vertical velocity increment reduced by
    (g_pyins - g_aligncore) dt = 0.57 ug dt (the IMU z axis stays vertical in these logs), so
    that the log's specific force fits aligncore's normal gravity as it fits pyins's;
    compared with pyins ZeroVelocity.

The last column repeats the baseline difference (run.py's results.json) of the pyins variant
the experiment departs from (``ned``: stock NedVelocity; ``zero``: ZeroVelocity).
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import run  # sets jax x64

EXPERIMENTS = {
    # name: (pyins_align.py options, log files, cases, rates, aligncore phi0 or None, baseline pyins variant)
    "start_error_x0.1": (
        ["--phi0", "0.05,0.05,0.1"],
        [run.PYINS_LOGS[0]],
        ["static", "two_position"],
        [1.0, 10.0],
        (0.05, 0.05, 0.1),
        "ned",
    ),
    "zero_velocity_H": (
        ["--measurement", "zero"],
        list(run.PYINS_LOGS),
        ["static", "two_position", "three_position"],
        [1.0, 10.0],
        None,
        "ned",
    ),
    "zero_velocity_H_x0.1": (
        ["--measurement", "zero", "--phi0", "0.05,0.05,0.1"],
        [run.PYINS_LOGS[0]],
        ["two_position"],
        [1.0],
        (0.05, 0.05, 0.1),
        "zero",
    ),
    "pyins_p0": (["--p0", "pyins"], [run.PYINS_LOGS[0]], ["two_position"], [1.0], None, "ned"),
    "position_sd_10m": (["--position-sd", "10"], [run.PYINS_LOGS[0]], ["two_position"], [1.0], None, "ned"),
    "time_step_0.02": (["--time-step", "0.02"], [run.PYINS_LOGS[0]], ["two_position"], [1.0], None, "ned"),
    "gravity_matched": (None, list(run.PYINS_LOGS), ["static", "two_position", "three_position"], [1.0, 10.0], None, "zero"),
}


def gravity_matched_log(log, g_pyins):
    """The log with dv_z reduced by (g_pyins - g_aligncore) dt (IMU z vertical throughout)."""
    c = np.asarray(log["c_truth"])
    assert np.allclose(np.abs(c[:, 2, 2]), 1.0, atol=1e-12), "IMU z must stay vertical"
    g_ac = float(run.earth.gravity(run.site().lat_rad, run.site().height_m))
    dt = float(log["t_s"][1] - log["t_s"][0])
    dv = np.array(log["dv"], copy=True)
    dv[:, 2] -= c[0, 2, 2] * (g_pyins - g_ac) * dt
    return {**log, "dv": dv}


def pyins_json(name, opts, files, cases, rates, python, scratch):
    out = Path(scratch) / f"diag_{name}.json"
    if out.exists():
        doc = json.loads(out.read_text())
        have = {(r["log"], float(r["rate_hz"])) for r in doc["results"]}
        if all((c, r) in have for c in cases for r in rates):
            return doc
    cmd = [
        python,
        str(HERE / "pyins_align.py"),
        *map(str, files),
        "--cases",
        ",".join(cases),
        "--rates",
        ",".join(f"{r:g}" for r in rates),
        "--out",
        str(out),
        *opts,
    ]
    print("running:", " ".join(cmd), file=sys.stderr)
    subprocess.run(cmd, check=True)
    return json.loads(out.read_text())


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pyins-python", default="/work/pyins-venv/bin/python")
    p.add_argument("--scratch", default="/work/scratch/pyins")
    p.add_argument("--baseline", default=str(HERE / "results.json"), help="run.py's results (the matched baseline)")
    p.add_argument("--only", default=None)
    p.add_argument("--out", default=str(HERE / "diagnostics.json"))
    args = p.parse_args(argv)
    base = {(r["log"], r["rate_hz"]): r for r in json.loads(Path(args.baseline).read_text())["rows"]}
    logs = {}
    for f in run.PYINS_LOGS:
        logs.update(run.load_logs(f))
    names = list(EXPERIMENTS) if args.only is None else args.only.split(",")
    out = {}
    print(
        f"{'experiment':<22} {'log':<15} {'Hz':>3} | {'ac phi U':>9} {'py phi U':>9} {'diff U':>8} | {'diff E':>8} {'diff N':>8}"
        f" | baseline diff E N U (variant)"
    )
    for name in names:
        opts, files, cases, rates, phi0, variant = EXPERIMENTS[name]
        if opts is None:  # aligncore-only experiment against the baseline pyins answers
            g_py = {}
            for f in files:
                m = json.loads(str(np.load(f)["meta_json"]))
                g_py.update({c: m["pyins_gravity_mps2"] for c in m["cases"]})
            results = []
            for c in cases:
                for r in rates:
                    q = dict(base[(c, r)][f"pyins_{variant}"])
                    q["_aligncore"] = run.aligncore_align(gravity_matched_log(logs[c], g_py[c]), r)
                    results.append(q)
        else:
            results = pyins_json(name, opts, files, cases, rates, args.pyins_python, args.scratch)["results"]
        rows = []
        for res in results:
            key = (res["log"], float(res["rate_hz"]))
            b = base.get(key)
            if "_aligncore" in res:
                a = res.pop("_aligncore")
            elif phi0 is None:
                a = b["aligncore"]
            else:
                a = run.aligncore_align(logs[res["log"]], key[1], phi0)
            d = np.subtract(a["phi_enu_arcsec"], res["phi_enu_arcsec"])
            bd = b.get(f"diff_{variant}_phi_enu_arcsec") if b else None
            rows.append(
                {
                    "log": key[0],
                    "rate_hz": key[1],
                    "aligncore_phi_enu_arcsec": a["phi_enu_arcsec"],
                    "pyins_phi_enu_arcsec": res["phi_enu_arcsec"],
                    "diff_phi_enu_arcsec": d.tolist(),
                    "baseline_variant": variant,
                    "baseline_diff_phi_enu_arcsec": bd,
                    "pyins_sigma_yaw_arcsec": res["sigma_pitch_roll_yaw_arcsec"][2],
                    "aligncore_sigma_yaw_arcsec": a["sigma_pitch_roll_yaw_arcsec"][2],
                }
            )
            bds = "" if bd is None else f"{variant}: {bd[0]:8.4f} {bd[1]:8.4f} {bd[2]:8.4f}"
            print(
                f"{name:<22} {key[0]:<15} {key[1]:3g} | {a['phi_enu_arcsec'][2]:9.4f} {res['phi_enu_arcsec'][2]:9.4f} {d[2]:8.4f}"
                f" | {d[0]:8.4f} {d[1]:8.4f} | {bds}"
            )
        out[name] = {"pyins_options": opts, "aligncore_phi0_deg": phi0, "baseline_variant": variant, "rows": rows}
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
