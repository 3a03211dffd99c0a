"""How far the fine filter's answer moves with its start error: the figures behind ``kf.recorded.START_TOLERANCE_DEG``.

    .venv/bin/python benchmarks/start_linearity.py [--time 300]

One simulated log per scheme (the paper's IMU, per-sample noise, body pitch 1, roll -2, yaw 40 deg,
``PRNGKey(7)``), aligned in one pass (``kf.align_increments``, 13-state, 10 Hz, default P0) from the
truth rotated by a start error of e deg about E, about U, and about (1, -1, 1). Printed: the final
attitude's change from the 0.001 deg start's, over the final sigma, per axis (the largest of the
three directions). A pass is final (``kf.align_recorded``) once the start its result implies is within
``kf.recorded.START_TOLERANCE_DEG`` of its own.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import aligncore as ac

ac.enable_x64()

import jax
import jax.numpy as jnp
import numpy as np

from aligncore import filter as kf
from aligncore.physics import frames, signals

STARTS_DEG = (0.01, 0.05, 0.1, 0.2, 0.5, 1.0)
DIRECTIONS = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, -1.0, 1.0))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--time", type=float, default=300.0)
    args = p.parse_args()
    rows = ["| scheme | start error (deg) | max change / sigma E, N, U |", "|---|---|---|"]
    for scheme in ("three-position", "rotation"):
        setup = ac.make_setup(
            ac.load_scheme(scheme, args.time), ac.load_imu("paper"), body_euler_rad=np.radians([1.0, -2.0, 40.0])
        )
        cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed"), time_s=args.time, noise="per-sample")
        dth, dv = kf.measurements(setup, jax.random.PRNGKey(7), cfg)
        c0 = signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, 0.0)

        def final(e_deg, d):
            start = frames.apply_attitude_error(c0, jnp.radians(e_deg * jnp.asarray(d)))
            res = kf.align_increments(dth, dv, start, setup.truth.site, setup.tuning, cfg)
            return np.asarray(res.c_n_p[-1]), np.asarray(res.sigma[-1, :3])

        ref, sig = final(0.001, DIRECTIONS[2])
        for e in STARTS_DEG:
            worst = np.max(
                [
                    np.abs(np.asarray(frames.attitude_error(jnp.asarray(ref), jnp.asarray(final(e, d)[0])))) / sig
                    for d in DIRECTIONS
                ],
                0,
            )
            rows.append(f"| {scheme} | {e:g} | {', '.join(f'{x:.4f}' for x in worst)} |")
    print(f"{args.time:g} s logs, 13-state, 10 Hz, one pass; START_TOLERANCE_DEG = {kf.recorded.START_TOLERANCE_DEG:g}\n")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
