"""Objectives for scheme design, in arcsec, from the filter's own covariance (fast) or
the true-error covariance analysis (slow, with every unmodelled error term)."""

from typing import NamedTuple

import jax.numpy as jnp

from aligncore import filter as kf
from aligncore import units
from aligncore.studies import covariance_analysis

from . import parametrize


class Problem(NamedTuple):
    """Everything an objective needs besides the variables (static template and config)."""

    template: parametrize.Template
    setup: kf.AlignSetup  # its profile is replaced by the template's
    cfg: kf.RunConfig


def _setup(problem: Problem, p: parametrize.Params):
    prof = parametrize.to_profile(problem.template, p)
    return problem.setup._replace(truth=problem.setup.truth._replace(profile=prof))


def filter_sigma(problem: Problem, p: parametrize.Params, substeps=1):
    """(R, n) filter sigma (SI) of the scheme of ``p`` (one model evaluation per filter step)."""
    return kf.nominal_covariance(_setup(problem, p), problem.cfg, substeps=substeps, checkpoint=True).sigma


def final_of_sigma(sigma, level_weight=0.0):
    """sqrt(sigma_U^2 + level_weight (sigma_E^2 + sigma_N^2)) of the last record of ``sigma`` (R, n) SI, arcsec."""
    s = sigma[-1]
    return units.rad_to_arcsec(jnp.sqrt(s[2] ** 2 + level_weight * (s[0] ** 2 + s[1] ** 2)))


def anytime_of_sigma(sigma, record_hz, t_min_s=300.0, mode="mean", level_weight=0.0):
    """Azimuth (plus weighted level) sigma over the stop times t in [t_min, T] of ``sigma`` (R, n)
    SI, arcsec: their RMS ("mean") or a smooth maximum ("max", log-sum-exp at 0.5 arcsec)."""
    t = jnp.arange(1, sigma.shape[0] + 1) / record_hz
    sel = t >= t_min_s
    v = units.rad_to_arcsec(jnp.sqrt(sigma[:, 2] ** 2 + level_weight * (sigma[:, 0] ** 2 + sigma[:, 1] ** 2)))
    if mode == "max":
        tau = 0.5
        return tau * jnp.log(jnp.sum(jnp.where(sel, jnp.exp((v - jnp.max(jnp.where(sel, v, 0.0))) / tau), 0.0))) + jnp.max(jnp.where(sel, v, 0.0))
    return jnp.sqrt(jnp.sum(jnp.where(sel, v**2, 0.0)) / jnp.sum(sel))


def final(problem: Problem, p, level_weight=0.0, source="filter"):
    """:func:`final_of_sigma` of the scheme of ``p``.

    source "filter": the filter's own sigma; "true": the true-error RMS (covariance analysis)."""
    if source == "true":
        s = covariance_analysis.rms(covariance_analysis.analyse(_setup(problem, p), problem.cfg))
    else:
        s = filter_sigma(problem, p)
    return final_of_sigma(s, level_weight)


def anytime(problem: Problem, p, t_min_s=300.0, mode="mean", level_weight=0.0):
    """:func:`anytime_of_sigma` of the scheme of ``p``, for an alignment that may be cut short."""
    return anytime_of_sigma(filter_sigma(problem, p), problem.cfg.record_hz, t_min_s, mode, level_weight)
