"""aligncore's strapdown on pyins's moving-base logs: the frames and the lever arm (no pyins needed).

    .venv/bin/python -m pytest -q tests/filter/test_crosscheck_moving.py

Reads ``tests/data/crosscheck_logs_moving.npz`` (made by pyins,
``benchmarks/crosscheck/make_moving_logs.py``): ``turning`` (a tilted IMU turning about its own
z axis at 6 deg/s, 60.2 N), ``sway`` (a still base swaying in pitch, roll and yaw with the IMU at
a lever arm of (0, 0.5, 1) m, 34.2 N) and their variants. Each log is integrated by aligncore's
own strapdown (``strapdown.init``/``step``, position held at the log's site, one jitted
``lax.scan`` over the 30,000 samples: 2 s to compile, 0.1 s a log), started at the stored truth
attitude and velocity at t = 0, and compared with the stored truth at every second. The
strapdown only follows the truth if the logs are in aligncore's frames (ENU, IMU
right-forward-up, increments over (t_{k-1}, t_k]) and if pyins's readings hold the lever arm's
acceleration; the negative controls below show the error a wrong frame makes.

Error-free logs must stay within 0.001" of the truth attitude over 300 s and within 2e-6 m/s of
the truth velocity. The velocity is compared after removing the known drift of the two gravity
models: pyins's normal gravity is dg = 0.57 ug above aligncore's at 34.2 N (benchmarks/crosscheck/README.md), so the
up velocity drifts by dg t (1.7 mm/s at 300 s) and, through the Coriolis term, the east
velocity by -W cos(L) dg t^2 (-3.1e-5 m/s at 300 s); without this the error-free residual
would be 3e-5 m/s. Logs with errors are integrated with their drawn biases removed from the
increments, so what is left is pyins's noise (ARW 0.0003 deg/sqrt(h), VRW 5 ug/sqrt(Hz));
their tolerances are several sigma of that noise. The measured values (benchmarks/crosscheck/README.md,
"Moving-base logs") are printed by ``PYTHONPATH=. .venv/bin/python tests/filter/test_crosscheck_moving.py``.
"""

import json
from functools import lru_cache
from pathlib import Path

import aligncore

aligncore.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from aligncore import units  # noqa: E402
from aligncore.physics import earth, frames, strapdown  # noqa: E402


def _root():
    p = Path(__file__).resolve()
    while not (p / "pyproject.toml").exists():
        p = p.parent
    return p


LOGS = _root() / "tests" / "data" / "crosscheck_logs_moving.npz"
FS_HZ = 100
DT_S = 0.01

# Tolerances: the measured maxima over 300 s (``python tests/filter/test_crosscheck_moving.py``,
# benchmarks/crosscheck/README.md) times about 3 (noisy logs) to 10 (error-free attitude).
ERRORFREE_ATT_ARCSEC = 0.001  # measured: turning 5e-6", sway_centre 1.0e-4"
ERRORFREE_VEL_MPS = 2e-6  # measured: turning 7.1e-8, sway_centre 4.1e-7 m/s (gravity drift removed)
NOISY_ATT_ARCSEC = 2.0  # ARW over 300 s: sigma ~0.3" per axis; measured 0.36" (turning_errors), 0.54" (sway)
NOISY_VEL_MPS = 0.015  # VRW and the ARW tilt over 300 s: sigma ~3 mm/s; measured 3.3 mm/s, 5.1 mm/s
LEVER_ARM_30S_VEL_MPS = 1.5e-3  # sway over t <= 30 s: VRW sigma 0.27 mm/s; measured 0.41 mm/s
ERRORFREE = ("turning", "sway_centre")
NOISY = ("turning_errors", "sway")


@lru_cache(maxsize=None)
def _data():
    d = np.load(LOGS)
    return {k: d[k] for k in d.files}, json.loads(str(d["meta_json"]))


def _site(case):
    arr, _ = _data()
    return earth.site(float(arr[f"{case}_lat_deg"]), float(arr[f"{case}_lon_deg"]), float(arr[f"{case}_height_m"]))


@jax.jit
def _integrate(c0, v0, site, dtheta, dv):
    """Strapdown over the samples (one ``lax.scan``); C_n_p and v_n at the end of every second."""
    cfg = strapdown.StrapdownConfig()

    def sample(nav, inc):
        nav = strapdown.step(cfg, nav, inc[0], inc[1], DT_S, site)
        return nav, (nav.q_n_p, nav.v_n_mps)

    _, (q, v) = jax.lax.scan(sample, strapdown.init(c0, site, v0), jnp.stack([dtheta, dv], 1))
    return frames.quat_to_dcm(q[FS_HZ - 1 :: FS_HZ]), v[FS_HZ - 1 :: FS_HZ]


def run(case, remove_biases=True, dtheta_map=None):
    """(attitude error (n_s, 3) arcsec, velocity error (n_s, 3) m/s, gravity drift (n_s, 3) m/s) at t = 1, 2, ... s.

    The velocity error has the drift of the two gravity models (``g_drift``) already removed.
    ``dtheta_map``: a 3x3 matrix applied to both increments (a negative control of the frames).
    """
    arr, meta = _data()
    dth, dv = arr[f"{case}_dtheta_rad"], arr[f"{case}_dv_mps"]
    if remove_biases:
        dth = dth - arr[f"{case}_gyro_bias_radps"] * DT_S
        dv = dv - arr[f"{case}_accel_bias_mps2"] * DT_S
    if dtheta_map is not None:
        dth, dv = dth @ np.asarray(dtheta_map).T, dv @ np.asarray(dtheta_map).T
    site = _site(case)
    c_truth, v_truth = arr[f"{case}_c_n_p_truth"], arr[f"{case}_v_n_truth_mps"]
    c, v = _integrate(jnp.asarray(c_truth[0]), jnp.asarray(v_truth[0]), site, jnp.asarray(dth), jnp.asarray(dv))
    att = units.rad_to_arcsec(np.asarray(frames.attitude_error(jnp.asarray(c_truth[1:]), c)))
    t = np.arange(1, len(c_truth)) * 1.0
    dg = meta["cases"][case]["pyins_gravity_mps2"] - float(earth.gravity(site.lat_rad, site.height_m))
    # pyins's gravity is dg above aligncore's: the strapdown's up velocity drifts by dg t, and the
    # Coriolis term -2 W cos(L) v_U turns that into an east drift -W cos(L) dg t^2
    g_drift = np.zeros((len(t), 3))
    g_drift[:, 0] = -earth.OMEGA_IE_RADPS * np.cos(site.lat_rad) * dg * t**2
    g_drift[:, 2] = dg * t
    dvel = np.asarray(v) - v_truth[1:] - g_drift
    return att, dvel, g_drift


def test_the_file_holds_the_cases_and_layout():
    arr, meta = _data()
    assert set(meta["cases"]) == set(ERRORFREE + NOISY)
    for case in ERRORFREE + NOISY:
        assert arr[f"{case}_dtheta_rad"].shape == arr[f"{case}_dv_mps"].shape == (30000, 3)
        assert arr[f"{case}_dtheta_rad"].dtype == np.float64
        np.testing.assert_array_equal(arr[f"{case}_t_s"], np.arange(1, 30001) * DT_S)
        assert arr[f"{case}_c_n_p_truth"].shape == (301, 3, 3) and arr[f"{case}_v_n_truth_mps"].shape == (301, 3)
        np.testing.assert_allclose(
            arr[f"{case}_euler_truth_rad"], np.asarray(frames.dcm_to_euler(jnp.asarray(arr[f"{case}_c_n_p_truth"]))), atol=1e-12
        )
        assert meta["cases"][case]["error_free"] == (case in ERRORFREE)
        if case in ERRORFREE:
            assert not np.any(arr[f"{case}_gyro_bias_radps"]) and not np.any(arr[f"{case}_accel_bias_mps2"])


def test_the_stored_truth_is_the_prescribed_motion_in_aligncore_s_euler_convention():
    """pyins's trajectory, mapped to ENU/RFU, is the motion make_moving_logs.py prescribes in
    aligncore's C = Rz(yaw) Rx(pitch) Ry(roll), built here with aligncore.physics.frames."""
    arr, meta = _data()
    t = np.arange(301) * 1.0
    m = meta["cases"]["turning"]["motion"]
    p, r = np.radians(m["tilt_pitch_roll_deg"])
    c0 = frames.euler_to_dcm(jnp.asarray([p, r, np.radians(m["yaw0_deg"])]))
    c_turn = c0 @ frames.rot_z(jnp.asarray(np.radians(m["rate_dps"]) * t))
    for case in ("turning", "turning_errors"):
        err = units.rad_to_arcsec(np.asarray(frames.attitude_error(c_turn, jnp.asarray(arr[f"{case}_c_n_p_truth"]))))
        assert np.max(np.abs(err)) < 1e-6, np.max(np.abs(err))
        np.testing.assert_array_equal(arr[f"{case}_v_n_truth_mps"], 0.0)
    s = meta["cases"]["sway"]["motion"]
    e = np.radians(s["mean_deg"]) + np.radians(s["amplitude_deg"]) * np.sin(
        2 * np.pi * t[:, None] / np.asarray(s["period_s"]) + np.radians(s["phase_deg"])
    )
    c_sway = frames.euler_to_dcm(jnp.asarray(e))
    for case in ("sway", "sway_centre"):
        err = units.rad_to_arcsec(np.asarray(frames.attitude_error(c_sway, jnp.asarray(arr[f"{case}_c_n_p_truth"]))))
        assert np.max(np.abs(err)) < 1e-6, np.max(np.abs(err))
    # the lever-arm case moves (the IMU point's velocity up to ~6 cm/s); the centre does not
    assert 0.03 < np.max(np.abs(arr["sway_v_n_truth_mps"])) < 0.1
    np.testing.assert_array_equal(arr["sway_centre_v_n_truth_mps"], 0.0)
    assert meta["cases"]["sway"]["lever_arm_m"] == [0.0, 0.5, 1.0]


@pytest.mark.parametrize("case", ERRORFREE)
def test_strapdown_follows_the_truth_on_the_error_free_logs(case):
    att, dvel, _ = run(case)
    assert np.max(np.abs(att)) < ERRORFREE_ATT_ARCSEC, np.max(np.abs(att), 0)
    assert np.max(np.abs(dvel)) < ERRORFREE_VEL_MPS, np.max(np.abs(dvel), 0)


@pytest.mark.parametrize("case", NOISY)
def test_strapdown_follows_the_truth_on_the_logs_with_errors_once_the_drawn_biases_are_removed(case):
    """The lever-arm case ``sway`` is here: a missing lever-arm acceleration would leave
    centimetres per second (the IMU point's velocity), the noise leaves millimetres."""
    att, dvel, _ = run(case)
    assert np.max(np.abs(att)) < NOISY_ATT_ARCSEC, np.max(np.abs(att), 0)
    assert np.max(np.abs(dvel)) < NOISY_VEL_MPS, np.max(np.abs(dvel), 0)


def test_the_check_fails_for_wrong_frames():
    """Negative controls: pyins's raw body frame (FRD, i.e. the increments left unconverted), or
    the drawn biases left in, are far outside the tolerances."""
    m = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    for case in ERRORFREE:
        att, dvel, _ = run(case, dtheta_map=m)
        assert np.max(np.abs(att)) > 1000.0 and np.max(np.abs(dvel)) > 1.0
    # x and y swapped without the z flip (an improper map): also far off
    att, dvel, _ = run("turning", dtheta_map=np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    assert np.max(np.abs(att)) > 1000.0
    # with its biases left in, the velocity of ``sway`` drifts by ~g * 30 ug * 300 s ~ 0.08 m/s
    _, dvel, _ = run("sway", remove_biases=False)
    assert np.max(np.abs(dvel)) > 4 * NOISY_VEL_MPS


def test_the_lever_arm_is_in_the_readings():
    """The strapdown's velocity on ``sway`` follows the IMU point's truth velocity (up to 5.9 cm/s)
    within the noise; against a still point (the readings without the lever arm's motion) it would
    be off by that much. Over the first 30 s, where the noise has grown least (VRW sigma 0.27 mm/s
    per axis), it follows within 1.5 mm/s (measured 0.41 mm/s): the lever arm's acceleration in
    pyins's readings is right to ~2 % of the motion."""
    arr, _ = _data()
    v_truth = arr["sway_v_n_truth_mps"][1:]
    _, dvel, _ = run("sway")
    assert np.max(np.abs(dvel)) < NOISY_VEL_MPS
    assert np.max(np.abs(dvel[:30])) < LEVER_ARM_30S_VEL_MPS, np.max(np.abs(dvel[:30]), 0)
    v_minus_still = dvel + v_truth  # the strapdown velocity (less the gravity term) against zero
    assert np.max(np.abs(v_minus_still[:30])) > 0.05, np.max(np.abs(v_minus_still))
    assert np.max(np.abs(v_minus_still)) > 3 * NOISY_VEL_MPS, np.max(np.abs(v_minus_still))


def _fmt(x):
    return np.array2string(np.asarray(x), formatter={"float_kind": lambda v: f"{v:.2e}"})


if __name__ == "__main__":  # the measured agreement quoted in benchmarks/crosscheck/README.md
    for case in ERRORFREE + NOISY:
        att, dvel, g = run(case)
        print(
            f"{case:15s} max|att err| E N U {_fmt(np.max(np.abs(att), 0))} arcsec; "
            f"max|v err| E N U {_fmt(np.max(np.abs(dvel), 0))} m/s; gravity drift removed at 300 s {_fmt(g[-1])} m/s"
        )
        if case in NOISY:
            print(
                f"{'':15s} t <= 30 s: max|att err| {_fmt(np.max(np.abs(att[:30]), 0))} arcsec, "
                f"max|v err| {_fmt(np.max(np.abs(dvel[:30]), 0))} m/s"
            )
            att, dvel, _ = run(case, remove_biases=False)
            print(
                f"{'':15s} biases left in: max|att err| {_fmt(np.max(np.abs(att), 0))} arcsec, "
                f"max|v err| {_fmt(np.max(np.abs(dvel), 0))} m/s"
            )
