"""Compile time of ``aligncore compare`` in a new process, without and with the persistent cache.

Each measurement is a fresh Python process that enables the cache as the CLI does
(``aligncore.io.compile_cache``), then runs the same small study three times: the first call
compiles (or reads the cache), the later two do not, so the first call's time less the faster
of the later two is the compile time (the faster one, because the machine's speed moves
between calls; with one later call a warm figure moved by +-0.5 s). Cold: an empty cache folder;
warm: the folder the cold process filled; off: no cache.
A ``jax.monitoring`` listener splits the first call's compile path into tracing (Python to
jaxpr), lowering (jaxpr to StableHLO) and XLA (compiling, or reading the cache), each the union
of its time spans (a trace nested in another counts once), and counts the programs. The
persistent cache saves only the XLA part; tracing and lowering run in every new process.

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
import jax
import aligncore as ac
import aligncore.studies.compare  # imported before the timed calls: the first call's extra time is compiling only
from aligncore.io import compile_cache
ac.enable_x64()
compile_cache.enable(no_cache=sys.argv[1] == "off")
spans, hits = [], []
jax.monitoring.register_event_time_span_listener(lambda event, start, end, **kw: spans.append((event, start, end)))
jax.monitoring.register_event_listener(lambda event, **kw: hits.append(event) if event.endswith("cache_hits") else None)
opts = dict(runs=int(sys.argv[2]), time_s=float(sys.argv[3]))
walls = []
for call in range(3):
    t = time.perf_counter()
    ac.compare(["two-position", "three-position"], **opts)
    walls.append(time.perf_counter() - t)
    if call == 0:
        first_spans, first_hits = list(spans), len(hits)
print(json.dumps({"first_s": walls[0], "second_s": min(walls[1:]), "spans": first_spans, "cache_hits": first_hits}))
"""

#: jax.monitoring's time-span events of the compile path (jax._src.dispatch).
EVENTS = {
    "trace": "/jax/core/compile/jaxpr_trace_duration",
    "lower": "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "xla": "/jax/core/compile/backend_compile_duration",
}


def union_s(spans):
    """Seconds covered by the union of ``(start, end)`` intervals."""
    total, reach = 0.0, float("-inf")
    for start, end in sorted(spans):
        if end > reach:
            total += end - max(start, reach)
            reach = end
    return total


def measure(mode, cache, runs, time_s):
    env = {**os.environ, "ALIGNCORE_CACHE_DIR": cache}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, mode, str(runs), str(time_s)], env=env, capture_output=True, text=True, check=True
    )
    r = json.loads(out.stdout.strip().splitlines()[-1])
    split = {k: union_s([(a, b) for e, a, b in r["spans"] if e == ev]) for k, ev in EVENTS.items()}
    split["all"] = union_s([(a, b) for e, a, b in r["spans"] if e in EVENTS.values()])
    split["programs"] = sum(e == EVENTS["xla"] for e, _, _ in r["spans"])
    split["cache_hits"] = r["cache_hits"]
    return r["first_s"] - r["second_s"], r["second_s"], split


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--time", type=float, default=600.0)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        rows = [
            ("off", *measure("off", cache, a.runs, a.time)),
            ("cold", *measure("on", cache, a.runs, a.time)),
            ("warm", *measure("on", cache, a.runs, a.time)),
        ]
    base = rows[0][1]
    print(f"compare of two schemes, {a.runs} runs x {a.time:g} s, compile time in a new process:")
    for name, compile_s, run_s, sp in rows:
        print(
            f"  cache {name:<5} compile {compile_s:6.2f} s ({compile_s / base:5.2f} x off)   run {run_s:6.2f} s   "
            f"compile path {sp['all']:5.2f} s: trace {sp['trace']:5.2f} lower {sp['lower']:5.2f} xla {sp['xla']:5.2f} s, "
            f"{sp['programs']} programs, {sp['cache_hits']} read from the cache"
        )


if __name__ == "__main__":
    main()
