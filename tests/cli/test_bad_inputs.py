"""The bad-input catalogue: every entry is refused with a ValueError (library) or exit code 2
and one line (CLI) that names the field and the value; nothing becomes NaN or is clamped.

Sample-rate boundaries (documented behaviour, tested at the end): a segment boundary need
not fall on a sample; the increments of the sample that straddles it integrate the
closed-form rates across the boundary (3-point Gauss-Legendre). Only the run's total time
must be a whole number of samples, and the filter and record periods whole numbers of
samples.
"""

import math

import jax.numpy as jnp
import pytest

from aligncore import filter as kf
from aligncore.io import imu_files, logs, scheme_files
from aligncore.physics import earth, scheme, signals
from aligncore.physics import sensor_errors as se
from aligncore.studies import montecarlo as mc
from optimize import cli as opt_cli

NAN, INF = float("nan"), float("inf")
from support import SHORT_SCHEME as SHORT  # noqa: E402


def _scheme_toml(tmp_path, body, name="s.toml"):
    p = tmp_path / name
    p.write_text(body)
    return str(p)


TWO = '[[segments]]\nkind = "dwell"\nduration = 295.0\n\n[[segments]]\nkind = "rotate"\naxis = "z"\nangle_deg = 180.0\nduration = 10.0\n\n' \
      '[[segments]]\nkind = "dwell"\nduration = 295.0\n'

LIBRARY = {
    # schemes
    "negative dwell": (lambda p: scheme.Dwell(-5.0), r"duration_s: must be > 0, got -5"),
    "zero dwell": (lambda p: scheme.Dwell(0.0), r"duration_s: must be > 0, got 0"),
    "NaN duration": (lambda p: scheme.Dwell(NAN), r"duration_s: .*nan"),
    "inf angle": (lambda p: scheme.Rotate("z", INF, 10.0), r"angle_rad: .*inf"),
    "zero-angle rotation": (lambda p: scheme.Rotate("z", 0.0, 10.0), r"angle_rad: a rotation needs a non-zero angle"),
    "ramp longer than half the turn": (lambda p: scheme.Rotate("z", 1.0, 10.0, 6.0), r"ramp_s: must be <= half the duration, 5 s, got 6"),
    "unknown axis": (lambda p: scheme.Rotate("w", 1.0, 10.0), r"axis: must be one of x, y, z; got 'w'"),
    "unknown preset": (lambda p: scheme_files.resolve("four-position"), r"scheme: 'four-position' is neither a preset"),
    "misspelt scheme key": (lambda p: scheme_files.load(_scheme_toml(p, '[[segments]]\nkind = "dwell"\ndurration = 5.0\n')),
                            r"segments\[0\]: unknown key 'durration'"),
    "segments do not sum to the requested time": (lambda p: scheme_files.resolve(_scheme_toml(p, TWO), 500.0),
                                                  r"alignment_time_s: scheme .* lasts 600 s, not the requested 500 s"),
    "turn faster than the rate limit": (lambda p: scheme.check_rate_limit(
        scheme.Scheme("fast", [scheme.Dwell(10.0), scheme.Rotate("z", math.pi, 2.0), scheme.Dwell(10.0)])),
        r"segments\[1\]: peak rate 180 deg/s .* exceeds the rate limit 36 deg/s"),
    "preset too short for its turns": (lambda p: scheme.preset("three-position", 30.0), r"alignment_time_s: must be > 40, got 30"),
    "rotation preset off its 60 s legs": (lambda p: scheme.preset("rotation", 90.0), r"alignment_time_s: the rotation preset needs a multiple of 60 s, got 90"),
    "scheme file is not TOML": (lambda p: scheme_files.load(_scheme_toml(p, "segments = [")), r"s\.toml: not valid TOML"),
    # IMU specs
    "misspelt IMU key": (lambda p: imu_files.loads('gyro_bias_dhp = 0.01\n'), r"imu: unknown key 'gyro_bias_dhp'"),
    "a number written as a TOML string": (lambda p: imu_files.loads('gyro_bias_dph = "0.002"\n'),
                                          r"imu\.gyro_bias_dph: expected a number, got '0\.002'"),
    "a duration written as a TOML string": (lambda p: scheme_files.loads('[[segments]]\nkind = "dwell"\nduration = "60"\n'),
                                            r"segments\[0\]\.duration: expected a number, got '60'"),
    "a duration with an underscore, as a string": (lambda p: scheme_files.loads('[[segments]]\nkind = "dwell"\nduration = "6_0"\n'),
                                                   r"segments\[0\]\.duration: expected a number, got '6_0'"),
    "an angle written as a TOML string": (lambda p: scheme_files.loads(
        '[[segments]]\nkind = "rotate"\naxis = "z"\nangle_deg = "180"\nduration = 10.0\n'), r"segments\[0\]\.angle_deg: expected a number"),
    "negative ARW": (lambda p: se.make_spec(gyro_arw_dpsh=-0.001), r"imu\.gyro_arw_dpsh\[0\]: must be >= 0, got -0.001"),
    "NaN accel bias": (lambda p: se.make_spec(accel_bias_ug=[10.0, NAN, 10.0]), r"imu\.accel_bias_ug\[1\]: .*nan"),
    "Markov drift without its time constant": (lambda p: se.make_spec(gyro_markov_dph=0.001), r"imu\.gyro_markov_tau_s: missing"),
    "unknown IMU preset": (lambda p: imu_files.resolve("tactical"), r"imu: 'tactical' is neither a preset"),
    # sites
    "latitude at the pole": (lambda p: earth.site(90.0), r"latitude_deg: must be < 90, got 90"),
    "latitude beyond the pole": (lambda p: earth.site(-95.0), r"latitude_deg: must be > -90, got -95"),
    "latitude within 2 deg of a pole": (lambda p: kf.make_setup(SHORT, se.preset("paper"), site=earth.site(88.5)),
                                        r"latitude_deg: 88.5 is within 2 deg of a pole"),
    "NaN longitude": (lambda p: earth.site(34.2, NAN), r"longitude_deg: .*nan"),
    # filter configurations
    "unknown scale-factor axis": (lambda p: kf.FilterConfig(gyro_sf_axes="zw"), r"filter\.gyro_sf_axes: .*'zw'"),
    "unknown covariance mode": (lambda p: kf.FilterConfig(covariance="exact"), r"filter\.covariance: .*'exact'"),
    "update rate that does not divide the sample rate": (lambda p: kf.steps(kf.RunConfig(filter=kf.FilterConfig(update_hz=30.0))),
                                                         r"filter\.update_hz: 30 Hz does not divide the sample rate 100 Hz"),
    "zero measurement noise": (lambda p: kf.make_tuning(se.preset("paper"), velocity_noise_mps=0.0), r"filter\.velocity_noise_mps\[0\]: must be > 0"),
    "float32 state": (lambda p: kf.nominal_covariance(kf.make_setup(SHORT, se.preset("paper"), dtype=jnp.float32),
                                                         kf.RunConfig(time_s=30.0)), r"setup: navigation-grade runs need float64, got float32"),
    "run time not a whole number of samples": (lambda p: signals.num_samples(600.005, 100.0), r"sample_rate_hz: total time 600.005 s is not a whole number"),
    # Monte Carlo sizes
    "zero runs": (lambda p: mc.check_range(0, None, None), r"runs: must be a whole number >= 1, got 0"),
    "a scheme longer than a day": (lambda p: scheme.Scheme("long", [scheme.Dwell(1e7)]), r"segments: scheme 'long' lasts 1e\+07 s, more than"),
    "a coarse window longer than the log": (lambda p: kf.window_samples(1e308, 0.01, 100), r"coarse_window_s: 1e\+308 s is not inside the record of 1 s"),
    "a negative seed": (lambda p: mc.simulate(kf.make_setup(SHORT, se.preset("paper")), kf.RunConfig(time_s=30.0), 8, seed=-1),
                        r"seed: must be a whole number in \[0, 2\*\*32\), got -1"),
    "negative runs": (lambda p: mc.check_range(-5, None, None), r"runs: must be a whole number >= 1, got -5"),
    "run range off the blocks": (lambda p: mc.check_range(1000, 50, 1000), r"run_range: 50:1000 must start and end on a multiple of 100"),
    # CSV logs
    "empty CSV": (lambda p: logs.read_imu_csv(_scheme_toml(p, "", "log.csv")), r"log\.csv: empty file"),
    "header-only CSV": (lambda p: logs.read_imu_csv(_scheme_toml(p, "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n", "log.csv")),
                        r"log\.csv: line 1: header only"),
    "non-monotonic CSV time": (lambda p: logs.read_imu_csv(_scheme_toml(
        p, "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0.02,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n0.03,0,0,0,0,0,0\n", "log.csv"), min_rows=2),
        r"log\.csv: .*t"),
    "NaN in a CSV log": (lambda p: logs.read_imu_csv(_scheme_toml(
        p, "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0.01,0,0,0,0,0,0\n0.02,0,nan,0,0,0,0\n", "log.csv")),
        r"log\.csv: line 3.*dtheta_y.*'nan' is not finite"),
    "CSV log shorter than one filter step": (lambda p: kf.align_log(logs.read_imu_csv(_scheme_toml(
        p, "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n" + "".join(f"{0.01 * (i + 1):.2f},0,0,0,0,0,9.8e-2\n" for i in range(5)), "log.csv")),
        earth.site(), kf.make_tuning(se.preset("paper")), kf.RunConfig(), initial_euler_rad=[0.0, 0.0, 0.0]),
        r"log: 5 rows are fewer than one filter step of 10 samples"),
}


@pytest.mark.parametrize("case", sorted(LIBRARY))
def test_library_refuses(case, tmp_path):
    fn, match = LIBRARY[case]
    with pytest.raises(ValueError, match=match):
        fn(tmp_path)


CLI = {
    "zero runs": (["compare", "--runs", "0"], "runs: must be a whole number >= 1, got '0'"),
    "negative runs": (["compare", "--runs", "-3"], "runs: must be a whole number >= 1, got '-3'"),
    "output directory is a file": (["compare", "--out", "afile"], "out: 'afile' exists and is not a directory"),
    "output directory under a file": (["compare", "--out", "afile/sub"], "out: 'afile/sub' lies under 'afile', which is a file"),
    "align output under a file": (["align", "missing.csv", "--coarse", "--out", "afile/res"], "out: 'afile/res' lies under 'afile'"),
    "latitude at the pole": (["compare", "--lat", "90"], "latitude_deg: must be < 90, got 90"),
    "latitude near the pole": (["compare", "--lat", "-89"], "latitude_deg: -89 is within 2 deg of a pole"),
    "NaN height": (["compare", "--height", "nan"], "height_m:"),
    "unknown scheme": (["compare", "--schemes", "two-position,bogus"], "scheme: 'bogus' is neither a preset"),
    "turn faster than the rate limit": (["compare", "--rate-limit", "20"], "segments[1]: peak rate 36 deg/s of scheme 'two-position' exceeds the rate limit 20 deg/s"),
    "negative rate limit": (["compare", "--rate-limit", "-1"], "rate_limit_dps: must be > 0, got -1"),
    "time the file does not last": (["compare", "--schemes", "s.toml", "--time", "500"], "lasts 600 s, not the requested 500 s"),
    "run time off the samples": (["compare", "--schemes", "two-position", "--time", "600.005"],
                                 "sample_rate_hz: total time 600.005 s is not a whole number of samples at 100 Hz"),
    "update rate off the sample rate": (["compare", "--rate", "33.3"], "filter.update_hz: 10 Hz does not divide the sample rate 33.3 Hz"),
    "unknown filter": (["compare", "--filter", "14"], "argument --filter: invalid choice: '14'"),
    "open loop with the shared covariance from a degree start": (["compare", "--open-loop"],
        "phi0_deg: an open-loop filter with the nominal covariance holds for start errors up to 0.05 deg, got 1 deg"),
    "initial velocity sigma below the velocity noise": (["compare", "--initial-velocity-sigma", "1e-5"],
        "filter.initial_velocity_sigma_mps[0]: 1e-05 m/s is below the per-update velocity noise 0.0001 m/s"),
    "unknown specific-force model": (["compare", "--specific-force", "none"], "argument --specific-force: invalid choice: 'none'"),
    "unknown tuning mode": (["align", "missing.csv", "--coarse", "--tuning", "guess"], "argument --tuning: invalid choice: 'guess'"),
    "misspelt IMU key": (["compare", "--imu", "bad_imu.toml"], "unknown key 'gyro_bias_dhp'"),
    "missing log": (["align", "missing.csv", "--coarse"], "missing.csv: cannot read IMU log"),
    "zero iterations": (["optimize", "--iterations", "0"], "iterations: must be a whole number >= 1, got '0'"),
    "absurd sample rate": (["compare", "--rate", "1e308"], "fs_hz: must be <= 10000, got 1e+308"),
    "absurd sample rate of a free run": (["simulate", "--rate", "1e308"], "sample_rate_hz: must be <= 10000, got 1e+308"),
    "absurd update rate": (["compare", "--update-hz", "1e-320"], "Hz does not divide the sample rate 100 Hz"),
    "absurd alignment time": (["compare", "--time", "1e308"], "alignment_time_s: must be <= 86400, got 1e+308"),
    "a seed beyond 32 bits": (["compare", "--seed", str(2**63)], "seed: must be a whole number in [0, 2**32)"),
    "a seed beyond 32 bits for a free run": (["simulate", "--seed", str(2**63)], "seed: must be a whole number in [0, 2**32)"),
    "a billion runs": (["compare", "--runs", "1000000000"], "runs: at most 10,000,000 per study"),
    "zero chunk": (["compare", "--chunk", "0"], "chunk_size: must be a whole number >= 1, got 0"),
    "negative chunk": (["compare", "--chunk", "-1"], "chunk_size: must be a whole number >= 1, got -1"),
    "zero devices": (["compare", "--devices", "0"], "n_devices: must be a whole number >= 1, got 0"),
    "run range beyond the runs": (["compare", "--run-range", "0:100", "--runs", "8"],
                                  "run_range: must satisfy 0 <= start < stop <= runs (8), got 0:100"),
    "initial attitude that is not a number": (["align", "log.csv", "--initial-attitude", "0,x,0"], "initial-attitude[1]: expected a number, got 'x'"),
    "unknown option": (["compare", "--runz", "5"], "unrecognized arguments: --runz 5"),
}


@pytest.mark.parametrize("case", sorted(CLI))
def test_cli_exits_2_with_one_line(case, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "s.toml").write_text(TWO)
    (tmp_path / "bad_imu.toml").write_text("gyro_bias_dhp = 0.01\n")
    out = tmp_path / "out" / "compare"
    (out / ".partial" / "0").mkdir(parents=True)
    (out / "summary.json").write_text("earlier result")
    interrupted = {".partial/study.json": "{}\n", ".partial/0/block_0.npz": "an interrupted study's finished block"}
    for name, text in interrupted.items():
        (out / name).write_text(text)
    argv, msg = CLI[case]
    try:
        rc = opt_cli.main(argv)
    except SystemExit as e:  # argparse's own refusals
        rc = e.code
    captured = capsys.readouterr()
    err = captured.err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert msg in lines[0], lines[0]
    assert (out / "summary.json").read_text() == "earlier result"  # a refused command never touches earlier results
    assert sorted(p.name for p in out.iterdir()) == [".partial", "summary.json"]  # nor creates anything
    assert all((out / name).read_text() == text for name, text in interrupted.items())  # nor deletes checkpoints
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == [".partial", ".partial/0", *sorted(interrupted), "summary.json"]
    assert captured.out == ""  # not even the first scheme's line


def test_catalogue_is_complete():
    assert len(LIBRARY) + len(CLI) >= 25


def test_segment_boundaries_need_not_fall_on_samples():
    """A turn from 10.005 s to 15.005 s (mid-sample at 100 Hz) is integrated across both
    boundaries: the z increments sum to the turn plus the earth rate's vertical part."""
    s = scheme.Scheme("off-grid", [scheme.Dwell(10.005), scheme.Rotate("z", math.pi, 5.0), scheme.Dwell(4.995)])
    site = earth.site()
    n = signals.num_samples(scheme.total_time_s(s), 100.0)
    dth, _ = signals.ideal_increments(scheme.to_profile(s), site, jnp.eye(3), jnp.arange(1, n + 1) * 0.01, 0.01)
    expected = math.pi + earth.OMEGA_IE_RADPS * math.sin(site.lat_rad) * scheme.total_time_s(s)
    assert float(jnp.sum(dth[:, 2])) == pytest.approx(expected, abs=1e-9)
