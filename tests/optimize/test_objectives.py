"""Objectives in arcsec of the filter's covariance (optimize.objectives)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import filter as kf
from aligncore import units
from aligncore.physics import scheme
from optimize import objectives
from optimize import parametrize as pz


@pytest.mark.slow
def test_objective_gradient_matches_central_differences(short_problem):
    _, prob = short_problem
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


@pytest.mark.slow
def test_the_true_source_scores_the_covariance_analysis_rms_and_presets_alike(short_problem):
    from aligncore.studies import covariance_analysis as cv

    t, prob = short_problem
    s = scheme.preset("three-position", 120.0)
    p = pz.from_scheme(t, s)
    true = float(objectives.final(prob, p, source="true"))
    per_sample = units.rad_to_arcsec(float(cv.rms(cv.analyse(objectives._setup(prob, p), prob.cfg))[-1, 2]))
    assert true == pytest.approx(per_sample, rel=1e-4)
    assert abs(true - float(objectives.final(prob, p))) > 0.1  # 57.28 against the filter's 57.61: its belief, not the truth
    as_preset = objectives.scheme_objective(prob._replace(source="true"), s, objectives.final_of_sigma)
    preset_rms = units.rad_to_arcsec(
        float(
            cv.rms(cv.analyse(prob.setup._replace(truth=prob.setup.truth._replace(profile=scheme.run_profile(s))), prob.cfg))[
                -1, 2
            ]
        )
    )
    assert as_preset == pytest.approx(preset_rms, rel=1e-4)  # the template's turns are not quite the preset's
    assert float(objectives.final(prob._replace(source="true"), p)) == true
    with pytest.raises(ValueError, match="source: must be one of filter, true, per-run; got 'truth'"):
        objectives.final(prob, p, source="truth")


def test_anytime_objective_weights_stop_times(short_problem):
    t, prob = short_problem
    p = pz.from_scheme(t, scheme.preset("three-position", 120.0))
    s = np.asarray(units.rad_to_arcsec(objectives.filter_sigma(prob, p)[:, 2]))
    assert float(objectives.anytime(prob, p, t_min_s=60.0)) == pytest.approx(np.sqrt(np.mean(s[59:] ** 2)), rel=1e-9)
    assert float(objectives.anytime(prob, p, t_min_s=60.0, mode="max")) >= s[59:].max() - 1e-9


def _sigma_records(level_arcsec=0.0):
    """(120, 3) sigma records, rad: the azimuth falls from 1 deg to 20 arcsec, like an alignment's."""
    az = 20.0 + 3580.0 * np.exp(-np.arange(120) / 15.0)
    lev = np.full(120, level_arcsec)
    return jnp.asarray(np.radians(np.stack([lev, lev, az], axis=1) / 3600.0))


def _old_anytime_max(sigma, record_hz, t_min_s, level_weight):
    """The smooth maximum as it was: exp of every record, masked afterwards."""
    t = jnp.arange(1, sigma.shape[0] + 1) / record_hz
    sel = t >= t_min_s
    v = units.rad_to_arcsec(jnp.sqrt(sigma[:, 2] ** 2 + level_weight * (sigma[:, 0] ** 2 + sigma[:, 1] ** 2)))
    m = jnp.max(jnp.where(sel, v, 0.0))
    return 0.5 * jnp.log(jnp.sum(jnp.where(sel, jnp.exp((v - m) / 0.5), 0.0))) + m


def test_anytime_max_has_a_finite_gradient_when_early_records_are_far_above_the_maximum():
    """exp((v - max) / 0.5) of a 1-deg early record overflowed; masked by where, its gradient
    was NaN, so a design by the smooth maximum stopped at its first step. The value is the same."""
    s = _sigma_records(level_arcsec=2.0)
    for lw in (0.0, 1e4):
        new = lambda x: objectives.anytime_of_sigma(x, 1.0, 60.0, "max", lw)  # noqa: E731
        old = lambda x: _old_anytime_max(x, 1.0, 60.0, lw)  # noqa: E731
        assert float(new(s)) == float(old(s))
        assert not np.all(np.isfinite(np.asarray(jax.grad(old)(s))))  # the old form, for the record
        g = np.asarray(jax.grad(new)(s))
        assert np.all(np.isfinite(g)) and np.all(g[:59] == 0.0) and np.any(g[59:, 2] != 0.0)


def test_sigma_objective_is_the_named_function_and_validates_its_options():
    s = _sigma_records(level_arcsec=2.0)
    assert float(objectives.sigma_objective("final", level_weight=3.0)(s)) == float(objectives.final_of_sigma(s, 3.0))
    f = objectives.sigma_objective("anytime", record_hz=1.0, t_min_s=60.0, mode="max", level_weight=3.0)
    assert float(f(s)) == float(objectives.anytime_of_sigma(s, 1.0, 60.0, "max", 3.0))
    for kwargs, msg in (
        (dict(objective="best"), "objective: must be one of final, anytime; got 'best'"),
        (dict(mode="median"), "anytime_mode: must be one of mean, max; got 'median'"),
        (dict(level_weight=-1.0), "level_weight: must be >= 0, got -1"),
        (dict(t_min_s=float("nan")), "t_min_s: must be finite, got nan"),
    ):
        with pytest.raises(ValueError, match=msg):
            objectives.sigma_objective(**kwargs)


def test_a_scheme_is_scored_like_the_variables_that_reproduce_it(short_problem):
    """scheme_objective (the presets' score) and params_objective (the design's) are one function."""
    _, prob = short_problem
    t = pz.check_template(pz.Template(axes=("z", "z"), total_s=120.0, min_rotation_s=1e-3))  # turns round-trip to 1e-4 s
    f = objectives.sigma_objective("anytime", t_min_s=60.0, mode="max", level_weight=1e4)
    preset = scheme.preset("three-position", 120.0)
    by_scheme = objectives.scheme_objective(prob, preset, f)
    by_params = float(objectives.params_objective(prob._replace(template=t), f)(pz.from_scheme(t, preset)))
    assert by_scheme == pytest.approx(by_params, rel=1e-5)
