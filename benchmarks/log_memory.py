"""Peak memory of reading a big IMU log (``read_imu_csv``), against the file's size, and of aligning one.

    .venv/bin/python benchmarks/log_memory.py [--rate 1000] [--seconds 60,600] [--out docs/log_memory.md]
    .venv/bin/python benchmarks/log_memory.py --align --rate 200 --seconds 3600,36000 [--out docs/log_align_memory.md]

For each length it writes a still log at ``--rate`` Hz (7 columns, ``%.17g`` as
``write_imu_csv`` writes them) into a temporary folder, then reads it in a fresh process and
prints the peak resident memory that the read adds over that process's own after its imports
(``ru_maxrss``), as a ratio to the file's size and to the arrays the reader returns, with the
time of the read. The baseline of each ratio (the file, the process after imports) is
measured in the same run. Issue 39: the reader held the bytes, the text, the lines and every
field string at once, 12x a 391 MB file; it now parses blocks of ``READ_BLOCK_BYTES``
straight into float arrays.

With ``--align`` the child runs the whole ``aligncore.align_log`` on the log instead (the
public API with its defaults, started at the true attitude) and prints the process's peak
resident memory, imports included, against the issue's bound: a 10-hour log at 200 Hz must
align within 2 GB. The logs are those of a still, level IMU at the paper's site (earth rate
and gravity in the IMU's axes, with white noise of the paper's ARW and VRW), so that the
log's still-base checks pass and the filter aligns a real gyrocompass signal.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from aligncore.physics import earth, sensor_errors

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, resource, sys, time
import numpy as np

from aligncore.physics import earth, sensor_errors
from aligncore.io import logs
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
t0 = time.perf_counter()
log = logs.read_imu_csv(sys.argv[1])
dt = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
arrays = sum(a.nbytes for a in (log.t_s, log.dtheta_rad, log.dv_mps, log.lines))
print(json.dumps({"rows": int(log.t_s.shape[0]), "base": base, "peak": peak, "arrays": arrays, "read_s": dt}))
"""

ALIGN_CHILD = r"""
import json, resource, sys, time
import aligncore as ac
ac.enable_x64()
t0 = time.perf_counter()
res = ac.align_log(sys.argv[1], initial_attitude_deg=[0.0, 0.0, 0.0])
dt = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"rows": int(res.log.t_s.shape[0]), "peak": peak, "align_s": dt}))
"""


def write_log(path: Path, rate_hz: float, seconds: float, block: int = 200_000) -> int:
    """A still log of ``seconds`` s at ``rate_hz`` Hz at ``path``; its size in bytes."""
    n = int(round(rate_hz * seconds))
    rng = np.random.default_rng(0)
    dt = 1.0 / rate_hz
    site, spec = earth.site(), sensor_errors.preset("paper")
    arw, vrw = np.asarray(spec.gyro_arw_radpsrs), np.asarray(spec.accel_vrw_mpsrs)
    w = earth.OMEGA_IE_RADPS
    rate = np.array([0.0, w * math.cos(site.lat_rad), w * math.sin(site.lat_rad)])  # level, facing north: ENU = IMU axes
    force = np.array([0.0, 0.0, float(earth.gravity(site.lat_rad, site.height_m))])
    with open(path, "w") as f:
        f.write("# aligncore IMU log: t [s], dtheta [rad], dv [m/s]\nt,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n")
        for k0 in range(0, n, block):
            k = np.arange(k0, min(k0 + block, n))
            rows = np.column_stack(
                [
                    (k + 1) * dt,
                    rng.normal(0.0, 1.0, (k.size, 3)) * arw * math.sqrt(dt) + rate * dt,
                    rng.normal(0.0, 1.0, (k.size, 3)) * vrw * math.sqrt(dt) + force * dt,
                ]
            )
            np.savetxt(f, rows, fmt="%.17g", delimiter=",")
    return path.stat().st_size


def measure(path: Path, child: str = CHILD) -> dict:
    """The child's measurement of reading (or aligning) ``path`` (a fresh process: its high-water mark is the task's)."""
    out = subprocess.run(
        [sys.executable, "-c", child, str(path)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Write, read (or align) and measure each length; print (and with ``--out`` write) the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate of the logs, Hz")
    ap.add_argument("--seconds", default="60,600", help="comma-separated log lengths, s")
    ap.add_argument("--align", action="store_true", help="measure aligncore.align_log on the log, not the read alone")
    ap.add_argument("--out", default=None, help="also write the table as Markdown to this file")
    args = ap.parse_args()
    if args.align:
        lines = [
            "| log | rows | file MB | peak RSS MB (whole process) | peak / file | within 2 GB | align s |",
            "|---|---:|---:|---:|---:|---|---:|",
        ]
    else:
        lines = [
            "| log | rows | file MB | peak added MB | peak / file | peak / arrays | read s |",
            "|---|---:|---:|---:|---:|---:|---:|",
        ]
    with tempfile.TemporaryDirectory() as d:
        for s in (float(x) for x in args.seconds.split(",")):
            p = Path(d) / "log.csv"
            t0 = time.perf_counter()
            size = write_log(p, args.rate, s)
            print(f"wrote {s:g} s at {args.rate:g} Hz: {size / 1e6:.1f} MB in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
            if args.align:
                m = measure(p, ALIGN_CHILD)
                lines.append(
                    f"| {s:g} s at {args.rate:g} Hz | {m['rows']:,} | {size / 1e6:.1f} | {m['peak'] / 1e6:.0f} | "
                    f"{m['peak'] / size:.2f} | {'yes' if m['peak'] <= 2e9 else 'no'} | {m['align_s']:.0f} |"
                )
            else:
                m = measure(p)
                added = m["peak"] - m["base"]
                lines.append(
                    f"| {s:g} s at {args.rate:g} Hz | {m['rows']:,} | {size / 1e6:.1f} | {added / 1e6:.1f} | "
                    f"{added / size:.2f} | {added / m['arrays']:.2f} | {m['read_s']:.1f} |"
                )
            print(lines[-1], flush=True)
            p.unlink()
    table = "\n".join(lines)
    print(table)
    if args.out:
        cmd = f"python benchmarks/log_memory.py{' --align' if args.align else ''} --rate {args.rate:g} --seconds {args.seconds}"
        if args.align:
            text = (
                "# Memory of aligning a long IMU log\n\n"
                f"Regenerate with `{cmd}`. Peak resident memory of a fresh process (imports, JAX and the "
                "compiled programs included) that runs `aligncore.align_log` with its defaults on a still, level "
                "log of the paper's IMU at the paper's site, started at the true attitude; the issue's bound "
                "is 2 GB for a 10-hour log at 200 Hz. Before issue 39's last changes the 10-hour log peaked at "
                "2201 MB: `align_log` copied the whole log to the device and sliced it twice, and carried the start "
                "back from a corrected copy of its gyros. The reader's arrays now start on a 64-byte boundary, where "
                "`jax.device_put` shares them (`aligncore.io.logs.SHARED_ALIGNMENT_BYTES`), and the gyros are "
                "corrected inside the scan (`aligncore.filter.coarse.carried_back`). The align time is of a "
                "shared 2-core machine, for scale only.\n\n"
            )
        else:
            text = (
                "# Memory of reading a big IMU log\n\n"
                f"Regenerate with `{cmd}`. Peak resident memory that `read_imu_csv` adds to a process "
                "(after its imports), against the size of the CSV file and of the arrays it returns "
                "(t, dtheta, dv and the line numbers, float64/int64). Before issue 39 the reader peaked "
                "at about 12x the file (4.6 GB for a one-hour 1 kHz log of 391 MB).\n\n"
            )
        Path(args.out).write_text(text + table + "\n")


if __name__ == "__main__":
    main()
