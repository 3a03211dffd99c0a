"""ac.characterize on aligncore's own simulated static logs: known terms within their intervals, imu.toml, refusals."""

import math

import jax
import numpy as np
import pytest

import aligncore as ac
from aligncore import filter as kf
from aligncore import units
from aligncore.io import imu_files, output_sets
from aligncore.studies import allan
from aligncore.studies import characterize as ch

#: A unit whose Markov drift shows above its white noise within a 2000 s log (the flat bottom near 40 s).
UNIT = dict(
    gyro_arw_dpsh=0.001,
    gyro_markov_dph=0.05,
    gyro_markov_tau_s=20.0,
    accel_vrw_ug_rthz=50.0,
    gyro_bias_dph=0.01,
    accel_bias_ug=50.0,
    gyro_sf_ppm=30.0,
    accel_sf_ppm=30.0,
    gyro_misalignment_arcsec=2.0,
    accel_misalignment_arcsec=2.0,
)


def static_log(spec, time_s, fs_hz, seed, scheme="static"):
    """An in-memory ImuLog of aligncore's truth (per-sample noise) through ``scheme``."""
    setup = ac.make_setup(ac.load_scheme(scheme, time_s), spec)
    cfg = ac.RunConfig(time_s=time_s, fs_hz=fs_hz, noise="per-sample")
    d, v = kf.measurements(setup, jax.random.PRNGKey(seed), cfg)
    n = d.shape[0]
    dt = 1.0 / fs_hz
    return ac.ImuLog(np.arange(1, n + 1) * dt, np.asarray(d), np.asarray(v), None, dt, 0.0)


@pytest.fixture(scope="module")
def measured():
    spec = ac.make_spec(**UNIT)
    return spec, ch.characterize(static_log(spec, 2000.0, 50.0, 7), base_spec=spec)


@pytest.mark.slow
def test_known_noise_terms_come_back_within_their_intervals(measured):
    spec, c = measured
    arw = float(spec.gyro_arw_radpsrs[0])
    vrw = float(spec.accel_vrw_mpsrs[0])
    s, tau = float(spec.gyro_markov_radps[0]), float(spec.gyro_markov_tau_s[0])
    bottoms = 0
    for a in ch.AXES:
        f = c.fits[a]
        assert f.consistent
        w = f.terms["white"]
        assert w.lo <= (arw if a.startswith("gyro") else vrw) <= w.hi, a
        if a.startswith("gyro"):
            m = f.terms["markov"]
            assert m.resolved and m.lo <= s <= m.hi and m.tau_lo_s <= tau <= m.tau_hi_s, (a, m)
            # the bias instability: the true deviation at tau_B over the flicker floor, within B's interval
            if f.bias_instability_note is not None:
                assert "no flat bottom" in f.bias_instability_note and math.isnan(f.bias_instability[0])
                continue
            bottoms += 1
            true = (
                math.sqrt(
                    arw**2 / f.bias_instability_tau_s
                    + s**2 * allan.markov_avar_shape(np.array([f.bias_instability_tau_s / tau]))[0]
                )
                / allan.FLICKER_FLOOR
            )
            assert f.bias_instability[1] <= true <= f.bias_instability[2]
        else:
            assert not f.terms["markov"].resolved  # the accelerometers have no drift in aligncore's model
    assert bottoms >= 2  # this seed: gyro_x's fitted deviation falls over every tau (no flat bottom)


def test_imu_toml_reads_back_and_says_what_is_measured_and_what_is_given(measured, tmp_path):
    spec, c = measured
    written = c.save(tmp_path / "out")
    assert written == ["imu.toml", "allan.json", "fig_allan.png", "manifest.json"]
    output_sets.check(tmp_path / "out", written[:-1])
    back = imu_files.load(tmp_path / "out" / "imu.toml")
    for f in back._fields:
        assert np.allclose(np.asarray(getattr(back, f)), np.asarray(getattr(c.spec, f)), rtol=1e-12), f
    text = (tmp_path / "out" / "imu.toml").read_text()
    lines = {ln.split("=")[0].strip(): ln for ln in text.splitlines() if "=" in ln and not ln.startswith("#")}
    for k in ("gyro_arw_dpsh", "accel_vrw_ug_rthz", "gyro_markov_dph", "gyro_markov_tau_s"):
        assert lines[k].endswith("# measured"), lines[k]
    for k in ("gyro_bias_dph", "gyro_sf_ppm", "accel_misalignment_arcsec"):
        assert "# given (base spec ImuSpec)" in lines[k]
    assert np.allclose(back.gyro_bias_radps, spec.gyro_bias_radps) and np.allclose(back.accel_sf, spec.accel_sf)
    import json

    data = json.loads((tmp_path / "out" / "allan.json").read_text())
    g = data["axes"]["gyro_x"]
    assert (
        len(g["tau_s"]) == len(g["sigma"]) == len(g["lo"]) == len(g["hi"]) == len(g["edf"]) == 14
    )  # m = 1 .. 8192 of 100000 rows
    assert g["tau_s"][-1] <= 0.1 * data["duration_s"] and g["unit"] == "deg/h"
    assert data["spec"]["gyro_arw_dpsh"]["source"] == "measured" and data["spec"]["gyro_bias_dph"]["source"] == "given"


@pytest.mark.slow
def test_without_a_base_spec_what_a_static_log_cannot_give_is_zero_and_stated():
    rng = np.random.default_rng(0)
    n, dt = 20000, 0.01
    dth = 1e-4 * math.sqrt(dt) * rng.standard_normal((n, 3))
    dv = np.array([0.0, 0.0, 9.79 * dt]) + 1e-4 * math.sqrt(dt) * rng.standard_normal((n, 3))
    c = ch.characterize(ac.ImuLog(np.arange(1, n + 1) * dt, dth, dv, None, dt, 0.0))
    assert c.sources["gyro_bias_dph"] == "default" and float(np.max(c.spec.gyro_bias_radps)) == 0.0
    assert c.sources["gyro_markov_dph"] == "default" and any("gyro_markov_dph: not measured" in n for n in c.notes)
    assert "default: zero (not measurable from a static log; give --base-spec)" in c.imu_toml()
    assert c.summary["axes"]["gyro_x"]["terms"]["white"]["value"] == pytest.approx(units.radpsrs_to_dpsh(1e-4), rel=0.02)


def _log(n=20000, dt=0.01, turn=None, tilt=None):
    rng = np.random.default_rng(5)
    dth = 1e-6 * rng.standard_normal((n, 3))
    dv = np.tile([0.0, 0.0, 9.79 * dt], (n, 1)) + 1e-6 * rng.standard_normal((n, 3))
    if turn is not None:
        dth[turn : turn + 100, 2] += math.radians(90.0) / 100  # 90 deg in 1 s about the vertical
    if tilt is not None:
        a = math.radians(5.0)
        dv[tilt:] = np.array([0.0, 9.79 * dt * math.sin(a), 9.79 * dt * math.cos(a)])
    return ac.ImuLog(np.arange(1, n + 1) * dt, dth, dv, None, dt, 0.0)


def test_a_log_that_turns_or_tilts_is_refused_naming_where():
    with pytest.raises(
        ValueError,
        match=r"ImuLog: rows 5000-5999 \(t = 50.01-60 s\), columns dtheta_x,dtheta_y,dtheta_z: "
        r"the IMU turns by 90 deg",
    ):
        ch.characterize(_log(turn=5500))
    with pytest.raises(
        ValueError,
        match=r"rows 15000-15999 \(t = 150.01-160 s\), columns dv_x,dv_y,dv_z: the specific force "
        r"tilts by 5 deg",
    ):
        ch.characterize(_log(tilt=15000))


def test_a_log_too_short_for_the_white_noise_says_what_it_needs():
    with pytest.raises(
        ValueError,
        match=r"lasts 5 s \(500 rows at 0.01 s\): too short for the ARW and the VRW, read at tau = 1 s "
        r".* it needs at least 10 s",
    ):
        ch.characterize(_log(n=500))


@pytest.mark.slow
def test_round_trip_the_written_spec_aligns_a_log_of_the_same_unit_with_a_mean_nis_in_its_band(measured, tmp_path):
    """Characterize the unit on the bench, then align a two-position log of the same unit with the spec it wrote."""
    spec, c = measured
    c.save(tmp_path / "unit")
    log = static_log(spec, 300.0, 50.0, 11, scheme="two-position")
    # a simulated log has no velocity noise of its own: 1e-5 m/s lets the IMU noise set the NIS (the default 1e-4 m/s
    # gives 1.9, below the band, with the true spec too); with the ARW and VRW twice or half the true ones it is 0.76 or 12
    res = ac.align_log(log, coarse_window_s=60.0, imu=str(tmp_path / "unit" / "imu.toml"), velocity_noise_mps=1e-5)
    lo, hi = res.summary["consistency"]["nis_band_99_9"]
    assert res.consistent, res.verdict.reasons
    assert lo <= res.summary["consistency"]["mean_nis_after_settling"] <= hi
