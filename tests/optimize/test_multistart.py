"""Multi-start design: K starts as one vmapped, sharded optimiser; every start reported, the best kept."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

from aligncore.studies.montecarlo import Execution
from optimize import cli as opt_cli
from optimize import design, minimizer
from optimize import parametrize as pz
from optimize.options import Optimiser

T = pz.Template(axes=("z",), total_s=100.0)


def double_well(p):
    """Two minima in the turn variable: 0 at angle_raw = -1, 0.25 at angle_raw = +1 (a bowl in the dwells)."""
    a = p.angle_raw[0]
    return (a**2 - 1.0) ** 2 + 0.25 * (a > 0) + jnp.sum(p.dwell_logits**2)


def _starts(angles):
    angles = jnp.asarray(angles, dtype=float)
    return pz.Params(jnp.full((len(angles), 2), 0.3), angles[:, None])


@pytest.mark.slow
@pytest.mark.parametrize("n_devices", [1, 2])
def test_each_start_finds_its_own_minimum_and_matches_a_single_start(n_devices):
    res = minimizer.minimize_starts(
        double_well, T, _starts([1.3, -1.4, 0.7]), optimiser=Optimiser(iterations=15), n_devices=n_devices
    )
    finals = [float(r.params.angle_raw[0]) for r in res]
    np.testing.assert_allclose(finals, [1.0, -1.0, 1.0], atol=1e-3)  # the starts right of 0 stay in the upper well
    assert [round(r.best.objective_arcsec, 6) for r in res] == [pytest.approx(0.25, abs=1e-5), 0.0, pytest.approx(0.25, abs=1e-5)]
    alone = minimizer.minimize(
        double_well, T, pz.Params(jnp.full(2, 0.3), jnp.asarray([-1.4])), optimiser=Optimiser(iterations=15)
    )
    np.testing.assert_allclose(res[1].best.objective_arcsec, alone.best.objective_arcsec, atol=1e-12)
    assert all(r.stop_reason == minimizer.ITERATIONS_EXHAUSTED and r.history[0].iteration == 0 for r in res)


ADAM = Optimiser("adam", learning_rate=0.2, iterations=6)


def test_a_start_that_turns_non_finite_is_frozen_and_the_others_go_on():
    def blows_up_right(p):
        a = p.angle_raw[0]
        return jnp.where(a > 2.5, jnp.nan, (a - 3.0) ** 2) + jnp.sum(p.dwell_logits**2)

    res = minimizer.minimize_starts(blows_up_right, T, _starts([2.4, -1.0]), optimiser=ADAM)
    assert res[0].stop_reason.startswith("non-finite objective at iteration")
    assert np.isfinite(res[0].best.objective_arcsec) and res[1].stop_reason == minimizer.ITERATIONS_EXHAUSTED
    assert len(res[1].history) == 7 and len(res[0].history) < 7
    with pytest.raises(minimizer.DesignError, match="of start 0"):
        minimizer.minimize_starts(blows_up_right, T, _starts([2.4, -1.0]), optimiser=ADAM, on_failure="raise")
    with pytest.raises(minimizer.DesignError, match="at start 1 \\(iteration 0\\)"):
        minimizer.minimize_starts(blows_up_right, T, _starts([0.0, 2.6]), optimiser=Optimiser(iterations=2))


@pytest.mark.slow
def test_a_multi_start_design_reports_every_start_and_keeps_the_best(design_options, tmp_path):
    opts = dict(design_options, optimiser=design_options["optimiser"]._replace(iterations=1))
    d = design.optimize_scheme("three-position", starts=3, starts_seed=1, execution=Execution(n_devices=2), **opts)
    assert [r.index for r in d.starts] == [0, 1, 2] and d.settings["starts"] == 3
    assert d.best_objective_arcsec == min(r.best.objective_arcsec for r in d.starts)
    single = design.optimize_scheme("three-position", **opts)
    assert d.starts[0].start.objective_arcsec == pytest.approx(single.start_objective_arcsec, rel=1e-9)
    drawn = [r.start.angles_deg for r in d.starts[1:]]
    assert all(90 - 1e-6 <= abs(a) <= 270 + 1e-6 for ang in drawn for a in ang)
    d.save(tmp_path)
    report = json.loads((tmp_path / "report.json").read_text())
    assert [s["index"] for s in report["starts"]] == [0, 1, 2]
    assert report["best_objective_arcsec"] == d.best_objective_arcsec


@pytest.mark.parametrize(
    "starts, msg",
    [
        (0, "starts: must be a whole number in 1..1024, got 0"),
        (True, "starts: must be a whole number in 1..1024, got True"),
        (2.0, "starts: must be a whole number in 1..1024, got 2.0"),
    ],
)
def test_bad_starts_are_refused_before_any_work(starts, msg):
    with pytest.raises(ValueError, match=msg.replace("(", "\\(").replace(".", "\\.")):
        design.optimize_scheme("three-position", starts=starts)


def test_the_command_passes_starts_and_devices(monkeypatch, tmp_path, capsys):
    seen = {}

    def fake(start=None, **kw):
        seen.update(kw)
        raise ValueError("stop here")

    monkeypatch.setattr(design, "optimize_scheme", fake)
    assert (
        opt_cli.main(
            [
                "optimize",
                "--from",
                "three-position",
                "--starts",
                "8",
                "--starts-seed",
                "5",
                "--devices",
                "2",
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    assert (
        seen["starts"] == 8
        and seen["starts_seed"] == 5
        and seen["execution"] == Execution(n_devices=2)
        and seen["log"] is opt_cli._log_start
    )
    assert opt_cli.main(["optimize", "--starts", "0", "--out", str(tmp_path / "o")]) == 2
    assert "starts: must be a whole number >= 1, got '0'" in capsys.readouterr().err
