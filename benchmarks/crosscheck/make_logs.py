"""Cross-check logs made with pyins's own simulator (run in the pyins virtual environment).

    /work/pyins-venv/bin/python benchmarks/crosscheck/make_logs.py [--out-dir tests/data]
        [--csv-dir /work/scratch/pyins/logs]

Three logs at 34.2 N, 108.9 E, 400 m, 100 Hz, 600 s (60,000 increments), all made by pyins
(python-ins 1.0.1) and converted to aligncore's frames:

``static``
    ``pyins.sim.generate_imu`` of a still IMU, error-free.
``two_position``
    ``pyins.sim.Turntable``: rest 295 s, +180 deg about the inner (IMU z, down) axis in 10 s
    (0.1 s rest, 25 deg/s^2 to 20 deg/s, cruise, 25 deg/s^2 down, 0.1 s rest), rest 295 s;
    error-free.
``three_position``
    Turntable: rest 145 s, +180 deg, rest 290 s, -180 deg, rest 145 s (the paper's
    three-position scheme), with Table-1-like errors applied by pyins's own error model
    (``inertial_sensor.EstimationModel`` -> ``Parameters.from_EstimationModel`` (biases drawn
    with a fixed seed) -> ``apply_imu_parameters``): gyro bias sigma 0.002 deg/h, ARW
    0.0003 deg/sqrt(h), accelerometer bias sigma 20 ug, VRW 5 ug/sqrt(Hz).

The table stands level with the IMU's forward axis at heading 30 deg (pyins heading; in
aligncore's convention yaw = -30 deg).

Frames: pyins uses NED and a forward-right-down body; aligncore ENU and a right-forward-up
IMU frame. One proper rotation ``M = [[0,1,0],[1,0,0],[0,0,-1]]`` (det +1, M = M^T = M^-1)
maps both, so ``x_RFU = M x_FRD``, ``x_ENU = M x_NED``, ``C_enu_rfu = M C_ned_frd M``, and
increments (vectors) map as ``dtheta_RFU = M dtheta_FRD``. ``check_frames`` below verifies
it (heading = -yaw, forward axis, gravity direction).

pyins's ``generate_imu(..., 'increment')`` returns raw integrals over (t_{k-1}, t_k] with
the first row duplicated (its convention for the strapdown's "before" sample); the logs
keep rows 1..N, the intervals (0, 0.01], ..., (599.99, 600].

Output (two .npz files, float64; ``FILES``): see ``README.md`` next to this file for the keys. With
``--csv-dir`` each log is also written as an aligncore CSV (``t,dtheta_x..z,dv_x..z``, repr
floats); ``run.py --write-csv DIR`` re-makes the same CSVs from the .npz files without pyins.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pyins
import pyins.earth
from pyins import inertial_sensor, sim, transform

LAT_DEG, LON_DEG, ALT_M = 34.2, 108.9, 400.0
FS_HZ = 100.0
DT_S = 0.01
N_SAMPLES = 60000
HEADING0_DEG = 30.0  # pyins heading of the IMU forward axis at the start
SEED = 20240519

# Table-1-like errors, edge units (as aligncore's make_spec keys) and SI (the factors of aligncore.units).
DEG = np.pi / 180.0
G0 = 9.80665
ERRORS_EDGE = {"gyro_bias_dph": 0.002, "gyro_arw_dpsh": 0.0003, "accel_bias_ug": 20.0, "accel_vrw_ug_rthz": 5.0}
ERRORS_SI = {
    "gyro_bias_radps": ERRORS_EDGE["gyro_bias_dph"] * DEG / 3600.0,
    "gyro_arw_radpsrs": ERRORS_EDGE["gyro_arw_dpsh"] * DEG / 60.0,
    "accel_bias_mps2": ERRORS_EDGE["accel_bias_ug"] * 1e-6 * G0,
    "accel_vrw_mpsrs": ERRORS_EDGE["accel_vrw_ug_rthz"] * 1e-6 * G0,
}

M = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # NED<->ENU and FRD<->RFU

CASES = ("static", "two_position", "three_position")
# fixture file (under tests/data) -> the cases it holds (each file stays below 3 MB)
FILES = {"crosscheck_logs_errorfree.npz": ("static", "two_position"), "crosscheck_logs_errors.npz": ("three_position",)}


def ned_to_enu_dcm(c_ned_frd):
    """C_enu_rfu (..., 3, 3) of C_ned_frd."""
    return M @ c_ned_frd @ M


def euler_aligncore(c_n_p):
    """[pitch, roll, yaw] (rad) with C = Rz(yaw) Rx(pitch) Ry(roll) (aligncore.physics.frames.dcm_to_euler)."""
    pitch = np.arcsin(np.clip(c_n_p[..., 2, 1], -1.0, 1.0))
    roll = np.arctan2(-c_n_p[..., 2, 0], c_n_p[..., 2, 2])
    yaw = np.arctan2(-c_n_p[..., 0, 1], c_n_p[..., 1, 1])
    return np.stack([pitch, roll, yaw], -1)


def check_frames():
    """Assert the NED/FRD -> ENU/RFU mapping on known attitudes (raises AssertionError)."""
    assert abs(np.linalg.det(M) - 1.0) < 1e-15
    for heading in (0.0, 30.0, -120.0):
        c = ned_to_enu_dcm(transform.mat_from_rph([0.0, 0.0, heading]))
        # forward axis (RFU y) points at compass heading `heading`: ENU (sin h, cos h, 0)
        h = np.radians(heading)
        assert np.allclose(c @ [0, 1, 0], [np.sin(h), np.cos(h), 0.0], atol=1e-15)
        assert np.isclose(euler_aligncore(c)[2], -h)  # yaw = -heading
    # pitch up 10 deg (nose up) -> aligncore pitch +10 deg; roll right wing down 5 deg -> aligncore roll +5 deg
    e = euler_aligncore(ned_to_enu_dcm(transform.mat_from_rph([5.0, 10.0, 0.0])))
    assert np.allclose(np.degrees(e), [10.0, 5.0, 0.0], atol=1e-12), np.degrees(e)


def times():
    t = np.arange(N_SAMPLES + 1) * DT_S
    assert t[-1] == 600.0
    return t


def make_static():
    t = times()
    n = len(t)
    traj, imu = sim.generate_imu(
        t,
        np.tile([LAT_DEG, LON_DEG, ALT_M], (n, 1)),
        np.tile([0.0, 0.0, HEADING0_DEG], (n, 1)),
        np.zeros((n, 3)),
        sensor_type="increment",
    )
    return traj, imu, "pyins.sim.generate_imu, still IMU at heading 30 deg"


def _turntable(steps):
    tt = sim.Turntable([LAT_DEG, LON_DEG, ALT_M], table_rph=[0.0, 0.0, HEADING0_DEG])
    for s in steps:
        if s[0] == "rest":
            tt.rest(s[1])
        else:
            tt.rotate("inner", s[1], angular_rate=20.0, angular_acceleration=25.0)
    # Turntable samples arange(0, total, dt): pad the last rest by half a sample so that the
    # grid ends at exactly 600 s (the pad itself is never sampled).
    tt.rest(0.5 * DT_S)
    traj, imu, labels = tt.generate_imu(DT_S, sensor_type="increment")
    assert len(imu) == N_SAMPLES + 1, len(imu)
    assert np.allclose(np.asarray(imu.index), times(), rtol=0, atol=1e-9)
    return traj, imu


def make_two_position():
    traj, imu = _turntable([("rest", 295.0), ("rotate", 180.0), ("rest", 295.0)])
    return traj, imu, "pyins.sim.Turntable: rest 295 s, +180 deg inner (z down) axis in 10 s (20 deg/s, 25 deg/s^2), rest 295 s"


def make_three_position():
    traj, imu = _turntable([("rest", 145.0), ("rotate", 180.0), ("rest", 290.0), ("rotate", -180.0), ("rest", 145.0)])
    rng = np.random.RandomState(SEED)
    gyro_model = inertial_sensor.EstimationModel(bias_sd=ERRORS_SI["gyro_bias_radps"], noise=ERRORS_SI["gyro_arw_radpsrs"])
    accel_model = inertial_sensor.EstimationModel(bias_sd=ERRORS_SI["accel_bias_mps2"], noise=ERRORS_SI["accel_vrw_mpsrs"])
    gyro = inertial_sensor.Parameters.from_EstimationModel(gyro_model, rng)
    accel = inertial_sensor.Parameters.from_EstimationModel(accel_model, rng)
    imu_err = inertial_sensor.apply_imu_parameters(imu, "increment", gyro, accel)
    errors = {"gyro_bias_frd_radps": gyro.bias.tolist(), "accel_bias_frd_mps2": accel.bias.tolist()}
    return (
        traj,
        imu_err,
        (
            "pyins.sim.Turntable: rest 145 s, +180 deg inner axis (10 s), rest 290 s, -180 deg (10 s), rest 145 s; "
            "errors by pyins.inertial_sensor (biases drawn, seed %d)" % SEED
        ),
        errors,
        (gyro.bias, accel.bias),
    )


def to_aligncore(traj, imu):
    """(t_s (N,), dtheta (N, 3), dv (N, 3) RFU; C_enu_rfu at every sample 0..N (N+1, 3, 3))."""
    gyro = imu[["gyro_x", "gyro_y", "gyro_z"]].to_numpy()[1:]
    accel = imu[["accel_x", "accel_y", "accel_z"]].to_numpy()[1:]
    t = np.asarray(imu.index, dtype=float)[1:]
    c = ned_to_enu_dcm(transform.mat_from_rph(traj[["roll", "pitch", "heading"]].to_numpy()))
    return t, gyro @ M.T, accel @ M.T, c


def write_csv(path, t, dtheta, dv):
    """aligncore IMU log CSV, every value as Python repr (round-trips float64 exactly)."""
    lines = [
        "# aligncore IMU log: t [s], dtheta [rad], dv [m/s] over (t_prev, t], IMU frame x right y forward z up",
        "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z",
    ]
    for row in np.column_stack([t, dtheta, dv]).tolist():
        lines.append(",".join(repr(v) for v in row))
    Path(path).write_text("\n".join(lines) + "\n")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out-dir", default=str(Path(__file__).resolve().parents[2] / "tests" / "data"))
    p.add_argument("--csv-dir", default=None, help="also write <case>.csv there")
    args = p.parse_args(argv)
    check_frames()

    arrays = {}
    meta = {
        "generator": "pyins",
        "pyins_version": getattr(pyins, "__version__", "1.0.1"),
        "numpy": np.__version__,
        "site": {"lat_deg": LAT_DEG, "lon_deg": LON_DEG, "height_m": ALT_M},
        "fs_hz": FS_HZ,
        "n_samples": N_SAMPLES,
        "frames": "ENU navigation, IMU x right / y forward / z up; C_n_p = Rz(yaw) Rx(pitch) Ry(roll); "
        "from pyins NED/FRD by M = [[0,1,0],[1,0,0],[0,0,-1]]",
        "increments": "raw integrals over (t_{k-1}, t_k], t_k = k/100 s, k = 1..60000",
        "truth": "<case>_c_n_p_truth: C_enu_rfu at t = 0, 1, ..., 600 s (601 rows, from pyins's trajectory)",
        "heading0_deg_pyins": HEADING0_DEG,
        "seed": SEED,
        "pyins_gravity_mps2": float(pyins.earth.gravity(LAT_DEG, ALT_M)),
        "pyins_earth_rate_radps": float(pyins.earth.RATE),
        "cases": {},
    }
    t_ref = None
    for case in CASES:
        errors, bias = {}, None
        if case == "static":
            traj, imu, desc = make_static()
        elif case == "two_position":
            traj, imu, desc = make_two_position()
        else:
            traj, imu, desc, errors, bias = make_three_position()
        t, dth, dv, c = to_aligncore(traj, imu)
        if t_ref is None:
            t_ref = t
        assert np.array_equal(t, t_ref)
        c_1hz = c[:: int(round(FS_HZ))]
        assert c_1hz.shape[0] == 601
        arrays[f"{case}_dtheta_rad"] = np.ascontiguousarray(dth, dtype=np.float64)
        arrays[f"{case}_dv_mps"] = np.ascontiguousarray(dv, dtype=np.float64)
        arrays[f"{case}_c_n_p_truth"] = np.ascontiguousarray(c_1hz, dtype=np.float64)
        arrays[f"{case}_euler_truth_rad"] = euler_aligncore(c_1hz)
        gb = np.zeros(3) if bias is None else M @ bias[0]
        ab = np.zeros(3) if bias is None else M @ bias[1]
        arrays[f"{case}_gyro_bias_radps"] = gb
        arrays[f"{case}_accel_bias_mps2"] = ab
        meta["cases"][case] = {
            "description": desc,
            "errors_edge": ERRORS_EDGE if bias is not None else {},
            "errors_si": ERRORS_SI if bias is not None else {},
            **errors,
            "gyro_bias_rfu_dph": (gb / (DEG / 3600.0)).tolist(),
            "accel_bias_rfu_ug": (ab / (1e-6 * G0)).tolist(),
            "final_euler_truth_deg": np.degrees(arrays[f"{case}_euler_truth_rad"][-1]).tolist(),
        }
        if args.csv_dir:
            Path(args.csv_dir).mkdir(parents=True, exist_ok=True)
            write_csv(Path(args.csv_dir) / f"{case}.csv", t, dth, dv)
        print(f"{case}: {desc}; final pitch/roll/yaw {np.degrees(arrays[f'{case}_euler_truth_rad'][-1])} deg", file=sys.stderr)
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, cases in FILES.items():
        part = {k: v for k, v in arrays.items() if any(k.startswith(c + "_") for c in cases)}
        part["t_s"] = t_ref
        part["meta_json"] = np.array(json.dumps({**meta, "cases": {c: meta["cases"][c] for c in cases}}))
        np.savez_compressed(out_dir / name, **part)
        print(f"wrote {out_dir / name} ({(out_dir / name).stat().st_size / 1e6:.2f} MB): {', '.join(cases)}")


if __name__ == "__main__":
    main()
