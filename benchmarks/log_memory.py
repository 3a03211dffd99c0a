"""Peak memory of reading a big IMU log (``read_imu_csv``), against the file's size.

    .venv/bin/python benchmarks/log_memory.py [--rate 1000] [--seconds 60,600] [--out docs/log_memory.md]

For each length it writes a still log at ``--rate`` Hz (7 columns, ``%.17g`` as
``write_imu_csv`` writes them) into a temporary folder, then reads it in a fresh process and
prints the peak resident memory that the read adds over that process's own after its imports
(``ru_maxrss``), as a ratio to the file's size and to the arrays the reader returns, with the
time of the read. The baseline of each ratio (the file, the process after imports) is
measured in the same run. Issue 39: the reader held the bytes, the text, the lines and every
field string at once, 12x a 391 MB file; it now parses blocks of ``READ_BLOCK_BYTES``
straight into float arrays.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, resource, sys, time
import numpy as np
from aligncore.io import logs
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
t0 = time.perf_counter()
log = logs.read_imu_csv(sys.argv[1])
dt = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
arrays = sum(a.nbytes for a in (log.t_s, log.dtheta_rad, log.dv_mps, log.lines))
print(json.dumps({"rows": int(log.t_s.shape[0]), "base": base, "peak": peak, "arrays": arrays, "read_s": dt}))
"""


def write_log(path: Path, rate_hz: float, seconds: float, block: int = 200_000) -> int:
    """A still log of ``seconds`` s at ``rate_hz`` Hz at ``path``; its size in bytes."""
    n = int(round(rate_hz * seconds))
    rng = np.random.default_rng(0)
    dt = 1.0 / rate_hz
    with open(path, "w") as f:
        f.write("# aligncore IMU log: t [s], dtheta [rad], dv [m/s]\nt,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n")
        for k0 in range(0, n, block):
            k = np.arange(k0, min(k0 + block, n))
            rows = np.column_stack([(k + 1) * dt, rng.normal(0.0, 1e-7, (k.size, 3)) + [0.0, 5e-5 * dt, 4e-5 * dt],
                                    rng.normal(0.0, 1e-5, (k.size, 3)) + [0.0, 0.0, 9.79 * dt]])
            np.savetxt(f, rows, fmt="%.17g", delimiter=",")
    return path.stat().st_size


def measure(path: Path) -> dict:
    """The child's measurement of reading ``path`` (a fresh process: its high-water mark is the read's)."""
    out = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Write, read and measure each length; print (and with ``--out`` write) the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate of the logs, Hz")
    ap.add_argument("--seconds", default="60,600", help="comma-separated log lengths, s")
    ap.add_argument("--out", default=None, help="also write the table as Markdown to this file")
    args = ap.parse_args()
    lines = ["| log | rows | file MB | peak added MB | peak / file | peak / arrays | read s |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    with tempfile.TemporaryDirectory() as d:
        for s in (float(x) for x in args.seconds.split(",")):
            p = Path(d) / "log.csv"
            t0 = time.perf_counter()
            size = write_log(p, args.rate, s)
            print(f"wrote {s:g} s at {args.rate:g} Hz: {size / 1e6:.1f} MB in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
            m = measure(p)
            added = m["peak"] - m["base"]
            lines.append(f"| {s:g} s at {args.rate:g} Hz | {m['rows']:,} | {size / 1e6:.1f} | {added / 1e6:.1f} | "
                         f"{added / size:.2f} | {added / m['arrays']:.2f} | {m['read_s']:.1f} |")
            print(lines[-1], flush=True)
            p.unlink()
    table = "\n".join(lines)
    print(table)
    if args.out:
        cmd = f"python benchmarks/log_memory.py --rate {args.rate:g} --seconds {args.seconds}"
        Path(args.out).write_text(
            "# Memory of reading a big IMU log\n\n"
            f"Regenerate with `{cmd}`. Peak resident memory that `read_imu_csv` adds to a process "
            "(after its imports), against the size of the CSV file and of the arrays it returns "
            "(t, dtheta, dv and the line numbers, float64/int64). Before issue 39 the reader peaked "
            "at about 12x the file (4.6 GB for a one-hour 1 kHz log of 391 MB).\n\n" + table + "\n")


if __name__ == "__main__":
    main()
