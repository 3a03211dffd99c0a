"""The per-run source of an objective: the RMS of Monte Carlo runs' own filter sigma (optimize.objectives.per_run_sigma)."""

import jax
import numpy as np
import pytest

import aligncore as ac
from aligncore import filter as kf
from aligncore.physics import scheme
from aligncore.physics import sensor_errors as se
from optimize import cli as opt_cli
from optimize import design, objectives
from optimize import parametrize as pz

T_S = 60.0


@pytest.fixture(scope="module")
def per_run_problem():
    """(template, Problem) of three positions in 60 s, per-run source over 2 runs of seed 5."""
    t = pz.check_template(pz.Template(axes=("z", "z"), total_s=T_S))
    setup = kf.make_setup(scheme.preset("three-position", T_S), se.preset("paper"))
    return t, objectives.Problem(t, setup, kf.RunConfig(time_s=T_S), source="per-run", runs=2, seed=5)


@pytest.mark.slow
def test_the_records_are_the_sigma_that_simulate_reports_for_the_same_runs(per_run_problem):
    _, prob = per_run_problem
    cfg = prob.cfg
    own = np.asarray(objectives.per_run_sigma(prob.setup, cfg, 2, 5))
    stats = ac.simulate(prob.setup, cfg._replace(filter=cfg.filter._replace(covariance="computed")), n_runs=2, seed=5)
    np.testing.assert_allclose(own, np.sqrt(np.sum(stats.block_sigma2, axis=0) / 2), rtol=1e-12)
    checkpointed = objectives.per_run_sigma(prob.setup, cfg, 2, 5, checkpoint=True)
    assert np.array_equal(own, np.asarray(checkpointed))  # recomputation in reverse mode changes no bit of the value
    nominal = np.asarray(kf.nominal_covariance(prob.setup, cfg).sigma)
    assert not np.array_equal(own, nominal)  # the runs' own F, not the nominal one ...
    np.testing.assert_allclose(own[-1, :3], nominal[-1, :3], rtol=0.05)  # ... which it stays close to


def test_bad_runs_seed_and_substeps_are_named(per_run_problem):
    t, prob = per_run_problem
    p = pz.from_scheme(t, scheme.preset("three-position", T_S))
    for bad, msg in (
        (prob._replace(runs=0), "runs: the per-run source needs a whole number of Monte Carlo runs >= 1, got 0"),
        (prob._replace(runs=1.5), "runs: the per-run source needs a whole number of Monte Carlo runs >= 1, got 1.5"),
        (prob._replace(seed=-1), "seed: must be a whole number in"),
        (prob._replace(source="filter"), "runs: only the per-run source runs the filter (got runs=2, source='filter')"),
        (prob._replace(source="truth"), "source: must be one of filter, true, per-run; got 'truth'"),
    ):
        with pytest.raises(ValueError, match=msg.replace("(", r"\(").replace(")", r"\)")):
            objectives.records(bad, p)
    with pytest.raises(ValueError, match="substeps: the per-run filter evaluates its model as its FilterConfig.model_rate"):
        objectives.records(prob, p, substeps=2)
    assert float(objectives.final(prob, p, source="filter")) == float(objectives.final(prob._replace(source="filter", runs=0), p))


@pytest.mark.parametrize(
    "kw, msg",
    [
        (dict(source_runs=3), "source_runs: only the per-run source runs Monte Carlo runs (got source_runs=3, source='filter')"),
        (dict(source_seed=2), "source_seed: only the per-run source runs Monte Carlo runs (got source_seed=2, source='filter')"),
        (dict(source="per-run", source_runs=0), "source_runs: must be a whole number in 1..256, got 0"),
        (dict(source="per-run", source_runs=2.5), "source_runs: must be a whole number in 1..256, got 2.5"),
        (dict(source="per-run", source_seed=-1), "source_seed: must be a whole number in"),
    ],
)
def test_the_design_refuses_bad_source_runs_before_it_starts(kw, msg):
    with pytest.raises(ValueError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        design.optimize_scheme("three-position", total_time_s=T_S, **kw)


def test_the_cli_passes_the_source_runs_and_names_its_options(monkeypatch, tmp_path, capsys):
    calls, real = [], design.optimize_scheme

    def fake(start=None, **kw):
        calls.append(kw)
        return real(start, **kw)  # validated as the real one validates, then refused below

    monkeypatch.setattr(design, "optimize_scheme", fake)
    argv = ["optimize", "--from", "three-position", "--total-time", "60", "--out", str(tmp_path / "o")]
    assert opt_cli.main([*argv, "--source-runs", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--source-runs: only the per-run source runs Monte Carlo runs (got source_runs=3" in err[0], err
    assert opt_cli.main([*argv, "--source", "per-run", "--source-runs", "0", "--source-seed", "4"]) == 2
    assert "--source-runs: must be a whole number in 1..256, got 0" in capsys.readouterr().err
    assert (calls[-1]["source"], calls[-1]["source_runs"], calls[-1]["source_seed"]) == ("per-run", 0, 4)
    sweep = ["optimize", "--from", "three-position", "--sweep-time", "60,90", "--out", str(tmp_path / "o")]
    assert opt_cli.main([*sweep, "--source-runs", "4"]) == 2
    assert "--source-runs: not with --sweep-time" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_the_gradient_through_the_runs_matches_central_differences(per_run_problem):
    t, prob = per_run_problem
    p = pz.Params(jax.numpy.array([0.3, -0.2, 0.1]), jax.numpy.array([1.1, -0.9]))
    f = jax.jit(lambda q: objectives.final(prob, q))
    g = jax.grad(lambda q: objectives.final(prob, q))(p)
    h = 1e-5
    for field in ("dwell_logits", "angle_raw"):
        arr = getattr(p, field)
        for j in range(arr.shape[0]):
            up, dn = f(p._replace(**{field: arr.at[j].add(h)})), f(p._replace(**{field: arr.at[j].add(-h)}))
            np.testing.assert_allclose(float(getattr(g, field)[j]), float((up - dn) / (2 * h)), rtol=1e-4, atol=1e-6)


@pytest.mark.slow
def test_a_per_run_design_records_its_runs_and_checks_their_health():
    d = design.optimize_scheme(
        "three-position",
        total_time_s=60.0,
        optimiser=design.options_mod.Optimiser("adam", iterations=2),
        source="per-run",
        source_runs=2,
        source_seed=3,
    )
    assert d.best_objective_arcsec <= d.start_objective_arcsec and d.healthy
    s = d.settings
    assert (s["source"], s["source_runs"], s["source_seed"], s["objective"]) == ("per-run", 2, 3, "per-run (2 runs) final")
    prob = objectives.Problem(
        None, kf.make_setup(scheme.preset("three-position", 60.0), se.preset("paper")), kf.RunConfig(time_s=60.0)
    )
    per_run = objectives.scheme_objective(
        prob._replace(source="per-run", runs=2, seed=3), scheme.preset("three-position", 60.0), objectives.final_of_sigma
    )
    assert d.presets_objective_arcsec["three-position"] == pytest.approx(per_run, rel=1e-12)
    assert (
        "source_runs"
        not in design.optimize_scheme(
            "three-position", total_time_s=60.0, optimiser=design.options_mod.Optimiser("adam", iterations=1)
        ).settings
    )


@pytest.mark.slow
def test_the_gradient_on_a_swaying_base_from_a_coarse_start_goes_through_the_runs_windows():
    from aligncore.physics import sway as sw
    from aligncore.studies import scheme_runs

    T = 120.0
    start = scheme.preset("three-position", T)
    t = pz.check_template(pz.Template(axes=("z", "z"), total_s=T))
    spec = se.preset("paper")
    sway, lever, window = scheme_runs.base_and_start(
        sw.make_sway([2.0, 3.0, 1.0], [6.0, 8.0, 10.0], [0.0, 30.0, 60.0], [0.3, 0.5, 1.0]), 40.0
    )
    cfg = kf.RunConfig(filter=kf.FilterConfig(specific_force="measured"), time_s=T, coarse_window_s=window)
    setup = kf.config.check_start(
        scheme_runs.make_scheme_setup(start, spec, None, kf.make_tuning(spec, lever_arm_m=lever), cfg, sway), cfg
    )
    prob = objectives.Problem(t, setup, cfg, source="per-run", runs=2)
    p = pz.from_scheme(t, start)
    plain = jax.jit(lambda q: objectives.final_of_sigma(objectives.per_run_sigma(objectives._setup(prob, q), cfg, 2)))
    checkpointed = jax.jit(lambda q: objectives.final(prob, q))  # records: checkpointed, the coarse window's too
    assert float(checkpointed(p)) == float(plain(p))  # the same bits
    value, g = jax.jit(jax.value_and_grad(lambda q: objectives.final(prob, q)))(p)
    assert float(value) == pytest.approx(float(plain(p)), rel=1e-12)  # another program: fused otherwise
    assert abs(float(g.dwell_logits[0])) > 1.0  # the first dwell holds the window: the runs' coarse stage moves with it
    h = 1e-5
    for field, j in (("dwell_logits", 0), ("dwell_logits", 1), ("angle_raw", 0)):
        arr = getattr(p, field)
        up, dn = plain(p._replace(**{field: arr.at[j].add(h)})), plain(p._replace(**{field: arr.at[j].add(-h)}))
        np.testing.assert_allclose(float(getattr(g, field)[j]), float((up - dn) / (2 * h)), rtol=1e-3, atol=1e-5)
