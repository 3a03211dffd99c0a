import numpy as np
import pytest

from aligncore import units
from aligncore.io import log_writers, logs

HEADER = "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z"
TABLE_HEADER = HEADER + ",table_x,table_y,table_z"


def _random_log(n, seed=0, table=False):
    rng = np.random.default_rng(seed)
    dt = 0.01
    t = 100.0 + dt * np.arange(1, n + 1)
    dtheta = rng.normal(scale=1e-4, size=(n, 3))
    dv = rng.normal(scale=0.1, size=(n, 3))
    # values %.17g must not lose: signed zero, subnormal, many digits (large ones beyond the
    # sensor ranges are refused: test_sample_beyond_a_sensor_range_is_refused)
    dtheta[0] = [-0.0, 5e-324, -1.2345678901234567]
    dv[1] = [np.nextafter(0.1, 1.0), -1.0 / 3.0, 2.0**-1074 * 3]
    tab = rng.uniform(-np.pi, np.pi, size=(n, 3)) if table else None
    return t, dtheta, dv, tab


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def _write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


def _rows(n=5, dt=0.01, t0=0.0):
    return [f"{t0 + dt * (k + 1)!r},1e-6,2e-6,3e-6,0.0,0.0,0.098" for k in range(n)]


def _good_text(n=5):
    return "\n".join([HEADER] + _rows(n)) + "\n"


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


# --------------------------------------------------------------------------- round trips


def test_round_trip_bit_identical_without_table(tmp_path):
    t, dth, dv, _ = _random_log(1000)
    p = tmp_path / "imu.csv"
    log_writers.write_imu_csv(p, t, dth, dv)
    log = logs.read_imu_csv(p)
    assert log.table_rad is None
    assert log.t_s.shape == (1000,) and log.dtheta_rad.shape == (1000, 3) and log.dv_mps.shape == (1000, 3)
    assert log.t_s.dtype == np.float64 and log.dtheta_rad.dtype == np.float64
    np.testing.assert_array_equal(_bits(log.t_s), _bits(t))
    np.testing.assert_array_equal(_bits(log.dtheta_rad), _bits(dth))
    np.testing.assert_array_equal(_bits(log.dv_mps), _bits(dv))
    assert log.median_dt_s == float(np.median(np.diff(t)))
    assert log.dt_s == 0.01  # the rate fitted to the stamps is 100 Hz to float rounding: exactly 1/100
    assert log.fitted_dt_s == pytest.approx(0.01, rel=1e-9)
    assert log.gaps == () and log.rows_dropped == 0
    assert log.t0_s == t[0] - log.dt_s
    assert log.t0_s == pytest.approx(100.0, abs=1e-9)


def test_round_trip_with_table(tmp_path):
    t, dth, dv, tab = _random_log(1000, seed=1, table=True)
    p = tmp_path / "imu.csv"
    log_writers.write_imu_csv(p, t, dth, dv, tab)
    header = [ln for ln in p.read_text().splitlines() if not ln.startswith("#")][0]
    assert header == TABLE_HEADER
    log = logs.read_imu_csv(p)
    np.testing.assert_array_equal(_bits(log.t_s), _bits(t))
    np.testing.assert_array_equal(_bits(log.dtheta_rad), _bits(dth))
    np.testing.assert_array_equal(_bits(log.dv_mps), _bits(dv))
    # degrees in the file are exact; rad -> deg -> rad costs at most an ulp or two
    np.testing.assert_array_equal(_bits(log.table_rad), _bits(units.deg_to_rad(units.rad_to_deg(tab))))
    np.testing.assert_allclose(log.table_rad, tab, rtol=1e-15, atol=0)


def test_file_holds_table_in_degrees(tmp_path):
    t = np.array([0.01, 0.02])
    tab = np.array([[np.pi / 2, 0.0, -np.pi], [np.pi / 4, np.pi / 6, 0.0]])
    p = tmp_path / "imu.csv"
    log_writers.write_imu_csv(p, t, np.zeros((2, 3)), np.zeros((2, 3)), tab)
    data = np.loadtxt(p, delimiter=",", comments="#", skiprows=2)
    np.testing.assert_allclose(data[:, 7:], [[90.0, 0.0, -180.0], [45.0, 30.0, 0.0]], rtol=1e-15, atol=1e-13)


def test_handwritten_shuffled_columns(tmp_path):
    t, dth, dv, tab = _random_log(1000, seed=2, table=True)
    tab_deg = units.rad_to_deg(tab)
    cols = {
        "t": t,
        "table_z": tab_deg[:, 2],
        "dv_y": dv[:, 1],
        "dtheta_z": dth[:, 2],
        "dtheta_x": dth[:, 0],
        "table_x": tab_deg[:, 0],
        "dv_z": dv[:, 2],
        "dtheta_y": dth[:, 1],
        "dv_x": dv[:, 0],
        "table_y": tab_deg[:, 1],
    }
    names = list(cols)
    lines = ["# handwritten", " , ".join(names)]  # spaces around names and values allowed
    for k in range(len(t)):
        lines.append(" , ".join(repr(float(cols[c][k])) for c in names))
    p = _write(tmp_path, "\r\n".join(lines) + "\r\n\r\n")  # CRLF and trailing blank line
    log = logs.read_imu_csv(p)
    np.testing.assert_array_equal(_bits(log.t_s), _bits(t))
    np.testing.assert_array_equal(_bits(log.dtheta_rad), _bits(dth))
    np.testing.assert_array_equal(_bits(log.dv_mps), _bits(dv))
    np.testing.assert_array_equal(_bits(log.table_rad), _bits(units.deg_to_rad(tab_deg)))


def test_comments_skipped_and_trailing_blank_lines_ignored(tmp_path):
    rows = _rows(4)
    text = "# c1\n#c2\n" + HEADER + "\n" + rows[0] + "\n# mid\n" + "\n".join(rows[1:]) + "\n# end\n\n  \n\n"
    log = logs.read_imu_csv(_write(tmp_path, text))
    assert log.t_s.shape == (4,)
    np.testing.assert_allclose(log.t_s, [0.01, 0.02, 0.03, 0.04], rtol=1e-15)
    np.testing.assert_array_equal(log.dtheta_rad[2], [1e-6, 2e-6, 3e-6])
    np.testing.assert_array_equal(log.dv_mps[3], [0.0, 0.0, 0.098])


def test_utf8_bom_accepted(tmp_path):
    log = logs.read_imu_csv(_write(tmp_path, b"\xef\xbb\xbf" + _good_text().encode()))
    assert log.t_s.shape == (5,)


def test_line_numbers_count_comment_lines(tmp_path):
    rows = _rows(5)
    rows[3] = rows[3].replace("2e-6", "x2")
    # lines: 1 '#', 2 '#', 3 header, 4 row0, 5 '#', 6 row1, 7 row2, 8 row3 (bad)
    text = "# a\n# b\n" + HEADER + "\n" + rows[0] + "\n# c\n" + "\n".join(rows[1:]) + "\n"
    with pytest.raises(ValueError) as e:
        logs.read_imu_csv(_write(tmp_path, text))
    msg = str(e.value)
    assert "line 8," in msg and "'dtheta_y'" in msg and "'x2'" in msg


def test_sixty_thousand_rows_round_trip(tmp_path):
    t, dth, dv, tab = _random_log(60_000, seed=3, table=True)
    p = tmp_path / "big.csv"
    log_writers.write_imu_csv(p, t, dth, dv, tab)
    log = logs.read_imu_csv(p, min_rows=60_000)
    np.testing.assert_array_equal(_bits(log.dv_mps), _bits(dv))


def test_jitter_inside_tolerance_accepted(tmp_path):
    rows = _rows(5)
    rows[2] = rows[2].replace(repr(0.03), repr(0.03 + 0.01 * 5e-7), 1)
    log = logs.read_imu_csv(_write(tmp_path, "\n".join([HEADER] + rows) + "\n"))
    assert log.dt_s == 0.01


# --------------------------------------------------------------------------- time stamps: jitter, gaps, rates


def _stamped(t, path):
    """A still log with stamps ``t`` (written with 6 decimals, as loggers do) and per-row increments."""
    lines = [HEADER] + [f"{v:.6f},1e-7,2e-7,{k * 1e-9:.3e},0,0,0.0979" for k, v in enumerate(t)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _jittered(n=3000, fs=100.0, jitter=50e-6, seed=0):
    """Stamps k/fs + uniform jitter, as read back from 6 decimals."""
    t = np.arange(1, n + 1) / fs + np.random.default_rng(seed).uniform(-jitter, jitter, n)
    return np.array([float(f"{v:.6f}") for v in t])


def test_jittered_stamps_read_as_the_uniform_log(tmp_path):
    clean = logs.read_imu_csv(_stamped(np.arange(1, 3001) / 100.0, tmp_path / "clean.csv"))
    log = logs.read_imu_csv(_stamped(_jittered(), tmp_path / "jit.csv"))  # +-50 us on 10 ms
    assert log.dt_s == clean.dt_s == 0.01  # the interval is the rate's, not the stamps'
    np.testing.assert_array_equal(_bits(log.dtheta_rad), _bits(clean.dtheta_rad))
    np.testing.assert_array_equal(_bits(log.dv_mps), _bits(clean.dv_mps))
    assert 0.5 < 100 * log.max_jitter <= 1.0 and clean.max_jitter < 1e-9
    assert log.fitted_dt_s == pytest.approx(0.01, rel=1e-6)
    assert log.t0_s == log.t_s[0] - 0.01 and abs(log.t0_s) <= 50e-6  # the start follows the first stamp
    assert log.gaps == () and log.rows_dropped == 0


@pytest.mark.parametrize("dev", [0.099, -0.099])
def test_jitter_up_to_the_tolerance_accepted(tmp_path, dev):
    t = np.arange(1, 101) / 100.0
    t[50] += dev * 0.01  # one stamp late/early: intervals 1+dev and 1-dev of the median
    log = logs.read_imu_csv(_stamped(t, tmp_path / "log.csv"))
    assert log.dt_s == 0.01 and log.max_jitter == pytest.approx(0.099, rel=1e-3)


@pytest.mark.parametrize("dev, line, pct", [(0.105, 52, "+10.50%"), (-0.105, 52, "-10.50%"), (0.45, 52, "+45.00%")])
def test_jitter_beyond_the_tolerance_refused(tmp_path, dev, line, pct):
    t = np.arange(1, 101) / 100.0
    t[50] += dev * 0.01
    p = _stamped(t, tmp_path / "log.csv")
    with pytest.raises(ValueError) as e:
        logs.read_imu_csv(p)
    msg = str(e.value)
    for part in (
        f"{p}: line {line}, column 't': sample interval",
        f"from t = 0.5 s at line {line - 1}",
        pct,
        "off the median interval 0.01 s",
        "beyond the jitter tolerance +-10%",
        "gaps='first-segment'",
    ):
        assert part in msg, msg


@pytest.mark.parametrize("missing", [1, 3, 250])
def test_gap_refused_naming_line_time_length_and_missing_samples(tmp_path, missing):
    t = _jittered(1000)
    t = np.concatenate([t[:400], t[400 + missing :]])
    p = _stamped(t, tmp_path / "log.csv")
    with pytest.raises(ValueError) as e:
        logs.read_imu_csv(p)
    msg = str(e.value)
    for part in (
        "line 402, column 't': gap of ",
        f"from t = {t[399]:.10g} s",
        "(line 401)",
        f"about {missing} missing sample(s)",
        "jitter tolerance +-10%",
        "never integrated across a gap",
        "the 400 row(s) before it: gaps='first-segment' (aligncore align --gaps first-segment)",
    ):
        assert part in msg, msg
    assert f"gap of {t[400] - t[399]:.6g} s" in msg


def test_first_segment_keeps_the_rows_before_the_first_fault(tmp_path):
    t = _jittered(1000)
    t = np.concatenate([t[:400], t[403:700], t[700:] - 600.0])  # a gap of 3, then a clock reset backwards
    p = _stamped(t, tmp_path / "log.csv")
    full = logs.read_imu_csv(_stamped(_jittered(1000), tmp_path / "clean.csv"))
    log = logs.read_imu_csv(p, gaps="first-segment")
    assert log.t_s.shape == (400,) and log.rows_dropped == 597 and log.dt_s == 0.01
    np.testing.assert_array_equal(log.t_s, full.t_s[:400])
    np.testing.assert_array_equal(log.dtheta_rad, full.dtheta_rad[:400])
    assert [(g.kind, g.line, g.row, g.missing) for g in log.gaps] == [("gap", 402, 400, 3), ("order", 699, 697, 0)]
    g = log.gaps[0]
    assert g.t_before_s == t[399] and g.t_after_s == t[400] and g.interval_s == t[400] - t[399]
    s = logs.timing_summary(log)
    import json

    assert json.loads(json.dumps(s)) == s
    assert s["rows_used"] == 400 and s["rows_dropped"] == 597 and s["sample_rate_hz"] == 100.0
    assert s["gaps_found"] == 2 and len(s["gaps"]) == 2
    assert s["dropped"] == {
        "from_line": 402,
        "from_t_s": t[400],
        "rows": 597,
        "reason": f"gap at line 402: interval {t[400] - t[399]:.6g} s, about 3 missing sample(s)",
    }
    with pytest.raises(ValueError, match=r"line 402, column 't': gap of .* about 3 missing"):
        logs.read_imu_csv(p)  # the default refuses


def test_first_segment_needs_enough_rows_before_the_fault(tmp_path):
    t = np.concatenate([np.arange(1, 6), np.arange(8, 101)]) / 100.0
    p = _stamped(t, tmp_path / "log.csv")
    assert logs.read_imu_csv(p, min_rows=5, gaps="first-segment").t_s.shape == (5,)
    with pytest.raises(ValueError) as e:
        logs.read_imu_csv(p, min_rows=10, gaps="first-segment")
    msg = str(e.value)
    assert "only 5 data row(s) before the first timing fault, need at least 10 (min_rows=10" in msg
    assert "line 7, column 't': gap of 0.03 s" in msg and "about 2 missing sample(s)" in msg
    t = np.concatenate([[0.01], np.arange(3, 101) / 100.0])
    with pytest.raises(ValueError, match=r"only 1 data row\(s\) before .*need at least 2 \(2 are needed"):
        logs.read_imu_csv(_stamped(t, tmp_path / "log1.csv"), gaps="first-segment")


def test_short_interval_refused_and_cut(tmp_path):
    t = np.arange(1, 101) / 100.0
    t = np.insert(t, 60, t[59] + 0.004)  # an extra sample 4 ms after the one before
    p = _stamped(t, tmp_path / "log.csv")
    with pytest.raises(ValueError, match=r"line 62, column 't': sample interval 0.004 s .* -60.00% off the median"):
        logs.read_imu_csv(p)
    log = logs.read_imu_csv(p, gaps="first-segment")
    assert log.t_s.shape == (60,) and [g.kind for g in log.gaps] == ["short", "short"]


@pytest.mark.parametrize("fs", [50.0, 125.0, 200.0, 400.0, 1000.0, 2000.0])
def test_rate_read_from_jittered_stamps(tmp_path, fs):
    jitter = min(50e-6, 0.025 / fs)  # 50 us, at most 2.5 % of the interval
    log = logs.read_imu_csv(_stamped(_jittered(int(30 * fs), fs, jitter), tmp_path / "log.csv"))
    assert log.dt_s == 1.0 / fs and round(1.0 / log.dt_s, 6) == fs
    assert logs.timing_summary(log)["sample_rate_hz"] == fs


@pytest.mark.parametrize("ppm, snapped", [(50.0, True), (-90.0, True), (300.0, False), (-1000.0, False)])
def test_stamp_clock_offset_snaps_to_the_whole_rate_within_100_ppm(tmp_path, ppm, snapped):
    t = np.arange(1, 6001) * 0.01 * (1 + ppm * 1e-6) + 1000.0
    log = logs.read_imu_csv(_stamped(t, tmp_path / "log.csv"))
    s = logs.timing_summary(log)
    assert s["stamp_rate_hz"] == pytest.approx(100.0 / (1 + ppm * 1e-6), rel=1e-8)
    if snapped:
        assert log.dt_s == 0.01 and s["stamp_rate_offset_ppm"] == pytest.approx(-ppm, rel=1e-3)
    else:
        assert log.dt_s == log.fitted_dt_s and log.dt_s == pytest.approx(0.01 * (1 + ppm * 1e-6), rel=1e-8)


def test_exact_rate_that_is_not_a_whole_number_of_hz(tmp_path):
    t = np.arange(1, 334) / 33.3
    log_writers.write_imu_csv(tmp_path / "log.csv", t, np.zeros((333, 3)), np.zeros((333, 3)))
    log = logs.read_imu_csv(tmp_path / "log.csv")
    assert round(1.0 / log.dt_s, 6) == 33.3


@pytest.mark.parametrize("bad", ["split", "", None, 1])
def test_bad_gaps_mode(tmp_path, bad):
    with pytest.raises(ValueError, match=r"gaps: expected one of 'refuse', 'first-segment', got"):
        logs.read_imu_csv(_write(tmp_path, _good_text()), gaps=bad)


def test_writer_accepts_jitter_and_refuses_gaps(tmp_path):
    t = _jittered(500)
    log_writers.write_imu_csv(tmp_path / "j.csv", t, np.zeros((500, 3)), np.zeros((500, 3)))
    np.testing.assert_array_equal(logs.read_imu_csv(tmp_path / "j.csv").t_s, t)
    t[300:] += 0.01
    with pytest.raises(
        ValueError, match=r"t_s\[300\]: interval 0.02\d* s is \+100.\d\d% off the median .* jitter tolerance \+-10%"
    ):
        log_writers.write_imu_csv(tmp_path / "j.csv", t, np.zeros((500, 3)), np.zeros((500, 3)))


# --------------------------------------------------------------------------- Unix-epoch stamps


EPOCH = 1700000000


def _epoch_text(n, fs=100, late_row=None, late="0", drop=()):
    """A still log stamped EPOCH + k/fs, written exactly in decimal; row ``late_row`` (0-based) ``late`` s late."""
    from decimal import Decimal

    lines = [HEADER]
    for k in range(1, n + 1):
        if k - 1 in drop:
            continue
        t = Decimal(EPOCH) + Decimal(k) / Decimal(fs)
        if k - 1 == late_row:
            t += Decimal(late)
        lines.append(f"{t},1e-7,2e-7,3e-7,0,0,{9.8 / fs!r}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("fs", [100, 1000])
def test_epoch_stamps_read_as_exactly_the_whole_rate_without_jitter(tmp_path, fs):
    p = _write(tmp_path, _epoch_text(6000, fs))
    log = logs.read_imu_csv(p)
    assert log.dt_s == 1.0 / fs and logs.timing_summary(log)["sample_rate_hz"] == fs
    assert log.max_jitter < 1e-9  # float64 stamps at 1.7e9 s: 2.4e-7 s steps, 2.4e-5 (100 Hz) of an interval
    assert log.fitted_dt_s == pytest.approx(1.0 / fs, rel=1e-12)
    # the log's time base is kept: t as read, t0 one interval before the first stamp
    assert log.t_s[0] == float(f"{EPOCH}.{'01' if fs == 100 else '001'}") and log.t0_s == pytest.approx(EPOCH, abs=1e-6)
    s = logs.timing_summary(log)
    assert s["t_first_s"] == log.t_s[0] and s["max_jitter_pct"] < 1e-7


def test_epoch_stamp_inside_the_jitter_band_is_jitter(tmp_path):
    # 9.9999 % late: inside the +-10 % band; float64 stamps at 1.7e9 s made it +10.0017 % (refused)
    p = _write(tmp_path, _epoch_text(100, late_row=5, late="0.00099999"))
    log = logs.read_imu_csv(p)
    assert log.dt_s == 0.01 and log.max_jitter == pytest.approx(0.099999, rel=1e-9)
    p = _write(tmp_path, _epoch_text(100, late_row=5, late="0.00100001"), "late.csv")
    with pytest.raises(
        ValueError,
        match=r"late\.csv: line 7, column 't': sample interval 0\.011 s \(from t = 1700000000\.05 s at line 6\) "
        r"is \+10\.00% off",
    ):
        logs.read_imu_csv(p)  # 10.0001 %: outside


def test_epoch_gap_message_gives_the_stamps_with_their_fraction(tmp_path):
    p = _write(tmp_path, _epoch_text(1000, drop={405}))
    with pytest.raises(ValueError) as e:
        logs.read_imu_csv(p)
    msg = str(e.value)
    assert (
        f"line 407, column 't': gap of 0.02 s from t = {EPOCH + 4}.05 s (line 406) to t = {EPOCH + 4}.07 s: "
        "2 x the median sample interval 0.01 s, about 1 missing sample(s)"
    ) in msg, msg
    log = logs.read_imu_csv(p, gaps="first-segment")
    assert log.t_s.shape == (405,) and log.gaps[0].interval_s == pytest.approx(0.02, rel=1e-12)


# --------------------------------------------------------------------------- sensor ranges


@pytest.mark.parametrize(
    "col, value, line, part",
    [
        (
            "dv_z",
            "1e308",
            3,
            "column 'dv_z': 1e+308 m/s in one sample exceeds any accelerometer's range (|dv| / dt <= 1000 m/s^2 "
            "per axis: |dv| <= 10 m/s at the 0.01 s sample interval); is dv in m/s per sample?",
        ),
        ("dv_x", "-10.5", 5, "column 'dv_x': -10.5 m/s in one sample exceeds any accelerometer's range"),
        (
            "dtheta_y",
            "2.0",
            4,
            "column 'dtheta_y': 2 rad in one sample exceeds any gyro's range (|dtheta| / dt <= 10000 deg/s "
            "per axis: |dtheta| <= 1.745 rad at the 0.01 s sample interval); is dtheta in rad per sample?",
        ),
    ],
)
def test_sample_beyond_a_sensor_range_is_refused(tmp_path, col, value, line, part):
    p = _write(tmp_path, _set_field(line - 2, col, value, n=50))
    with pytest.raises(ValueError) as e:
        logs.read_imu_csv(p)
    assert str(e.value) == f"{p}: line {line}, {part}" or (
        str(e.value).startswith(f"{p}: line {line}, ") and part in str(e.value)
    ), str(e.value)


def test_sensor_range_bounds_themselves_are_accepted(tmp_path):
    text = _set_field(1, "dv_z", "9.999", n=50)  # 999.9 m/s^2
    p = _write(tmp_path, text.replace("1e-6,2e-6", "1.745,-1.745", 1))  # 9998 deg/s on row 0
    log = logs.read_imu_csv(p)
    assert log.dv_mps[1, 2] == 9.999 and log.dtheta_rad[0, 0] == 1.745


# --------------------------------------------------------------------------- bad files


def _replace_row(k, old, new, n=5):
    rows = _rows(n)
    assert old in rows[k]
    rows[k] = rows[k].replace(old, new, 1)
    return "\n".join([HEADER] + rows) + "\n"


def _set_field(k, col, value, n=5):
    rows = _rows(n)
    fields = rows[k].split(",")
    fields[HEADER.split(",").index(col)] = value
    rows[k] = ",".join(fields)
    return "\n".join([HEADER] + rows) + "\n"


BAD_FILES = {
    # name: (text, min_rows, substrings the message must contain)
    "empty": ("", 1, ["empty file"]),
    "whitespace_only": ("\n  \n\n", 1, ["empty file"]),
    "comments_only": ("# nothing\n# here\n", 1, ["empty file"]),
    "header_only": (HEADER + "\n", 1, ["line 1", "no data rows"]),
    "header_only_after_comment": ("# c\n" + HEADER + "\n\n", 1, ["line 2", "no data rows"]),
    "missing_column": ("t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y\n0.01,0,0,0,0,0\n", 1, ["line 1", "missing column 'dv_z'"]),
    "unknown_extra_column": (HEADER + ",temp\n" + "0.01,0,0,0,0,0,0,25\n", 1, ["line 1", "column 8", "unknown column 'temp'"]),
    "misspelt_column": (HEADER.replace("dv_y", "dv_Y") + "\n0.01,0,0,0,0,0,0\n", 1, ["line 1", "unknown column 'dv_Y'"]),
    "duplicate_column": (
        "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z,dv_x\n0.01,0,0,0,0,0,0,0\n",
        1,
        ["line 1", "duplicate column 'dv_x'"],
    ),
    "empty_column_name": (HEADER + ",\n0.01,0,0,0,0,0,0,\n", 1, ["line 1", "column 8", "empty column name"]),
    "table_partial": (HEADER + ",table_x,table_y\n0.01,0,0,0,0,0,0,0,0\n", 1, ["line 1", "table", "'table_z'"]),
    "too_few_fields": (_replace_row(2, ",0.098", ""), 1, ["line 4", "expected 7 fields", "got 6", "'dv_z'"]),
    "too_many_fields": (_replace_row(1, ",0.098", ",0.098,1"), 1, ["line 3", "expected 7 fields", "got 8", "extra field"]),
    "non_numeric": (_set_field(2, "dv_y", "abc"), 1, ["line 4", "'dv_y'", "'abc'", "not a decimal number"]),
    "empty_value": (_set_field(0, "dtheta_z", ""), 1, ["line 2", "'dtheta_z'", "empty value"]),
    "underscore_number": (_set_field(3, "dv_x", "1_0"), 1, ["line 5", "'dv_x'", "'1_0'"]),
    "hex_number": (_set_field(1, "dtheta_x", "0x10"), 1, ["line 3", "'dtheta_x'", "'0x10'"]),
    "two_dots": (_set_field(4, "t", "0.0.5"), 1, ["line 6", "'t'", "'0.0.5'"]),
    "nan": (_set_field(2, "dtheta_x", "nan"), 1, ["line 4", "'dtheta_x'", "not finite"]),
    "NaN": (_set_field(1, "dv_z", "NaN"), 1, ["line 3", "'dv_z'", "not finite"]),
    "inf": (_set_field(3, "dtheta_y", "inf"), 1, ["line 5", "'dtheta_y'", "not finite"]),
    "minus_infinity": (_set_field(0, "dv_x", "-Infinity"), 1, ["line 2", "'dv_x'", "not finite"]),
    "overflow_to_inf": (_set_field(4, "dv_y", "1e999"), 1, ["line 6", "'dv_y'", "'1e999'", "not finite"]),
    "dv_beyond_range": (_set_field(1, "dv_z", "1e308"), 1, ["line 3", "column 'dv_z'", "1e+308 m/s", "accelerometer's range"]),
    "dtheta_beyond_range": (_set_field(2, "dtheta_x", "-3"), 1, ["line 4", "column 'dtheta_x'", "-3 rad", "gyro's range"]),
    "t_repeated": (_set_field(3, "t", repr(0.03)), 1, ["line 5", "'t'", "strictly increasing", "line 4"]),
    "t_decreasing": (_set_field(2, "t", "0.005"), 1, ["line 4", "'t'", "strictly increasing"]),
    "non_uniform": (
        _set_field(3, "t", repr(0.04 + 0.01 * 0.15)),
        1,
        ["line 5", "'t'", "0.0115 s", "+15.00% off the median interval 0.01 s", "jitter tolerance +-10%"],
    ),
    "gap": (
        "\n".join([HEADER] + _rows(3) + _rows(3, t0=0.04)) + "\n",
        1,
        [
            "line 5",
            "'t'",
            "gap of 0.02 s from t = 0.03 s (line 4) to t = 0.05 s",
            "2 x the median sample interval 0.01 s",
            "about 1 missing sample",
            "gaps='first-segment'",
            "--gaps first-segment",
        ],
    ),
    "too_few_rows": (_good_text(5), 10, ["found 5", "need at least 10", "min_rows=10"]),
    "one_row": (_good_text(1), 1, ["found 1", "need at least 2", "sample interval"]),
    "blank_line_inside": ("\n".join([HEADER] + _rows(2) + [""] + _rows(2, t0=0.02)) + "\n", 1, ["line 4", "blank line"]),
    "not_utf8": (HEADER.encode() + b"\n0.01,0,0,0,0,0,\xff\n", 1, ["line 2", "UTF-8"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_raises_with_location(tmp_path, case):
    text, min_rows, parts = BAD_FILES[case]
    p = _write(tmp_path, text)
    before = _snapshot(tmp_path)
    with pytest.raises(ValueError) as e:
        logs.read_imu_csv(p, min_rows=min_rows)
    msg = str(e.value)
    assert str(p) in msg
    for part in parts:
        assert part in msg, f"{part!r} not in {msg!r}"
    assert _snapshot(tmp_path) == before  # a failed read creates and changes nothing


def test_bad_file_cases_are_otherwise_good(tmp_path):
    # the helpers themselves produce a readable file, so each bad case fails for its own reason
    assert logs.read_imu_csv(_write(tmp_path, _good_text(5))).t_s.shape == (5,)
    assert logs.read_imu_csv(_write(tmp_path, _set_field(2, "dv_y", "-1.5e-3"))).dv_mps[2, 1] == -1.5e-3
    assert logs.read_imu_csv(_write(tmp_path, _good_text(10)), min_rows=10).t_s.shape == (10,)


def test_missing_file(tmp_path):
    p = tmp_path / "nope.csv"
    with pytest.raises(ValueError, match="nope.csv: cannot read"):
        logs.read_imu_csv(p)
    assert not p.exists()
    assert list(tmp_path.iterdir()) == []


def test_unreadable_path_is_a_directory(tmp_path):
    with pytest.raises(ValueError, match="cannot read"):
        logs.read_imu_csv(tmp_path)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "3", None])
def test_bad_min_rows(tmp_path, bad):
    p = _write(tmp_path, _good_text())
    with pytest.raises(ValueError, match="min_rows"):
        logs.read_imu_csv(p, min_rows=bad)


# --------------------------------------------------------------------------- writing


def _good_args(n=4):
    t = 0.01 * np.arange(1, n + 1)
    return t, np.full((n, 3), 1e-6), np.full((n, 3), 0.098)


@pytest.mark.parametrize(
    "arg, value, part",
    [
        ("t_s", np.array([0.01, 0.02, np.nan, 0.04]), "t_s[2]: must be finite"),
        ("dtheta_rad", np.array([[0, 0, 0]] * 3 + [[0, np.inf, 0]]), "dtheta_rad[3, 1]: must be finite"),
        ("dv_mps", np.full((4, 3), np.nan), "dv_mps[0, 0]: must be finite"),
        ("table_rad", np.array([[0, 0, 0]] * 3 + [[0, 0, np.nan]]), "table_rad[3, 2]: must be finite"),
        ("dv_mps", np.zeros((4, 2)), "dv_mps: expected shape (4, 3), got (4, 2)"),
        ("dtheta_rad", np.zeros((3, 3)), "dtheta_rad: expected shape (4, 3)"),
        ("table_rad", np.zeros(4), "table_rad: expected shape (4, 3)"),
        ("t_s", np.zeros((4, 1)), "t_s: expected shape (N,)"),
        ("t_s", np.array([0.01, 0.02, 0.02, 0.03]), "t_s[2]: must be greater"),
        ("t_s", np.array([0.01, 0.02, 0.03, 0.05]), "t_s[3]: interval"),
        ("dv_mps", [["a", "b", "c"]] * 4, "dv_mps: expected an array of real numbers"),
        ("dv_mps", np.ones((4, 3), dtype=bool), "dv_mps: expected an array of real numbers"),
    ],
)
def test_failed_write_leaves_existing_file_unchanged(tmp_path, arg, value, part):
    p = tmp_path / "imu.csv"
    t, dth, dv = _good_args()
    log_writers.write_imu_csv(p, t, dth, dv)
    before = _snapshot(tmp_path)
    kwargs = {"t_s": t, "dtheta_rad": dth, "dv_mps": dv, "table_rad": None}
    kwargs[arg] = value
    with pytest.raises(ValueError) as e:
        log_writers.write_imu_csv(p, **kwargs)
    assert part in str(e.value), str(e.value)
    assert _snapshot(tmp_path) == before  # same bytes, no temp file left


def test_write_needs_two_samples(tmp_path):
    with pytest.raises(ValueError, match="t_s: expected at least 2 samples, got 1"):
        log_writers.write_imu_csv(tmp_path / "x.csv", [0.01], [[0, 0, 0]], [[0, 0, 0]])
    assert list(tmp_path.iterdir()) == []


def test_write_is_atomic_when_rename_fails(tmp_path, monkeypatch):
    import aligncore.io.atomic as atomic

    p = tmp_path / "imu.csv"
    t, dth, dv = _good_args()
    log_writers.write_imu_csv(p, t, dth, dv)
    before = _snapshot(tmp_path)

    def broken_replace(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(atomic.os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk gone"):
        log_writers.write_imu_csv(p, t, 2 * dth, dv)
    assert _snapshot(tmp_path) == before


def test_written_file_layout(tmp_path):
    p = tmp_path / "imu.csv"
    log_writers.write_imu_csv(p, [0.1, 0.2], [[0.1, 0, 0], [0, 0, 0]], [[0, 0, 9.8], [0, 0, 9.8]])
    lines = p.read_text().splitlines()
    assert lines[0].startswith("#")
    assert lines[1] == HEADER
    assert lines[2] == "0.10000000000000001,0.10000000000000001,0,0,0,0,9.8000000000000007"
    assert len(lines) == 4 and p.read_text().endswith("\n")


# --------------------------------------------------------------------------- attitude output


def test_attitude_csv_without_sigma(tmp_path):
    p = tmp_path / "att.csv"
    t = np.array([1.0, 2.0, 4.0])  # need not be uniform
    att = np.array([[0.01, -0.02, 3.0], [0.0, 0.0, -3.1], [1e-7, 2e-7, np.pi]])
    log_writers.write_attitude_csv(p, t, att)
    lines = p.read_text().splitlines()
    assert lines[0].startswith("#")
    assert lines[1] == "t,pitch_deg,roll_deg,yaw_deg"
    data = np.loadtxt(p, delimiter=",", comments="#", skiprows=2)
    np.testing.assert_array_equal(_bits(data[:, 0]), _bits(t))
    np.testing.assert_array_equal(_bits(data[:, 1:]), _bits(units.rad_to_deg(att)))


def test_attitude_csv_with_sigma(tmp_path):
    p = tmp_path / "att.csv"
    t = np.array([10.0, 20.0])
    att = np.array([[0.01, -0.02, 3.0], [0.0, 0.0, -3.1]])
    sig = units.arcsec_to_rad(np.array([[5.0, 6.0, 120.0], [4.0, 5.0, 60.0]]))
    log_writers.write_attitude_csv(p, t, att, sig)
    lines = p.read_text().splitlines()
    assert lines[1] == "t,pitch_deg,roll_deg,yaw_deg,sigma_pitch_arcsec,sigma_roll_arcsec,sigma_yaw_arcsec"
    data = np.loadtxt(p, delimiter=",", comments="#", skiprows=2)
    np.testing.assert_array_equal(_bits(data[:, 4:]), _bits(units.rad_to_arcsec(sig)))
    np.testing.assert_allclose(data[:, 4:], [[5.0, 6.0, 120.0], [4.0, 5.0, 60.0]], rtol=1e-14)


@pytest.mark.parametrize(
    "arg, value, part",
    [
        ("pitch_roll_yaw_rad", np.array([[0, 0, np.nan], [0, 0, 0]]), "pitch_roll_yaw_rad[0, 2]: must be finite"),
        ("sigma_rad", np.array([[0, 0, 0], [0, np.inf, 0]]), "sigma_rad[1, 1]: must be finite"),
        ("sigma_rad", np.array([[0, 0, 0], [0, -1e-6, 0]]), "sigma_rad[1, 1]: must be >= 0"),
        ("sigma_rad", np.zeros((2, 2)), "sigma_rad: expected shape (2, 3)"),
        ("t_s", np.array([2.0, 1.0]), "t_s[1]: must be greater"),
        ("t_s", np.array([1.0, np.nan]), "t_s[1]: must be finite"),
    ],
)
def test_failed_attitude_write_leaves_existing_file_unchanged(tmp_path, arg, value, part):
    p = tmp_path / "att.csv"
    kwargs = {"t_s": np.array([1.0, 2.0]), "pitch_roll_yaw_rad": np.zeros((2, 3)), "sigma_rad": np.zeros((2, 3))}
    log_writers.write_attitude_csv(p, **kwargs)
    before = _snapshot(tmp_path)
    kwargs[arg] = value
    with pytest.raises(ValueError) as e:
        log_writers.write_attitude_csv(p, **kwargs)
    assert part in str(e.value), str(e.value)
    assert _snapshot(tmp_path) == before


def test_written_files_get_the_users_umask_not_the_temporary_files_0600(tmp_path):
    import os

    from aligncore.io.atomic import atomic_write_text

    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        os.umask(0o077)
        atomic_write_text(tmp_path / "b.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.txt").stat().st_mode & 0o777 == 0o600


# --------------------------------------------------------------------------- reading in blocks (issue 39)


@pytest.fixture
def tiny_blocks(monkeypatch):
    """The reader's blocks cut to 16 bytes: every line falls in a block of its own or across two reads."""
    monkeypatch.setattr(logs, "READ_BLOCK_BYTES", 16)


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_read_in_blocks_names_the_same_line_and_column(tmp_path, case, tiny_blocks):
    text, min_rows, parts = BAD_FILES[case]
    with pytest.raises(ValueError) as e:
        logs.read_imu_csv(_write(tmp_path, text), min_rows=min_rows)
    for part in parts:
        assert part in str(e.value), f"{part!r} not in {str(e.value)!r}"


@pytest.mark.parametrize("t0", [100.0, 1_700_000_000.0])  # plain and Unix-epoch stamps (exact offsets per block)
def test_a_log_read_in_blocks_is_the_log_read_whole(tmp_path, monkeypatch, t0):
    t, dth, dv, tab = _random_log(300, table=True)
    t = t - 100.0 + t0
    p = tmp_path / "imu.csv"
    log_writers.write_imu_csv(p, t, dth, dv, table_rad=tab)
    p.write_bytes(b"\xef\xbb\xbf# a comment\n" + p.read_bytes() + b"\n\n")  # a BOM, a comment, trailing blank lines
    whole = logs.read_imu_csv(p)
    monkeypatch.setattr(logs, "READ_BLOCK_BYTES", 100)
    blocks = logs.read_imu_csv(p)
    for a, b in zip(whole, blocks):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b
    assert whole.dt_s == 0.01  # the whole rate, epoch stamps included
