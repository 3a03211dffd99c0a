"""The optimiser and its failure policy (optimize.minimizer)."""

import jax.numpy as jnp
import pytest

from aligncore.physics import scheme
from optimize import minimizer, objectives
from optimize import parametrize as pz
from optimize.options import Optimiser

TOY = pz.Template(axes=("z",), total_s=100.0)
P0 = pz.Params(jnp.zeros(2), jnp.zeros(1))


def _toy(nan_above=None):
    """(angle_raw - 3)^2: adam at learning rate 0.5 takes angle_raw to about 0.5, 1.0, 1.49, ...;
    NaN once angle_raw exceeds ``nan_above``."""

    def f(p):
        v = (p.angle_raw[0] - 3.0) ** 2 + jnp.sum(p.dwell_logits**2)
        return v if nan_above is None else jnp.where(p.angle_raw[0] > nan_above, jnp.nan, v)

    return f


def _adam(f, **kw):
    iterations = kw.pop("iterations")
    return minimizer.minimize(f, TOY, P0, optimiser=Optimiser("adam", learning_rate=0.5, iterations=iterations), **kw)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["lbfgs", "adam"])
def test_optimizers_lower_the_objective_and_stay_feasible(short_problem, method):
    t, prob = short_problem
    p0 = pz.from_scheme(t, scheme.preset("three-position", 120.0))
    best, hist, _ = minimizer.minimize(lambda p: objectives.final(prob, p), t, p0, optimiser=Optimiser(method, 0.1, iterations=4))
    assert min(h.objective_arcsec for h in hist) < hist[0].objective_arcsec
    assert all(sum(h.dwells_s) + sum(h.turn_durations_s) == pytest.approx(120.0, abs=5e-3) for h in hist)  # logged to 1 ms
    assert minimizer.describe(t, best, 0, 0.0, 0.0).dwells_s == min(hist, key=lambda h: h.objective_arcsec).dwells_s


def test_every_iteration_run_is_reported_as_iterations_exhausted():
    seen = []
    res = _adam(_toy(), iterations=4, log=seen.append)
    assert res.stop_reason == minimizer.ITERATIONS_EXHAUSTED == "iterations exhausted"
    assert [h.iteration for h in res.history] == [0, 1, 2, 3, 4] and list(res.history) == seen
    assert res.best.iteration == 4 and float(res.params.angle_raw[0]) == pytest.approx(1.95, abs=0.05)


def test_a_tolerance_stops_once_the_best_improves_by_less_over_the_patience():
    res = minimizer.minimize(_toy(), TOY, P0, optimiser=Optimiser("lbfgs", iterations=60, tol_arcsec=1e-6))
    v = [h.objective_arcsec for h in res.history]
    assert res.stop_reason == minimizer.CONVERGED == "converged" and len(v) < 61
    assert min(v[: -minimizer.PATIENCE]) - min(v) < 1e-6 and not minimizer.converged(v[:-1], 1e-6)
    assert (
        minimizer.minimize(_toy(), TOY, P0, optimiser=Optimiser("lbfgs", iterations=6)).stop_reason
        == minimizer.ITERATIONS_EXHAUSTED
    )
    (a, b) = minimizer.minimize_starts(
        _toy(),
        TOY,
        pz.Params(jnp.zeros((2, 2)), jnp.asarray([[1.0], [-2.0]])),
        optimiser=Optimiser(iterations=60, tol_arcsec=1e-6),
    )
    assert a.stop_reason == b.stop_reason == minimizer.CONVERGED and a.best.objective_arcsec < 1e-6 > b.best.objective_arcsec
    with pytest.raises(ValueError, match="tol_arcsec: must be >= 0, got -1"):
        Optimiser(tol_arcsec=-1.0)


def test_a_non_finite_objective_stops_and_keeps_the_best_finite_iterate():
    res = _adam(_toy(nan_above=1.25), iterations=6)
    assert res.stop_reason == "non-finite objective at iteration 3" == minimizer.non_finite_at(3)
    assert [h.iteration for h in res.history] == [0, 1, 2]  # the NaN iterate is not in the history
    assert res.best.iteration == 2
    assert float(res.params.angle_raw[0]) == pytest.approx(1.0, abs=0.01)  # the variables of iteration 2


def test_on_failure_raise_raises_at_a_non_finite_objective():
    with pytest.raises(
        minimizer.DesignError,
        match=r"objective: non-finite \(nan\) at iteration 3; the best finite "
        r"iterate was iteration 2",
    ) as e:
        _adam(_toy(nan_above=1.25), iterations=6, on_failure="raise")
    assert e.value.stop_reason == "non-finite objective at iteration 3"
    assert [h.iteration for h in e.value.history] == [0, 1, 2]
    assert isinstance(e.value, ValueError)  # the CLI prints it on one line, exit code 2


@pytest.mark.parametrize("on_failure", ["stop", "raise"])
def test_a_non_finite_start_is_refused_in_either_mode(on_failure):
    with pytest.raises(minimizer.DesignError, match=r"non-finite \(nan\) at the start \(iteration 0\)"):
        _adam(_toy(nan_above=-1.0), iterations=2, on_failure=on_failure)


def _interrupt_at(k):
    def log(it):
        if it.iteration == k:
            raise KeyboardInterrupt

    return log


def test_an_interrupt_stops_with_the_best_iterate_so_far_or_propagates():
    res = _adam(_toy(), iterations=50, log=_interrupt_at(2))
    assert res.stop_reason == minimizer.INTERRUPTED == "interrupted"
    assert [h.iteration for h in res.history] == [0, 1, 2] and res.best.iteration == 2
    assert float(res.params.angle_raw[0]) == pytest.approx(1.0, abs=0.01)
    with pytest.raises(KeyboardInterrupt):
        _adam(_toy(), iterations=50, log=_interrupt_at(2), on_failure="raise")


@pytest.mark.parametrize(
    "kwargs, msg",
    [
        (dict(method="newton"), "method: must be one of lbfgs, adam; got 'newton'"),
        (dict(iterations=0), "iterations: must be a whole number >= 1, got 0"),
        (dict(iterations=2.5), "iterations: must be a whole number >= 1, got 2.5"),
        (dict(iterations=True), "iterations: must be a whole number >= 1, got True"),
        (dict(learning_rate=0.0), "learning_rate: must be > 0, got 0"),
        (dict(on_failure="ignore"), "on_failure: must be one of stop, raise; got 'ignore'"),
    ],
)
def test_bad_options_are_refused(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        on_failure = kwargs.pop("on_failure", "stop")
        minimizer.minimize(_toy(), TOY, P0, optimiser=Optimiser(**kwargs), on_failure=on_failure)


def test_an_optimiser_that_is_not_one_is_refused_by_name():
    with pytest.raises(ValueError, match=r"optimiser: expected an optimize.Optimiser, got \{'iterations': 3\}"):
        minimizer.minimize(_toy(), TOY, P0, optimiser={"iterations": 3})
    with pytest.raises(ValueError, match="iterations: must be a whole number >= 1, got 0"):
        Optimiser()._replace(iterations=0)  # a copy is validated as a new one is
