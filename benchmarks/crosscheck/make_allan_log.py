"""A static log with known noise made by pyins, for the Allan-deviation cross-check (run in the pyins environment).

    /work/pyins-venv/bin/python benchmarks/crosscheck/make_allan_log.py [--out tests/data/crosscheck_allan_static.npz]

``pyins.sim.generate_imu`` of a still IMU (34.2 N, 108.9 E, 400 m, heading 30 deg), 5 Hz for 4000 s
(20 000 increments), with noise applied by pyins's own error model
(``inertial_sensor.Parameters(noise=..., bias_walk=...).apply``, fixed seed): white noise (ARW, VRW)
and a bias random walk (a rate random walk, Allan variance ``K^2 tau / 3``), per axis:

=====================  ==========================  =================================
term                   gyro                        accelerometer
=====================  ==========================  =================================
white noise            2e-5 rad/sqrt(s)            1e-3 (m/s)/sqrt(s)
bias walk (RRW)        1.7e-6 rad/s/sqrt(s)        8.7e-5 (m/s^2)/sqrt(s)
=====================  ==========================  =================================

The walk crosses the white noise near tau = sqrt(3) N / K = 20 s, inside the taus up to 400 s.
Frames as make_logs.py (``M`` maps FRD to RFU); pyins's duplicated first row is dropped. The file
(.npz, float64, about 1 MB): ``dtheta_rad`` (N, 3), ``dv_mps`` (N, 3), ``dt_s``, the true terms
``gyro_white``, ``gyro_walk``, ``accel_white``, ``accel_walk`` and ``made_by``.
tests/studies/test_characterize_pyins.py fits it (no pyins needed there).
"""

import argparse
from pathlib import Path

import numpy as np
from make_logs import ALT_M, HEADING0_DEG, LAT_DEG, LON_DEG, M
from pyins import inertial_sensor, sim

DT_S = 0.2
N = 20000
SEED = 20261223
TERMS = {"gyro_white": 2e-5, "gyro_walk": 1.7e-6, "accel_white": 1e-3, "accel_walk": 8.7e-5}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(Path(__file__).resolve().parents[2] / "tests" / "data" / "crosscheck_allan_static.npz"))
    a = p.parse_args(argv)
    t = np.arange(N + 1) * DT_S
    n = len(t)
    _, imu = sim.generate_imu(
        t,
        np.tile([LAT_DEG, LON_DEG, ALT_M], (n, 1)),
        np.tile([0.0, 0.0, HEADING0_DEG], (n, 1)),
        np.zeros((n, 3)),
        sensor_type="increment",
    )
    rng = np.random.RandomState(SEED)
    gyro = inertial_sensor.Parameters(noise=TERMS["gyro_white"], bias_walk=TERMS["gyro_walk"], rng=rng)
    accel = inertial_sensor.Parameters(noise=TERMS["accel_white"], bias_walk=TERMS["accel_walk"], rng=rng)
    err = inertial_sensor.apply_imu_parameters(imu, "increment", gyro, accel)
    g = np.asarray(err[sim.GYRO_COLS])[1:] @ M.T
    v = np.asarray(err[sim.ACCEL_COLS])[1:] @ M.T
    np.savez_compressed(
        a.out,
        dtheta_rad=g,
        dv_mps=v,
        dt_s=DT_S,
        made_by=f"pyins (python-ins 1.0.1) sim.generate_imu + inertial_sensor.Parameters(noise, bias_walk), seed {SEED}",
        **TERMS,
    )
    print(f"wrote {a.out}: {g.shape[0]} increments at {DT_S:g} s")


if __name__ == "__main__":
    main()
