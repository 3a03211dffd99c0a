"""Compile time of ``aligncore compare`` in a new process, without and with the persistent cache.

Each measurement is a fresh Python process that enables the cache as the CLI does
(``aligncore.cli.compile_cache``), then runs the same small study twice: the first call
compiles (or reads the cache), the second does not, so their difference is the compile
time. Cold: an empty cache folder; warm: the folder the cold process filled; off: no cache.

    python benchmarks/compile_cache.py [--runs 100] [--time 600]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, sys, time
import aligncore as ac
from aligncore.cli import compile_cache
ac.enable_x64()
compile_cache.enable(no_cache=sys.argv[1] == "off")
opts = dict(runs=int(sys.argv[2]), time_s=float(sys.argv[3]))
walls = []
for _ in range(2):
    t = time.perf_counter()
    ac.compare(["two-position", "three-position"], **opts)
    walls.append(time.perf_counter() - t)
print(json.dumps({"first_s": walls[0], "second_s": walls[1]}))
"""


def measure(mode, cache, runs, time_s):
    env = {**os.environ, "ALIGNCORE_CACHE_DIR": cache}
    out = subprocess.run([sys.executable, "-c", CHILD, mode, str(runs), str(time_s)], env=env, capture_output=True, text=True,
                         check=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    return r["first_s"] - r["second_s"], r["second_s"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--time", type=float, default=600.0)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        rows = [("off", *measure("off", cache, a.runs, a.time)), ("cold", *measure("on", cache, a.runs, a.time)),
                ("warm", *measure("on", cache, a.runs, a.time))]
    base = rows[0][1]
    print(f"compare of two schemes, {a.runs} runs x {a.time:g} s, compile time in a new process:")
    for name, compile_s, run_s in rows:
        print(f"  cache {name:<5} compile {compile_s:6.2f} s ({compile_s / base:5.2f} x off)   run {run_s:6.2f} s")


if __name__ == "__main__":
    main()
