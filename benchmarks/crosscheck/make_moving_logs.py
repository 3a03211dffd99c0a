"""Cross-check logs of a moving base made with pyins's own simulator (run in the pyins environment).

    /work/pyins-venv/bin/python benchmarks/crosscheck/make_moving_logs.py [--out tests/data/crosscheck_logs_moving.npz]
        [--csv-dir /work/scratch/pyins/moving_logs]

The logs of ``make_logs.py`` rest between rotations; these never rest. Four logs, 100 Hz,
300 s (30,000 increments over (t_{k-1}, t_k], t_k = k/100 s), each made by
``pyins.sim.generate_imu`` (python-ins 1.0.1) from an attitude and position time series and
converted to aligncore's frames exactly as ``make_logs.py`` does:

``turning``
    60.2 N, 24.9 E, 50 m. An IMU tilted by pitch 2 deg and roll -1.5 deg (aligncore's
    convention; start yaw -30 deg, i.e. pyins heading 30 deg) turns continuously about its
    own z axis (up) at +6 deg/s from t = 0: ``C_n_p(t) = Rz(yaw0) Rx(pitch) Ry(roll)
    Rz(6 deg/s * t)``, 5 turns in 300 s, no still window. The IMU point itself is still.
    Error-free.
``turning_errors``
    The same motion with Table-1-like errors by pyins's own error model, as make_logs.py's
    ``three_position`` (``inertial_sensor.EstimationModel`` -> ``Parameters.from_EstimationModel``
    (biases drawn, fixed seed) -> ``apply_imu_parameters``): gyro bias sigma 0.002 deg/h,
    ARW 0.0003 deg/sqrt(h), accelerometer bias sigma 20 ug, VRW 5 ug/sqrt(Hz).
``sway``
    34.2 N, 108.9 E, 400 m (the rotation centre, earth-fixed). The body sways sinusoidally,
    Euler angles ``mean + A sin(2 pi t / T + phase)`` in [pitch, roll, yaw] order with mean
    (0, 0, -40) deg, A (2, 3, 1) deg, T (6, 8, 10) s, phase (0, 30, 60) deg. The IMU sits at
    the lever arm ``r^b = (0, 0.5, 1.0)`` m (body x right, y forward, z up) from the centre,
    so its position is ``centre + C_n_b(t) r^b`` (ENU at the centre; pyins gets the IMU
    point's lla from ``pyins.transform.perturb_lla`` and derives velocity and acceleration
    from it; ``check_lever_arm`` compares pyins's velocity with the analytic
    ``dC_n_b/dt r^b``). Table-1-like errors as ``turning_errors`` (another seed).
``sway_centre``
    The same sway with zero lever arm (the IMU at the centre), error-free.

To keep the spline end effects of ``generate_imu`` (not-a-knot position spline, the
rotation spline's end conditions) out of the logs, each motion is simulated over
[-2 s, 302 s] and the rows of (0, 300] are kept; errors are applied to the kept rows only.

Frames (``check_frames`` here adds tilted attitudes and pyins's readings of a still tilted
IMU to ``make_logs.check_frames``): ``x_ENU = M x_NED``, ``x_RFU = M x_FRD``,
``C_enu_rfu = M C_ned_frd M`` with ``M = [[0,1,0],[1,0,0],[0,0,-1]]``; aligncore's
``C = Rz(yaw) Rx(pitch) Ry(roll)`` is pyins's ``Rz(heading) Ry(pitch) Rx(roll)`` with
pitch = pitch, roll = roll, yaw = -heading. The attitudes are given to pyins as
``mat_to_rph(M C_enu_rfu M)``; their round trip is checked to 1e-13 rad.

Output: one .npz (float64, ~5 MB) with ``meta_json`` and per case ``<case>_t_s`` (30000,),
``<case>_dtheta_rad``, ``<case>_dv_mps`` (30000, 3) (IMU frame RFU), ``<case>_c_n_p_truth``
(301, 3, 3) C_enu_rfu at t = 0, 1, ..., 300 s, ``<case>_euler_truth_rad`` (301, 3) pitch,
roll, yaw, ``<case>_v_n_truth_mps`` (301, 3) the IMU point's true ENU velocity (analytic),
``<case>_gyro_bias_radps``, ``<case>_accel_bias_mps2`` (3,) (IMU frame; zeros if error-free),
``<case>_lat_deg``, ``<case>_lon_deg``, ``<case>_height_m`` (the IMU point's site: for
``sway`` the IMU at the mean attitude, ``centre + C_n_b(mean) r^b``). README.md next to this
file describes the logs and the frames check (``tests/filter/test_crosscheck_moving.py``).
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pyins
import pyins.earth
import scipy
from pyins import inertial_sensor, sim, transform

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_logs import DEG, ERRORS_EDGE, ERRORS_SI, G0, M, euler_aligncore, ned_to_enu_dcm, to_aligncore, write_csv
from make_logs import check_frames as check_frames_static

FS_HZ = 100.0
DT_S = 0.01
DURATION_S = 300.0
N_SAMPLES = 30000
PAD_SAMPLES = 200  # 2 s simulated before t = 0 and after 300 s, then cut off

TURNING = {
    "lat_deg": 60.2,
    "lon_deg": 24.9,
    "height_m": 50.0,
    "tilt_pitch_roll_deg": [2.0, -1.5],
    "yaw0_deg": -30.0,
    "rate_dps": 6.0,
}
SWAY = {
    "lat_deg": 34.2,
    "lon_deg": 108.9,
    "height_m": 400.0,
    "order": ["pitch", "roll", "yaw"],
    "mean_deg": [0.0, 0.0, -40.0],
    "amplitude_deg": [2.0, 3.0, 1.0],
    "period_s": [6.0, 8.0, 10.0],
    "phase_deg": [0.0, 30.0, 60.0],
}
LEVER_ARM_M = [0.0, 0.5, 1.0]  # r^b, body x right, y forward, z up
SEEDS = {"turning_errors": 20240601, "sway": 20240602}

CASES = ("turning", "turning_errors", "sway", "sway_centre")
OUT = Path(__file__).resolve().parents[2] / "tests" / "data" / "crosscheck_logs_moving.npz"


# --- aligncore's Euler convention (numpy) ---------------------------------------------------------


def _rx(a):
    c, s, o, i = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([i, o, o], -1), np.stack([o, c, -s], -1), np.stack([o, s, c], -1)], -2)


def _ry(a):
    c, s, o, i = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, o, s], -1), np.stack([o, i, o], -1), np.stack([-s, o, c], -1)], -2)


def _rz(a):
    c, s, o, i = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, -s, o], -1), np.stack([s, c, o], -1), np.stack([o, o, i], -1)], -2)


def euler_to_dcm(pry):
    """C = Rz(yaw) Rx(pitch) Ry(roll) (..., 3, 3) from [pitch, roll, yaw] (..., 3) rad (aligncore.physics.frames)."""
    pry = np.asarray(pry, dtype=float)
    return _rz(pry[..., 2]) @ _rx(pry[..., 0]) @ _ry(pry[..., 1])


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def dcm_to_rph_pyins(c_enu_rfu):
    """pyins roll, pitch, heading (deg) of C_enu_rfu (..., 3, 3)."""
    return transform.mat_to_rph(M @ c_enu_rfu @ M)


# --- checks ---------------------------------------------------------------------------------------


def check_frames(lat_deg, lon_deg, height_m):
    """make_logs.check_frames plus tilted attitudes and pyins's readings of a still tilted IMU.

    Returns the residuals of (2) (a dict for meta_json); raises AssertionError. (1) For random
    [pitch, roll, yaw] (all three nonzero) aligncore's
    C = Rz(yaw) Rx(pitch) Ry(roll) equals M mat_from_rph([roll, pitch, -yaw]) M. (2) A still
    IMU at pitch 2, roll -1.5, yaw -40 deg simulated by pyins: the mean dv/dt in RFU is
    C^T (0, 0, g) (gravity direction) and the mean dtheta/dt is C^T (0, W cos L, W sin L)
    (the earth rate: north and heading), to 1e-6 m/s^2 and 1e-10 rad/s.
    """
    check_frames_static()
    rng = np.random.RandomState(1)
    for _ in range(20):
        pry = np.radians(rng.uniform([-80, -170, -179], [80, 170, 179]))
        c = euler_to_dcm(pry)
        c_py = ned_to_enu_dcm(transform.mat_from_rph(np.degrees([pry[1], pry[0], -pry[2]])))
        assert np.allclose(c, c_py, rtol=0, atol=1e-14), (pry, c, c_py)
        assert np.allclose(euler_aligncore(c), pry, rtol=0, atol=1e-12)
    pry = np.radians([2.0, -1.5, -40.0])
    c = euler_to_dcm(pry)
    t = np.arange(301) * DT_S  # 3 s; the middle second (1, 2] is free of the splines' end effects
    rph = np.tile(dcm_to_rph_pyins(c), (len(t), 1))
    _, imu = sim.generate_imu(t, np.tile([lat_deg, lon_deg, height_m], (len(t), 1)), rph, sensor_type="increment")
    w = imu[["gyro_x", "gyro_y", "gyro_z"]].to_numpy()[101:201].sum(0) @ M.T / 1.0
    f = imu[["accel_x", "accel_y", "accel_z"]].to_numpy()[101:201].sum(0) @ M.T / 1.0
    g = pyins.earth.gravity(lat_deg, height_m)
    lat = np.radians(lat_deg)
    w_ie = pyins.earth.RATE * np.array([0.0, np.cos(lat), np.sin(lat)])
    res = {
        "lat_deg": lat_deg,
        "still_tilted_imu_pitch_roll_yaw_deg": [2.0, -1.5, -40.0],
        "max_abs_f_minus_CT_g_mps2": float(np.max(np.abs(f - c.T @ [0.0, 0.0, g]))),
        "max_abs_w_minus_CT_w_ie_radps": float(np.max(np.abs(w - c.T @ w_ie))),
    }
    print(
        "check_frames at %g N: still tilted IMU, |f - C^T g| %.2e m/s^2, |w - C^T w_ie| %.2e rad/s"
        % (lat_deg, res["max_abs_f_minus_CT_g_mps2"], res["max_abs_w_minus_CT_w_ie_radps"]),
        file=sys.stderr,
    )
    # a wrong axis or sign moves f by ~g sin(2 deg) = 0.34 m/s^2 and w by ~W = 7e-5 rad/s; the
    # tolerances are the spline's round-off (pyins differentiates ECEF positions of ~6e6 m)
    assert np.allclose(f, c.T @ [0.0, 0.0, g], rtol=0, atol=1e-6), (f, c.T @ [0, 0, g])
    assert np.allclose(w, c.T @ w_ie, rtol=0, atol=1e-10), (w, c.T @ w_ie)
    return res


# --- motions --------------------------------------------------------------------------------------


def padded_times():
    """t (N + 2 PAD + 1,) from -2 s to 302 s; index PAD is t = 0 exactly."""
    t = (np.arange(N_SAMPLES + 2 * PAD_SAMPLES + 1) - PAD_SAMPLES) * DT_S
    assert t[PAD_SAMPLES] == 0.0 and t[PAD_SAMPLES + N_SAMPLES] == DURATION_S
    return t


def turning_attitude(t):
    """C_enu_rfu (n, 3, 3) and its velocity (zeros) of the turning IMU at times t."""
    p, r = np.radians(TURNING["tilt_pitch_roll_deg"])
    c0 = euler_to_dcm([p, r, np.radians(TURNING["yaw0_deg"])])
    return c0 @ _rz(np.radians(TURNING["rate_dps"]) * t)


def sway_euler(t):
    """[pitch, roll, yaw] (n, 3) rad and their rates (n, 3) rad/s of the sway at times t."""
    mean, amp = np.radians(SWAY["mean_deg"]), np.radians(SWAY["amplitude_deg"])
    w, ph = 2.0 * np.pi / np.asarray(SWAY["period_s"]), np.radians(SWAY["phase_deg"])
    arg = w * t[:, None] + ph
    return mean + amp * np.sin(arg), amp * w * np.cos(arg)


def sway_attitude(t):
    """C_enu_rfu (n, 3, 3) and dC/dt (n, 3, 3) of the sway (C = Rz(yaw) Rx(pitch) Ry(roll))."""
    e, de = sway_euler(t)
    rx, ry, rz = _rx(e[:, 0]), _ry(e[:, 1]), _rz(e[:, 2])
    kx, ky, kz = _skew([1, 0, 0]), _skew([0, 1, 0]), _skew([0, 0, 1])  # dR(a)/da = R(a) K
    c = rz @ rx @ ry
    dc = (
        de[:, 2, None, None] * (rz @ kz @ rx @ ry)
        + de[:, 0, None, None] * (rz @ rx @ kx @ ry)
        + de[:, 1, None, None] * (rz @ rx @ ry @ ky)
    )
    return c, dc


def simulate(t, c_enu_rfu, lla):
    """pyins generate_imu on the padded grid; returns the rows of [0, 300 s] (first = t 0).

    Returns (traj, imu) cut to indices PAD..PAD+N (N + 1 rows, imu's first row is the
    "before" sample that to_aligncore drops, as for generate_imu's duplicated first row).
    """
    rph = dcm_to_rph_pyins(c_enu_rfu)
    back = ned_to_enu_dcm(transform.mat_from_rph(rph))
    assert np.max(np.abs(back - c_enu_rfu)) < 1e-13  # the Euler round trip
    traj, imu = sim.generate_imu(t, lla, rph, sensor_type="increment")
    sl = slice(PAD_SAMPLES, PAD_SAMPLES + N_SAMPLES + 1)
    return traj.iloc[sl], imu.iloc[sl]


def apply_errors(imu, seed):
    """pyins's error model as make_logs.make_three_position; (imu with errors, errors dict, biases FRD)."""
    rng = np.random.RandomState(seed)
    gyro_model = inertial_sensor.EstimationModel(bias_sd=ERRORS_SI["gyro_bias_radps"], noise=ERRORS_SI["gyro_arw_radpsrs"])
    accel_model = inertial_sensor.EstimationModel(bias_sd=ERRORS_SI["accel_bias_mps2"], noise=ERRORS_SI["accel_vrw_mpsrs"])
    gyro = inertial_sensor.Parameters.from_EstimationModel(gyro_model, rng)
    accel = inertial_sensor.Parameters.from_EstimationModel(accel_model, rng)
    imu_err = inertial_sensor.apply_imu_parameters(imu, "increment", gyro, accel)
    errors = {"seed": seed, "gyro_bias_frd_radps": gyro.bias.tolist(), "accel_bias_frd_mps2": accel.bias.tolist()}
    return imu_err, errors, (gyro.bias, accel.bias)


def make_case(case):
    """(traj, imu, v_enu_truth (N+1, 3), site dict, description, extra meta, biases FRD or None)."""
    t = padded_times()
    n = len(t)
    if case.startswith("turning"):
        s = TURNING
        lla = np.tile([s["lat_deg"], s["lon_deg"], s["height_m"]], (n, 1))
        traj, imu = simulate(t, turning_attitude(t), lla)
        v = np.zeros((N_SAMPLES + 1, 3))
        site = {"lat_deg": s["lat_deg"], "lon_deg": s["lon_deg"], "height_m": s["height_m"]}
        desc = (
            "pyins.sim.generate_imu: IMU tilted pitch %g, roll %g deg (yaw0 %g deg) turning about its own z (up) "
            "axis at +%g deg/s from t = 0" % (*s["tilt_pitch_roll_deg"], s["yaw0_deg"], s["rate_dps"])
        )
        extra = {"motion": s}
    else:
        s = SWAY
        lever = np.asarray(LEVER_ARM_M if case == "sway" else [0.0, 0.0, 0.0])
        c, dc = sway_attitude(t)
        centre = np.array([s["lat_deg"], s["lon_deg"], s["height_m"]])
        lla = transform.perturb_lla(np.tile(centre, (n, 1)), (c @ lever) @ M.T)  # ENU offset -> NED
        traj, imu = simulate(t, c, lla)
        v = (dc @ lever)[PAD_SAMPLES : PAD_SAMPLES + N_SAMPLES + 1]
        c_mean = euler_to_dcm(np.radians(s["mean_deg"]))
        site_lla = transform.perturb_lla(centre, M @ (c_mean @ lever))
        site = {"lat_deg": float(site_lla[0]), "lon_deg": float(site_lla[1]), "height_m": float(site_lla[2])}
        v_pyins = traj[["VN", "VE", "VD"]].to_numpy() @ M.T
        extra = {
            "motion": s,
            "lever_arm_m": lever.tolist(),
            "rotation_centre": {"lat_deg": s["lat_deg"], "lon_deg": s["lon_deg"], "height_m": s["height_m"]},
            "check_lever_arm": {
                "max_abs_v_truth_mps": float(np.max(np.abs(v))),
                "max_abs_pyins_velocity_minus_analytic_mps": float(np.max(np.abs(v_pyins - v))),
                "what": "pyins's trajectory velocity (its spline derivative of the IMU point's lla) "
                "against the analytic dC_n_b/dt r^b, all samples in [0, 300] s",
            },
        }
        assert np.max(np.abs(v_pyins - v)) < 1e-6 * max(1.0, np.max(np.abs(v))), extra["check_lever_arm"]
        desc = (
            "pyins.sim.generate_imu: sway about an earth-fixed centre, [pitch, roll, yaw] = (0, 0, -40) deg "
            "+ (2, 3, 1) deg sin(2 pi t / (6, 8, 10) s + (0, 30, 60) deg); IMU at lever arm %s m" % lever.tolist()
        )
    bias = None
    if case in SEEDS:
        imu, errors, bias = apply_errors(imu, SEEDS[case])
        extra.update(errors)
        desc += "; errors by pyins.inertial_sensor (biases drawn, seed %d)" % SEEDS[case]
    else:
        desc += "; error-free"
    return traj, imu, v, site, desc, extra, bias


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(OUT))
    p.add_argument("--csv-dir", default=None, help="also write <case>.csv there")
    args = p.parse_args(argv)
    frames_checks = [check_frames(s["lat_deg"], s["lon_deg"], s["height_m"]) for s in (TURNING, SWAY)]

    step = int(round(FS_HZ))
    arrays = {}
    meta = {
        "generator": "pyins (benchmarks/crosscheck/make_moving_logs.py)",
        "pyins_version": getattr(pyins, "__version__", "1.0.1"),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "fs_hz": FS_HZ,
        "n_samples": N_SAMPLES,
        "duration_s": DURATION_S,
        "frames": "ENU navigation, IMU x right / y forward / z up; C_n_p = Rz(yaw) Rx(pitch) Ry(roll); "
        "from pyins NED/FRD by M = [[0,1,0],[1,0,0],[0,0,-1]] (pitch = pitch, roll = roll, yaw = -heading)",
        "increments": "raw integrals over (t_{k-1}, t_k], t_k = k/100 s, k = 1..30000; simulated over [-2, 302] s "
        "and cut to (0, 300] s (no spline end effects)",
        "truth": "<case>_c_n_p_truth: C_enu_rfu at t = 0, 1, ..., 300 s (301 rows, from pyins's trajectory); "
        "<case>_v_n_truth_mps: the IMU point's ENU velocity, analytic (dC_n_b/dt r^b), same times",
        "site": "<case>_lat_deg/_lon_deg/_height_m: the IMU point (sway: at the mean attitude)",
        "pyins_earth_rate_radps": float(pyins.earth.RATE),
        "errors_edge": ERRORS_EDGE,
        "errors_si": ERRORS_SI,
        "check_frames": {
            "euler_round_trip_max_abs_dcm_below": 1e-13,
            "random_attitudes_max_abs_dcm_below": 1e-14,
            "still_tilted_imu": frames_checks,
            "what": "asserted by make_moving_logs.check_frames (make_logs.check_frames included)",
        },
        "cases": {},
    }
    for case in CASES:
        traj, imu, v, site, desc, extra, bias = make_case(case)
        t, dth, dv, c = to_aligncore(traj, imu)
        assert len(t) == N_SAMPLES and np.allclose(t, np.arange(1, N_SAMPLES + 1) * DT_S, rtol=0, atol=1e-9)
        t = np.arange(1, N_SAMPLES + 1) * DT_S
        c_1hz, v_1hz = c[::step], v[::step]
        assert c_1hz.shape[0] == v_1hz.shape[0] == int(DURATION_S) + 1
        gb = np.zeros(3) if bias is None else M @ bias[0]
        ab = np.zeros(3) if bias is None else M @ bias[1]
        arrays[f"{case}_t_s"] = t
        arrays[f"{case}_dtheta_rad"] = np.ascontiguousarray(dth, dtype=np.float64)
        arrays[f"{case}_dv_mps"] = np.ascontiguousarray(dv, dtype=np.float64)
        arrays[f"{case}_c_n_p_truth"] = np.ascontiguousarray(c_1hz, dtype=np.float64)
        arrays[f"{case}_euler_truth_rad"] = euler_aligncore(c_1hz)
        arrays[f"{case}_v_n_truth_mps"] = np.ascontiguousarray(v_1hz, dtype=np.float64)
        arrays[f"{case}_gyro_bias_radps"] = gb
        arrays[f"{case}_accel_bias_mps2"] = ab
        for k in ("lat_deg", "lon_deg", "height_m"):
            arrays[f"{case}_{k}"] = np.float64(site[k])
        meta["cases"][case] = {
            "description": desc,
            "site": site,
            "error_free": bias is None,
            **extra,
            "pyins_gravity_mps2": float(pyins.earth.gravity(site["lat_deg"], site["height_m"])),
            "gyro_bias_rfu_dph": (gb / (DEG / 3600.0)).tolist(),
            "accel_bias_rfu_ug": (ab / (1e-6 * G0)).tolist(),
            "final_euler_truth_deg": np.degrees(arrays[f"{case}_euler_truth_rad"][-1]).tolist(),
        }
        if args.csv_dir:
            Path(args.csv_dir).mkdir(parents=True, exist_ok=True)
            write_csv(Path(args.csv_dir) / f"{case}.csv", t, dth, dv)
        print(f"{case}: {desc}; site {site}; max |v| {np.max(np.abs(v)):.4f} m/s", file=sys.stderr)
    arrays["meta_json"] = np.array(json.dumps(meta))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **arrays)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): {', '.join(CASES)}")


if __name__ == "__main__":
    main()
