"""Two processes x one device against one process x two devices: the cost of JAX's distributed runtime.

One study (three-position, `paper` IMU, default noise mode) runs in each layout on this machine,
alternating A B C A B C, each in fresh processes (C: two plain single-device processes side by
side, half the runs each, no runtime and not pinned to cores: what the study's own split of the
host's cores saves, see ``distributed.share_host_cores``): one warm-up study (compiles), then the timed one
(after a barrier when there are two processes). Prints the run-steps/s of each and the ratio,
and checks that the two layouts give the same final yaw sigma bit for bit. Usage::

    python benchmarks/distributed.py [--runs 3200] [--seconds 120] [--repeats 2]

RUNS must be a multiple of 800 up to 4,096: both layouts then run four equal chunks (400 runs per
device), the warm-up one of them.
"""

import argparse
import json
import os
import socket
import subprocess
import sys
import time


def worker(a):
    import jax

    jax.config.update("jax_enable_x64", True)
    from aligncore import filter as kf
    from aligncore.physics import scheme
    from aligncore.physics import sensor_errors as se
    from aligncore.studies import distributed
    from aligncore.studies import montecarlo as mc

    if a.processes > 1:
        distributed.initialize(distributed.Cluster(f"127.0.0.1:{a.port}", a.processes, a.process_id))
    elif a.devices > 1:
        jax.config.update("jax_num_cpu_devices", a.devices)
    setup = kf.make_setup(scheme.preset("three-position", a.seconds), se.preset("paper"))
    cfg = kf.RunConfig(time_s=float(a.seconds))
    ex = mc.Execution(n_devices=a.devices)
    # warm-up: one chunk of the timed study's shape (a quarter of it in both layouts), so that the timed study compiles nothing
    mc.simulate(setup, cfg, a.runs // 4, seed=1, execution=ex)
    if a.processes > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices("timed study")
    t0 = time.perf_counter()
    stats = mc.simulate(setup, cfg, a.runs, seed=0, execution=ex)
    wall = time.perf_counter() - t0
    if distributed.is_writer():
        import numpy as np

        yaw = np.std(stats.final["euler"][:, 2], ddof=1)
        print(json.dumps({"wall_s": wall, "run_steps_per_s": a.runs * cfg.n_samples / wall, "yaw_sigma_rad": float(yaw).hex()}))


def _port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def layout(processes, devices, runs, seconds):
    port = _port()
    base = [
        sys.executable,
        os.path.abspath(__file__),
        "--worker",
        "--runs",
        str(runs),
        "--seconds",
        str(seconds),
        "--processes",
        str(processes),
        "--devices",
        str(devices),
        "--port",
        str(port),
    ]
    procs = [
        subprocess.Popen(base + ["--process-id", str(p)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for p in range(processes)
    ]
    outs = [p.communicate() for p in procs]
    for p, (_, err) in zip(procs, outs):
        if p.returncode:
            raise RuntimeError(err[-2000:])
    return json.loads([line for line in outs[0][0].splitlines() if line.startswith("{")][-1])


def independent(runs, seconds):
    """Two single-device processes side by side, half the runs each, no distributed runtime and no pinning to cores."""
    base = [
        sys.executable,
        os.path.abspath(__file__),
        "--worker",
        "--runs",
        str(runs // 2),
        "--seconds",
        str(seconds),
        "--processes",
        "1",
        "--devices",
        "1",
    ]
    procs = [subprocess.Popen(base, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    walls = []
    for p in procs:
        out, err = p.communicate()
        if p.returncode:
            raise RuntimeError(err[-2000:])
        walls.append(json.loads([line for line in out.splitlines() if line.startswith("{")][-1])["wall_s"])
    return {"run_steps_per_s": runs * seconds * 100 / max(walls), "wall_s": max(walls)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3200)
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--processes", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--process-id", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--devices", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        return worker(a)
    if a.runs % 800 or not 800 <= a.runs <= 4096:
        ap.error(f"--runs: a multiple of 800 up to 4096, got {a.runs}")
    rows = {"1 process x 2 devices": [], "2 processes x 1 device": [], "2 independent halves": []}
    for _ in range(a.repeats):
        rows["1 process x 2 devices"].append(layout(1, 2, a.runs, a.seconds))
        rows["2 processes x 1 device"].append(layout(2, 1, a.runs, a.seconds))
        rows["2 independent halves"].append(independent(a.runs, a.seconds))
    print(
        f"{a.runs} three-position runs x {a.seconds:g} s, default noise mode, 4 chunks of 400 runs per device; "
        "timed study after a warm-up, A B C A B C"
    )
    best = {}
    for name, rs in rows.items():
        best[name] = max(r["run_steps_per_s"] for r in rs)
        print(f"  {name:<24} " + "  ".join(f"{r['run_steps_per_s']:.3g}" for r in rs) + f"  run-steps/s (best {best[name]:.3g})")
    a_rate, b_rate, c_rate = best.values()
    print(
        f"  ratio 2 processes / 1 process (best of each): {b_rate / a_rate:.3f}; two independent single-device processes "
        f"(half the study each, no runtime, not pinned) / 1 process: {c_rate / a_rate:.3f}"
    )
    yaws = {r["yaw_sigma_rad"] for name, rs in rows.items() if "independent" not in name for r in rs}
    print(
        f"  final yaw sigma identical in every run of both layouts: {len(yaws) == 1} "
        f"({float.fromhex(yaws.pop()) * 206264.806:.4f} arcsec)"
    )


if __name__ == "__main__":
    main()
