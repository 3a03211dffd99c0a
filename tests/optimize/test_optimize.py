import json
import math
import pathlib
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aligncore import filter as kf
from aligncore import units
from aligncore.io import scheme_files
from aligncore.physics import scheme
from aligncore.physics import sensor_errors as se
from optimize import design, objectives
from optimize import parametrize as pz

T3 = pz.check_template(pz.Template(axes=("z", "z")))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-8, 8), min_size=3, max_size=3), st.lists(st.floats(-4, 4), min_size=2, max_size=2))
def test_every_variable_value_is_a_feasible_scheme(w, a):
    p = pz.Params(jnp.asarray(w), jnp.asarray(a))
    prof = pz.to_profile(T3, p)
    d = np.asarray(prof.duration_s)
    assert float(np.sum(d)) == pytest.approx(600.0, abs=1e-9)
    assert np.all(d[0::2] >= T3.min_dwell_s - 1e-9)
    peak = 2 * np.abs(np.asarray(prof.angle_rad[1::2])) / d[1::2]
    assert np.all(peak <= T3.rate_limit_radps * (1 + 1e-12))
    assert np.all(np.abs(np.asarray(prof.angle_rad)) < T3.max_angle_rad)
    s = pz.to_scheme(T3, p)  # validated by Scheme
    assert scheme.total_time_s(s) == pytest.approx(600.0, abs=1e-9)


def test_three_position_round_trips_through_the_variables():
    t = pz.check_template(pz.Template(axes=("z", "z"), min_rotation_s=1e-3))  # 180 deg at 36 deg/s: 10 s
    p = pz.from_scheme(t, scheme.preset("three-position"))
    s = pz.to_scheme(t, p)
    np.testing.assert_allclose([x.duration_s for x in s.segments], [145.0, 10.0, 290.0, 10.0, 145.0], atol=1e-4)
    np.testing.assert_allclose([s.segments[1].angle_rad, s.segments[3].angle_rad], [math.pi, -math.pi], atol=1e-12)


def test_infeasible_template_is_refused():
    with pytest.raises(ValueError, match="total_time_s: 50 s cannot hold 3 dwells"):
        pz.check_template(pz.Template(axes=("z", "z"), total_s=50.0))
    with pytest.raises(ValueError, match=r"axes\[1\]: must be one of x, y, z; got 'w'"):
        pz.check_template(pz.Template(axes=("z", "w")))


@pytest.fixture(scope="module")
def short_problem():
    t = pz.check_template(pz.Template(axes=("z", "z"), total_s=120.0))
    setup = kf.make_setup(scheme.preset("three-position", 120.0), se.preset("paper"))
    return t, objectives.Problem(t, setup, kf.RunConfig(time_s=120.0))


def test_objective_gradient_matches_central_differences(short_problem):
    t, prob = short_problem
    p = pz.Params(jnp.array([0.3, -0.2, 0.1]), jnp.array([1.1, -0.9]))
    g = jax.grad(lambda q: objectives.final(prob, q))(p)
    h = 1e-5
    for field in ("dwell_logits", "angle_raw"):
        arr = getattr(p, field)
        for j in range(arr.shape[0]):
            up = objectives.final(prob, p._replace(**{field: arr.at[j].add(h)}))
            dn = objectives.final(prob, p._replace(**{field: arr.at[j].add(-h)}))
            np.testing.assert_allclose(float(getattr(g, field)[j]), float((up - dn) / (2 * h)), rtol=1e-4, atol=1e-7)


def test_one_evaluation_per_filter_step_keeps_the_objective(short_problem):
    t, prob = short_problem
    p = pz.from_scheme(t, scheme.preset("three-position", 120.0))
    fast = float(objectives.final(prob, p))
    full = units.rad_to_arcsec(float(kf.nominal_covariance(objectives._setup(prob, p), prob.cfg).sigma[-1, 2]))
    assert fast == pytest.approx(full, rel=1e-3)


@pytest.mark.parametrize("method", ["lbfgs", "adam"])
def test_optimizers_lower_the_objective_and_stay_feasible(short_problem, method):
    t, prob = short_problem
    p0 = pz.from_scheme(t, scheme.preset("three-position", 120.0))
    best, hist = design.optimize(lambda p: objectives.final(prob, p), t, p0, method, iterations=4, learning_rate=0.1)
    assert min(h.objective_arcsec for h in hist) < hist[0].objective_arcsec
    assert all(sum(h.dwells_s) + sum(h.turn_durations_s) == pytest.approx(120.0, abs=5e-3) for h in hist)  # logged to 1 ms


def test_anytime_objective_weights_stop_times(short_problem):
    t, prob = short_problem
    p = pz.from_scheme(t, scheme.preset("three-position", 120.0))
    s = np.asarray(units.rad_to_arcsec(objectives.filter_sigma(prob, p)[:, 2]))
    assert float(objectives.anytime(prob, p, t_min_s=60.0)) == pytest.approx(np.sqrt(np.mean(s[59:] ** 2)), rel=1e-9)
    assert float(objectives.anytime(prob, p, t_min_s=60.0, mode="max")) >= s[59:].max() - 1e-9


def test_aligncore_never_imports_optimize():
    root = pathlib.Path(__file__).resolve().parents[2] / "aligncore"
    for f in root.rglob("*.py"):
        text = f.read_text()
        assert "import optimize" not in text and "from optimize" not in text, f.name


@pytest.mark.slow
def test_optimize_cli_writes_scheme_report_and_figures(tmp_path):
    r = subprocess.run([sys.executable, "-m", "optimize.cli", "optimize", "--positions", "3", "--total-time", "120",
                        "--iterations", "3", "--out", "opt"], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr
    s = scheme_files.load(tmp_path / "opt" / "scheme.toml")
    assert scheme.total_time_s(s) == pytest.approx(120.0, abs=1e-9)
    rep = json.loads((tmp_path / "opt" / "report.json").read_text())
    assert rep["best_objective_arcsec"] <= rep["history"][0]["objective_arcsec"]
    assert set(rep["presets_objective_arcsec"]) == {"two-position", "rotation", "three-position"}
    h = rep["settings"]["covariance_health"]
    assert h["positive_definite"] and not h["nan"] and h["max_asymmetry"] < 1e-12
    for f in ("fig_objective_history.png", "fig_profile.png"):
        assert (tmp_path / "opt" / f).stat().st_size > 1000
    bad = subprocess.run([sys.executable, "-m", "optimize.cli", "optimize", "--positions", "3", "--total-time", "30", "--out", "o2"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert bad.returncode == 2 and "total_time_s: 30 s cannot hold" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.slow
def test_interrupted_optimize_leaves_earlier_results_intact(tmp_path):
    """SIGINT to a running ``aligncore optimize``: exit 130, the files of an earlier design
    are byte-identical, no temporary file is left."""
    import signal
    import time

    out = tmp_path / "opt"
    out.mkdir()
    earlier = {"scheme.toml": "name = \"earlier\"\n", "report.json": "{\"earlier\": true}\n"}
    for name, text in earlier.items():
        (out / name).write_text(text)
    proc = subprocess.Popen([sys.executable, "-m", "optimize.cli", "optimize", "--total-time", "120", "--iterations", "500",
                             "--method", "adam", "--out", str(out)], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    t0 = time.time()
    while time.time() - t0 < 300 and proc.poll() is None:
        line = proc.stderr.readline()
        lines.append(line)
        if "iter   2:" in line:
            break
    assert proc.poll() is None, "".join(lines)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted; nothing written" in err and "Traceback" not in err
    for name, text in earlier.items():
        assert (out / name).read_text() == text
    assert sorted(p.name for p in out.iterdir()) == sorted(earlier)


@pytest.mark.slow
@pytest.mark.parametrize("objective", [["--objective", "final"], ["--objective", "anytime", "--t-min", "60", "--anytime-mode", "max"]])
def test_presets_are_scored_by_the_objective_the_design_minimises(tmp_path, objective):
    """report.json compared the design and the presets with different objectives (anytime
    dropped level_weight, max used a hard maximum). Starting the design from the
    three-position preset (durations round-trip to 1e-4 s), its first objective must be the
    preset's score (the old anytime score, without the level weight and with a hard maximum,
    was 1.9 % lower here)."""
    r = subprocess.run([sys.executable, "-m", "optimize.cli", "optimize", "--from", "three-position", "--total-time", "120",
                        "--iterations", "1", "--level-weight", "1e4", *objective, "--out", "opt"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "opt" / "report.json").read_text())
    assert rep["presets_objective_arcsec"]["three-position"] == pytest.approx(rep["history"][0]["objective_arcsec"], rel=1e-3)
