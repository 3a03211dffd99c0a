"""Logs as users have them, end to end through ``aligncore align``: jittered time stamps,
sample rates other than 100 Hz, gaps, and attitude.csv at any record rate.

The logs are error-free (ideal IMU) 60 s turntable runs, a dwell, a 180 deg z turn and a
dwell, written with their table angles and +-50 us of uniform stamp jitter; the filter
assumes the paper IMU and starts 0.5/0.5/1 deg off. Figures measured (final body attitude
error with 5 Hz updates, minus the 100 Hz one; arcsec): pitch and roll within 0.0010 at
every rate; yaw +0.705 at 50 Hz, -0.079 at 125 Hz, -0.158 at 200 Hz, -0.189 at 400 Hz
(it shrinks 4-6x per halving of the sample interval; the yaw is still converging from
its 1 deg start, error -19", filter sigma 265"). The bounds are about 3x those.
"""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import cli, units
from aligncore import filter as kf
from aligncore.io import log_writers, logs
from aligncore.physics import earth, frames, scheme, signals

SCHEME = scheme.Scheme("short", [scheme.Dwell(20.0), scheme.Rotate("z", math.pi, 10.0), scheme.Dwell(30.0)])
BODY = (0.001, -0.002, 0.6)  # rad
JITTER_S = 50e-6
UPDATE_HZ = 5.0  # divides every rate below, so only the sample rate changes
RATES = (50.0, 100.0, 125.0, 200.0, 400.0)
# |final(fs) - final(100 Hz)| bounds, arcsec: ~3x the figures in the module docstring
YAW_BOUND = {50.0: 2.0, 125.0: 0.25, 200.0: 0.5, 400.0: 0.6}
LEVEL_BOUND = 0.004
ARCSEC = units.rad_to_arcsec


def _c_n_b():
    return frames.euler_to_dcm(jnp.asarray(BODY))


def _start_deg():
    """Body pitch, roll, yaw of the filter's start (the paper's 0.5/0.5/1 deg error), deg."""
    c0 = frames.apply_attitude_error(_c_n_b(), jnp.radians(jnp.asarray(kf.PAPER_INITIAL_ATTITUDE_ERROR_DEG)))
    return ",".join(repr(float(v)) for v in np.degrees(np.asarray(frames.dcm_to_euler(c0))))


@jax.jit
def _ideal(t, dt):
    """Ideal increments and table angles (rad) of SCHEME at the sample ends ``t``."""
    prof = scheme.to_profile(SCHEME)
    dth, dv = signals.ideal_increments(prof, earth.site(), _c_n_b(), t, dt)
    return dth, dv, frames.dcm_to_euler(scheme.turntable_dcm(prof, t))


def _log_arrays(fs, jitter_s=JITTER_S, seed=0):
    """(stamps, dtheta, dv, table) of the error-free run at ``fs`` Hz with uniform stamp jitter."""
    n = int(round(scheme.total_time_s(SCHEME) * fs))
    t = np.arange(1, n + 1) / fs
    dth, dv, table = (np.asarray(a) for a in _ideal(jnp.asarray(t), 1.0 / fs))
    stamps = t + np.random.default_rng(seed).uniform(-jitter_s, jitter_s, n)
    return stamps, dth, dv, table


def _align(path, out, *extra, rc=0):
    assert cli.main(["align", str(path), f"--initial-attitude={_start_deg()}", "--out", str(out), *extra]) == rc
    return json.loads((out / "summary.json").read_text())


def _final(summary):
    return np.array([summary["final"][k] for k in ("pitch_deg", "roll_deg", "yaw_deg")])


def _error_arcsec(summary):
    """Final body attitude minus the truth (pitch, roll, yaw), arcsec."""
    c = frames.euler_to_dcm(jnp.radians(jnp.asarray(_final(summary))))
    return ARCSEC(np.asarray(frames.euler_error(_c_n_b(), c)))


@pytest.fixture(scope="module")
def rate_logs(tmp_path_factory):
    """fs -> path of the jittered log at fs Hz, written on first use."""
    d = tmp_path_factory.mktemp("rates")

    class Logs(dict):
        def __missing__(self, fs):
            p = self[fs] = d / f"log_{fs:g}hz.csv"
            log_writers.write_imu_csv(p, *_log_arrays(fs))
            return p

    return Logs()


@pytest.fixture(scope="module")
def reference(rate_logs, tmp_path_factory):
    """The 100 Hz alignment: summary.json."""
    return _align(rate_logs[100.0], tmp_path_factory.mktemp("ref"), "--update-hz", str(UPDATE_HZ))


@pytest.mark.slow
@pytest.mark.parametrize("fs", [50.0, 125.0, 200.0, 400.0])
def test_alignment_does_not_depend_on_the_sample_rate(rate_logs, reference, tmp_path, fs):
    s = _align(rate_logs[fs], tmp_path / "out", "--update-hz", str(UPDATE_HZ))
    assert s["timing"]["sample_rate_hz"] == fs  # read from the jittered stamps, exactly
    assert s["timing"]["rows_used"] == int(60 * fs)
    diff = _error_arcsec(s) - _error_arcsec(reference)
    assert np.all(np.abs(diff[:2]) < LEVEL_BOUND), diff
    assert abs(diff[2]) < YAW_BOUND[fs], diff
    # the filter's own sigma is the same at every rate
    for a in ("pitch", "roll", "yaw"):
        assert s["final_sigma_arcsec"][a] == pytest.approx(reference["final_sigma_arcsec"][a], rel=1e-3)
    assert np.all(np.abs(_error_arcsec(s)) < 3 * np.array([s["final_sigma_arcsec"][a] for a in ("pitch", "roll", "yaw")]))


def test_jitter_changes_nothing_but_the_start_time(rate_logs, reference, tmp_path):
    stamps, dth, dv, table = _log_arrays(100.0, jitter_s=0.0)
    log_writers.write_imu_csv(tmp_path / "clean.csv", stamps, dth, dv, table)
    s = _align(tmp_path / "clean.csv", tmp_path / "out", "--update-hz", str(UPDATE_HZ))
    np.testing.assert_array_equal(_final(s), _final(reference))  # bit-identical attitude
    assert s["final_sigma_arcsec"] == reference["final_sigma_arcsec"]
    assert reference["timing"]["max_jitter_pct"] > 0.5 and s["timing"]["max_jitter_pct"] < 1e-6
    a = np.loadtxt(tmp_path / "out" / "attitude.csv", delimiter=",", comments="#", skiprows=2)
    assert a[0, 0] == pytest.approx(1.0, abs=1e-12) and a[-1, 0] == pytest.approx(60.0, abs=1e-12)


def _cli_refuses(argv, tmp_path, capsys, *parts):
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    (out / "summary.json").write_text("earlier result")
    rc = cli.main([*argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for p in parts:
        assert p in lines[0], lines[0]
    assert (out / "summary.json").read_text() == "earlier result"
    assert sorted(x.name for x in out.iterdir()) == ["summary.json"]


def test_update_rate_that_does_not_divide_the_log_rate_is_refused(rate_logs, tmp_path, capsys):
    _cli_refuses(
        ["align", str(rate_logs[125.0]), "--initial-attitude", "0,0,0"],
        tmp_path,
        capsys,
        "--update-hz: 10 Hz does not divide the log's sample rate 125 Hz",
        "6.25 or 12.5 Hz",
    )


def test_update_rate_refused_for_a_stamp_rate_off_a_whole_rate(tmp_path, capsys):
    t = np.arange(1, 1001) * 0.01 * (1 + 300e-6)  # a logger clock 300 ppm off: 99.97 Hz, not taken as 100 Hz
    log_writers.write_imu_csv(tmp_path / "log.csv", t, np.zeros((1000, 3)), np.tile([0, 0, 0.098], (1000, 1)))
    _cli_refuses(
        ["align", str(tmp_path / "log.csv"), "--coarse", "--coarse-window", "5"],
        tmp_path,
        capsys,
        "--update-hz: 10 Hz does not divide the log's sample rate 99.97",
        "more than 100 ppm from a whole number of Hz",
    )


# --------------------------------------------------------------------------- record rate


@pytest.fixture(scope="module")
def log_60_3s(tmp_path_factory):
    """The 100 Hz log cut to 60.3 s: not a whole number of 2 s records."""
    d = tmp_path_factory.mktemp("rec")
    stamps, dth, dv, table = _log_arrays(100.0)
    n = 6030
    stamps = np.concatenate([stamps, 60.0 + np.arange(1, 31) * 0.01])
    dth = np.concatenate([dth, np.tile(dth[-1], (30, 1))])
    dv = np.concatenate([dv, np.tile(dv[-1], (30, 1))])
    table = np.concatenate([table, np.tile(table[-1], (30, 1))])
    p = d / "log.csv"
    log_writers.write_imu_csv(p, stamps[:n], dth[:n], dv[:n], table[:n])
    return p


@pytest.mark.parametrize("record_hz, rows", [(0.5, 31), (1.0, 61), (2.0, 121), (10.0, 603)])
def test_attitude_csv_at_any_record_rate(log_60_3s, tmp_path, record_hz, rows):
    s = _align(log_60_3s, tmp_path / "out", "--record-hz", repr(record_hz))
    a = np.loadtxt(tmp_path / "out" / "attitude.csv", delimiter=",", comments="#", skiprows=2)
    t0 = s["timing"]["t_first_s"] - 0.01
    want = t0 + np.arange(1, int(60.3 * record_hz + 1e-9) + 1) / record_hz
    if abs(want[-1] - (t0 + 60.3)) > 1e-9:
        want = np.append(want, t0 + 60.3)  # plus the final filter step
    assert a.shape == (rows, 7) and s["timing"]["attitude_rows"] == rows
    np.testing.assert_allclose(a[:, 0], want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a[-1, 1:4], _final(s), rtol=1e-15)
    assert s["timing"]["record_hz"] == record_hz


@pytest.mark.parametrize(
    "record_hz, part",
    [
        ("3", "--record-hz: 3 Hz is not a whole fraction of the update rate 10 Hz"),
        ("20", "--record-hz: 20 Hz is not a whole fraction of the update rate 10 Hz"),
        ("0", "--record-hz: must be > 0, got 0"),
        ("nan", "--record-hz: must be finite"),
    ],
)
def test_bad_record_rate_is_refused(log_60_3s, tmp_path, capsys, record_hz, part):
    _cli_refuses(["align", str(log_60_3s), "--initial-attitude", "0,0,0", "--record-hz", record_hz], tmp_path, capsys, part)


# --------------------------------------------------------------------------- gaps


@pytest.fixture(scope="module")
def gap_logs(tmp_path_factory):
    """(a 100 Hz log with 3 samples missing after 45 s, the same log cut at the gap)."""
    d = tmp_path_factory.mktemp("gaps")
    stamps, dth, dv, table = _log_arrays(100.0)
    keep = np.r_[0:4500, 4503:6000]
    text = log_writers._csv_text(
        ["# gap"],
        list(logs.REQUIRED_COLUMNS + logs.TABLE_COLUMNS),
        np.hstack([stamps[keep, None], dth[keep], dv[keep], units.rad_to_deg(table[keep])]),
    )
    gap = d / "gap.csv"
    gap.write_text(text)
    cut = d / "cut.csv"
    log_writers.write_imu_csv(cut, stamps[:4500], dth[:4500], dv[:4500], table[:4500])
    return gap, cut


def test_gap_is_refused_by_default(gap_logs, tmp_path, capsys):
    _cli_refuses(
        ["align", str(gap_logs[0]), "--initial-attitude", "0,0,0"],
        tmp_path,
        capsys,
        "line 4503, column 't': gap of 0.04",
        "from t = 45.0",
        "about 3 missing sample(s)",
        "--gaps first-segment",
    )


def test_first_segment_aligns_the_rows_before_the_gap(gap_logs, tmp_path, capsys):
    s = _align(gap_logs[0], tmp_path / "gap", "--gaps", "first-segment")
    out = capsys.readouterr().out
    assert "used the 4500 rows before the first timing fault" in out and "dropped 1497 rows from line 4503" in out
    ref = _align(gap_logs[1], tmp_path / "cut")
    np.testing.assert_array_equal(_final(s), _final(ref))
    tm = s["timing"]
    assert tm["gaps_mode"] == "first-segment" and tm["rows_used"] == 4500 and tm["rows_dropped"] == 1497
    assert tm["dropped"]["from_line"] == 4503 and tm["dropped"]["from_t_s"] == pytest.approx(45.04, abs=1e-4)
    assert [(g["kind"], g["missing"], g["line"]) for g in tm["gaps"]] == [("gap", 3, 4503)]
    assert s["rows"] == 4500 and ref["timing"]["gaps"] == [] and ref["timing"]["rows_dropped"] == 0


# --------------------------------------------------------------------------- Unix-epoch stamps


EPOCH_S = 1700000000.0


def test_epoch_stamps_align_as_the_log_from_zero_and_keep_the_epoch(reference, tmp_path):
    stamps, dth, dv, table = _log_arrays(100.0, jitter_s=0.0)
    log_writers.write_imu_csv(tmp_path / "clean.csv", stamps, dth, dv, table)
    lines = (tmp_path / "clean.csv").read_text().splitlines()
    # the stamps as a logger writes them: 1700000000.01, .02, ... (exact decimals)
    rows = [f"{1700000000 + k // 100}.{k % 100:02d}," + r.split(",", 1)[1] for k, r in enumerate(lines[2:], 1)]
    (tmp_path / "epoch.csv").write_text("\n".join(lines[:2] + rows) + "\n")
    s = _align(tmp_path / "epoch.csv", tmp_path / "out", "--update-hz", str(UPDATE_HZ))
    np.testing.assert_array_equal(_final(s), _final(reference))  # bit-identical attitude
    assert s["final_sigma_arcsec"] == reference["final_sigma_arcsec"]
    tm = s["timing"]
    assert tm["sample_rate_hz"] == 100.0 and tm["max_jitter_pct"] < 1e-6  # float64 stamps at 1.7e9 s: 0.0024 %
    assert tm["t_first_s"] == EPOCH_S + 0.01
    a = np.loadtxt(tmp_path / "out" / "attitude.csv", delimiter=",", comments="#", skiprows=2)
    np.testing.assert_allclose(a[:, 0], EPOCH_S + np.arange(1, 61), rtol=0, atol=1e-6)  # the log's time base


# --------------------------------------------------------------------------- the still base


def test_turntable_log_passes_the_still_base_check(reference):
    sb = reference["still_base"]
    assert sb["warnings"] == [] and abs(sb["specific_force_offset_pct"]) < 1e-3
    assert 0.0 < sb["max_sustained_rate_dps"] < 100.0 and 0.0 < sb["dwell_s"] < 60.0


def _spinning_log(path, spin_dps, f_scale=1.0, n=1000):
    """A level still IMU at 100 Hz on the default site turning about z at ``spin_dps``, specific force g * ``f_scale``."""
    site = earth.site()
    g = float(earth.gravity(site.lat_rad, site.height_m))
    w = earth.OMEGA_IE_RADPS * np.array([0.0, np.cos(site.lat_rad), np.sin(site.lat_rad)]) + [0.0, 0.0, np.radians(spin_dps)]
    log_writers.write_imu_csv(
        path, np.arange(1, n + 1) * 0.01, np.tile(w * 0.01, (n, 1)), np.tile([0.0, 0.0, g * f_scale * 0.01], (n, 1))
    )
    return path


def test_align_warns_of_a_turn_faster_than_a_turntable(tmp_path, capsys):
    p = _spinning_log(tmp_path / "spin.csv", 1000.0)
    s = _align(p, tmp_path / "out", rc=3)  # its constant increments are no real turn: the filter cannot stand behind it
    err = capsys.readouterr().err
    assert not s["consistent"] and "not consistent" in err
    assert "aligncore align: warning: " in err and "angular rate averages 1000 deg/s over 1 s" in err, err
    assert "faster than a turntable turns (100 deg/s)" in err and "lines 3-102" in err, err
    assert len(s["still_base"]["warnings"]) == 1 and s["still_base"]["warnings"][0] in err


def test_align_refuses_an_all_zero_log(tmp_path, capsys):
    p = tmp_path / "zero.csv"
    log_writers.write_imu_csv(p, np.arange(1, 1001) * 0.01, np.zeros((1000, 3)), np.zeros((1000, 3)))
    _cli_refuses(
        ["align", str(p), "--coarse", "--coarse-window", "5"],
        tmp_path,
        capsys,
        f"{p}: lines 3-502, columns dv_x,dv_y,dv_z: the specific force averages 0 m/s^2 over the coarse window (5 s)",
        "a still base on earth reads about 9.795 m/s^2",
        "is dv in m/s per sample?",
    )
    _cli_refuses(
        ["align", str(p), "--initial-attitude", "0,0,0"],
        tmp_path,
        capsys,
        f"{p}: lines 3-1002, columns dv_x,dv_y,dv_z: the specific force averages 0 m/s^2 over its dwells (10 s of 10 s)",
    )


def test_align_refuses_a_sample_beyond_the_accelerometer_range(tmp_path, capsys):
    p = _spinning_log(tmp_path / "big.csv", 0.0)
    lines = p.read_text().splitlines()
    fields = lines[4].split(",")
    fields[6] = "1e308"
    lines[4] = ",".join(fields)
    p.write_text("\n".join(lines) + "\n")
    _cli_refuses(
        ["align", str(p), "--coarse", "--coarse-window", "5"],
        tmp_path,
        capsys,
        f"{p}: line 5, column 'dv_z': 1e+308 m/s in one sample exceeds any accelerometer's range (|dv| / dt <= 1000 m/s^2",
    )
