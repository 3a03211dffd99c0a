"""Issue 'one public Python API': the failure policy of one run (``kf.align(..., checks=True)``)
and the named carries and results of a run.

A run with checks fails loudly (kf.FilterFailure naming what failed and the record) where the
unchecked run returns NaN or an indefinite P; a healthy run returns the same bits either way,
and without checks the computation holds no check at all.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.experimental import checkify

from aligncore import filter as kf
from aligncore.physics import scheme
from aligncore.physics import sensor_errors as se

KEY = jax.random.PRNGKey(0)
T_S = 20.0
SETUP = kf.make_setup(scheme.Scheme("still", [scheme.Dwell(T_S)]), se.preset("paper"))
# One configuration for every case below, so each entry point compiles once.
CFG = kf.RunConfig(filter=kf.FilterConfig(covariance="computed", gyro_markov=True), time_s=T_S)


def _nan_setup(setup=SETUP):
    """A velocity noise of NaN (``_replace`` skips make_tuning's checks): R, K and P turn NaN."""
    return setup._replace(
        tuning=setup.tuning._replace(velocity_noise_mps=jnp.full_like(setup.tuning.velocity_noise_mps, jnp.nan))
    )


def _indefinite_setup():
    """A negative Markov time constant (-20 s) and a drift 1,000 times the paper's: negative
    process noise that outgrows the drift states' variance, so P turns indefinite after a few
    seconds (its smallest LDL^T pivot falls to -3.6e3 at record 6) while it stays finite to
    record 15. (A -0.2 s time constant, used before, only blows P up to 1e19: an ``eigh`` read
    its rounding as negative eigenvalues, while its correlation matrix stays positive definite.)"""
    spec = SETUP.tuning.spec._replace(
        gyro_markov_tau_s=jnp.full_like(SETUP.tuning.spec.gyro_markov_tau_s, -20.0),
        gyro_markov_radps=SETUP.tuning.spec.gyro_markov_radps * 1e3,
    )
    return SETUP._replace(tuning=SETUP.tuning._replace(spec=spec))


@functools.lru_cache(maxsize=None)
def _run(which, checks):
    setup = {"healthy": SETUP, "nan": _nan_setup(), "indefinite": _indefinite_setup()}[which]
    return kf.align(setup, KEY, CFG, checks=checks)


def _leaves_equal(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    return len(la) == len(lb) and all(np.array_equal(x, y) for x, y in zip(la, lb))


@pytest.mark.slow
def test_healthy_run_same_bits_with_checks():
    assert _leaves_equal(_run("healthy", False), _run("healthy", True))


def test_nan_raises_only_with_checks():
    res = _run("nan", False)  # unchecked: the run completes and returns NaN
    assert np.isnan(np.asarray(res.record.phi_rad)).any() and bool(res.health.nan[0])
    with pytest.raises(kf.FilterFailure, match=r"the covariance P is not finite at record 0 \(t = 1\.0 s\)"):
        _run("nan", True)


def test_indefinite_covariance_raises_with_record_and_time():
    res = _run("indefinite", False)
    min_pivot, nan = np.asarray(res.health.min_pivot), np.asarray(res.health.nan)
    first = int(np.argmax(min_pivot <= 0))
    assert min_pivot[first] < 0 and not nan[: first + 1].any()  # indefinite before any NaN: no error without checks
    t = float(res.record.t_s[first])
    with pytest.raises(
        kf.FilterFailure, match=rf"lost positive definiteness \(smallest LDL\^T pivot -.*\) at record {first} \(t = {t} s\)"
    ):
        _run("indefinite", True)


@pytest.mark.slow
def test_nominal_mode_checks_the_shared_covariance():
    cfg = CFG._replace(filter=CFG.filter._replace(covariance="nominal"))
    with pytest.raises(kf.FilterFailure, match="the covariance P is not finite at record 0"):
        kf.align(_nan_setup(), KEY, cfg, checks=True)


@pytest.mark.slow
def test_unchecked_run_holds_no_check():
    """checks=False adds no operation: the traced run has no check primitive, checks=True has."""
    trace = lambda checks: str(jax.make_jaxpr(lambda s, k: kf.run(s, k, CFG, checks=checks))(SETUP, KEY))  # noqa: E731
    assert "check[" not in trace(False)
    assert trace(True).count("check[") == 9  # P finite, P positive definite, 4 record fields, 3 NEES/NIS


def test_check_records_reports_the_earliest_failure():
    t = jnp.arange(1.0, 6.0)
    nan_p = jnp.asarray([False, False, False, True, True])
    indefinite = jnp.asarray([False, False, True, True, False])
    bad_x = jnp.asarray([False, True, False, False, False])

    def f(nan_p, indefinite, bad_x):
        kf.kalman.check_records(t, {"P is NaN": nan_p, "P is indefinite (min {m})": (indefinite, {"m": -t}), "x is NaN": bad_x})

    err, _ = jax.jit(checkify.checkify(f))(nan_p, indefinite, bad_x)
    assert err.get().startswith("alignment filter: x is NaN at record 1 (t = 2.0 s)")
    err, _ = jax.jit(checkify.checkify(f))(nan_p, indefinite, jnp.zeros(5, bool))
    assert err.get().startswith("alignment filter: P is indefinite (min -3.0) at record 2 (t = 3.0 s)")
    err, _ = jax.jit(checkify.checkify(f))(nan_p, indefinite.at[3].set(False).at[2].set(False), jnp.zeros(5, bool))
    assert err.get().startswith("alignment filter: P is NaN at record 3")
    err, _ = jax.jit(checkify.checkify(f))(jnp.zeros(5, bool), jnp.zeros(5, bool), jnp.zeros(5, bool))
    assert err.get() is None
    kf.kalman.raise_failure(err)  # nothing failed: no error


def test_named_results():
    steps = kf.config.steps(CFG)
    assert isinstance(steps, kf.config.Steps) and steps == (10, 100, 20)
    k, m, n_rec = steps  # still unpacks as before
    assert (steps.samples_per_update, steps.samples_per_record, steps.n_records) == (k, m, n_rec)
    rec = _run("healthy", False).record
    c = rec.consistency
    assert isinstance(c, kf.runs.Consistency) and c.attitude_nees.shape == c.state_nees.shape == c.nis.shape == (n_rec,)
    assert not hasattr(rec, "nees")  # the former positional array is gone
