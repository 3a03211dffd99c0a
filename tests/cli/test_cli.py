import json
import re
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest
from support import LOG_SCHEME, run_main

from aligncore import cli, units
from aligncore import filter as kf
from aligncore.io import log_writers
from aligncore.physics import frames, scheme, signals
from aligncore.physics import sensor_errors as se


def _main(args, capsys):
    """The command in this process through the entry point's main: (exit code, stdout, stderr)."""
    return run_main(cli.main, args, capsys)


@pytest.mark.parametrize(
    "args,msg",
    [
        (["compare", "--runs", "0"], "runs: must be a whole number >= 1, got '0'"),
        (["compare", "--runs", "ten"], "runs: expected a whole number, got 'ten'"),
        (["compare", "--schemes", "bad.toml"], "segments[0].duration: must be > 0, got -3"),
        (["compare", "--schemes", "four-position"], "scheme: 'four-position' is neither a preset"),
        (["compare", "--out", "afile"], "out: 'afile' exists and is not a directory"),
        (["compare", "--lat", "90"], "--lat: must be < 90, got 90"),
        (["compare", "--time", "610", "--schemes", "rotation"], "--time: the rotation preset needs a multiple of 60 s"),
        (["align", "missing.csv", "--coarse"], "missing.csv"),
        (["align", "log.csv"], "initial-attitude: give exactly one of"),
        (["align", "log.csv", "--initial-attitude", "1,2"], "initial-attitude: expected 3 comma-separated numbers"),
        (["align", "log.csv", "--initial-attitude", "-1,2"], "initial-attitude: expected 3 comma-separated numbers"),
        (
            ["align", "log.csv", "--coarse", "--initial-attitude-sigma", "1,1,5"],
            "initial-attitude-sigma: a coarse start brings its own",
        ),
        (
            ["align", "log.csv", "--initial-attitude", "0,0,0", "--initial-attitude-sigma", "-1,1,5"],
            "filter.initial_attitude_sigma_deg[0]: must be >= 0, got -1",
        ),
    ],
)
def test_bad_cli_input_exits_2_with_one_line(tmp_path, monkeypatch, capsys, args, msg):
    # in this process through the entry point's main (the executable itself: test_installed_executable_...)
    (tmp_path / "bad.toml").write_text('[[segments]]\nkind = "dwell"\nduration = -3.0\n')
    (tmp_path / "afile").write_text("keep me")
    (tmp_path / "log.csv").write_text("t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0.01,0,0,0,0,0,0.098\n0.02,0,0,0,0,0,0.098\n")
    monkeypatch.chdir(tmp_path)
    rc = cli.main(args)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert msg in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert (tmp_path / "afile").read_text() == "keep me"


@pytest.mark.parametrize(
    "text,values",
    [
        ("-2,3.5,-99", [-2.0, 3.5, -99.0]),
        ("-2.0,3.5,-99", [-2.0, 3.5, -99.0]),
        ("-.5,1e-3,-2E+1", [-0.5, 1e-3, -20.0]),
        ("-1, 2, 3", [-1.0, 2.0, 3.0]),
    ],
)
def test_a_comma_list_that_starts_negative_is_a_value_not_an_option(text, values):
    args = cli.build_parser().parse_args(["align", "log.csv", "--initial-attitude", text])
    assert args.initial_attitude == text
    from aligncore.cli.args import floats

    assert floats("initial-attitude", text, 3) == values
    args = cli.build_parser().parse_args(["free-inertial", "--attitude", text])
    assert args.attitude == text


def test_compare_writes_summary_curves_and_figures(tmp_path, capsys):
    out = tmp_path / "cmp"
    code, stdout, stderr = _main(
        ["compare", "--runs", "16", "--time", "60", "--schemes", "static,two-position", "--out", str(out)], capsys
    )
    assert code == 0, stderr
    assert "yaw sigma" in stdout
    s = json.loads((out / "summary.json").read_text())
    two = s["schemes"]["two-position"]
    assert two["runs"] == 16 and two["seed"] == 0
    f = two["final_arcsec"]["yaw"]
    assert f["std_ci95"][0] < f["std"] < f["std_ci95"][1]
    assert s["settings"]["alignment_time_s"] == 60.0
    assert two["distance_from_noise_limit_arcsec"] == pytest.approx(f["std"] - s["settings"]["noise_limit_yaw_sigma_arcsec"])
    assert len(s["settings"]["filter"]["states"]) == 13
    h = two["covariance_health"]
    assert h["positive_definite"] and not h["nan"] and 0 < h["min_pivot"] and h["max_asymmetry"] < 1e-12
    c = two["consistency"]
    assert [c[k]["dof"] for k in ("attitude NEES", "full-state NEES", "NIS")] == [3, 13, 3]
    # the paper IMU has errors the 13-state filter omits; the consider covariance (the default) covers them
    assert s["settings"]["filter"]["consider"] and s["settings"]["measurement_noise"]
    assert c["attitude NEES"]["mean_final"] < c["attitude NEES"]["band"][1]
    assert "filter consistency" in stdout
    for name in [
        "curves.npz",
        "fig08_z_gyro_input.png",
        "fig09_level_rms.png",
        "fig10_azimuth_rms.png",
        "fig11_eps_estimation_sigma.png",
        "fig12_nabla_estimation_sigma.png",
        "fig13_dkg_estimation_sigma.png",
    ]:
        assert (out / name).stat().st_size > 1000, name
    z = np.load(out / "curves.npz")
    assert z["s1_rms_euler"].shape == (60, 3)
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]


def test_align_cli_on_a_simulated_log(tmp_path, monkeypatch, capsys):
    s = LOG_SCHEME
    setup = kf.make_setup(s, se.preset("paper"), body_euler_rad=(0.001, -0.002, 0.6))
    cfg = kf.RunConfig(time_s=120.0)
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(5), cfg)
    t = np.arange(1, 12001) * 0.01
    log_writers.write_imu_csv(tmp_path / "log.csv", t, np.asarray(dth), np.asarray(dv))
    monkeypatch.chdir(tmp_path)
    code, _, stderr = _main(["align", "log.csv", "--coarse", "--coarse-window", "30", "--out", "res"], capsys)
    assert code == 0, stderr
    summ = json.loads((tmp_path / "res" / "summary.json").read_text())
    assert 0.0 < summ["nis"]["mean"] < 3.0  # a still base: exact velocity, so below the 3 of a consistent filter
    assert summ["frame"] == "imu"
    assert summ["covariance_health"]["positive_definite"] and not summ["covariance_health"]["nan"]
    c_true_end = frames.euler_to_dcm(np.array([0.001, -0.002, 0.6])) @ np.asarray(
        scheme.turntable_dcm(setup.truth.profile, 120.0)
    )
    est = np.radians([summ["final"]["pitch_deg"], summ["final"]["roll_deg"], summ["final"]["yaw_deg"]])
    err = units.rad_to_arcsec(np.asarray(frames.euler_error(c_true_end, frames.euler_to_dcm(est))))
    sig = summ["final_sigma_arcsec"]
    assert abs(err[2]) < 4 * sig["yaw"], (err, sig)
    assert abs(err[0]) < 30 and abs(err[1]) < 30
    att = np.loadtxt(tmp_path / "res" / "attitude.csv", delimiter=",", comments="#", skiprows=2)
    assert att.shape == (90, 7)  # the fine filter starts at the coarse window's end (30 s)
    assert att[0, 0] == 31.0 and summ["fine_start_s"] == 30.0 and summ["consistent"]
    assert summ["coarse"]["method"] == "inertial" and summ["passes"]["converged"]
    # the paper IMU's terms that the 13-state filter does not estimate are named; its sigma covers them by default
    assert summ["filter"]["unestimated_terms"] == [
        "gyro_sf[x]",
        "gyro_sf[y]",
        "gyro_misalignment_rad",
        "gyro_markov_radps",
        "accel_sf",
        "accel_misalignment_rad",
    ]
    assert summ["filter"]["sigma_covers_unestimated"] and "does not cover" not in stderr
    code, _, stderr = _main(["align", "log.csv", "--coarse", "--coarse-window", "30", "--no-consider", "--out", "own"], capsys)
    assert code == 0 and "note: the sigma does not cover the IMU spec's gyro_sf[x]" in stderr
    own = json.loads((tmp_path / "own" / "summary.json").read_text())
    assert own["final"] == summ["final"]  # the same estimate, bit for bit
    assert own["final_sigma_arcsec"]["pitch"] < summ["final_sigma_arcsec"]["pitch"]


@pytest.mark.slow
def test_align_cli_auto_tuning_on_a_swaying_base(tmp_path, monkeypatch, capsys):
    """A base whose velocity is white with 3 mm/s: the given default R is not consistent (exit 3,
    excess white noise), --tuning auto finds the sway and writes its passes into summary.json."""
    s = LOG_SCHEME
    setup = kf.make_setup(s, se.preset("paper"))
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(5), kf.RunConfig(time_s=120.0))
    t = np.arange(1, 12001) * 0.01
    v_base = np.random.default_rng(2).normal(size=(12001, 3)) * 3e-3
    c = np.asarray(signals.true_c_n_p(setup.truth.profile, setup.truth.c_n_b, t))
    dv = np.asarray(dv) + np.einsum("kji,kj->ki", c, np.diff(v_base, axis=0))
    log_writers.write_imu_csv(tmp_path / "log.csv", t, np.asarray(dth), dv)
    monkeypatch.chdir(tmp_path)
    code, _, given = _main(["align", "log.csv", "--initial-attitude", "0,0,0", "--out", "given"], capsys)
    assert code == 3, given
    assert "not consistent" in given and "above its 99.9 % band" in given and "excess white noise" in given
    assert not json.loads((tmp_path / "given" / "summary.json").read_text())["consistent"]
    code, _, accepted = _main(
        ["align", "log.csv", "--initial-attitude", "0,0,0", "--out", "given", "--accept-inconsistent"], capsys
    )
    assert code == 0 and "accepted with --accept-inconsistent" in accepted
    code, _, auto = _main(["align", "log.csv", "--initial-attitude", "0,0,0", "--tuning", "auto", "--out", "auto"], capsys)
    assert code == 0, auto
    assert "warning" not in auto and "not consistent" not in auto
    summ = json.loads((tmp_path / "auto" / "summary.json").read_text())
    assert summ["tuning"]["mode"] == "auto" and summ["tuning"]["converged"]
    np.testing.assert_allclose(summ["filter"]["velocity_noise_mps"], 3e-3, rtol=0.25)
    assert 1.5 < summ["nis"]["mean_after_settling"] < 6.0


def test_installed_executable_and_module_find_the_optimize_command():
    """The console script is aligncore's; optimize joins it through its entry point."""
    from pathlib import Path

    exe = Path(sys.executable).parent / "aligncore"
    for argv in ([str(exe), "optimize", "--help"], [sys.executable, "-m", "aligncore.cli", "optimize", "--help"]):
        r = subprocess.run(argv, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, (argv, r.stderr)
        assert "--objective" in r.stdout and "--initial-velocity-sigma" in r.stdout
    assert "optimize" not in cli.build_parser(extra_commands=()).format_help()


def test_parser_has_every_subcommand():
    """Each of the seven commands parses its least arguments into its own function, and --help lists it."""
    from aligncore.cli import characterize as characterize_cli
    from aligncore.cli import commands
    from optimize import cli as optimize_cli

    parser = cli.build_parser()
    least = {
        "compare": ([], commands.cmd_compare),
        "align": (["log.csv", "--coarse"], commands.cmd_align),
        "optimize": (["--from", "three-position"], optimize_cli.cmd_optimize),
        "merge": (["a", "b", "--out", "c"], commands.cmd_merge),
        "single-errors": ([], commands.cmd_single_errors),
        "free-inertial": ([], commands.cmd_free_inertial),
        "characterize": (["log.csv"], characterize_cli.cmd_characterize),
    }
    text = parser.format_help()
    for name, (rest, func) in least.items():
        args = parser.parse_args([name, *rest])
        assert (args.command, args.func) == (name, func)
        assert name in text
    with pytest.raises(SystemExit):
        parser.parse_args(["no-such-command"])


@pytest.mark.slow
def test_split_run_ranges_merge_into_the_single_study(tmp_path, monkeypatch, capsys):
    # in this process through the entry point's main: no new interpreter and JAX import per command
    monkeypatch.chdir(tmp_path)
    common = ["compare", "--runs", "150", "--time", "60", "--schemes", "static", "--no-figures"]
    for extra, out in [([], "all"), (["--run-range", "0:100"], "a"), (["--run-range", "100:150", "--chunk", "17"], "b")]:
        assert cli.main(common + extra + ["--out", out]) == 0, capsys.readouterr().err
    assert cli.main(["merge", "a", "b", "--out", "m", "--no-figures"]) == 0, capsys.readouterr().err
    whole = json.loads((tmp_path / "all" / "summary.json").read_text())["schemes"]["static"]
    merged = json.loads((tmp_path / "m" / "summary.json").read_text())["schemes"]["static"]
    assert merged["final_arcsec"] == whole["final_arcsec"]
    assert merged["runs"] == 150
    za, zm = np.load(tmp_path / "all" / "curves.npz"), np.load(tmp_path / "m" / "curves.npz")
    for k in ("s0_std_euler", "s0_rms_error", "s0_final_euler"):
        np.testing.assert_array_equal(za[k], zm[k])
    code, _, err = _main(["merge", "a", "a", "--out", "m2"], capsys)
    assert code == 2 and "appears in two parts" in err


def test_a_full_disk_while_writing_results_is_one_line_and_keeps_the_earlier_set(tmp_path, monkeypatch, capsys):
    import errno

    from aligncore.io import output_sets
    from aligncore.studies import outputs

    out = tmp_path / "out"
    argv = ["compare", "--schemes", "two-position", "--runs", "8", "--time", "60", "--no-figures", "--out", str(out)]
    assert cli.main(argv) == 0
    earlier = {p.name: p.read_bytes() for p in out.iterdir()}

    def full(path, data):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(outputs, "atomic_write_bytes", full)
    capsys.readouterr()
    assert cli.main(argv + ["--seed", "1"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("aligncore compare: error: No space left on device: ") and "curves.npz" in last
    assert {
        p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name not in ("manifest.json", output_sets.PREVIOUS)
    } == {k: v for k, v in earlier.items() if k != "manifest.json"}
    assert (out / ".partial" / "0" / "block_0.npz").exists()  # the finished runs are kept for --resume
    with pytest.raises(ValueError, match="no manifest.json"):  # the set is marked as not completed
        output_sets.check(out, ["summary.json"])


def test_a_closed_stdout_after_the_results_are_written_exits_0(tmp_path, monkeypatch, capsys):
    """Issue 39: ``aligncore compare ... | head -0``: the results are safe in --out, so the lost table is no failure."""
    import io

    from aligncore.io import output_sets

    class Closed(io.TextIOBase):
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

    out = tmp_path / "out"
    monkeypatch.setattr(sys, "stdout", Closed())
    rc = cli.main(["compare", "--schemes", "two-position", "--runs", "8", "--time", "60", "--no-figures", "--out", str(out)])
    monkeypatch.undo()
    assert rc == 0, capsys.readouterr().err
    assert "Broken pipe" not in capsys.readouterr().err
    assert output_sets.check(out, ["summary.json", "curves.npz"]) == out


def test_devices_auto_is_every_local_device_and_changes_no_result(tmp_path):
    from aligncore.cli import args as cli_args

    assert cli_args.n_devices("auto") == len(jax.local_devices()) >= 2  # tests run on two emulated CPU devices
    assert cli_args.n_devices("1") == 1 and cli_args.cpu_cores() >= 1
    argv = ["compare", "--schemes", "two-position", "--runs", "8", "--time", "60", "--no-figures"]
    assert cli.main([*argv, "--out", str(tmp_path / "auto")]) == 0
    assert cli.main([*argv, "--devices", "1", "--out", str(tmp_path / "one")]) == 0
    auto, one = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("auto", "one"))
    assert auto["settings"]["devices"] == len(jax.local_devices()) and one["settings"]["devices"] == 1
    assert auto["schemes"] == one["schemes"]


def test_align_cli_on_pyins_swaying_log_with_and_without_its_lever_arm(tmp_path, monkeypatch, capsys):
    """pyins's sway log (IMU 1.1 m from the centre): with --lever-arm the coarse start and the fine filter end
    within 3 sigma and consistent (exit 0); without it the result is refused as not consistent (exit 3), a
    periodic base motion named as the likely cause."""
    d = np.load(Path(__file__).resolve().parents[1] / "data" / "crosscheck_logs_moving.npz")
    n = d["sway_dtheta_rad"].shape[0]
    log_writers.write_imu_csv(tmp_path / "sway.csv", np.arange(1, n + 1) / 100.0, d["sway_dtheta_rad"], d["sway_dv_mps"])
    (tmp_path / "imu.toml").write_text(
        "gyro_bias_dph = 0.002\ngyro_arw_dpsh = 0.0003\naccel_bias_ug = 20.0\naccel_vrw_ug_rthz = 5.0\n"
        "gyro_sf_ppm = 0.0\ngyro_misalignment_arcsec = 0.0\ngyro_markov_dph = 0.0\naccel_sf_ppm = 0.0\n"
        "accel_misalignment_arcsec = 0.0\n"
    )
    monkeypatch.chdir(tmp_path)
    site = [
        "--lat",
        repr(float(d["sway_lat_deg"])),
        "--lon",
        repr(float(d["sway_lon_deg"])),
        "--height",
        repr(float(d["sway_height_m"])),
    ]
    base = ["align", "sway.csv", "--coarse", "--imu", "imu.toml", "--filter", "12", "--velocity-noise", "0.0316", *site]
    code, out, err = _main([*base, "--lever-arm", "0,0.5,1", "--specific-force", "measured", "--out", "lever"], capsys)
    assert code == 0, err
    summ = json.loads((tmp_path / "lever" / "summary.json").read_text())
    assert summ["consistent"] and summ["filter"]["lever_arm_m"] == [0.0, 0.5, 1.0] and "coarse (inertial, 60 s)" in out
    est = np.radians([summ["final"]["pitch_deg"], summ["final"]["roll_deg"], summ["final"]["yaw_deg"]])
    err_arcsec = units.rad_to_arcsec(np.asarray(frames.euler_error(d["sway_c_n_p_truth"][-1], frames.euler_to_dcm(est))))
    sig = summ["final_sigma_arcsec"]
    assert all(abs(e) < 3 * sig[k] for e, k in zip(err_arcsec, ("pitch", "roll", "yaw"))), (err_arcsec, sig)
    code, _, err = _main([*base, "--out", "nolever"], capsys)
    assert code == 3, err
    assert "not consistent" in err and "periodic base motion" in err
    assert not json.loads((tmp_path / "nolever" / "summary.json").read_text())["consistent"]


#: How an option's help names its unit: ", s", ", Hz", ", deg/s^2", "+-deg", "per second", "no unit".
UNIT = re.compile(r"(, |\+-)(s|Hz|deg|m|m/s|arcsec|deg/s|deg/s\^2)\b|per second|no unit")


def test_every_subcommand_has_help_with_every_option_and_its_unit(capsys):
    """Issue 39: ``--help`` of every subcommand exits 0; every option is explained, every number with its unit."""
    from optimize import cli as opt_cli

    parser = cli.build_parser(extra_commands=(opt_cli.add_command,))
    (sub,) = [a for a in parser._actions if a.dest == "command"]
    for name, command in sub.choices.items():
        with pytest.raises(SystemExit) as e:
            opt_cli.main([name, "--help"])
        assert e.value.code == 0, name
        text = capsys.readouterr().out
        for a in command._actions:
            if a.dest == "help":
                continue
            assert a.help, f"{name} {a.option_strings or a.dest}: no help"
            assert (a.option_strings or [a.dest])[0] in text
            if a.type is float:
                assert UNIT.search(a.help), f"{name} {a.option_strings[0]}: no unit in {a.help!r}"
