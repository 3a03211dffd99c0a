"""Objectives for scheme design, in arcsec.

They come from the filter's own covariance (fast) or the true-error covariance analysis
(slow, with every unmodelled error term).

The per-run source runs the filter itself: the RMS over a few Monte Carlo runs of each run's own
covariance (its F from the run's computed attitude and measured increments), differentiated
through the truth, the strapdown and the filter.

An objective is a function of the filter's sigma records (R, n) SI (:func:`final_of_sigma`,
:func:`anytime_of_sigma`, or one of :func:`sigma_objective`); :func:`params_objective` makes
it a function of the design variables and :func:`scheme_objective` scores any scheme (a
preset) with the same function, so that a design and the presets are compared alike.
"""

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from aligncore import filter as kf
from aligncore import units
from aligncore._base import validate
from aligncore.physics import scheme as scheme_mod
from aligncore.studies import covariance_analysis
from aligncore.studies import montecarlo as mc

from . import parametrize

OBJECTIVES = ("final", "anytime")
#: What an objective's records are: the filter's own sigma, the true error's RMS (covariance analysis),
#: or the RMS of the per-run filters' own sigma over Monte Carlo runs (:func:`per_run_sigma`).
SOURCES = ("filter", "true", "per-run")
#: Monte Carlo runs of a per-run objective when a design names none.
DEFAULT_PER_RUN_RUNS = 8
ANYTIME_MODES = ("mean", "max")
#: How a robust objective joins its scenarios' objectives (:func:`robust_of_sigma`).
ROBUST_MODES = ("max", "mean")
#: Temperature of the smooth maximum over scenarios, arcsec (it exceeds the maximum by at most this times ln S).
SMOOTH_MAX_TAU_ARCSEC = 0.5


class Problem(NamedTuple):
    """Everything an objective needs besides the variables (static template and config).

    Attributes:
        template: the :class:`~optimize.parametrize.Template` of the variables.
        setup: the alignment setup (IMU, site, tuning); its turntable profile is replaced by
            the scheme of the variables.
        cfg: the run configuration (filter, time, rates); its ``time_s`` is the template's.
        scenarios: 0 for one setup; S when every leaf of ``setup`` has a leading axis of S
            scenarios (:func:`stack_setups`: sites, IMUs), evaluated in one vmapped pass.
        source: the records an objective scores (:data:`SOURCES`): ``"filter"``, the filter's
            own sigma (R, n); ``"true"``, the true error's RMS (R, N) from the covariance
            analysis against ``setup.truth_spec``, with every unmodelled term (misalignments,
            Markov drift, scale factors the filter lacks), about 6x the cost; ``"per-run"``,
            the RMS over ``runs`` Monte Carlo runs of each run's own filter sigma (R, n)
            (:func:`per_run_sigma`). All start with the attitude errors E, N, U, rad.
        runs: with ``source="per-run"``, the Monte Carlo runs (>= 1); 0 with the other sources.
        seed: with ``source="per-run"``, the study seed of those runs: run i is
            :func:`aligncore.simulate`'s run i of this seed, for every value of the variables
            (common random numbers), so the objective is a smooth function of them.
    """

    template: parametrize.Template
    setup: kf.AlignSetup  # its profile is replaced by the template's
    cfg: kf.RunConfig
    scenarios: int = 0
    source: str = "filter"
    runs: int = 0
    seed: int = 0


def stack_setups(setups) -> kf.AlignSetup:
    """One setup whose every leaf stacks those of ``setups`` on a leading scenario axis (same structure and shapes).

    Example:
        >>> import aligncore
        >>> aligncore.enable_x64()
        >>> from aligncore.physics import earth, sensor_errors
        >>> s = scheme_mod.preset("two-position", 60.0)
        >>> paper = sensor_errors.preset("paper")
        >>> su = stack_setups([kf.make_setup(s, paper, site=earth.site(lat, 0.0, 0.0)) for lat in (0.0, 45.0)])
        >>> su.truth.c_n_b.shape
        (2, 3, 3)
    """
    return jax.tree.map(lambda *x: jnp.stack(x), *setups)


def _setup(problem: Problem, p: parametrize.Params):
    prof = parametrize.to_profile(problem.template, p)
    return problem.setup._replace(truth=problem.setup.truth._replace(profile=prof))


def check_problem(problem: Problem) -> Problem:
    """``problem`` if its source, runs and seed agree; else a ValueError that names the field and its value."""
    validate.one_of("source", problem.source, SOURCES)
    if problem.source == "per-run":
        if not validate.is_whole(problem.runs) or problem.runs < 1:
            raise ValueError(f"runs: the per-run source needs a whole number of Monte Carlo runs >= 1, got {problem.runs!r}")
        validate.seed("seed", problem.seed)
    elif problem.runs:
        raise ValueError(f"runs: only the per-run source runs the filter (got runs={problem.runs!r}, source={problem.source!r})")
    return problem


def per_run_sigma(setup: kf.AlignSetup, cfg: kf.RunConfig, runs: int, seed: int = 0, checkpoint: bool = False):
    """The RMS over ``runs`` Monte Carlo runs of each run's own filter sigma: (R, n) SI.

    Each run is :func:`aligncore.filter.run` in the per-run covariance mode (``cfg``'s filter with
    ``covariance="computed"``), keyed as :func:`aligncore.simulate` keys run i of study ``seed``:
    the square root of the mean of the runs' variances is what ``simulate`` reports as the
    per-run mode's sigma. Differentiable in ``setup`` (its turntable profile, its sway) through
    the truth, the strapdown and the filter; the sensor draws are fixed by the keys.

    Args:
        setup: the alignment setup (float64).
        cfg: the run configuration (static); its covariance mode is replaced.
        runs: the number of runs (static, >= 1).
        seed: the study seed.
        checkpoint: recompute each record and filter step in reverse mode (static;
            :func:`aligncore.filter.run`): gradient memory then holds one carry per record and run.

    Cost: ``runs`` per-run filters, about 6x a nominal covariance pass per run (value), 4-5x
    that for value and gradient.
    """
    sigma = per_run_results(setup, cfg, runs, seed, checkpoint).sigma
    return jnp.sqrt(jnp.mean(sigma**2, axis=0))


def per_run_results(setup: kf.AlignSetup, cfg: kf.RunConfig, runs: int, seed: int = 0, checkpoint: bool = False):
    """:class:`aligncore.filter.Result` (leading axis: runs) of runs 0..``runs``-1 of study ``seed``, per-run covariance.

    The runs of :func:`per_run_sigma` (its arguments); a design reads their health from it.
    """
    cfg = cfg._replace(filter=cfg.filter._replace(covariance="computed"))
    keys = jax.vmap(lambda i: mc.run_key(seed, i))(jnp.arange(runs, dtype=jnp.uint32))
    return jax.vmap(lambda key: kf.run(setup, key, cfg, checkpoint=checkpoint))(keys)


def _sigma_of_profile(problem: Problem, profile, substeps=1, checkpoint=False):
    """The records of ``problem.source`` for ``profile`` in the problem's setup: (R, n|N), or (S, R, n|N) over its scenarios."""
    check_problem(problem)
    if problem.source == "per-run" and substeps != 1:
        raise ValueError(
            f"substeps: the per-run filter evaluates its model as its FilterConfig.model_rate says, not in substeps "
            f"(got substeps={substeps!r})"
        )

    def one(setup):
        su = setup._replace(truth=setup.truth._replace(profile=profile))
        if problem.source == "per-run":
            return per_run_sigma(su, problem.cfg, problem.runs, problem.seed, checkpoint=checkpoint)
        if problem.source == "true":
            return covariance_analysis.rms(
                covariance_analysis.analyse(su, problem.cfg, checkpoint=checkpoint, substeps=substeps, split_noise=False)
            )
        return kf.nominal_covariance(su, problem.cfg, substeps=substeps, checkpoint=checkpoint).sigma

    return jax.vmap(one)(problem.setup) if problem.scenarios else one(problem.setup)


def records(problem: Problem, p: parametrize.Params, substeps=1):
    """The records of ``problem.source`` for the scheme of ``p`` (one model evaluation per filter step).

    Args:
        problem: the :class:`Problem`.
        p: the variables.
        substeps: model evaluations per filter step (see ``kf.riccati.step_intervals``).

    Returns:
        (R, n) filter sigma or (R, N) true-error RMS, SI (rad, m/s, ...), one row per record of
        ``problem.cfg``; (S, R, .) over a problem's S scenarios.
    """
    return _sigma_of_profile(problem, parametrize.to_profile(problem.template, p), substeps, checkpoint=True)


def filter_sigma(problem: Problem, p: parametrize.Params, substeps=1):
    """The filter's own sigma (R, n) SI of the scheme of ``p``, whatever ``problem.source`` (:func:`records`)."""
    return records(problem._replace(source="filter", runs=0), p, substeps)


def robust_of_sigma(of_sigma: Callable, mode: str = "max") -> Callable:
    """An objective of the sigma records of S scenarios: ``of_sigma`` of each, joined by ``mode``.

    Args:
        of_sigma: a function ``sigma (R, n) SI -> arcsec``.
        mode: ``"max"``: a smooth maximum (log-sum-exp at :data:`SMOOTH_MAX_TAU_ARCSEC`, above
            the largest by at most tau ln S, and by nothing once one scenario leads by a few tau);
            ``"mean"``: the RMS over the scenarios.

    Returns:
        A function ``sigma (S, R, n) SI -> arcsec``.

    Example:
        >>> import numpy as np
        >>> s = np.zeros((2, 1, 3)); s[:, 0, 2] = np.radians(np.array([10.0, 30.0]) / 3600)
        >>> worst, mean = robust_of_sigma(final_of_sigma, "max"), robust_of_sigma(final_of_sigma, "mean")
        >>> round(float(worst(s)), 3), round(float(mean(s)), 3)
        (30.0, 22.361)
    """
    validate.one_of("robust", mode, ROBUST_MODES)

    def joined(sigma):
        v = jax.vmap(of_sigma)(sigma)
        if mode == "mean":
            return jnp.sqrt(jnp.mean(v**2))
        tau = SMOOTH_MAX_TAU_ARCSEC
        m = jax.lax.stop_gradient(jnp.max(v))
        return tau * jnp.log(jnp.sum(jnp.exp((v - m) / tau))) + m

    return joined


def final_of_sigma(sigma, level_weight=0.0):
    """The final-time objective of sigma records.

    It is sqrt(sigma_U^2 + level_weight (sigma_E^2 + sigma_N^2)) of the last record.

    Args:
        sigma: (R, n) sigma records, SI (the attitude errors E, N, U first, rad).
        level_weight: weight of the level errors' variance (>= 0, dimensionless).

    Returns:
        The objective, arcsec (a JAX scalar).

    Example:
        >>> import numpy as np
        >>> s = np.zeros((2, 3)); s[-1] = [0.0, 0.0, np.radians(10 / 3600)]
        >>> round(float(final_of_sigma(s)), 3)
        10.0
    """
    s = sigma[-1]
    return units.rad_to_arcsec(jnp.sqrt(s[2] ** 2 + level_weight * (s[0] ** 2 + s[1] ** 2)))


def anytime_of_sigma(sigma, record_hz, t_min_s=300.0, mode="mean", level_weight=0.0):
    """The objective of an alignment that may be stopped at any time t in [t_min, T].

    It is the azimuth (plus weighted level) sigma over those stop times: their RMS ("mean")
    or a smooth maximum ("max", log-sum-exp at 0.5 arcsec).

    Args:
        sigma: (R, n) sigma records, SI; record k (1-based) is at time k / record_hz.
        record_hz: the records' rate, Hz.
        t_min_s: the earliest stop time, s (at most the last record's time).
        mode: ``"mean"`` or ``"max"``.
        level_weight: weight of the level errors' variance (>= 0).

    Returns:
        The objective, arcsec (a JAX scalar).

    Example:
        >>> import numpy as np
        >>> s = np.zeros((4, 3)); s[:, 2] = np.radians(np.array([9.0, 6.0, 3.0, 3.0]) / 3600)
        >>> round(float(anytime_of_sigma(s, 1.0, t_min_s=3.0)), 3)
        3.0
    """
    t = jnp.arange(1, sigma.shape[0] + 1) / record_hz
    sel = t >= t_min_s
    v = units.rad_to_arcsec(jnp.sqrt(sigma[:, 2] ** 2 + level_weight * (sigma[:, 0] ** 2 + sigma[:, 1] ** 2)))
    if mode == "max":
        tau = 0.5
        vmax = jnp.max(jnp.where(sel, v, 0.0))
        # exp of -inf outside [t_min, T], not exp(...) masked afterwards: an early record far above
        # the maximum overflowed exp, and where's gradient of the masked inf was NaN.
        return tau * jnp.log(jnp.sum(jnp.exp(jnp.where(sel, (v - vmax) / tau, -jnp.inf)))) + vmax
    return jnp.sqrt(jnp.sum(jnp.where(sel, v**2, 0.0)) / jnp.sum(sel))


def sigma_objective(objective="final", *, record_hz=1.0, t_min_s=300.0, mode="mean", level_weight=0.0) -> Callable:
    """The objective called ``objective`` as a function of sigma records, validated.

    Args:
        objective: ``"final"`` (:func:`final_of_sigma`) or ``"anytime"`` (:func:`anytime_of_sigma`).
        record_hz: the records' rate, Hz (anytime).
        t_min_s: the earliest stop time, s (anytime).
        mode: ``"mean"`` or ``"max"`` (anytime).
        level_weight: weight of the level errors' variance (>= 0).

    Returns:
        A function ``sigma (R, n) SI -> arcsec``.

    Example:
        >>> import numpy as np
        >>> s = np.zeros((2, 3)); s[-1] = [0.0, 0.0, np.radians(4 / 3600)]
        >>> round(float(sigma_objective("final")(s)), 3)
        4.0
        >>> sigma_objective("best")
        Traceback (most recent call last):
        ValueError: objective: must be one of final, anytime; got 'best'
    """
    validate.one_of("objective", objective, OBJECTIVES)
    validate.one_of("anytime_mode", mode, ANYTIME_MODES)
    level_weight = validate.nonnegative("level_weight", level_weight)
    t_min_s = validate.number("t_min_s", t_min_s)
    if objective == "final":
        return lambda sigma: final_of_sigma(sigma, level_weight)
    record_hz = validate.positive("record_hz", record_hz)
    return lambda sigma: anytime_of_sigma(sigma, record_hz, t_min_s, mode, level_weight)


def params_objective(problem: Problem, of_sigma: Callable) -> Callable:
    """``of_sigma`` of the records of the variables' scheme (:func:`records`: the filter's sigma or the true RMS).

    Args:
        problem: the :class:`Problem`.
        of_sigma: a function ``sigma (R, n) SI -> arcsec`` (e.g. of :func:`sigma_objective`).

    Returns:
        A differentiable function ``Params -> arcsec``, the objective a design minimises.
    """
    return lambda p: of_sigma(records(problem, p))


def scheme_objective(problem: Problem, s: scheme_mod.Scheme, of_sigma: Callable, time_s: float | None = None) -> float:
    """``of_sigma`` of the records of any scheme ``s`` (e.g. a preset) in the problem's setup and source.

    This is the score the design's objective gives the scheme.

    Args:
        problem: the :class:`Problem` (its setup and config; its template is not used).
        s: the scheme, lasting ``problem.cfg.time_s`` (or ``time_s``).
        of_sigma: a function ``sigma (R, n) SI -> arcsec``.
        time_s: score the records up to this time only, s (on the record grid, at most
            ``problem.cfg.time_s``; default: all). The filter is causal, so the records up to
            ``time_s`` of a longer run of a scheme that ends at ``time_s`` are those of a run of
            ``time_s``, bit for bit: runs of one length serve schemes of many lengths.

    Returns:
        The objective, arcsec.
    """
    n_records = kf.config.steps(problem.cfg).n_records
    if time_s is not None:
        n = time_s * problem.cfg.record_hz
        if abs(n - round(n)) > 1e-9 or not 1 <= round(n) <= n_records:
            raise ValueError(
                f"time_s: must be a whole number of records within the run's {problem.cfg.time_s:g} s, got {time_s!r}"
            )
        n_records = int(round(n))
    sig = _sigma_of_profile(problem, scheme_mod.run_profile(s))  # as records evaluates it
    return float(of_sigma(sig[..., :n_records, :]))


def final(problem: Problem, p, level_weight=0.0, source=None):
    """:func:`final_of_sigma` of the scheme of ``p``.

    Args:
        problem: the :class:`Problem`.
        p: the variables.
        level_weight: weight of the level errors' variance.
        source: ``"filter"``: the filter's own sigma; ``"true"``: the true-error RMS
            (covariance analysis, about 4x slower, with every unmodelled error term);
            ``"per-run"``: over ``problem.runs`` per-run filters (:func:`per_run_sigma`);
            None: ``problem.source``.

    Returns:
        The objective, arcsec (a JAX scalar, differentiable in ``p``).
    """
    if source is not None:
        problem = problem._replace(source=source, runs=problem.runs if source == "per-run" else 0)
    return final_of_sigma(records(problem, p), level_weight)


def anytime(problem: Problem, p, t_min_s=300.0, mode="mean", level_weight=0.0):
    """:func:`anytime_of_sigma` of the scheme of ``p``, for an alignment that may be cut short.

    Args:
        problem: the :class:`Problem`.
        p: the variables.
        t_min_s: the earliest stop time, s.
        mode: ``"mean"`` or ``"max"``.
        level_weight: weight of the level errors' variance.

    Returns:
        The objective, arcsec (a JAX scalar, differentiable in ``p``).
    """
    return anytime_of_sigma(records(problem, p), problem.cfg.record_hz, t_min_s, mode, level_weight)
