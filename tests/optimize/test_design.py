"""The public design API: optimize.optimize_scheme and its Design."""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

import optimize
from aligncore import filter as kf
from aligncore import units
from aligncore.io import scheme_files
from aligncore.physics import scheme
from aligncore.physics import sensor_errors as se
from aligncore.physics import sway as sw
from aligncore.studies import scheme_runs
from optimize import design, minimizer, objectives
from optimize import parametrize as pz


def test_the_public_names_are_exported():
    assert sorted(optimize.__all__) == sorted(set(optimize.__all__))
    for name in optimize.__all__:
        assert getattr(optimize, name) is not None
    assert optimize.optimize_scheme is design.optimize_scheme and optimize.Design is design.Design
    assert optimize.Template is pz.Template and optimize.Params is pz.Params and optimize.Problem is objectives.Problem


def test_a_design_lowers_the_objective_and_says_why_it_stopped(designed, design_options):
    d = designed
    assert isinstance(d, optimize.Design)
    assert d.stop_reason == "iterations exhausted"
    assert [h.iteration for h in d.history] == [0, 1, 2]
    assert d.best_objective_arcsec <= d.start_objective_arcsec == d.history[0].objective_arcsec
    assert d.best_objective_arcsec < d.start_objective_arcsec - 1.0  # it did design something
    assert d.objective == "anytime" and d.healthy and d.covariance_health == d.settings["covariance_health"]
    assert scheme.total_time_s(d.scheme) == pytest.approx(120.0, abs=1e-9) and d.scheme.name == "optimized"
    assert scheme_files.to_dict(d.scheme) == scheme_files.to_dict(pz.to_scheme(d.template, d.params, "optimized"))
    assert [round(s.duration_s, 3) for s in d.scheme.segments[0::2]] == d.best.dwells_s
    assert d.template.axes == ("z", "z") and d.template.total_s == 120.0
    assert {k: d.settings[k] for k in ("objective", "level_weight", "t_min_s", "anytime_mode")} == {
        k: design_options[k] for k in ("objective", "level_weight", "t_min_s", "anytime_mode")
    }
    opt = design_options["optimiser"]
    assert (d.settings["method"], d.settings["iterations"], d.settings["tol_arcsec"]) == (
        opt.method,
        opt.iterations,
        opt.tol_arcsec,
    )
    assert d.settings["site_deg_m"] == [34.2, 108.9, 400.0] and d.settings["imu"] == "paper"
    assert d.noise_limit_arcsec == d.settings["noise_limit_arcsec"] > 0


def test_presets_are_scored_by_the_designs_objective_function(designed, design_options):
    """Each preset's score is the design's objective (anytime, smooth maximum, level weight)
    of its filter sigma; the old score (a hard maximum without the level weight) differs."""
    o = design_options
    assert list(designed.presets_objective_arcsec) == list(optimize.PRESETS)
    for name, score in designed.presets_objective_arcsec.items():
        setup = kf.make_setup(scheme.preset(name, 120.0), se.preset("paper"))
        sig = kf.nominal_covariance(setup, kf.RunConfig(time_s=120.0), substeps=1).sigma
        assert score == pytest.approx(
            float(objectives.anytime_of_sigma(sig, 1.0, o["t_min_s"], "max", o["level_weight"])), rel=1e-12
        )
        old = float(np.max(np.degrees(np.asarray(sig[int(o["t_min_s"]) - 1 :, 2])) * 3600))
        assert abs(score - old) > 1e-3 * score
    # the start round-trips the three-position preset (turns 0.2 s longer): its score is the start's objective
    assert designed.presets_objective_arcsec["three-position"] == pytest.approx(designed.start_objective_arcsec, rel=1e-3)


def test_a_non_finite_objective_stops_the_design_at_the_best_finite_iterate(designed, design_options):
    """A custom objective (of the sigma records) that turns NaN below the first step's value:
    the second step stops the design, which keeps the first; the presets are scored by the
    same custom function (two-position and rotation score below it: NaN)."""
    o = {k: v for k, v in design_options.items() if k not in ("objective", "optimiser")}
    first = designed.history[1].objective_arcsec
    smooth_max = objectives.sigma_objective(
        "anytime", t_min_s=o.pop("t_min_s"), mode=o.pop("anytime_mode"), level_weight=o.pop("level_weight")
    )

    def nan_below_first(sigma):
        v = smooth_max(sigma)
        return jnp.where(v < first * (1 - 1e-9), jnp.nan, v)

    d = optimize.optimize_scheme(
        "three-position", objective=nan_below_first, optimiser=design_options["optimiser"]._replace(iterations=5), **o
    )
    assert d.stop_reason == "non-finite objective at iteration 2"
    assert [h.iteration for h in d.history] == [0, 1] and d.best.iteration == 1
    assert d.best_objective_arcsec == pytest.approx(first, rel=1e-9)
    assert [round(s.duration_s, 3) for s in d.scheme.segments[0::2]] == d.best.dwells_s
    assert d.objective == "nan_below_first" and d.settings["objective"] == "nan_below_first"
    p = d.presets_objective_arcsec
    assert math.isnan(p["two-position"]) and math.isnan(p["rotation"]) and p["three-position"] > first


@pytest.fixture
def unhealthy(monkeypatch, designed):
    """optimize_scheme without its optimiser and preset runs, and a covariance health report
    that finds P not positive definite."""
    bad = {"min_pivot": -1e-3, "positive_definite": False, "max_asymmetry": 0.0, "nan": False}
    monkeypatch.setattr(
        design.minimizer,
        "minimize",
        lambda *a, **k: minimizer.Optimum(designed.params, designed.history, minimizer.ITERATIONS_EXHAUSTED),
    )
    monkeypatch.setattr(design.objectives, "scheme_objective", lambda *a: 1.0)
    monkeypatch.setattr(design.consistency, "health_report", lambda h: dict(bad))
    return bad


def test_an_unhealthy_design_is_reported_or_with_raise_refused(unhealthy, design_options):
    d = optimize.optimize_scheme("three-position", **design_options)
    assert not d.healthy and d.covariance_health == unhealthy == d.settings["covariance_health"]
    with pytest.raises(optimize.DesignError, match=r"covariance: the filter covariance of the designed scheme is unhealthy") as e:
        optimize.optimize_scheme("three-position", on_failure="raise", **design_options)
    assert e.value.stop_reason == "unhealthy covariance" and len(e.value.history) == 3


@pytest.mark.slow
def test_on_failure_raise_raises_at_a_non_finite_objective(designed, design_options):
    first = designed.history[1].objective_arcsec
    o = dict(design_options, optimiser=design_options["optimiser"]._replace(iterations=5))
    smooth_max = objectives.sigma_objective(
        "anytime", t_min_s=o.pop("t_min_s"), mode=o.pop("anytime_mode"), level_weight=o.pop("level_weight")
    )
    o.pop("objective")
    with pytest.raises(optimize.DesignError, match=r"non-finite \(nan\) at iteration 2; the best finite iterate was iteration 1"):
        optimize.optimize_scheme(
            "three-position",
            objective=lambda s: jnp.where(smooth_max(s) < first * (1 - 1e-9), jnp.nan, smooth_max(s)),
            on_failure="raise",
            **o,
        )


NOT_A_SCHEME = scheme.Scheme(
    "short", [scheme.Dwell(200.0), scheme.Rotate("z", math.pi, 10.0), scheme.Rotate("z", -math.pi, 10.0), scheme.Dwell(80.0)]
)


@pytest.mark.parametrize(
    "kwargs, msg",
    [
        (dict(iterations=0), "iterations: must be a whole number >= 1, got 0"),
        (dict(method="newton"), "method: must be one of lbfgs, adam; got 'newton'"),
        (dict(learning_rate=-0.1), "learning_rate: must be > 0, got -0.1"),
        (dict(on_failure="warn"), "on_failure: must be one of stop, raise; got 'warn'"),
        (dict(objective="best"), "objective: must be one of final, anytime; got 'best'"),
        (dict(anytime_mode="median"), "anytime_mode: must be one of mean, max; got 'median'"),
        (dict(level_weight=-1.0), "level_weight: must be >= 0, got -1"),
        (dict(objective="anytime", t_min_s=700.0), "t_min_s: the earliest stop time must be <= the total time, 600 s, got 700"),
        (dict(total_time_s=0.0), "total_time_s: must be > 0, got 0"),
        (dict(total_time_s=50.0), "total_time_s: 50 s cannot hold 3 dwells"),
        (dict(rate_limit_dps=float("nan")), "rate_limit_dps: must be finite, got nan"),
        (dict(min_dwell_s=-1.0), "min_dwell_s: must be > 0, got -1"),
        (dict(positions=0), "positions: must be a whole number >= 1, got 0"),
        (dict(positions=1), "positions: a design needs at least 2 positions"),
        (dict(positions=3, axes="z"), "axes: 3 positions need 2 axes, got 'z'"),
        (dict(axes="z,w"), r"axes\[1\]: must be one of x, y, z; got 'w'"),
        (dict(start="three-position", positions=3), "positions: give a start scheme or a number of positions, not both"),
        (dict(start="three-position", axes=("y", "z")), r"axes\[0\]: template turns about y, scheme 'three-position' about z"),
        (dict(start="static"), "start: scheme 'static' has no turns to design around"),
        (dict(start="four-position"), "scheme: 'four-position' is neither a preset"),
        (dict(start=NOT_A_SCHEME, total_time_s=600.0), "total_time_s: scheme 'short' lasts 300 s, not 600 s"),
        (dict(start=NOT_A_SCHEME), "start: scheme 'short' is not 3 dwells separated by 2 turns"),
        (dict(start=42), "start: expected a preset name, a scheme TOML path or a Scheme, got 42"),
        (dict(imu="perfect"), "imu: 'perfect' is neither a preset"),
        (dict(imu=3.0), "imu: expected a preset name, a TOML path or an ImuSpec, got 3.0"),
        (dict(site=(95.0, 0.0, 0.0)), "latitude_deg: must be < 90, got 95"),
        (dict(site="Xi'an"), "site: expected an earth.Site or"),
        (dict(filter="13"), "filter: expected a FilterConfig, got '13'"),
        (dict(velocity_noise_mps=-1.0), "velocity_noise"),
        (dict(name=""), "name: expected a non-empty string, got ''"),
        (dict(log="print"), "log: expected a function of an Iterate or None, got 'print'"),
        (dict(turntable={"rate_limit_dps": 5.0}), r"turntable: expected an optimize.Turntable, got \{'rate_limit_dps': 5.0\}"),
        (dict(optimiser="adam"), "optimiser: expected an optimize.Optimiser, got 'adam'"),
        (dict(execution=2), "execution: expected an Execution, got 2"),
    ],
)
def test_bad_options_are_refused_before_any_work(monkeypatch, kwargs, msg):
    """Every option, the parameter objects' fields included (given here as keywords, built in the raises block)."""
    monkeypatch.setattr(design.minimizer, "minimize", lambda *a, **k: pytest.fail("the optimiser ran"))
    with pytest.raises(ValueError, match=msg):
        objects = {}
        for name, cls in (("optimiser", optimize.Optimiser), ("turntable", optimize.Turntable)):
            fields = {k: kwargs.pop(k) for k in list(kwargs) if k in cls._fields}
            if fields:
                objects[name] = cls(**fields)
        optimize.optimize_scheme(**objects, **kwargs)


def test_save_writes_the_files_and_a_failure_leaves_earlier_ones(designed, tmp_path, monkeypatch):
    out = tmp_path / "opt"
    assert designed.save(out) == [*optimize.FILES, "manifest.json"]
    assert sorted(p.name for p in out.iterdir()) == sorted(optimize.FILES + ("manifest.json",))
    for name, data in designed.render().items():
        assert (out / name).read_bytes() == data
    rep = json.loads((out / "report.json").read_text())
    assert rep["stop_reason"] == "iterations exhausted" and rep["best_objective_arcsec"] == designed.best_objective_arcsec
    assert rep["presets_objective_arcsec"] == designed.presets_objective_arcsec
    assert scheme_files.to_dict(scheme_files.load(out / "scheme.toml")) == scheme_files.to_dict(designed.scheme)
    earlier = {"scheme.toml": b'name = "earlier"\n', "report.json": b'{"earlier": true}\n'}
    for name, data in earlier.items():
        (out / name).write_bytes(data)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*a):
        raise RuntimeError("no figure today")

    monkeypatch.setattr(design.plots, "profile_png", broken)
    with pytest.raises(RuntimeError, match="no figure today"):
        designed.save(out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # nothing replaced, no temporary file
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="out: .* exists and is not a directory"):
        designed.save(tmp_path / "afile")


def test_a_base_file_that_does_not_parse_and_a_window_that_does_not_fit_are_refused(monkeypatch, tmp_path):
    monkeypatch.setattr(design.minimizer, "minimize", lambda *a, **k: pytest.fail("the optimiser ran"))
    p = tmp_path / "base.toml"
    p.write_text("[sway]\namplitude_deg = [2.0, 3.0, 1.0]\n")
    with pytest.raises(ValueError, match=r"base.toml: sway.period_s: missing"):
        optimize.optimize_scheme("three-position", total_time_s=120.0, base=str(p))
    with pytest.raises(ValueError, match="coarse_window_s: the coarse window must be shorter than the run"):
        optimize.optimize_scheme("three-position", total_time_s=120.0, coarse_window_s=150.0)
    with pytest.raises(ValueError, match="coarse_window_s: the anytime objective"):
        optimize.optimize_scheme("three-position", total_time_s=120.0, coarse_window_s=60.0, objective="anytime", t_min_s=60.0)


@pytest.mark.slow
def test_a_design_from_a_coarse_start_on_a_swaying_base_scores_itself_and_the_presets_alike():
    """120 s with a 60 s coarse window on a swaying base (lever arm): the presets' scores are the objective of their schemes."""
    sway = sw.make_sway([2.0, 3.0, 1.0], [6.0, 8.0, 10.0], [0.0, 30.0, 60.0], [0.3, 0.5, 1.0])
    f = kf.FilterConfig(specific_force="measured")
    d = optimize.optimize_scheme(
        "three-position",
        total_time_s=120.0,
        optimiser=optimize.Optimiser("adam", 0.1, iterations=2),
        base=sway,
        coarse_window_s=60.0,
        filter=f,
    )
    assert d.best_objective_arcsec <= d.start_objective_arcsec and d.healthy
    assert d.settings["start"]["coarse_window_s"] == 60.0 and d.settings["base"]["sway"]["lever_arm_m"] == [0.3, 0.5, 1.0]
    # the preset that is the start scheme scores what the start's iterate scored (to the variables' round trip)
    assert d.presets_objective_arcsec["three-position"] == pytest.approx(d.start_objective_arcsec, rel=1e-2)
    # and the nominal filter sigma of the preset from its own coarse P0 is that score
    cfg = kf.RunConfig(filter=f, time_s=120.0, coarse_window_s=60.0)
    tuning = kf.make_tuning(se.preset("paper"), lever_arm_m=[0.3, 0.5, 1.0])
    setup = scheme_runs.make_scheme_setup(scheme.preset("three-position", 120.0), se.preset("paper"), None, tuning, cfg, sway)
    sigma_u = float(kf.nominal_covariance(setup, cfg).sigma[-1, 2])
    assert d.presets_objective_arcsec["three-position"] == pytest.approx(units.rad_to_arcsec(sigma_u), rel=1e-2)
