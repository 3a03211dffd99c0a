"""aligncore.filter.still_base: a log no still base records is refused naming the file, the columns and the lines;
a doubtful one draws a warning (summary.json's ``still_base``)."""

import numpy as np
import pytest

from aligncore.io import log_writers, logs


def _still_log(tmp_path, n=1000, fs=100.0, f_scale=1.0, spin_dps=0.0, name="log.csv"):
    """A level IMU (yaw 0) on the paper's site at ``fs`` Hz: gravity times ``f_scale``, earth rate plus a z spin."""
    from aligncore.physics import earth

    site = earth.site()
    g = float(earth.gravity(site.lat_rad, site.height_m))
    w = earth.OMEGA_IE_RADPS * np.array([0.0, np.cos(site.lat_rad), np.sin(site.lat_rad)]) + [0.0, 0.0, np.radians(spin_dps)]
    dt = 1.0 / fs
    p = tmp_path / name
    log_writers.write_imu_csv(p, np.arange(1, n + 1) * dt, np.tile(w * dt, (n, 1)), np.tile([0.0, 0.0, g * f_scale * dt], (n, 1)))
    return p


def _align(p, **kw):
    from aligncore.studies import log_alignment

    kw = kw or {"initial_attitude_deg": (0.0, 0.0, 0.0)}
    return log_alignment.align_log(p, **kw)


def test_sample_beyond_a_range_in_an_imulog_is_refused_before_alignment(tmp_path):
    log = logs.read_imu_csv(_still_log(tmp_path))
    dv = log.dv_mps.copy()
    dv[2, 2] = 1e308
    with pytest.raises(ValueError, match=r"^ImuLog: dv_mps\[2, 2\] \(column 'dv_z'\): 1e\+308 m/s in one sample exceeds"):
        _align(log._replace(dv_mps=dv, path=None, lines=None))


@pytest.mark.parametrize("start", ["coarse", "given"])
def test_all_zero_log_is_refused_naming_the_file_columns_and_lines(tmp_path, start):
    p = tmp_path / "log.csv"
    log_writers.write_imu_csv(p, np.arange(1, 1001) * 0.01, np.zeros((1000, 3)), np.zeros((1000, 3)))
    kw = {"coarse_window_s": 5.0} if start == "coarse" else {"initial_attitude_deg": (0.0, 0.0, 0.0)}
    where = "over the coarse window (5 s)" if start == "coarse" else "over its dwells (10 s of 10 s)"
    lines = "lines 3-502" if start == "coarse" else "lines 3-1002"  # line 1 is the writer's comment
    with pytest.raises(ValueError) as e:
        _align(p, **kw)
    assert str(e.value) == (
        f"{p}: {lines}, columns dv_x,dv_y,dv_z: the specific force averages 0 m/s^2 {where}; a still base "
        "on earth reads about 9.795 m/s^2 (local gravity; refused beyond +-50%): is dv in m/s per sample?"
    )


def test_specific_force_in_g_is_refused(tmp_path):
    p = _still_log(tmp_path, f_scale=1.0 / 9.795425776)  # dv in g per sample
    with pytest.raises(
        ValueError, match=r"lines 3-1002, columns dv_x,dv_y,dv_z: the specific force averages 1 m/s\^2 over its dwells"
    ):
        _align(p)


def test_coarse_window_without_gyro_data_is_refused(tmp_path):
    p = _still_log(tmp_path)
    text = p.read_text().splitlines()
    rows = [",".join([r.split(",")[0], "0", "0", "0", *r.split(",")[4:]]) for r in text[2:]]
    p.write_text("\n".join(text[:2] + rows) + "\n")
    with pytest.raises(
        ValueError,
        match=r"log\.csv: lines 3-502, columns dtheta_x,dtheta_y,dtheta_z: the angular rate over the "
        r"coarse window \(5 s\) has no part across the specific force",
    ):
        _align(p, coarse_window_s=5.0)


def test_still_log_draws_no_still_base_warning(tmp_path):
    a = _align(_still_log(tmp_path))
    sb = a.summary["still_base"]
    assert sb["warnings"] == [] and abs(sb["specific_force_offset_pct"]) < 1e-9 and sb["dwell_s"] == 10.0
    assert sb["max_sustained_rate_dps"] == pytest.approx(np.degrees(7.292115e-5), rel=1e-4)
    assert a.warning is None or "still base" not in a.warning


def test_fast_turn_on_a_still_base_draws_a_warning(tmp_path):
    a = _align(_still_log(tmp_path, spin_dps=1000.0))
    w = a.summary["still_base"]["warnings"]
    assert len(w) == 1 and a.summary["still_base"]["max_sustained_rate_dps"] == pytest.approx(1000.0, rel=1e-5)
    assert w[0].startswith(
        f"{tmp_path / 'log.csv'}: lines 3-102, columns dtheta_x,dtheta_y,dtheta_z: the angular rate averages "
        "1000 deg/s over 1 s (at most 1000 deg/s in the log), faster than a turntable turns (100 deg/s): "
        "the alignment assumes a still base"
    ), w[0]
    assert a.warning.startswith(w[0])  # printed by aligncore align
    assert _align(_still_log(tmp_path, spin_dps=90.0, name="slow.csv")).summary["still_base"]["warnings"] == []


@pytest.mark.parametrize("scale, pct", [(1.03, "+3.00%"), (0.98, "-2.00%")])
def test_specific_force_off_gravity_draws_a_warning(tmp_path, scale, pct):
    a = _align(_still_log(tmp_path, f_scale=scale))
    sb = a.summary["still_base"]
    assert sb["specific_force_offset_pct"] == pytest.approx(100 * (scale - 1), rel=1e-9)
    assert len(sb["warnings"]) == 1 and a.warning.startswith(sb["warnings"][0])
    assert (
        f"lines 3-1002, columns dv_x,dv_y,dv_z: the specific force averages {9.795425776 * scale:.6g} m/s^2 over its dwells "
        f"(10 s of 10 s), {pct} off local gravity 9.79543 m/s^2 (tolerance +-1%)"
    ) in sb["warnings"][0], sb["warnings"][0]
    assert not _align(_still_log(tmp_path, f_scale=1.009, name="ok.csv")).summary["still_base"]["warnings"]
