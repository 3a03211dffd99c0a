"""Time and memory of ``characterize`` on a 10-hour log at 200 Hz (7.2 M rows), against allantools in the same run.

    .venv/bin/python benchmarks/characterize_10h.py [--hours 10] [--rate 200] [--csv-rows 360000] [--out docs/characterize_10h.md]

Stages, each timed (wall) with its extra peak memory (tracemalloc: NumPy's buffers above what was
held before the stage):

1. the log: aligncore's truth for a static paper-grade unit (per-sample noise), 7.2 M rows in memory;
2. ``ac.characterize`` of that :class:`~aligncore.io.logs.ImuLog`: still-base and static checks, the
   overlapping Allan variance of six axes at 20 octave taus, the fits and their intervals;
3. the baseline: allantools' ``oadev`` of the same six axes at the same taus (skipped without it),
   and the ratio of stage 2's Allan variance part to it;
4. reading a CSV: ``read_imu_csv`` of a ``--csv-rows`` file (default 360 000 rows, 30 minutes):
   its time per row times 7.2 M is the estimate for the whole file. A 7.2 M-row CSV (about 1 GB of
   text) is not written here: the shared 2-core machine cannot spare the minutes and the memory of
   parsing 50 M fields as text, so the estimate says so.
"""

import argparse
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import aligncore as ac

ac.enable_x64()

import jax
import numpy as np

from aligncore import filter as kf
from aligncore.studies import allan
from aligncore.studies import characterize as ch


def staged(fn):
    """(result, wall s, extra peak MB) of ``fn()``."""
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    t0 = time.perf_counter()
    out = fn()
    wall = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return out, wall, (peak - base) / 2**20


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hours", type=float, default=10.0)
    p.add_argument("--rate", type=float, default=200.0)
    p.add_argument("--csv-rows", type=int, default=360000)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    time_s = a.hours * 3600.0
    spec = ac.make_spec(
        gyro_arw_dpsh=0.001,
        gyro_markov_dph=0.01,
        gyro_markov_tau_s=300.0,
        accel_vrw_ug_rthz=20.0,
        gyro_bias_dph=0.01,
        accel_bias_ug=50.0,
    )
    setup = ac.make_setup(ac.load_scheme("static", time_s), spec)
    cfg = ac.RunConfig(time_s=time_s, fs_hz=a.rate, noise="per-sample")
    dt = 1.0 / a.rate

    def simulate():
        d, v = kf.measurements(setup, jax.random.PRNGKey(0), cfg)
        return np.asarray(d), np.asarray(v)

    (d, v), t_sim, _ = staged(simulate)
    n = d.shape[0]
    log = ac.ImuLog(np.arange(1, n + 1) * dt, d, v, None, dt, 0.0)
    res, t_char, m_char = staged(lambda: ch.characterize(log))
    ms = allan.octave_factors(n)
    both = np.concatenate([d, v], axis=1)
    _, t_avar, m_avar = staged(lambda: allan.overlapping_avar(both, dt, ms))
    rows = [
        f"| simulate the log (aligncore's truth, JAX) | {t_sim:.1f} s | - |",
        f"| `ac.characterize(log)` (checks, 6 axes, {len(ms)} taus, fits and intervals) | {t_char:.1f} s | {m_char:.0f} MB |",
        f"| of which the Allan variance alone (`allan.overlapping_avar`, 6 axes) | {t_avar:.1f} s | {m_avar:.0f} MB |",
    ]
    try:
        import allantools
    except ImportError:
        rows.append("| allantools `oadev`, 6 axes (baseline) | not installed | - |")
    else:

        def theirs():
            for j in range(6):
                allantools.oadev(both[:, j] / dt, rate=a.rate, data_type="freq", taus=ms * dt)

        _, t_at, m_at = staged(theirs)
        rows.append(f"| allantools `oadev`, 6 axes (baseline) | {t_at:.1f} s | {m_at:.0f} MB |")
        rows.append(f"| ratio: our Allan variance / allantools | {t_avar / t_at:.2f} | {m_avar / max(m_at, 1e-9):.2f} |")
    with tempfile.TemporaryDirectory() as tmp:
        k = min(a.csv_rows, n)
        path = Path(tmp) / "part.csv"
        ac.write_imu_csv(path, log.t_s[:k], d[:k], v[:k])
        size = path.stat().st_size
        _, t_read, m_read = staged(lambda: ac.read_imu_csv(path))
    rows.append(f"| `read_imu_csv` of {k} rows ({size / 2**20:.0f} MB of CSV) | {t_read:.1f} s | {m_read:.0f} MB |")
    rows.append(f"| estimate for the {n} rows' CSV (x {n / k:.0f}, not run) | {t_read * n / k:.0f} s | {m_read * n / k:.0f} MB |")
    text = (
        "\n".join(
            [
                f"`ac.characterize` of a {a.hours:g}-hour log at {a.rate:g} Hz ({n} rows); wall time and extra peak "
                "memory (tracemalloc) per stage",
                "",
                "| stage | time | memory |",
                "|---|---|---|",
                *rows,
                "",
                f"`python benchmarks/characterize_10h.py --hours {a.hours:g} --rate {a.rate:g} --csv-rows {a.csv_rows}`"
                " on the shared 2-core machine",
            ]
        )
        + "\n"
    )
    print(text)
    notes = [
        f"{ax}: white {res.summary['axes'][ax]['terms']['white']['value']:.4g} "
        f"{res.summary['axes'][ax]['terms']['white']['unit']}"
        for ax in ch.AXES[:1] + ch.AXES[3:4]
    ]
    print("; ".join(notes))
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
