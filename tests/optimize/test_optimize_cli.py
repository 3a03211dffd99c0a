"""``aligncore optimize``: argument parsing plus one call of optimize_scheme, and printing."""

import json
import pathlib
import subprocess
import sys

import pytest
from support import run_main

from aligncore.io import scheme_files
from aligncore.physics import scheme
from optimize import cli as opt_cli
from optimize import design, minimizer

EARLIER = {"scheme.toml": 'name = "earlier"\n', "report.json": '{"earlier": true}\n'}


def test_aligncore_never_imports_optimize():
    root = pathlib.Path(__file__).resolve().parents[2] / "aligncore"
    for f in root.rglob("*.py"):
        text = f.read_text()
        assert "import optimize" not in text and "from optimize" not in text, f.name


@pytest.fixture
def fake_design(monkeypatch, designed):
    """Replace optimize_scheme by one that records its keywords and returns ``designed``
    (changed by ``fake.change``)."""

    class Fake:
        calls = []
        change = {}
        error = None

        def __call__(self, start=None, **kwargs):
            self.calls.append(dict(kwargs, start=start))
            if self.error is not None:
                raise self.error
            return designed._replace(**self.change)

    fake = Fake()
    monkeypatch.setattr(design, "optimize_scheme", fake)
    return fake


def _earlier(out):
    out.mkdir()
    for name, text in EARLIER.items():
        (out / name).write_text(text)


def _untouched(out):
    return {p.name: p.read_text() for p in out.iterdir()} == EARLIER


def test_the_command_passes_its_options_and_prints_the_stop_reason_last(
    fake_design, designed, design_argv, design_options, tmp_path, capsys
):
    out = tmp_path / "opt"
    assert opt_cli.main(["optimize", *design_argv, "--out", str(out)]) == 0
    (kw,) = fake_design.calls
    assert kw["start"] == "three-position" and kw["positions"] is None and kw["axes"] is None
    assert {k: kw[k] for k in design_options} == design_options
    assert kw["site"] == (34.2, 108.9, 400.0) and kw["imu"] == "paper" and kw["name"] == "optimized"
    assert kw["filter"].gyro_sf_axes == "z" and kw["filter"].covariance == "nominal" and kw["on_failure"] == "stop"
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(
        f"optimized anytime objective: {designed.best_objective_arcsec:.3f} arcsec (start "
        f"{designed.start_objective_arcsec:.3f}); presets: two-position "
    )
    assert lines[1] == f"wrote scheme.toml, report.json, fig_objective_history.png, fig_profile.png, manifest.json to {out}"
    assert lines[-1] == "stop reason: iterations exhausted"
    for name, data in designed.render().items():
        assert (out / name).read_bytes() == data


def test_a_design_stopped_by_a_non_finite_objective_is_written_with_its_reason(fake_design, tmp_path, capsys):
    fake_design.change = {"stop_reason": minimizer.non_finite_at(2)}
    assert opt_cli.main(["optimize", "--positions", "4", "--axes", "z,y,z", "--out", str(tmp_path / "o")]) == 0
    assert fake_design.calls[0]["positions"] == 4 and fake_design.calls[0]["axes"] == "z,y,z"
    assert capsys.readouterr().out.splitlines()[-1] == "stop reason: non-finite objective at iteration 2"
    assert json.loads((tmp_path / "o" / "report.json").read_text())["stop_reason"] == "non-finite objective at iteration 2"


@pytest.mark.parametrize("how", ["design", "exception"])
def test_an_interrupted_design_exits_130_and_writes_nothing(fake_design, tmp_path, capsys, how):
    out = tmp_path / "opt"
    _earlier(out)
    if how == "design":
        fake_design.change = {"stop_reason": minimizer.INTERRUPTED}
    else:
        fake_design.error = KeyboardInterrupt()
    assert opt_cli.main(["optimize", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert f"aligncore optimize: interrupted; nothing written, earlier files in {out} are untouched" in err
    assert _untouched(out)


def test_an_unhealthy_design_is_refused_and_writes_nothing(fake_design, tmp_path, capsys):
    out = tmp_path / "opt"
    _earlier(out)
    fake_design.change = {
        "covariance_health": {"min_pivot": -1.0, "positive_definite": False, "max_asymmetry": 0.0, "nan": False}
    }
    assert opt_cli.main(["optimize", "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "optimize: the filter covariance of the designed scheme is unhealthy" in lines[0]
    assert _untouched(out)


def test_options_are_refused_on_one_line_before_the_design(fake_design, tmp_path, capsys):
    for argv, msg in (
        (["--positions", "2.5"], "positions: expected a whole number, got '2.5'"),
        (["--iterations", "0"], "iterations: must be a whole number >= 1, got '0'"),
        (["--from", "three-position", "--positions", "3"], "not allowed with argument"),
        (["--latitudes", "0:70:1"], "latitudes: expected START:STOP:N (deg, deg, count >= 2) or L1,L2,... (deg), got '0:70:1'"),
        (["--source", "true", "--imu-scales", "1,x"], "--imu-scales: expected F1,F2,... (factors >= 0), got '1,x'"),
    ):
        try:
            rc = opt_cli.main(["optimize", *argv, "--out", str(tmp_path / "o")])
        except SystemExit as e:  # argparse's own refusals
            rc = e.code
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and msg in err[0], err
    assert fake_design.calls == [] and not (tmp_path / "o").exists()


def _main(args, capsys):
    """``aligncore optimize args...`` in this process through the command's main: (exit code, stdout, stderr)."""
    return run_main(opt_cli.main, ["optimize", *args], capsys)


@pytest.mark.slow
def test_the_command_writes_what_the_api_returns(designed, design_argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, stdout, stderr = _main([*design_argv, "--out", "opt"], capsys)
    assert code == 0, stderr
    assert stdout.splitlines()[-1] == "stop reason: iterations exhausted"
    rep = json.loads((tmp_path / "opt" / "report.json").read_text())
    want = json.loads(designed.report())
    for h in rep["history"] + want["history"]:
        h.pop("elapsed_s")
    assert rep == want
    assert (tmp_path / "opt" / "scheme.toml").read_bytes() == designed.render()["scheme.toml"]


@pytest.mark.slow
def test_optimize_cli_writes_scheme_report_and_figures(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, _, stderr = _main(["--positions", "3", "--total-time", "120", "--iterations", "3", "--out", "opt"], capsys)
    assert code == 0, stderr
    s = scheme_files.load(tmp_path / "opt" / "scheme.toml")
    assert scheme.total_time_s(s) == pytest.approx(120.0, abs=1e-9)
    rep = json.loads((tmp_path / "opt" / "report.json").read_text())
    assert rep["best_objective_arcsec"] <= rep["history"][0]["objective_arcsec"]
    assert set(rep["presets_objective_arcsec"]) == {"two-position", "rotation", "three-position"}
    h = rep["settings"]["covariance_health"]
    assert h["positive_definite"] and not h["nan"] and h["max_asymmetry"] < 1e-12
    for f in ("fig_objective_history.png", "fig_profile.png"):
        assert (tmp_path / "opt" / f).stat().st_size > 1000
    code, _, stderr = _main(["--positions", "3", "--total-time", "30", "--out", "o2"], capsys)
    assert code == 2 and "--total-time: 30 s cannot hold" in stderr and "Traceback" not in stderr


@pytest.mark.slow
def test_interrupted_optimize_leaves_earlier_results_intact(tmp_path):
    """SIGINT to a running ``aligncore optimize``: exit 130, the files of an earlier design
    are byte-identical, no temporary file is left."""
    import signal
    import time

    out = tmp_path / "opt"
    out.mkdir()
    earlier = {"scheme.toml": 'name = "earlier"\n', "report.json": '{"earlier": true}\n'}
    for name, text in earlier.items():
        (out / name).write_text(text)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "optimize.cli",
            "optimize",
            "--total-time",
            "120",
            "--iterations",
            "500",
            "--method",
            "adam",
            "--out",
            str(out),
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []
    t0 = time.time()
    while time.time() - t0 < 300 and proc.poll() is None:
        line = proc.stderr.readline()
        lines.append(line)
        if "iter   2:" in line:
            break
    assert proc.poll() is None, "".join(lines)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)  # after the interrupt it scores the presets: compiles, slow on a loaded CI machine
    assert proc.returncode == 130, err
    assert "interrupted; nothing written" in err and "Traceback" not in err
    for name, text in earlier.items():
        assert (out / name).read_text() == text
    assert sorted(p.name for p in out.iterdir()) == sorted(earlier)


@pytest.mark.slow
@pytest.mark.parametrize(
    "objective", [["--objective", "final"], ["--objective", "anytime", "--t-min", "60", "--anytime-mode", "max"]]
)
def test_presets_are_scored_by_the_objective_the_design_minimises(tmp_path, monkeypatch, capsys, objective):
    """report.json compared the design and the presets with different objectives (anytime
    dropped level_weight, max used a hard maximum). Starting the design from the
    three-position preset (durations round-trip to 1e-4 s), its first objective must be the
    preset's score (the old anytime score, without the level weight and with a hard maximum,
    was 1.9 % lower here)."""
    monkeypatch.chdir(tmp_path)
    code, _, stderr = _main(
        [
            "--from",
            "three-position",
            "--total-time",
            "120",
            "--iterations",
            "1",
            "--level-weight",
            "1e4",
            *objective,
            "--out",
            "opt",
        ],
        capsys,
    )
    assert code == 0, stderr
    rep = json.loads((tmp_path / "opt" / "report.json").read_text())
    assert rep["presets_objective_arcsec"]["three-position"] == pytest.approx(rep["history"][0]["objective_arcsec"], rel=1e-3)


def test_base_and_start_reach_the_design_and_bad_ones_are_named(fake_design, tmp_path, capsys):
    base = tmp_path / "base.toml"
    base.write_text("[sway]\namplitude_deg = [2.0, 3.0, 1.0]\nperiod_s = [6.0, 8.0, 10.0]\n")
    argv = ["optimize", "--from", "three-position", "--total-time", "120", "--out", str(tmp_path / "opt")]
    assert opt_cli.main([*argv, "--base", str(base), "--start", "coarse:30"]) == 0
    assert opt_cli.main([*argv, "--start", "coarse"]) == 0
    assert opt_cli.main(argv) == 0
    first, default_window, drawn = fake_design.calls
    assert (first["base"], first["coarse_window_s"], first["start"]) == (str(base), 30.0, "three-position")
    assert default_window["coarse_window_s"] == 60.0 and (drawn["base"], drawn["coarse_window_s"]) == (None, None)
    capsys.readouterr()
    assert opt_cli.main([*argv, "--start", "coarse:x"]) == 2
    assert "--start: the coarse window must be a number of seconds (coarse:60), got 'coarse:x'" in capsys.readouterr().err
    fake_design.error = ValueError("coarse_window_s: the coarse window must be shorter than the run (120 s), got 200")
    assert opt_cli.main([*argv, "--start", "coarse:200"]) == 2
    err = capsys.readouterr().err
    assert "--start: the coarse window must be shorter than the run (120 s), got 200 (--start coarse:200)" in err
    fake_design.error = None
    assert (
        opt_cli.main(
            [
                "optimize",
                "--from",
                "three-position",
                "--out",
                str(tmp_path / "opt"),
                "--sweep-time",
                "120,180",
                "--base",
                str(base),
            ]
        )
        == 2
    )
    assert "--base: not with --sweep-time" in capsys.readouterr().err
