"""optimize.sweep, optimize.target and optimize.check: the time-accuracy front, the shortest alignment for a target sigma,
and their Monte Carlo check."""

import json
import math

import numpy as np
import pytest

from aligncore import filter as kf
from aligncore.io import imu_files
from aligncore.physics import earth
from aligncore.physics import scheme as scheme_mod
from aligncore.studies import closed_forms, statistics
from optimize import check as check_mod
from optimize import cli as opt_cli
from optimize import design, minimizer, objectives
from optimize import parametrize as pz
from optimize import sweep as sweep_mod
from optimize import target as target_mod
from optimize.options import SWEEP_OPTIMISER, Optimiser, Turntable


def test_parse_times_reads_both_forms_and_names_the_field_of_bad_ones():
    assert sweep_mod.parse_times("120:900:3") == (120.0, 510.0, 900.0)
    assert sweep_mod.parse_times("120:200:3") == (120.0, 160.0, 200.0)
    assert sweep_mod.parse_times("300, 600") == (300.0, 600.0)
    assert sweep_mod.parse_times([60, 120.5]) == (60.0, 120.5)
    for bad in ("120:900", "120:900:1", "900:120:4", "a:b:3", "120,x", "", 600):
        with pytest.raises(ValueError, match="sweep_time"):
            sweep_mod.parse_times(bad)
    with pytest.raises(ValueError, match=r"sweep_time\[1\]: must be > 0, got -5"):
        sweep_mod.parse_times("60,-5")
    with pytest.raises(ValueError, match="sweep_time: the times must increase"):
        sweep_mod.parse_times("60,60")


def test_shortest_on_grid_is_the_first_grid_time_that_meets_in_logarithmic_calls():
    for threshold in np.linspace(300.0, 900.0, 97):
        calls = []
        got = target_mod.shortest_on_grid(lambda t: calls.append(t) or t >= threshold, 300.0, 900.0, 5.0)
        grid = np.arange(300.0, 900.0 + 1e-9, 5.0)
        assert got == grid[grid >= threshold][0], threshold
        assert len(calls) <= 1 + math.ceil(math.log2(len(grid))), (threshold, len(calls))
    assert target_mod.shortest_on_grid(lambda t: t >= 0.0, 300.0, 900.0, 5.0) == 300.0
    assert target_mod.shortest_on_grid(lambda t: t >= 897.0, 300.0, 897.0, 5.0) == 897.0  # hi off the grid


def test_noise_limit_time_inverts_the_closed_form():
    spec, site = imu_files.resolve("paper"), earth.site()
    for target in (8.0, 13.04, 25.0, 60.0):
        t = target_mod.noise_limit_time_s(spec, site, target)
        assert closed_forms.noise_limit_arcsec(spec, site, t) <= target < closed_forms.noise_limit_arcsec(spec, site, t - 0.02)


def test_the_records_of_a_longer_run_score_a_shorter_scheme_bit_for_bit():
    spec = imu_files.resolve("paper")
    s = scheme_mod.preset("three-position", 60.0)
    of = objectives.sigma_objective("final", level_weight=2.0)
    prob = lambda T: objectives.Problem(None, kf.make_setup(s, spec), kf.RunConfig(time_s=T))  # noqa: E731
    own = objectives.scheme_objective(prob(60.0), s, of)
    assert objectives.scheme_objective(prob(120.0), s, of, time_s=60.0) == own
    assert objectives.scheme_objective(prob(60.0), s, of, time_s=60.0) == own
    assert objectives.scheme_objective(prob(120.0), s, of) != own  # the filter goes on aligning after the scheme
    for bad in (0.5, 121.0, 60.25):
        with pytest.raises(ValueError, match="time_s: must be a whole number of records within the run's 120 s"):
            objectives.scheme_objective(prob(120.0), s, of, time_s=bad)


@pytest.fixture
def no_design(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("a design ran before the options were refused")

    monkeypatch.setattr(design, "optimize_scheme", refuse)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(times_s="30,120"), r"sweep_time\[0\] = 30 s: alignment_time_s: must be > 40, got 30"),
        (
            dict(times_s="120,200", turntable=dict(min_dwell_s=60.0)),
            r"sweep_time\[0\] = 120 s: total_time_s: 120 s cannot hold 3 dwells of 60 s",
        ),
        (dict(times_s="120", check_runs=1), "check_runs: must be 0 .* or a whole number >= 2, got 1"),
        (dict(times_s="120", warm_start="yes"), "warm_start: expected True or False, got 'yes'"),
        (dict(times_s="120", imu=3), "imu: expected a preset name"),
        (dict(times_s="120", site=(90.0, 0.0, 0.0)), "latitude"),
        (dict(times_s="120", check_seed=-1), "check_seed"),
        (dict(times_s="120", turntable=dict(accel_limit_dps2=-2.0)), "accel_limit_dps2: must be > 0, got -2"),
        (dict(times_s="120", turntable=2.0), "turntable: expected an optimize.Turntable, got 2.0"),
        (
            dict(times_s="120", optimiser=dict(iterations=40)),
            r"optimiser: expected an optimize.Optimiser, got \{'iterations': 40\}",
        ),
        (
            dict(times_s="120,240", turntable=dict(accel_limit_dps2=0.1)),
            r"sweep_time\[0\] = 120 s: total_time_s: 120 s cannot hold 3 dwells of 10 s and 2 turns "
            r"of up to 225 deg at 36 deg/s and 0.1 deg/s\^2",
        ),
        (
            dict(times_s="240", turntable=dict(angle_range_deg=90.0)),
            r"sweep_time\[0\] = 240 s: start: scheme 'three-position' turns the table to 180 deg",
        ),
    ],
)
def test_the_sweep_refuses_bad_input_before_any_design(no_design, kwargs, message):
    with pytest.raises(ValueError, match=message):
        if isinstance(kwargs.get("turntable"), dict):  # built in the raises block: a bad limit is refused as it is built
            kwargs = dict(kwargs, turntable=Turntable(**kwargs["turntable"]))
        sweep_mod.sweep_time(**kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(target_arcsec=-1.0), "target_arcsec: must be > 0, got -1"),
        (dict(target_arcsec=float("nan")), "target_arcsec"),
        (
            dict(target_arcsec=5.0, max_time_s=600.0),
            r"target_arcsec: 5 arcsec is below the noise limit .* max_time_s = 600 s \(13.04",
        ),
        (dict(target_arcsec=20.0, resolution_s=0.0), "resolution_s: must be > 0"),
    ],
)
def test_the_target_search_refuses_bad_input_before_any_design(no_design, kwargs, message):
    with pytest.raises(ValueError, match=message):
        target_mod.shortest_time(**kwargs)


@pytest.fixture
def fake_designs(monkeypatch, designed):
    """optimize_scheme replaced by one that records its start and returns ``designed`` at the asked time."""
    calls = []

    def fake(start=None, **kw):
        calls.append((start, kw))
        T = kw["total_time_s"]
        return designed._replace(
            template=designed.template._replace(total_s=T),
            scheme=pz.to_scheme(pz.check_template(designed.template._replace(total_s=T)), designed.params),
        )

    monkeypatch.setattr(design, "optimize_scheme", fake)
    return calls


def test_the_sweep_warm_starts_each_time_from_the_design_before_and_writes_one_set(fake_designs, designed, tmp_path):
    f = sweep_mod.sweep_time("120,180,240", check_runs=0, optimiser=Optimiser(iterations=3, tol_arcsec=0.01))
    assert f.times_s == (120.0, 180.0, 240.0)
    starts = [c[0] for c in fake_designs]
    assert starts[0] == "three-position"
    for (start, kw), T in zip(fake_designs[1:], (180.0, 240.0)):
        assert kw["total_time_s"] == T and kw["optimiser"] == Optimiser(iterations=3, tol_arcsec=0.01)
        t = designed.template._replace(total_s=T)
        got = pz.from_scheme(t, start)  # the design's dwell shares of the free time and its turn angles, at T
        np.testing.assert_allclose(pz.dwells(t, got), pz.dwells(t, designed.params), rtol=1e-9)
        np.testing.assert_allclose(pz.angles(t, got), pz.angles(designed.template, designed.params), rtol=1e-12)
    doc = json.loads(f.render()["front.json"])
    assert [p["time_s"] for p in doc["points"]] == [120.0, 180.0, 240.0] and doc["settings"]["warm_start"] is True
    assert doc["points"][0]["presets_arcsec"] == designed.presets_objective_arcsec and doc["points"][0]["check_yaw_arcsec"] == {}
    lines = f.table().splitlines()
    assert lines[0].split()[:3] == ["time", "s", "optimized"] and len(lines) == 4 and "MC" not in lines[0]
    assert lines[1].split()[1] == f"{designed.best_objective_arcsec:.2f}"
    written = f.save(tmp_path / "front")
    assert written == [*sweep_mod.FRONT_FILES, "manifest.json"]
    assert (tmp_path / "front" / "front.txt").read_text() == f.table()
    cold = sweep_mod.sweep_time("120,180", check_runs=0, warm_start=False)
    assert all(p.design.scheme.name for p in cold.points) and [c[0] for c in fake_designs[-2:]] == ["three-position"] * 2


def test_the_paired_comparison_resolves_what_two_intervals_cannot():
    rng = np.random.default_rng(1)
    common = rng.normal(0.0, 1e-4, 2000)
    ours, theirs = 0.97 * common + rng.normal(0.0, 1e-6, 2000), common  # 3 % better in every run
    c = check_mod.paired_comparison(ours, theirs)
    assert c["ms_diff_ci95"][1] < 0 and c["rms_ratio"] == pytest.approx(0.97, abs=2e-3)
    lo_o, hi_o = statistics.sigma_interval_of(np.std(ours, ddof=1), 2000)
    lo_t, hi_t = statistics.sigma_interval_of(np.std(theirs, ddof=1), 2000)
    assert hi_o > lo_t  # the separate 95 % intervals overlap
    same = check_mod.paired_comparison(common, common[::-1])
    assert same["ms_diff_ci95"][0] < 0 < same["ms_diff_ci95"][1]


def test_a_ctrl_c_in_one_design_ends_the_sweep_and_writes_nothing(monkeypatch, designed, tmp_path, capsys):
    calls = []

    def interrupted(start=None, **kw):
        calls.append(kw["total_time_s"])
        return designed._replace(stop_reason=minimizer.INTERRUPTED)

    monkeypatch.setattr(design, "optimize_scheme", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sweep_mod.sweep_time("120,180", check_runs=0)
    assert calls == [120.0]
    out = tmp_path / "f"
    assert opt_cli.main(["optimize", "--sweep-time", "120,180", "--check-runs", "0", "--out", str(out)]) == 130
    assert "interrupted; nothing written" in capsys.readouterr().err and not out.exists()


def test_a_point_says_where_the_monte_carlo_separates_the_schemes(designed):
    check = {
        "optimized": {"rms": 10.0},
        "two-position": {"paired": {"ms_diff_ci95": [-30.0, -10.0]}},
        "rotation": {"paired": {"ms_diff_ci95": [-3.0, 2.0]}},
        "three-position": {"paired": {"ms_diff_ci95": [1.0, 4.0]}},
    }
    p = sweep_mod.FrontPoint(120.0, designed, check, 2000)
    assert p.beats_presets_by_mc == {"two-position": True, "rotation": None, "three-position": False}
    assert sweep_mod.FrontPoint(120.0, designed, {}, 0).beats_presets_by_mc == {}
    assert p.gap_to_noise_limit_pct == pytest.approx(100 * (designed.best_objective_arcsec / designed.noise_limit_arcsec - 1))


@pytest.mark.slow
def test_a_preset_told_apart_at_its_first_look_stops_there_and_the_others_run_every_run(fake_designs):
    from aligncore.studies import montecarlo as mc

    one = mc.Execution(chunk_size=8)  # one chunk program for every call of the three checks
    check = lambda n, first: sweep_mod.sweep_time("120", check_runs=n, preset_check_runs=first, execution=one).points[0]  # noqa: E731
    full, looks, p = check(48, None).check, check(24, None), check(48, 24)
    assert list(p.check) == list(full) and p.check["optimized"] == full["optimized"] and full["optimized"]["runs"] == 48
    runs = {n: c["runs"] for n, c in p.check.items() if n != "optimized"}
    assert set(runs.values()) == {24, 48}, runs  # both branches: this case has a preset of each kind
    for n, r in runs.items():
        if r == 48:  # undecided at its first look: compared over every run, the bits of the one-look check
            assert looks.beats_presets_by_mc[n] is None and p.check[n] == full[n]
        else:  # decided at 24 runs: the figures of a check of 24 runs
            assert looks.beats_presets_by_mc[n] is not None and p.check[n] == looks.check[n]
    with pytest.raises(ValueError, match="preset_check_runs: must be a whole number >= 2 or None .*, got 1"):
        sweep_mod.sweep_time("120", preset_check_runs=1)


def test_the_target_table_gives_each_checked_scheme_its_own_runs(designed):
    fig = {"rms": 20.0, "rms_ci95": [19.0, 21.0]}
    check = {"optimized": {**fig, "runs": 2000}, "three-position": {**fig, "runs": 500, "paired": {"ms_diff_ci95": [-9.0, -1.0]}}}
    tg = target_mod.Target(
        20.0, 370.0, designed, ((370.0, 19.8),), {"three-position": 450.0, "rotation": None}, 330.0, check, {"max_time_s": 3600.0}
    )
    lines = tg.table().splitlines()
    assert "Monte Carlo at 370 s, 2000 runs, optimized: yaw RMS 20.00 [19.00, 21.00] arcsec" in lines
    assert "Monte Carlo at 370 s, 500 runs, three-position: yaw RMS 20.00 [19.00, 21.00] arcsec" in lines
    assert "three-position: 450 s (1.22x)" in lines and "rotation: not within 3600 s" in lines


def test_the_command_sweeps_and_targets_through_the_api(monkeypatch, tmp_path, capsys):
    seen = {}

    class Done:
        def save(self, out):
            return ["front.json", "manifest.json"]

        def table(self):
            return "the table\n"

    def sweep(times, **kw):
        seen["sweep"] = (times, kw)
        return Done()

    def target(x, **kw):
        seen["target"] = (x, kw)
        return Done()

    monkeypatch.setattr(sweep_mod, "sweep_time", sweep)
    monkeypatch.setattr(target_mod, "shortest_time", target)
    out = str(tmp_path / "f")
    assert opt_cli.main(["optimize", "--sweep-time", "120:900:4", "--check-runs", "0", "--out", out]) == 0
    times, kw = seen["sweep"]
    assert times == "120:900:4" and kw["check_runs"] == 0 and kw["start"] == "three-position"
    assert kw["optimiser"] == SWEEP_OPTIMISER == Optimiser(iterations=40, tol_arcsec=1e-3)
    assert kw["site"] == (34.2, 108.9, 400.0) and kw["filter"].gyro_sf_axes == "z"
    assert kw["turntable"] == Turntable()
    assert kw["preset_check_runs"] == check_mod.DEFAULT_PRESET_CHECK_RUNS
    assert capsys.readouterr().out == f"the table\nwrote front.json, manifest.json to {out}\n"
    assert (
        opt_cli.main(
            [
                "optimize",
                "--target-arcsec",
                "20",
                "--positions",
                "4",
                "--resolution",
                "10",
                "--max-time",
                "1200",
                "--iterations",
                "5",
                "--tol",
                "0.1",
                "--out",
                out,
            ]
        )
        == 0
    )
    x, kw = seen["target"]
    assert (
        opt_cli.main(
            [
                "optimize",
                "--sweep-time",
                "240",
                "--accel-limit",
                "2",
                "--angle-range",
                "200",
                "--preset-check-runs",
                "2000",
                "--out",
                out,
            ]
        )
        == 0
    )
    assert seen["sweep"][1]["turntable"] == Turntable(accel_limit_dps2=2.0, angle_range_deg=200.0)
    assert seen["sweep"][1]["preset_check_runs"] == 2000
    assert (x, kw["start"], kw["positions"], kw["resolution_s"], kw["max_time_s"], kw["optimiser"]) == (
        20.0,
        None,
        4,
        10.0,
        1200.0,
        Optimiser(iterations=5, tol_arcsec=0.1),
    )


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--sweep-time", "120,240", "--total-time", "600"], "--total-time: not with --sweep-time"),
        (["--target-arcsec", "20", "--starts", "4"], "starts: not with --target-arcsec"),
        (["--sweep-time", "120,240", "--objective", "anytime"], "objective: not with --sweep-time"),
    ],
)
def test_the_command_refuses_options_that_do_not_apply_to_a_sweep(no_design, argv, message, tmp_path, capsys):
    assert opt_cli.main(["optimize", *argv, "--out", str(tmp_path / "o")]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_every_designed_time_beats_every_preset_and_is_checked_by_monte_carlo(tmp_path):
    f = sweep_mod.sweep_time("120,180", check_runs=16)
    for p in f.points:
        assert p.optimized_arcsec <= min(p.design.presets_objective_arcsec.values())
        assert set(p.check) == {"optimized", *p.design.presets_objective_arcsec}
        assert all(c["rms_ci95"][0] < c["rms"] < c["rms_ci95"][1] for c in p.check.values())
        assert set(p.beats_presets_by_mc) == set(p.design.presets_objective_arcsec)
        # the ratio of RMS of the paired comparison is the ratio of the two RMS figures
        for n in p.design.presets_objective_arcsec:
            assert p.check[n]["paired"]["rms_ratio"] == pytest.approx(p.check["optimized"]["rms"] / p.check[n]["rms"], rel=1e-12)
        assert p.design_s > 0 and p.check_s > 0 and p.design.stop_reason in ("converged", "iterations exhausted")
    assert set(f.points[0].design.presets_objective_arcsec) == {"two-position", "rotation", "three-position"}
    assert "MC optimized" in f.table().splitlines()[0]
    assert f.points[1].design.history[0].objective_arcsec < f.points[1].design.presets_objective_arcsec["three-position"]
    f.save(tmp_path)
    assert json.loads((tmp_path / "front.json").read_text())["points"][1]["check_runs"] == 16


@pytest.mark.slow
def test_the_shortest_time_is_the_first_grid_time_whose_design_meets_the_target():
    # a 60 s grid (the rotation preset's own): each time tried is a program of its own to compile,
    # and a 20 s grid tried five times and took twice as long (115 s against 52 s, cold)
    tg = target_mod.shortest_time(40.0, resolution_s=60.0, check_runs=0)
    assert tg.design.best_objective_arcsec <= 40.0 and tg.design.template.total_s == tg.time_s
    assert all(v > 40.0 for t, v in tg.tried if t < tg.time_s) and (tg.time_s - 60.0) in dict(tg.tried)
    assert tg.noise_limit_time_s <= tg.time_s <= min(t for t in tg.presets_time_s.values() if t is not None)
    spec = imu_files.resolve("paper")
    of = objectives.sigma_objective("final")
    for name, t in tg.presets_time_s.items():

        def sigma(T, name=name):
            s = scheme_mod.preset(name, T)
            return objectives.scheme_objective(objectives.Problem(None, kf.make_setup(s, spec), kf.RunConfig(time_s=T)), s, of)

        assert sigma(t) <= 40.0 < sigma(t - 60.0), name


def test_the_sweep_hands_the_turntable_limits_to_every_design(fake_designs):
    table = Turntable(accel_limit_dps2=2.0, angle_range_deg=200.0)
    sweep_mod.sweep_time("120,180", check_runs=0, turntable=table)
    assert [kw["turntable"] for _, kw in fake_designs] == [table] * 2


def test_the_table_marks_the_presets_that_break_the_turntable_limits(designed):
    unfit = designed._replace(
        settings={**designed.settings, "presets_outside_limits": {"two-position": "segments[1]: peak acceleration"}}
    )
    f = sweep_mod.Front((sweep_mod.FrontPoint(120.0, unfit, {}, 0, 1.0, 0.0),), {})
    lines = f.table().splitlines()
    assert lines[1].split()[2] == f"{designed.presets_objective_arcsec['two-position']:.2f}*" and lines[-1].startswith(
        "* this preset"
    )
    assert json.loads(f.render()["front.json"])["points"][0]["presets_outside_limits"] == {
        "two-position": "segments[1]: peak acceleration"
    }
    assert "*" not in sweep_mod.Front((sweep_mod.FrontPoint(120.0, designed, {}, 0, 1.0, 0.0),), {}).table()
