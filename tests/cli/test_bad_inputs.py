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

import aligncore as ac
from aligncore import filter as kf
from aligncore.io import imu_files, logs, scheme_files
from aligncore.physics import earth, scheme, signals
from aligncore.physics import sensor_errors as se
from aligncore.studies import montecarlo as mc
from optimize import cli as opt_cli

NAN, INF = float("nan"), float("inf")
H = "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n"
from support import SHORT_SCHEME as SHORT  # noqa: E402


def _scheme_toml(tmp_path, body, name="s.toml"):
    p = tmp_path / name
    p.write_text(body)
    return str(p)


TWO = (
    '[[segments]]\nkind = "dwell"\nduration = 295.0\n\n'
    '[[segments]]\nkind = "rotate"\naxis = "z"\nangle_deg = 180.0\nduration = 10.0\n\n'
    '[[segments]]\nkind = "dwell"\nduration = 295.0\n'
)

STILL_LOG = H + "".join(f"{0.01 * (i + 1):.2f},0,5e-7,4e-7,0,0,0.0979\n" for i in range(1000))
JERK = (
    '[[segments]]\nkind = "dwell"\nduration = 25.0\n\n'
    '[[segments]]\nkind = "rotate"\naxis = "z"\nangle_deg = 180.0\nduration = 10.0\nramp = 0.001\n\n'
    '[[segments]]\nkind = "dwell"\nduration = 25.0\n'
)

LIBRARY = {
    # schemes
    "negative dwell": (lambda p: scheme.Dwell(-5.0), r"duration_s: must be > 0, got -5"),
    "zero dwell": (lambda p: scheme.Dwell(0.0), r"duration_s: must be > 0, got 0"),
    "NaN duration": (lambda p: scheme.Dwell(NAN), r"duration_s: .*nan"),
    "inf angle": (lambda p: scheme.Rotate("z", INF, 10.0), r"angle_rad: .*inf"),
    "zero-angle rotation": (lambda p: scheme.Rotate("z", 0.0, 10.0), r"angle_rad: a rotation needs a non-zero angle"),
    "ramp longer than half the turn": (
        lambda p: scheme.Rotate("z", 1.0, 10.0, 6.0),
        r"ramp_s: must be <= half the duration, 5 s, got 6",
    ),
    "unknown axis": (lambda p: scheme.Rotate("w", 1.0, 10.0), r"axis: must be one of x, y, z; got 'w'"),
    "unknown preset": (lambda p: scheme_files.resolve("four-position"), r"scheme: 'four-position' is neither a preset"),
    "misspelt scheme key": (
        lambda p: scheme_files.load(_scheme_toml(p, '[[segments]]\nkind = "dwell"\ndurration = 5.0\n')),
        r"segments\[0\]: unknown key 'durration'",
    ),
    "segments do not sum to the requested time": (
        lambda p: scheme_files.resolve(_scheme_toml(p, TWO), 500.0),
        r"alignment_time_s: scheme .* lasts 600 s, not the requested 500 s",
    ),
    "turn faster than the rate limit": (
        lambda p: scheme.check_rate_limit(
            scheme.Scheme("fast", [scheme.Dwell(10.0), scheme.Rotate("z", math.pi, 2.0), scheme.Dwell(10.0)])
        ),
        r"segments\[1\]: peak rate 180 deg/s .* exceeds the rate limit 36 deg/s",
    ),
    "preset too short for its turns": (
        lambda p: scheme.preset("three-position", 30.0),
        r"alignment_time_s: must be > 40, got 30",
    ),
    "rotation preset off its 60 s legs": (
        lambda p: scheme.preset("rotation", 90.0),
        r"alignment_time_s: the rotation preset needs a multiple of 60 s, got 90",
    ),
    "scheme file is not TOML": (lambda p: scheme_files.load(_scheme_toml(p, "segments = [")), r"s\.toml: not valid TOML"),
    # IMU specs
    "misspelt IMU key": (lambda p: imu_files.loads("gyro_bias_dhp = 0.01\n"), r"imu: unknown key 'gyro_bias_dhp'"),
    "a number written as a TOML string": (
        lambda p: imu_files.loads('gyro_bias_dph = "0.002"\n'),
        r"imu\.gyro_bias_dph: expected a number, got '0\.002'",
    ),
    "a duration written as a TOML string": (
        lambda p: scheme_files.loads('[[segments]]\nkind = "dwell"\nduration = "60"\n'),
        r"segments\[0\]\.duration: expected a number, got '60'",
    ),
    "a duration with an underscore, as a string": (
        lambda p: scheme_files.loads('[[segments]]\nkind = "dwell"\nduration = "6_0"\n'),
        r"segments\[0\]\.duration: expected a number, got '6_0'",
    ),
    "an angle written as a TOML string": (
        lambda p: scheme_files.loads('[[segments]]\nkind = "rotate"\naxis = "z"\nangle_deg = "180"\nduration = 10.0\n'),
        r"segments\[0\]\.angle_deg: expected a number",
    ),
    "negative ARW": (lambda p: se.make_spec(gyro_arw_dpsh=-0.001), r"imu\.gyro_arw_dpsh\[0\]: must be >= 0, got -0.001"),
    "NaN accel bias": (lambda p: se.make_spec(accel_bias_ug=[10.0, NAN, 10.0]), r"imu\.accel_bias_ug\[1\]: .*nan"),
    "Markov drift without its time constant": (lambda p: se.make_spec(gyro_markov_dph=0.001), r"imu\.gyro_markov_tau_s: missing"),
    "unknown IMU preset": (lambda p: imu_files.resolve("tactical"), r"imu: 'tactical' is neither a preset"),
    # sites
    "latitude at the pole": (lambda p: earth.site(90.0), r"latitude_deg: must be < 90, got 90"),
    "latitude beyond the pole": (lambda p: earth.site(-95.0), r"latitude_deg: must be > -90, got -95"),
    "latitude within 2 deg of a pole": (
        lambda p: kf.make_setup(SHORT, se.preset("paper"), site=earth.site(88.5)),
        r"latitude_deg: 88.5 is within 2 deg of a pole",
    ),
    "NaN longitude": (lambda p: earth.site(34.2, NAN), r"longitude_deg: .*nan"),
    # filter configurations
    "unknown scale-factor axis": (lambda p: kf.FilterConfig(gyro_sf_axes="zw"), r"filter\.gyro_sf_axes: .*'zw'"),
    "unknown covariance mode": (lambda p: kf.FilterConfig(covariance="exact"), r"filter\.covariance: .*'exact'"),
    "update rate that does not divide the sample rate": (
        lambda p: kf.config.steps(kf.RunConfig(filter=kf.FilterConfig(update_hz=30.0))),
        r"filter\.update_hz: 30 Hz does not divide the sample rate 100 Hz",
    ),
    "zero measurement noise": (
        lambda p: kf.make_tuning(se.preset("paper"), velocity_noise_mps=0.0),
        r"filter\.velocity_noise_mps\[0\]: must be > 0",
    ),
    "float32 state": (
        lambda p: kf.nominal_covariance(kf.make_setup(SHORT, se.preset("paper"), dtype=jnp.float32), kf.RunConfig(time_s=30.0)),
        r"setup: navigation-grade runs need float64, got float32",
    ),
    "run time not a whole number of samples": (
        lambda p: signals.num_samples(600.005, 100.0),
        r"sample_rate_hz: total time 600.005 s is not a whole number",
    ),
    # Monte Carlo sizes
    "zero runs": (lambda p: mc.check_range(0, None, None), r"runs: must be a whole number >= 1, got 0"),
    "a scheme of a thousand segments": (
        lambda p: scheme.Scheme("busy", [scheme.Dwell(0.5)] * 1000),
        r"segments: scheme 'busy' has 1000 segments, more than 256",
    ),
    "a scheme longer than a day": (
        lambda p: scheme.Scheme("long", [scheme.Dwell(1e7)]),
        r"segments: scheme 'long' lasts 1e\+07 s, more than",
    ),
    "a coarse window longer than the log": (
        lambda p: kf.coarse.window_samples(1e308, 0.01, 100),
        r"coarse_window_s: 1e\+308 s is not inside the record of 1 s",
    ),
    "a negative seed": (
        lambda p: mc.simulate(kf.make_setup(SHORT, se.preset("paper")), kf.RunConfig(time_s=30.0), 8, seed=-1),
        r"seed: must be a whole number in \[0, 2\*\*32\), got -1",
    ),
    "negative runs": (lambda p: mc.check_range(-5, None, None), r"runs: must be a whole number >= 1, got -5"),
    "run range off the blocks": (
        lambda p: mc.check_range(1000, 50, 1000),
        r"run_range: 50:1000 must start and end on a multiple of 100",
    ),
    # CSV logs
    "empty CSV": (lambda p: logs.read_imu_csv(_scheme_toml(p, "", "log.csv")), r"log\.csv: empty file"),
    "header-only CSV": (
        lambda p: logs.read_imu_csv(_scheme_toml(p, "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n", "log.csv")),
        r"log\.csv: line 1: header only",
    ),
    "non-monotonic CSV time": (
        lambda p: logs.read_imu_csv(
            _scheme_toml(
                p,
                "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0.02,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n0.03,0,0,0,0,0,0\n",
                "log.csv",
            ),
            min_rows=2,
        ),
        r"log\.csv: .*t",
    ),
    "NaN in a CSV log": (
        lambda p: logs.read_imu_csv(
            _scheme_toml(p, "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0.01,0,0,0,0,0,0\n0.02,0,nan,0,0,0,0\n", "log.csv")
        ),
        r"log\.csv: line 3.*dtheta_y.*'nan' is not finite",
    ),
    "CSV log shorter than one filter step": (
        lambda p: kf.align_recorded(
            logs.read_imu_csv(
                _scheme_toml(
                    p,
                    "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n"
                    + "".join(f"{0.01 * (i + 1):.2f},0,0,0,0,0,9.8e-2\n" for i in range(5)),
                    "log.csv",
                )
            ),
            earth.site(),
            kf.make_tuning(se.preset("paper")),
            kf.RunConfig(),
            initial_euler_rad=[0.0, 0.0, 0.0],
        ),
        r"log: 5 rows are fewer than one filter step of 10 samples",
    ),
    "CSV log sample beyond the accelerometer range": (
        lambda p: logs.read_imu_csv(_scheme_toml(p, H + "0.01,0,0,0,0,0,0.098\n0.02,0,0,0,0,0,1e308\n", "log.csv")),
        r"log\.csv: line 3, column 'dv_z': 1e\+308 m/s in one sample exceeds any accelerometer's range",
    ),
    "CSV log sample beyond the gyro range": (
        lambda p: logs.read_imu_csv(_scheme_toml(p, H + "0.01,2.0,0,0,0,0,0.098\n0.02,0,0,0,0,0,0.098\n", "log.csv")),
        r"log\.csv: line 2, column 'dtheta_x': 2 rad in one sample exceeds any gyro's range",
    ),
    "all-zero CSV log": (
        lambda p: ac.align_log(
            _scheme_toml(p, H + "".join(f"{0.01 * (i + 1):.2f},0,0,0,0,0,0\n" for i in range(1000)), "log.csv"),
            coarse_window_s=5.0,
        ),
        r"log\.csv: lines 2-501, columns dv_x,dv_y,dv_z: the specific force averages 0 m/s\^2 over the coarse window \(5 s\)",
    ),
    "CSV log with dv in g": (
        lambda p: ac.align_log(
            _scheme_toml(p, H + "".join(f"{0.01 * (i + 1):.2f},0,5e-7,4e-7,0,0,0.01\n" for i in range(1000)), "log.csv"),
            initial_attitude_deg=(0, 0, 0),
        ),
        r"log\.csv: lines 2-1001, columns dv_x,dv_y,dv_z: the specific force averages 1 m/s\^2 over its dwells",
    ),
    "CSV log without gyro data in the coarse window": (
        lambda p: ac.align_log(
            _scheme_toml(p, H + "".join(f"{0.01 * (i + 1):.2f},0,0,0,0,0,0.098\n" for i in range(1000)), "log.csv"),
            coarse_window_s=5.0,
        ),
        r"log\.csv: lines 2-501, columns dtheta_x,dtheta_y,dtheta_z: the angular rate over the coarse window \(5 s\) has no part",
    ),
    "a pitch beyond 90 deg at the start of a log": (
        lambda p: ac.align_log(_scheme_toml(p, STILL_LOG, "log.csv"), initial_attitude_deg=(1e308, 0, 0)),
        r"initial_attitude_deg\[0\] \(pitch\): must be <= 90, got 1e\+308",
    ),
    "a body roll beyond 360 deg": (
        lambda p: ac.free_inertial("two-position", body_attitude_deg=(0, 400, 0)),
        r"body_attitude_deg\[1\] \(roll\): must be <= 360, got 400",
    ),
    "an update rate beyond any IMU rate": (
        lambda p: kf.FilterConfig(update_hz=1e308),
        r"filter\.update_hz: must be <= 10000, got 1e\+308",
    ),
    # sizes beyond any instrument (finite, but they overflowed the filter)
    "absurd gyro bias": (
        lambda p: se.make_spec(gyro_bias_dph=1e300),
        r"imu\.gyro_bias_dph\[0\]: must be within \+-10000, got 1e\+300",
    ),
    "absurd velocity noise": (
        lambda p: kf.make_tuning(se.preset("paper"), velocity_noise_mps=1e200, initial_velocity_sigma_mps=1e201),
        r"filter\.initial_velocity_sigma_mps\[0\]: must be <= 100, got 1e\+201",
    ),
    "a turn of more than 100 revolutions": (
        lambda p: scheme.Rotate("z", 1e308, 10.0),
        r"angle_rad: must be <= 628\.319, got 1e\+308",
    ),
    "a file's turn of 1e308 deg": (
        lambda p: scheme_files.loads('[[segments]]\nkind = "rotate"\naxis = "z"\nangle_deg = 1e308\nduration = 60.0\n'),
        r"segments\[0\]\.angle_deg: must be <= 36000, got 1e\+308",
    ),
    "a rate limit beyond any gyro": (
        lambda p: scheme.check_rate_limit(SHORT, 1e308),
        r"rate_limit_dps: must be <= 10000, got 1e\+308",
    ),
    # what the sampling cannot integrate
    "a ramp shorter than 5 samples": (
        lambda p: kf.config.check_start(
            kf.make_setup(
                scheme.Scheme("jerk", [scheme.Dwell(10.0), scheme.Rotate("z", math.pi, 10.0, 0.001), scheme.Dwell(10.0)]),
                se.preset("paper"),
            ),
            kf.RunConfig(time_s=30.0),
        ),
        r"segments\[1\]\.ramp: 0\.001 s is shorter than 5 samples \(0\.05 s at 100 Hz\)",
    ),
    # the API as a user calls it (issue 39)
    "an output folder that is not a path": (
        lambda p: ac.compare(["two-position"], runs=8, time_s=60.0, out=123),
        r"out: expected a folder path \(str or os\.PathLike\), got int 123",
    ),
    "a site that is neither a Site nor a tuple": (
        lambda p: ac.compare(["two-position"], runs=8, time_s=60.0, site="Xi'an"),
        r"site: expected an earth\.Site or \(latitude deg, longitude deg, height m\)",
    ),
    "a site tuple beyond the pole": (
        lambda p: ac.compare(["two-position"], runs=8, time_s=60.0, site=(95.0, 0.0, 0.0)),
        r"latitude_deg: must be < 90, got 95",
    ),
    "NaN alignment time of a scheme file": (
        lambda p: ac.compare([_scheme_toml(p, TWO)], runs=8, time_s=NAN),
        r"time_s: must be finite",
    ),
    # names
    "two different schemes under one name": (
        lambda p: ac.compare(
            [
                scheme.preset("two-position", 60.0),
                scheme.Scheme("two-position", [scheme.Dwell(25.0), scheme.Rotate("z", -math.pi, 10.0), scheme.Dwell(25.0)]),
            ],
            runs=8,
        ),
        r"schemes: two different schemes are both named 'two-position'",
    ),
    "a scheme name that is not a string": (
        lambda p: scheme_files.loads('name = 5\n[[segments]]\nkind = "dwell"\nduration = 60.0\n'),
        r"scheme\.name: expected a non-empty string, got 5",
    ),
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
    "align output under a file": (
        ["align", "missing.csv", "--coarse", "--out", "afile/res"],
        "out: 'afile/res' lies under 'afile'",
    ),
    "latitude at the pole": (["compare", "--lat", "90"], "--lat: must be < 90, got 90"),
    "latitude near the pole": (["compare", "--lat", "-89"], "--lat: -89 is within 2 deg of a pole"),
    "NaN height": (["compare", "--height", "nan"], "--height: must be finite, got nan"),
    "unknown scheme": (["compare", "--schemes", "two-position,bogus"], "scheme: 'bogus' is neither a preset"),
    "turn faster than the rate limit": (
        ["compare", "--rate-limit", "20"],
        "segments[1]: peak rate 36 deg/s of scheme 'two-position' exceeds the rate limit 20 deg/s",
    ),
    "negative rate limit": (["compare", "--rate-limit", "-1"], "--rate-limit: must be > 0, got -1"),
    "time the file does not last": (["compare", "--schemes", "s.toml", "--time", "500"], "lasts 600 s, not the requested 500 s"),
    "run time off the samples": (
        ["compare", "--schemes", "two-position", "--time", "600.005"],
        "sample_rate_hz: total time 600.005 s is not a whole number of samples at 100 Hz",
    ),
    "update rate off the sample rate": (
        ["compare", "--rate", "33.3"],
        "--update-hz: 10 Hz does not divide the sample rate 33.3 Hz",
    ),
    "unknown filter": (["compare", "--filter", "14"], "argument --filter: invalid choice: '14'"),
    "open loop with the shared covariance from a degree start": (
        ["compare", "--open-loop"],
        "phi0_deg: an open-loop filter with the nominal covariance holds for start errors up to 0.05 deg, got 1 deg",
    ),
    "initial velocity sigma below the velocity noise": (
        ["compare", "--initial-velocity-sigma", "1e-5"],
        "--initial-velocity-sigma[0]: 1e-05 m/s is below the per-update velocity noise 0.0001 m/s",
    ),
    "unknown specific-force model": (
        ["compare", "--specific-force", "none"],
        "argument --specific-force: invalid choice: 'none'",
    ),
    "unknown model rate": (["compare", "--model-rate", "update"], "argument --model-rate: invalid choice: 'update'"),
    "unknown tuning mode": (
        ["align", "missing.csv", "--coarse", "--tuning", "guess"],
        "argument --tuning: invalid choice: 'guess'",
    ),
    "misspelt IMU key": (["compare", "--imu", "bad_imu.toml"], "unknown key 'gyro_bias_dhp'"),
    "missing log": (["align", "missing.csv", "--coarse"], "missing.csv: cannot read IMU log"),
    "zero iterations": (["optimize", "--iterations", "0"], "iterations: must be a whole number >= 1, got '0'"),
    "absurd sample rate": (["compare", "--rate", "1e308"], "--rate: must be <= 10000, got 1e+308"),
    "absurd sample rate of a free run": (["free-inertial", "--rate", "1e308"], "--rate: must be <= 10000, got 1e+308"),
    "absurd update rate": (["compare", "--update-hz", "1e-320"], "Hz does not divide the sample rate 100 Hz"),
    "absurd alignment time": (["compare", "--time", "1e308"], "--time: must be <= 86400, got 1e+308"),
    "a seed beyond 32 bits": (["compare", "--seed", str(2**63)], "seed: must be a whole number in [0, 2**32)"),
    "a seed beyond 32 bits for a free run": (
        ["free-inertial", "--seed", str(2**63)],
        "seed: must be a whole number in [0, 2**32)",
    ),
    "a billion runs": (["compare", "--runs", "1000000000"], "runs: at most 10,000,000 per study"),
    "zero chunk": (["compare", "--chunk", "0"], "--chunk: must be a whole number >= 1, got 0"),
    "negative chunk": (["compare", "--chunk", "-1"], "--chunk: must be a whole number >= 1, got -1"),
    "zero devices": (["compare", "--devices", "0"], "--devices: must be a whole number >= 1, got 0"),
    "devices that are not a number": (["compare", "--devices", "two"], "devices: expected a whole number or 'auto', got 'two'"),
    "run range beyond the runs": (
        ["compare", "--run-range", "0:100", "--runs", "8"],
        "--run-range: must satisfy 0 <= start < stop <= runs (8), got 0:100",
    ),
    "initial attitude that is not a number": (
        ["align", "log.csv", "--initial-attitude", "0,x,0"],
        "initial-attitude[1]: expected a number, got 'x'",
    ),
    "unknown option": (["compare", "--runz", "5"], "unrecognized arguments: --runz 5"),
    "absurd velocity noise": (
        ["compare", "--velocity-noise", "1e200", "--initial-velocity-sigma", "1e201"],
        "--initial-velocity-sigma[0]: must be <= 100, got 1e+201",
    ),
    "absurd IMU bias in a file": (
        ["compare", "--imu", "big_imu.toml"],
        "big_imu.toml.gyro_bias_dph[0]: must be within +-10000, got 1e+300",
    ),
    "absurd rate limit": (["compare", "--rate-limit", "1e308"], "--rate-limit: must be <= 10000, got 1e+308"),
    "a ramp shorter than 5 samples": (
        ["compare", "--schemes", "jerk.toml", "--time", "60"],
        "segments[1].ramp: 0.001 s of scheme 'jerk' is shorter than 5 samples",
    ),
    "a scheme listed twice": (["compare", "--schemes", "two-position,two-position"], "schemes: 'two-position' is listed twice"),
    "NaN level weight": (["optimize", "--level-weight", "nan"], "--level-weight: must be finite, got nan"),
    # round three (issue 39)
    "an abbreviated option": (["optimize", "--rate", "200"], "unrecognized arguments: --rate 200"),
    "an abbreviated option of compare": (["compare", "--run", "5"], "unrecognized arguments: --run 5"),
    "an empty output folder": (["compare", "--out", ""], "--out: an empty path (''; an unset shell variable?)"),
    "an output folder that is a dangling symlink": (["compare", "--out", "dangling"], "--out: 'dangling' is a symbolic link to"),
    "an output folder name of 300 bytes": (["compare", "--out", "n" * 300], "--out: 'nnnnnnnn"),
    "an output path of 4,221 bytes": (["compare", "--out", "/".join(["abcdefgh"] * 469)], "(4,220 characters)"),
    "an absurd longest time of a target search": (
        ["optimize", "--target-arcsec", "20", "--max-time", "1e308"],
        "--max-time: must be <= 86400, got 1e+308",
    ),
    "NaN time with a scheme file": (["compare", "--schemes", "s.toml", "--time", "nan"], "--time: must be finite, got nan"),
    "NaN time with presets": (["compare", "--time", "nan"], "--time: must be finite, got nan"),
    "an earliest stop time with the final objective": (
        ["optimize", "--t-min", "100"],
        "--t-min: applies to --objective anytime only, not --objective final",
    ),
    "an anytime mode with the final objective": (
        ["optimize", "--anytime-mode", "max"],
        "--anytime-mode: applies to --objective anytime only",
    ),
    "a design of one position": (["optimize", "--positions", "1"], "--positions: a design needs at least 2 positions"),
    "a design from the rotation preset": (["optimize", "--from", "rotation"], "--from: scheme 'rotation' is not 11 dwells"),
    "a log file of NUL bytes": (["align", "nul.csv", "--coarse"], "nul.csv: line 1, column 1: unknown column '\\x00"),
}


@pytest.mark.parametrize("case", sorted(CLI))
def test_cli_exits_2_with_one_line(case, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "s.toml").write_text(TWO)
    (tmp_path / "bad_imu.toml").write_text("gyro_bias_dhp = 0.01\n")
    (tmp_path / "big_imu.toml").write_text("gyro_bias_dph = 1e300\n")
    (tmp_path / "jerk.toml").write_text(JERK)
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "nul.csv").write_bytes(b"\0" * 262_000)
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
    assert len(lines[0]) < 400, len(lines[0])  # an echoed value is cut to a readable length
    assert (out / "summary.json").read_text() == "earlier result"  # a refused command never touches earlier results
    assert sorted(p.name for p in out.iterdir()) == [".partial", "summary.json"]  # nor creates anything
    assert all((out / name).read_text() == text for name, text in interrupted.items())  # nor deletes checkpoints
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == [
        ".partial",
        ".partial/0",
        *sorted(interrupted),
        "summary.json",
    ]
    assert captured.out == ""  # not even the first scheme's line


#: What the catalogue and the reliability tests check, by the kind of fault (issue 16's list and the
#: brief): each kind names its cases, ``LIBRARY:``/``CLI:`` entries above or ``path::test`` elsewhere.
#: Every CLI entry also asserts that the refusal wrote, deleted and printed nothing.
KINDS = {
    "a refused command touches nothing (earlier results, checkpoints, stdout)": [
        "CLI:zero chunk",
        "CLI:negative chunk",
        "CLI:zero devices",
        "CLI:devices that are not a number",
        "CLI:run range beyond the runs",
        "tests/optimize/test_optimize_cli.py::test_options_are_refused_on_one_line_before_the_design",
    ],
    "finite but absurd numbers get a range": [
        "CLI:absurd sample rate",
        "CLI:absurd sample rate of a free run",
        "CLI:absurd update rate",
        "CLI:absurd alignment time",
        "CLI:a seed beyond 32 bits",
        "CLI:a billion runs",
        "LIBRARY:a scheme longer than a day",
        "LIBRARY:a scheme of a thousand segments",
        "LIBRARY:absurd gyro bias",
        "CLI:absurd IMU bias in a file",
        "LIBRARY:absurd velocity noise",
        "CLI:absurd velocity noise",
        "LIBRARY:a turn of more than 100 revolutions",
        "LIBRARY:a file's turn of 1e308 deg",
        "CLI:absurd rate limit",
        "LIBRARY:a coarse window longer than the log",
        "LIBRARY:a pitch beyond 90 deg at the start of a log",
        "LIBRARY:an update rate beyond any IMU rate",
        "LIBRARY:a body roll beyond 360 deg",
        "tests/studies/test_montecarlo.py::test_a_chunk_too_large_for_the_memory_is_split_and_changes_nothing",
    ],
    "NaN and non-finite values are refused or reported, JSON stays strict": [
        "LIBRARY:NaN duration",
        "LIBRARY:NaN accel bias",
        "LIBRARY:NaN longitude",
        "CLI:NaN height",
        "CLI:NaN level weight",
        "LIBRARY:NaN in a CSV log",
        "tests/test_api.py::test_a_study_whose_figures_are_not_finite_is_refused",
        "tests/test_api.py::test_an_ideal_imu_has_a_full_state_nees_over_the_states_it_has",
        "tests/studies/test_merge.py::test_a_one_run_part_has_finite_intervals",
    ],
    "a string is not a number": [
        "LIBRARY:a number written as a TOML string",
        "LIBRARY:a duration written as a TOML string",
        "LIBRARY:a duration with an underscore, as a string",
        "LIBRARY:an angle written as a TOML string",
        "CLI:initial attitude that is not a number",
        "LIBRARY:a scheme name that is not a string",
    ],
    "physics the sampling cannot integrate is refused": [
        "LIBRARY:a ramp shorter than 5 samples",
        "CLI:a ramp shorter than 5 samples",
        "LIBRARY:run time not a whole number of samples",
        "tests/physics/test_scheme.py::test_the_shortest_ramps_accepted_are_integrated",
    ],
    "schemes are identified by their segments, not their names": [
        "LIBRARY:two different schemes under one name",
        "CLI:a scheme listed twice",
        "tests/studies/test_merge.py::test_two_schemes_under_one_name_are_not_merged",
        "tests/studies/test_merge.py::test_parts_with_other_schemes_are_refused_by_name",
        "tests/studies/test_merge.py::test_a_merged_study_is_a_part_like_any_other",
        "tests/studies/test_merge.py::test_a_merge_of_some_parts_names_the_missing_runs",
    ],
    "output folders: checked first, locked, written as one set": [
        "CLI:output directory is a file",
        "CLI:output directory under a file",
        "CLI:align output under a file",
        "tests/studies/test_merge.py::test_a_study_on_a_folder_in_use_is_refused_before_it_runs",
        "tests/studies/test_merge.py::test_a_part_whose_outputs_were_not_completed_is_refused",
        "tests/io/test_output_sets.py::test_the_lock_of_a_killed_process_is_released",
        "tests/io/test_output_sets.py::test_a_set_interrupted_while_written_has_no_manifest",
        "tests/io/test_logs.py::test_written_files_get_the_users_umask_not_the_temporary_files_0600",
        "tests/cli/test_cli.py::test_a_full_disk_while_writing_results_is_one_line_and_keeps_the_earlier_set",
    ],
    "corrupt checkpoints are named with what to do": [
        "tests/io/test_checkpoints.py::test_a_corrupt_checkpoint_is_named_with_what_to_do"
    ],
    "logs: stamps, ranges, a still base": [
        "tests/io/test_logs.py::test_bad_file_read_in_blocks_names_the_same_line_and_column",
        "tests/io/test_logs.py::test_a_log_read_in_blocks_is_the_log_read_whole",
        "tests/io/test_logs.py::test_epoch_stamps_read_as_exactly_the_whole_rate_without_jitter",
        "tests/io/test_log_timing.py::test_epoch_stamps_align_as_the_log_from_zero_and_keep_the_epoch",
        "LIBRARY:CSV log sample beyond the accelerometer range",
        "LIBRARY:CSV log sample beyond the gyro range",
        "LIBRARY:all-zero CSV log",
        "LIBRARY:CSV log with dv in g",
        "LIBRARY:CSV log without gyro data in the coarse window",
        "tests/filter/test_still_base.py::test_fast_turn_on_a_still_base_draws_a_warning",
        "tests/filter/test_still_base.py::test_specific_force_off_gravity_draws_a_warning",
    ],
    "signals: Ctrl-C at any moment exits 130, kills leave whole files": [
        "tests/cli/test_interrupts.py::test_ctrl_c_while_importing_compiling_or_running_exits_130",
        "tests/io/test_checkpoints.py::test_interrupted_compare_resumes_to_the_uninterrupted_result",
        "tests/optimize/test_optimize_cli.py::test_interrupted_optimize_leaves_earlier_results_intact",
    ],
    "a study over several processes ends in bounded time, naming the setting": [
        "tests/studies/test_distributed.py::test_bad_distributed_options_exit_2_before_joining",
        "tests/studies/test_distributed.py::test_an_unreachable_coordinator_exits_2_within_the_timeout",
        "tests/studies/test_distributed.py::test_processes_started_with_other_settings_exit_2_naming_the_setting",
        "tests/studies/test_distributed.py::test_a_killed_process_stops_the_other_and_a_resume_gives_the_same_bits",
    ],
    "round three (issue 39): options as typed, echoes cut, the API as users call it": [
        "CLI:an abbreviated option",
        "CLI:an abbreviated option of compare",
        "CLI:an empty output folder",
        "CLI:an output folder that is a dangling symlink",
        "CLI:an output folder name of 300 bytes",
        "CLI:an output path of 4,221 bytes",
        "CLI:an absurd longest time of a target search",
        "CLI:NaN time with a scheme file",
        "CLI:NaN time with presets",
        "CLI:an earliest stop time with the final objective",
        "CLI:an anytime mode with the final objective",
        "CLI:a design of one position",
        "CLI:a design from the rotation preset",
        "CLI:absurd sample rate",
        "CLI:a log file of NUL bytes",
        "LIBRARY:an output folder that is not a path",
        "LIBRARY:a site that is neither a Site nor a tuple",
        "LIBRARY:a site tuple beyond the pole",
        "LIBRARY:NaN alignment time of a scheme file",
        "tests/test_api.py::test_compare_takes_a_site_tuple_and_numpy_integers",
        "tests/studies/test_merge.py::test_a_truncated_curves_file_in_a_part_is_named",
        "tests/io/test_output_sets.py::test_files_of_the_previous_set_that_the_new_one_does_not_write_are_removed",
        "tests/io/test_output_sets.py::test_a_set_killed_while_written_is_cleaned_up_by_the_next",
        "tests/io/test_checkpoints.py::test_resume_after_an_interrupt_in_the_final_write_gives_the_same_bytes",
    ],
    "round three (issue 39): caches checked, quiet, and movable; a closed stdout after the results": [
        "tests/io/test_programs.py::test_a_kept_program_with_a_flipped_bit_is_traced_again_with_one_warning",
        "tests/io/test_programs.py::test_the_key_does_not_hold_the_cache_folder",
        "tests/io/test_compile_cache.py::test_entries_that_cannot_be_written_are_one_warning_line",
        "tests/cli/test_cli.py::test_a_closed_stdout_after_the_results_are_written_exits_0",
        "tests/cli/test_cli.py::test_every_subcommand_has_help_with_every_option_and_its_unit",
    ],
    "a hang fails the suite": [
        "tests/studies/test_montecarlo_watchdog.py::test_per_run_covariance_1024_runs_in_one_chunk_on_two_devices_finishes"
    ],
}


def _test_names(path):
    import ast
    from pathlib import Path

    tree = ast.parse((Path(__file__).parents[2] / path).read_text())
    return {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_of_fault_is_checked(kind):
    cases = KINDS[kind]
    assert cases, kind
    for case in cases:
        where, _, name = case.partition(":") if not case.startswith("tests/") else ("", "", case)
        if where == "LIBRARY":
            assert name in LIBRARY, case
        elif where == "CLI":
            assert name in CLI, case
        else:
            path, _, test = case.partition("::")
            assert test in _test_names(path), case


def test_segment_boundaries_need_not_fall_on_samples():
    """A turn from 10.005 s to 15.005 s (mid-sample at 100 Hz) is integrated across both
    boundaries: the z increments sum to the turn plus the earth rate's vertical part."""
    s = scheme.Scheme("off-grid", [scheme.Dwell(10.005), scheme.Rotate("z", math.pi, 5.0), scheme.Dwell(4.995)])
    site = earth.site()
    n = signals.num_samples(scheme.total_time_s(s), 100.0)
    dth, _ = signals.ideal_increments(scheme.to_profile(s), site, jnp.eye(3), jnp.arange(1, n + 1) * 0.01, 0.01)
    expected = math.pi + earth.OMEGA_IE_RADPS * math.sin(site.lat_rad) * scheme.total_time_s(s)
    assert float(jnp.sum(dth[:, 2])) == pytest.approx(expected, abs=1e-9)
