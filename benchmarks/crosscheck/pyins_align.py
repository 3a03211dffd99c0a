"""Fine alignment of the cross-check logs with pyins's own filter (run in the pyins virtual environment).

    /work/pyins-venv/bin/python benchmarks/crosscheck/pyins_align.py LOGS.npz [LOGS.npz ...]
        [--rates 1,2,5,10] [--cases static,...] [--measurement ned|zero] [--time-step 0.1] [--p0 exact|pyins]
        [--position-sd 0] [--phi0 0.5,0.5,1]
        [--out /work/scratch/pyins/pyins_results.json]

The filter is ``pyins.filters.run_feedback_filter`` (closed loop: its strapdown
``Integrator``, the ``InsErrorModel`` of 9 INS error states -- position, velocity, attitude --
plus the bias states of two ``inertial_sensor.EstimationModel``s) with one zero-velocity measurement per update:
``--measurement ned`` (default) pyins's stock ``measurements.NedVelocity``, whose Jacobian
``H[:, PHI] = [v_ins x]`` is its modified phi-angle model linearised at the INS velocity;
``--measurement zero`` the same linearised at the true (zero) velocity, ``H[:, PHI] = 0``
(``ZeroVelocity`` below; aligncore's H = [0 I 0]). The tuning matches aligncore's
12-state filter (``run.py`` passes the same numbers to aligncore):

=====================  =========================================  ===========================
quantity               aligncore                                  pyins
=====================  =========================================  ===========================
P0 attitude            phi E, N, U sigma 0.5, 0.5, 1 deg          level_sd 0.5, azimuth_sd 1 deg
                                                                  (roll/pitch/heading; with
                                                                  ``--p0 exact`` the phi block
                                                                  is set to diag(0.5,0.5,1) deg)
P0 velocity            0.1 m/s each axis                          velocity_sd 0.1 m/s
P0 position            (no position states: held at the site)     position_sd (default 0 m)
P0 gyro / accel bias   spec sigma 0.002 deg/h, 20 ug               EstimationModel bias_sd, same
process noise          ARW 0.0003 deg/sqrt(h), VRW 5 ug/sqrt(Hz)  EstimationModel noise, same
velocity noise R       (0.01 m/s sqrt(f / 1 Hz))^2 per update     NedVelocity sd, same
update times           t = k / f, k = 1 .. 600 f                  the same (none at t = 0)
covariance step        Phi accumulated per IMU sample             Van Loan over ``time_step``
=====================  =========================================  ===========================

Start: the attitude of the log's truth at t = 0 with the error phi0 = (0.5, 0.5, 1) deg
(E, N, U; ``C_est = exp(-[phi0 x]) C_true``, aligncore's convention), zero velocity, the
site's position. Output per log, case and rate: the final attitude error at t = 600 s,
``phi = rotvec(C_true C_est^T)`` (E, N, U, arcsec; the same formula for both filters),
the Euler error (pitch, roll, yaw, arcsec), pyins's own sigma of roll/pitch/heading, and
the final bias estimates (IMU RFU frame).

pyins's loop stops when its integrator reaches the last increment's time, so an update
due exactly there is skipped; the log is padded with one copy of its last increment
(t_N + dt) so the update at t_N = 600 s is made. Results are taken at t_N.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyins
from pyins import filters, inertial_sensor, measurements, strapdown, transform
from pyins.util import TRAJECTORY_COLS
from scipy.spatial.transform import Rotation

M = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # NED<->ENU, FRD<->RFU
DEG = np.pi / 180.0
ARCSEC = DEG / 3600.0
G0 = 9.80665

PHI0_DEG = (0.5, 0.5, 1.0)  # start error, E N U
INITIAL_ATTITUDE_SIGMA_DEG = (0.5, 0.5, 1.0)
INITIAL_VELOCITY_SIGMA_MPS = 0.1
VELOCITY_NOISE_1HZ_MPS = 0.01
from make_logs import ERRORS_EDGE as SPEC_EDGE  # same folder; the logs' error sizes
from make_logs import ERRORS_SI as SPEC_SI


def rotvec_to_dcm(rv):
    return Rotation.from_rotvec(rv).as_matrix()


def attitude_error(c_true, c_est):
    """phi (rad) with C_true C_est^T = exp([phi x]) (aligncore.physics.frames.attitude_error)."""
    return Rotation.from_matrix(c_true @ c_est.T).as_rotvec()


def euler_aligncore(c):
    pitch = np.arcsin(np.clip(c[2, 1], -1.0, 1.0))
    roll = np.arctan2(-c[2, 0], c[2, 2])
    yaw = np.arctan2(-c[0, 1], c[1, 1])
    return np.array([pitch, roll, yaw])


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def start_dcm(c_true0, phi0_deg=PHI0_DEG):
    """C_est0 = exp(-[phi0 x]) C_true0 (ENU/RFU)."""
    return rotvec_to_dcm(-np.radians(phi0_deg)) @ c_true0


def load_logs(path):
    d = np.load(path)
    meta = json.loads(str(d["meta_json"]))
    out = {}
    for case in meta["cases"]:
        out[case] = {
            "t_s": d["t_s"],
            "dtheta": d[f"{case}_dtheta_rad"],
            "dv": d[f"{case}_dv_mps"],
            "c_truth": d[f"{case}_c_n_p_truth"],
            "generator": meta.get("generator", "?"),
            "site": meta["site"],
            "fs_hz": meta["fs_hz"],
        }
    return out


def pyins_increments(t, dtheta_rfu, dv_rfu):
    """pyins Increments of a log: FRD readings with the duplicated first row and one pad row at the end."""
    dt = t[1] - t[0]
    gyro = dtheta_rfu @ M.T
    accel = dv_rfu @ M.T
    gyro = np.vstack([gyro[:1], gyro, gyro[-1:]])
    accel = np.vstack([accel[:1], accel, accel[-1:]])
    index = np.concatenate([[t[0] - dt], t, [t[-1] + dt]])
    imu = pd.DataFrame(
        np.hstack([gyro, accel]),
        index=pd.Index(index, name="time"),
        columns=["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"],
    )
    return strapdown.compute_increments_from_imu(imu, "increment")


_original_init_cov = filters._initialize_covariance


def _exact_attitude_p0(pva, pos_sd, vel_sd, level_sd, azimuth_sd, error_model, gyro_model, accel_model):
    """pyins's P0 with its attitude block replaced by diag(level, level, azimuth)^2 in phi (N, E, D)."""
    P = _original_init_cov(pva, pos_sd, vel_sd, level_sd, azimuth_sd, error_model, gyro_model, accel_model)
    phi = error_model.PHI
    P[phi, :] = 0.0
    P[:, phi] = 0.0
    P[phi, phi] = np.radians([level_sd, level_sd, azimuth_sd]) ** 2
    return P


class ZeroVelocity(measurements.NedVelocity):
    """pyins's NedVelocity of a base known to stand still, linearised at the true velocity (zero).

    pyins's InsErrorModel uses the modified phi-angle velocity error ``dV = v_est - (I - [phi x]) v``,
    so its NedVelocity Jacobian has ``H[:, PHI] = [v x]`` with ``v`` the INS velocity. On a still
    base the true velocity is known to be zero and ``H[:, PHI] = 0`` (aligncore's H = [0 I 0]);
    everything else is NedVelocity's.
    """

    def compute_matrices(self, time, pva, error_model):
        ret = super().compute_matrices(time, pva, error_model)
        if ret is None:
            return None
        z, H, R = ret
        H = H.copy()
        H[:, error_model.PHI] = 0.0  # skew of the true (zero) velocity
        return z, H, R


MEASUREMENTS = {"ned": measurements.NedVelocity, "zero": ZeroVelocity}


def initial_pva(c_est0_enu, site, t0):
    rph = transform.mat_to_rph(M @ c_est0_enu @ M)
    return pd.Series(
        np.hstack([[site["lat_deg"], site["lon_deg"], site["height_m"]], np.zeros(3), rph]), index=TRAJECTORY_COLS, name=t0
    )


def align_one(log, rate_hz, time_step=0.1, p0="exact", position_sd=0.0, phi0_deg=PHI0_DEG, measurement="ned"):
    t = log["t_s"]
    fs = log["fs_hz"]
    k = int(round(fs / rate_hz))
    assert abs(fs / rate_hz - k) < 1e-9
    dt = t[1] - t[0]
    t0 = t[0] - dt
    c_true0 = log["c_truth"][0]
    c_true_end = log["c_truth"][-1]
    c_est0 = start_dcm(c_true0, phi0_deg)
    inc = pyins_increments(t, log["dtheta"], log["dv"])
    pva0 = initial_pva(c_est0, log["site"], t0)
    gyro_model = inertial_sensor.EstimationModel(bias_sd=SPEC_SI["gyro_bias_radps"], noise=SPEC_SI["gyro_arw_radpsrs"])
    accel_model = inertial_sensor.EstimationModel(bias_sd=SPEC_SI["accel_bias_mps2"], noise=SPEC_SI["accel_vrw_mpsrs"])
    t_meas = t[k - 1 :: k]  # the log's own time stamps: t = k/f exactly as the increments' index
    sd = VELOCITY_NOISE_1HZ_MPS * np.sqrt(rate_hz)
    meas = MEASUREMENTS[measurement](pd.DataFrame(np.zeros((len(t_meas), 3)), index=t_meas, columns=["VN", "VE", "VD"]), sd)
    filters._initialize_covariance = _exact_attitude_p0 if p0 == "exact" else _original_init_cov
    try:
        tic = time.perf_counter()
        res = filters.run_feedback_filter(
            pva0,
            position_sd,
            INITIAL_VELOCITY_SIGMA_MPS,
            INITIAL_ATTITUDE_SIGMA_DEG[0],
            INITIAL_ATTITUDE_SIGMA_DEG[2],
            inc,
            gyro_model,
            accel_model,
            [meas],
            time_step=time_step,
            with_altitude=True,
        )
        wall = time.perf_counter() - tic
    finally:
        filters._initialize_covariance = _original_init_cov
    t_end = t[-1]
    n_updates = len(res.innovations[type(meas).__name__])
    pva = res.trajectory.loc[t_end]
    c_est = M @ transform.mat_from_rph(pva[["roll", "pitch", "heading"]].to_numpy(float)) @ M
    phi = attitude_error(c_true_end, c_est)
    eul = wrap(euler_aligncore(c_est) - euler_aligncore(c_true_end))
    sd_row = res.trajectory_sd.loc[t_end]
    gyro = res.gyro.loc[t_end].to_numpy(float)
    accel = res.accel.loc[t_end].to_numpy(float)
    v = pva[["VN", "VE", "VD"]].to_numpy(float)
    innov = res.innovations[type(meas).__name__].to_numpy()
    return {
        "rate_hz": rate_hz,
        "velocity_noise_mps": sd,
        "phi_enu_arcsec": (phi / ARCSEC).tolist(),
        "euler_err_arcsec": (eul / ARCSEC).tolist(),
        "sigma_pitch_roll_yaw_arcsec": [sd_row["pitch"] * 3600.0, sd_row["roll"] * 3600.0, sd_row["heading"] * 3600.0],
        "gyro_bias_rfu_dph": ((M @ gyro) / (DEG / 3600.0)).tolist(),
        "accel_bias_rfu_ug": ((M @ accel) / (1e-6 * G0)).tolist(),
        "velocity_enu_mps": (M @ v).tolist(),
        "n_updates": int(n_updates),
        "last_update_s": float(res.innovations[type(meas).__name__].index[-1]),
        "nis_mean": float(np.mean(np.sum(innov**2, axis=1))),
        "time_step_s": time_step,
        "p0": p0,
        "measurement": measurement,
        "position_sd_m": position_sd,
        "wall_s": wall,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("logs", nargs="+", help=".npz log files (make_logs.py / run.py layout)")
    p.add_argument("--rates", default="1,2,5,10")
    p.add_argument("--cases", default=None, help="comma-separated subset of the cases")
    p.add_argument("--time-step", type=float, default=0.1, help="pyins covariance propagation step, s (default 0.1)")
    p.add_argument(
        "--p0",
        default="exact",
        choices=("exact", "pyins"),
        help="attitude P0: exact diag(0.5, 0.5, 1) deg in phi (as aligncore), or pyins's own from roll/pitch/heading sigmas",
    )
    p.add_argument("--position-sd", type=float, default=0.0, help="pyins P0 of the position states, m (aligncore has none)")
    p.add_argument(
        "--phi0",
        default=",".join(f"{x:g}" for x in PHI0_DEG),
        help="start attitude error E,N,U deg (diagnostics; default 0.5,0.5,1)",
    )
    p.add_argument(
        "--measurement",
        default="ned",
        choices=tuple(MEASUREMENTS),
        help="ned: pyins's NedVelocity (H[:, PHI] = [v_ins x]); zero: the same linearised at the true zero velocity",
    )
    p.add_argument("--out", default="/work/scratch/pyins/pyins_results.json")
    args = p.parse_args(argv)
    rates = [float(r) for r in args.rates.split(",")]
    phi0 = tuple(float(x) for x in args.phi0.split(","))
    want = None if args.cases is None else set(args.cases.split(","))
    results = []
    for path in args.logs:
        for case, log in load_logs(path).items():
            if want is not None and case not in want:
                continue
            for r in rates:
                row = {
                    "log": case,
                    "file": str(path),
                    "generator": log["generator"],
                    **align_one(log, r, args.time_step, args.p0, args.position_sd, phi0, args.measurement),
                }
                results.append(row)
                e = row["phi_enu_arcsec"]
                print(
                    f"{case:>22} {log['generator']:>9} {r:5g} Hz  phi E N U {e[0]:10.4f} {e[1]:10.4f} {e[2]:10.4f} arcsec"
                    f"  sigma yaw {row['sigma_pitch_roll_yaw_arcsec'][2]:8.3f}  ({row['wall_s']:.1f} s)",
                    file=sys.stderr,
                )
    out = {
        "pyins_version": getattr(pyins, "__version__", "1.0.1"),
        "phi0_enu_deg": list(phi0),
        "tuning": {
            "initial_attitude_sigma_deg": list(INITIAL_ATTITUDE_SIGMA_DEG),
            "initial_velocity_sigma_mps": INITIAL_VELOCITY_SIGMA_MPS,
            "velocity_noise_1hz_mps": VELOCITY_NOISE_1HZ_MPS,
            "spec_edge": SPEC_EDGE,
            "time_step_s": args.time_step,
            "p0": args.p0,
            "position_sd_m": args.position_sd,
            "measurement": args.measurement,
        },
        "results": results,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
