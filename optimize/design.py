"""Design an alignment scheme by the gradient of the filter's azimuth covariance.

:func:`optimize_scheme` validates everything, runs the optimiser from a start scheme (or
from a number of positions and turn axes), scores the paper's presets with the very
objective function it minimised, checks the covariance health of the best design and
returns a :class:`Design`: its scheme, history, stop reason and files. The ``aligncore
optimize`` command is argument parsing plus one call of it.

Its steps, each a function of the validated plan: ``_plan`` (every option checked, the
template, start, IMU, sites and objective built), ``_problem`` (the objective's setups on a
scheme), ``_optimise`` (one start or a vmapped batch of starts), ``_score_presets``,
``_health`` (the best design's covariance) and ``_settings`` (report.json's).
"""

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from aligncore import filter as kf
from aligncore import units
from aligncore._base import validate
from aligncore.io import imu_files, output_sets, scheme_files
from aligncore.io.atomic import atomic_write_bytes
from aligncore.physics import earth, sensor_errors
from aligncore.physics import scheme as scheme_mod
from aligncore.physics import sway as sway_mod
from aligncore.studies import closed_forms, consistency, distributed, outputs, scheme_runs, statistics
from aligncore.studies import montecarlo as mc

from . import minimizer, objectives, parametrize, plots
from . import options as options_mod

#: The presets every design is compared with (those that exist at its total time).
PRESETS = ("two-position", "rotation", "three-position")
#: The files :meth:`Design.save` writes.
FILES = ("scheme.toml", "report.json", "fig_objective_history.png", "fig_profile.png")
DEFAULT_TOTAL_TIME_S = 600.0
#: Most starts of one multi-start design (each costs one covariance pass per optimiser evaluation).
MAX_STARTS = 1024
#: Most Monte Carlo runs of a per-run objective (each is a per-run filter per evaluation, with its
#: reverse pass: 256 runs x 600 s hold about 2 GB of checkpoints).
MAX_SOURCE_RUNS = 256
DEFAULT_POSITIONS = 3


class Design(NamedTuple):
    """A finished design (:func:`optimize_scheme`).

    Attributes:
        scheme: the best design's :class:`~aligncore.physics.scheme.Scheme`.
        params: its variables (:class:`~optimize.parametrize.Params`).
        template: the :class:`~optimize.parametrize.Template` of the variables.
        history: every finite iterate (:class:`~optimize.minimizer.Iterate`), the start first.
        stop_reason: why the optimiser stopped: ``"iterations exhausted"``, ``"converged"``
            (with ``tol_arcsec``), ``"non-finite objective at iteration k"`` or ``"interrupted"``.
        objective: the objective's name (``"final"``, ``"anytime"`` or a custom function's).
        presets_objective_arcsec: preset name -> its objective, arcsec, computed with the
            design's objective function (the presets that exist at the total time).
        noise_limit_arcsec: the noise limit of gyrocompassing at the total time, arcsec.
        covariance_health: the filter covariance's health over the best design's records
            (:func:`aligncore.studies.consistency.health_report`).
        settings: the design's settings, JSON-ready (as report.json writes them).
        starts: with several starts, one :class:`StartResult` per start (this design is the
            best of them); empty for a single start.
    """

    scheme: scheme_mod.Scheme
    params: parametrize.Params
    template: parametrize.Template
    history: tuple
    stop_reason: str
    objective: str
    presets_objective_arcsec: dict
    noise_limit_arcsec: float
    covariance_health: dict
    settings: dict
    starts: tuple = ()

    @property
    def best(self) -> minimizer.Iterate:
        """The best iterate (the lowest objective; the earliest of equal ones)."""
        return min(self.history, key=lambda h: h.objective_arcsec)

    @property
    def best_objective_arcsec(self) -> float:
        """The best design's objective, arcsec."""
        return self.best.objective_arcsec

    @property
    def start_objective_arcsec(self) -> float:
        """The start's objective, arcsec."""
        return self.history[0].objective_arcsec

    @property
    def healthy(self) -> bool:
        """Whether the best design's filter covariance stayed positive definite and free of NaN."""
        return bool(self.covariance_health["positive_definite"] and not self.covariance_health["nan"])

    def report(self) -> str:
        """The text of report.json.

        Returns:
            JSON: the objective, the best iterate and objective (arcsec), the stop reason, the
            scheme, the template, the presets' objectives, the history and the settings.
        """
        return minimizer.report(
            self.template,
            self.history,
            self.scheme,
            self.presets_objective_arcsec,
            self.objective,
            self.settings,
            stop_reason=self.stop_reason,
            starts=[r.to_dict() for r in self.starts] or None,
        )

    def render(self) -> dict:
        """The files :meth:`save` writes, rendered in memory.

        Returns:
            File name -> contents (bytes), in the order of :data:`FILES`.
        """
        paper = scheme_mod.preset("three-position", self.template.total_s) if self.template.total_s > 40 else None
        return {
            "scheme.toml": scheme_files.dumps(self.scheme).encode("utf-8"),
            "report.json": self.report().encode("utf-8"),
            "fig_objective_history.png": plots.objective_history_png(self.history),
            "fig_profile.png": plots.profile_png(self.scheme, paper),
        }

    def save(self, out_dir) -> list:
        """Write scheme.toml, report.json, fig_objective_history.png and fig_profile.png into ``out_dir``.

        Every file is rendered before the first is written (a failure there leaves the earlier
        files of ``out_dir`` as they were), each is replaced atomically, and ``manifest.json``
        is written last (:mod:`aligncore.io.output_sets`), under the folder's lock.

        Args:
            out_dir: the folder (created if missing).

        Returns:
            The names of the files written, manifest.json last.
        """
        return save_set(out_dir, self.render)


def save_set(out_dir, render: Callable[[], dict]) -> list:
    """Write the files of ``render()`` (name -> bytes) into ``out_dir`` as one set: each atomically, ``manifest.json`` last.

    ``out_dir`` is checked first, then every file is rendered, then they are written under the
    folder's lock (:mod:`aligncore.io.output_sets`): a failure before the writing leaves the
    folder as it was. Returns the names written, manifest.json last.
    """
    out = outputs.check_out_dir(out_dir)
    files = render()
    out.mkdir(parents=True, exist_ok=True)
    with output_sets.locked(out, wait_s=outputs.SAVE_WAIT_S), output_sets.writing(out) as written:
        for name, data in files.items():
            atomic_write_bytes(out / name, data)
            written.append(name)
    return written


class StartResult(NamedTuple):
    """Where one start of a multi-start design went.

    Attributes:
        index: the start's number (0: the given start; then the drawn ones).
        start: the start's :class:`~optimize.minimizer.Iterate` (iteration 0).
        best: its best :class:`~optimize.minimizer.Iterate`.
        stop_reason: why its optimiser stopped.
        iterations: its finite iterates after the start.
    """

    index: int
    start: minimizer.Iterate
    best: minimizer.Iterate
    stop_reason: str
    iterations: int

    def to_dict(self) -> dict:
        """JSON-ready: the start's and the best iterate's figures (arcsec, s, deg)."""
        return {
            "index": self.index,
            "start": self.start._asdict(),
            "best": self.best._asdict(),
            "stop_reason": self.stop_reason,
            "iterations": self.iterations,
        }


def drawn_starts(t: parametrize.Template, p0: parametrize.Params, starts: int, seed: int) -> parametrize.Params:
    """``p0`` and ``starts - 1`` drawn starts, stacked on a leading axis.

    A drawn start has normal dwell logits (sigma 1) and turns of random sign and a size uniform
    in [90, 270] deg (at most 95 % of the template's largest), so that the starts reach the
    minima of either turn direction.

    Example:
        >>> t = parametrize.Template(axes=("z", "z"))
        >>> ps = drawn_starts(t, parametrize.Params(jnp.zeros(3), jnp.zeros(2)), 4, seed=0)
        >>> ps.dwell_logits.shape, ps.angle_raw.shape
        ((4, 3), (4, 2))
    """
    rng = np.random.default_rng(seed)
    n = starts - 1
    logits = rng.normal(0.0, 1.0, (n, t.positions))
    size = np.minimum(rng.uniform(0.5 * np.pi, 1.5 * np.pi, (n, t.positions - 1)), 0.95 * t.max_angle_rad)
    ang = rng.choice([-1.0, 1.0], (n, t.positions - 1)) * size
    drawn = parametrize.Params(jnp.asarray(logits), jnp.arctanh(jnp.asarray(ang) / t.max_angle_rad))
    return jax.tree.map(lambda a, b: jnp.concatenate([jnp.asarray(a)[None], b]), p0, drawn)


def _minimize_shared(fn, t, starts, log, **options) -> tuple:
    """Every start's Optimum of :func:`~optimize.minimizer.minimize_starts`, in order, on every process.

    In a study of several processes each optimises its share of ``starts`` on its devices, and
    the results are gathered (exactly: JSON floats round-trip).
    """
    k = int(np.shape(starts.dwell_logits)[0])
    mine = np.array_split(np.arange(k), distributed.process_count())[distributed.process_index()]
    local = ()
    if len(mine):
        share = jax.tree.map(lambda x: x[mine], starts)
        local = minimizer.minimize_starts(
            fn, t, share, log=None if log is None else (lambda j, it: log(int(mine[j]), it)), **options
        )
    if not distributed.is_multiprocess():
        return local
    rows = [
        [
            np.asarray(r.params.dwell_logits).tolist(),
            np.asarray(r.params.angle_raw).tolist(),
            [h._asdict() for h in r.history],
            r.stop_reason,
        ]
        for r in local
    ]
    return tuple(
        minimizer.Optimum(parametrize.Params(jnp.asarray(d), jnp.asarray(a)), tuple(minimizer.Iterate(**h) for h in hist), why)
        for part in distributed.gather_json(rows)
        for d, a, hist, why in part
    )


def _site(site):
    """(Site, [lat deg, lon deg, height m] as given) of ``site``."""
    if site is None:
        site = earth.site()
    if isinstance(site, earth.Site):
        s = site
        deg_m = [units.rad_to_deg(float(s.lat_rad)), units.rad_to_deg(float(s.lon_rad)), float(s.height_m)]
    elif isinstance(site, (tuple, list)) and len(site) == 3:
        s = earth.site(*site)
        deg_m = list(site)
    else:
        raise ValueError(f"site: expected an earth.Site or (latitude deg, longitude deg, height m), got {site!r}")
    return earth.check_alignment_latitude(s), deg_m


def _latitude_sites(latitudes_deg, site_deg_m) -> tuple:
    """(sites, latitudes deg as floats) of a robust design (the given site's longitude and height), or ([], None) for None."""
    if latitudes_deg is None:
        return [], None
    lats = np.atleast_1d(np.asarray(latitudes_deg, dtype=float)) if not isinstance(latitudes_deg, str) else None
    if lats is None or lats.ndim != 1 or lats.size < 2:
        raise ValueError(f"latitudes_deg: expected two or more latitudes, deg, got {latitudes_deg!r}")
    out = []
    for i, lat in enumerate(lats):
        validate.number(f"latitudes_deg[{i}]", lat, lo=-90.0, hi=90.0)
        try:
            out.append(earth.check_alignment_latitude(earth.site(float(lat), site_deg_m[1], site_deg_m[2])))
        except ValueError as e:
            raise ValueError(f"latitudes_deg[{i}] = {lat:g}: {e}") from None
    return out, [float(x) for x in lats]


def _imu_scales(imu_scales, source) -> list | None:
    """The factors of a robust design over IMU error sizes, as floats, or None for None."""
    if imu_scales is None:
        return None
    if source != "true":
        raise ValueError(
            f"imu_scales: the filter's own sigma does not depend on the true IMU's error sizes; "
            f"use source='true' (got source={source!r}, imu_scales={imu_scales!r})"
        )
    try:
        c = np.atleast_1d(np.asarray(imu_scales, dtype=float)) if not isinstance(imu_scales, str) else None
    except (TypeError, ValueError):
        c = None
    if c is None or c.ndim != 1 or c.size < 1:
        raise ValueError(f"imu_scales: expected one or more factors (>= 0), got {imu_scales!r}")
    return [validate.nonnegative(f"imu_scales[{i}]", float(x)) for i, x in enumerate(c)]


def _source_runs(source, source_runs, source_seed) -> tuple[int, int]:
    """(runs, seed) of a per-run objective; (0, 0) for the other sources, which refuse either."""
    if source != "per-run":
        for name, given, default in (("source_runs", source_runs, None), ("source_seed", source_seed, 0)):
            if given is not default and given != default:
                raise ValueError(
                    f"{name}: only the per-run source runs Monte Carlo runs (got {name}={given!r}, source={source!r})"
                )
        return 0, 0
    runs = objectives.DEFAULT_PER_RUN_RUNS if source_runs is None else source_runs
    if not validate.is_whole(runs) or not 1 <= runs <= MAX_SOURCE_RUNS:
        raise ValueError(f"source_runs: must be a whole number in 1..{MAX_SOURCE_RUNS}, got {source_runs!r}")
    return int(runs), validate.seed("source_seed", source_seed)


def _axes(axes, k):
    if axes is None:
        return ("z",) * (k - 1)
    if isinstance(axes, str):
        return tuple(a.strip() for a in axes.split(","))
    if isinstance(axes, (tuple, list)):
        return tuple(axes)
    raise ValueError(f"axes: expected turn axes like 'z,z' or ('z', 'z'), got {axes!r}")


def _positions(positions):
    if not validate.is_whole(positions) or positions < 1:
        raise ValueError(f"positions: must be a whole number >= 1, got {positions!r}")
    if positions < 2:
        raise ValueError(f"positions: a design needs at least 2 positions (a turn between two dwells), got {positions!r}")
    return int(positions)


def _start(start, positions, axes, total_time_s):
    """(start scheme or None, axes, total time) from the options."""
    if start is not None and positions is not None:
        raise ValueError(f"positions: give a start scheme or a number of positions, not both (got {positions!r})")
    if start is None:
        if positions is None:
            positions = DEFAULT_POSITIONS if axes is None else len(_axes(axes, 1)) + 1
        k = _positions(positions)
        ax = _axes(axes, k)
        if len(ax) != k - 1:
            raise ValueError(f"axes: {k} positions need {k - 1} axes, got {axes!r}")
        return None, ax, DEFAULT_TOTAL_TIME_S if total_time_s is None else total_time_s
    if isinstance(start, str):
        s = scheme_files.resolve(start, total_time_s)
    elif isinstance(start, scheme_mod.Scheme):
        s = start
        T = scheme_mod.total_time_s(s)
        if total_time_s is not None and abs(T - total_time_s) > 1e-9 * total_time_s:
            raise ValueError(f"total_time_s: scheme {s.name!r} lasts {T:g} s, not {total_time_s:g} s")
    else:
        raise ValueError(f"start: expected a preset name, a scheme TOML path or a Scheme, got {start!r}")
    turns = tuple(x.axis for x in s.segments if isinstance(x, scheme_mod.Rotate))
    if not turns:
        raise ValueError(f"start: scheme {start if isinstance(start, str) else s.name!r} has no turns to design around")
    return (
        s,
        turns if axes is None else _axes(axes, len(turns) + 1),
        scheme_mod.total_time_s(s) if total_time_s is None else total_time_s,
    )


def _objective(objective, record_hz, total_s, t_min_s, anytime_mode, level_weight):
    """(name, sigma -> arcsec) of the objective options."""
    if callable(objective):
        return getattr(objective, "__name__", "custom"), objective
    of_sigma = objectives.sigma_objective(
        objective, record_hz=record_hz, t_min_s=t_min_s, mode=anytime_mode, level_weight=level_weight
    )
    if objective == "anytime" and t_min_s > total_s:
        raise ValueError(f"t_min_s: the earliest stop time must be <= the total time, {total_s:g} s, got {t_min_s:g}")
    return objective, of_sigma


def optimize_scheme(
    start=None,
    *,
    positions: int | None = None,
    axes=None,
    objective="final",
    t_min_s: float = 300.0,
    anytime_mode: str = "mean",
    level_weight: float = 0.0,
    total_time_s: float | None = None,
    turntable: options_mod.Turntable = options_mod.Turntable(),
    optimiser: options_mod.Optimiser = options_mod.Optimiser(),
    imu="paper",
    site=None,
    filter: kf.FilterConfig = kf.THIRTEEN_STATE,
    velocity_noise_mps: float = kf.DEFAULT_VELOCITY_NOISE_MPS,
    initial_velocity_sigma_mps: float = kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
    name: str = "optimized",
    on_failure: str = "stop",
    log: Callable[[minimizer.Iterate], None] | None = None,
    starts: int = 1,
    starts_seed: int = 0,
    execution: mc.Execution = mc.Execution(),
    latitudes_deg=None,
    robust: str = "max",
    source: str = "filter",
    source_runs: int | None = None,
    source_seed: int = 0,
    imu_scales=None,
    base=None,
    coarse_window_s: float | None = None,
) -> Design:
    """Design an alignment scheme by the gradient of the filter's (or the true error's) azimuth covariance.

    The variables (:mod:`optimize.parametrize`) are the dwells' shares of the free time and the
    turn angles; every value of them is a feasible scheme of the template (the total time,
    the minimum dwell and the rate limit hold by construction).

    Args:
        start: the start scheme: a preset name, a scheme TOML path or a
            :class:`~aligncore.physics.scheme.Scheme`; its turn axes make the template. None:
            start from ``positions`` equal dwells separated by turns of +180, -180, ... deg.
        positions: the number of dwell positions without a start (default 3, or one more
            than ``axes``); not with ``start``.
        axes: the turn axes, ``"z,y"`` or ``("z", "y")`` (IMU axes; default: the start's turns,
            or z for every turn).
        objective: ``"final"``: the azimuth sigma at the end (plus the weighted level sigma);
            ``"anytime"``: over every stop time in [t_min_s, T] (:func:`~optimize.objectives.anytime_of_sigma`);
            or a differentiable function of the records (R, n) SI at 1 Hz -> arcsec (the
            attitude errors E, N, U first).
        source: what the objective scores: ``"filter"``, the filter's own sigma; ``"true"``,
            the true error's RMS from the covariance analysis (every unmodelled term:
            misalignments, Markov drift, scale factors the filter lacks; about 6x the cost);
            ``"per-run"``, the RMS over ``source_runs`` Monte Carlo runs of each run's own filter
            sigma (:func:`~optimize.objectives.per_run_sigma`: F from the run's computed attitude
            and measured increments, the coarse stage on the run's own window), differentiated
            through the truth, the strapdown and the filter. The presets are scored the same way.
        source_runs: with ``source="per-run"``, the number of runs (default
            :data:`~optimize.objectives.DEFAULT_PER_RUN_RUNS`); refused with the other sources.
        source_seed: with ``source="per-run"``, the study seed of those runs (run i is
            :func:`aligncore.simulate`'s run i of this seed, the same at every iterate).
        t_min_s: anytime: the earliest stop time, s (<= the total time).
        anytime_mode: anytime: ``"mean"`` (RMS over the stop times) or ``"max"`` (smooth maximum).
        level_weight: weight of the level errors' variance in the objective (>= 0).
        total_time_s: the alignment time, s (default: the start's, or 600); a preset start is
            scaled to it, a file or Scheme must last it.
        turntable: the turntable's limits (:class:`~optimize.options.Turntable`: peak rate and
            acceleration, angle range, shortest dwell); every design keeps them, and the presets
            that do not are reported (:attr:`Design.settings`).
        optimiser: the method, step size, most iterations and convergence tolerance
            (:class:`~optimize.options.Optimiser`).
        latitudes_deg: a robust design over these latitudes, deg (the site's longitude and
            height): the objective of every latitude is evaluated in one vmapped pass and joined
            by ``robust``; the presets and the noise limit are joined the same way. None: the
            site alone.
        imu_scales: a robust design over true IMUs whose constant-error sizes are the IMU's
            times each of these factors (:func:`~aligncore.physics.sensor_errors.scaled_constants`;
            the filter still believes the IMU); needs ``source="true"`` (the filter's sigma does
            not depend on them). With ``latitudes_deg``, every pair is a scenario. None: the IMU.
        robust: how the scenarios' objectives are joined: ``"max"`` (a smooth maximum) or
            ``"mean"`` (their RMS) (:func:`~optimize.objectives.robust_of_sigma`).
        imu: the IMU: a preset name (``"paper"``, ``"ideal"``), an IMU TOML path or an
            :class:`~aligncore.physics.sensor_errors.ImuSpec`; the filter believes it.
        site: an :class:`~aligncore.physics.earth.Site` or ``(latitude deg, longitude deg,
            height m)`` (default: the paper's).
        filter: the filter's structure (its nominal covariance is what the design minimises).
        velocity_noise_mps: velocity measurement sigma per update, m/s.
        initial_velocity_sigma_mps: P0 of the velocity error, m/s.
        name: the designed scheme's name.
        on_failure: ``"stop"``: a non-finite objective or a KeyboardInterrupt stops the
            optimiser and the best finite iterate so far is the design (its
            :attr:`Design.stop_reason` says why); an unhealthy covariance of the best design
            is reported in :attr:`Design.covariance_health`. ``"raise"``: the first and the
            last raise :class:`~optimize.minimizer.DesignError`, a KeyboardInterrupt propagates.
        log: called with each finite :class:`~optimize.minimizer.Iterate` (physical units), the
            start first; with several starts as ``log(k, iterate)`` for start k.
        starts: the number of starts: the given (or default) start and ``starts - 1`` drawn by
            :func:`drawn_starts`, optimised together as one vmapped batch
            (:func:`~optimize.minimizer.minimize_starts`); the best is the design, every start's
            result is in :attr:`Design.starts`.
        starts_seed: the seed of the drawn starts.
        execution: its ``n_devices``: the local devices the starts are sharded over
            (:class:`aligncore.Execution`; its chunk size does not apply to a design).
        base: None (a still base), a base TOML path or a :class:`~aligncore.physics.sway.Sway`, as
            :func:`aligncore.compare` takes it: the objective's covariance follows the nominal
            swaying motion, and the base's lever arm is the filter's (which then needs
            ``filter.specific_force="measured"``).
        coarse_window_s: None (the drawn start) or a coarse start over this window, s, as in
            :func:`aligncore.compare`: ``total_time_s`` is then the whole alignment, window
            included, and the objective scores the records after the window (the fine filter
            from the coarse covariance as P0). In the design's objective that P0 is the coarse
            stage's on the window of the *start* scheme, held fixed: the gradient sees nothing of
            it (the coarse stage's Jacobians over the window cost a pass of their own, and a
            design whose first dwell covers the window has the start's window exactly). The
            presets are scored each from its own window's coarse stage (what a Monte Carlo of it
            measures), and so is the design once more (``settings["start"]["objective_own_coarse_arcsec"]``):
            a design whose window turns differs by that (docs/design.md, "A swaying base and a
            coarse start", measures both).

    Returns:
        The :class:`Design`. Everything is validated before the optimiser starts.

    Raises:
        ValueError: an option is not valid (the message names the field and the value).
        optimize.minimizer.DesignError: the start's objective is not finite; with
            ``on_failure="raise"``, a non-finite objective or an unhealthy best design.

    Example:
        >>> import aligncore
        >>> aligncore.enable_x64()
        >>> from optimize import Optimiser, optimize_scheme
        >>> d = optimize_scheme("three-position", total_time_s=120.0, optimiser=Optimiser("adam", iterations=2))
        >>> d.stop_reason, len(d.history), d.best_objective_arcsec <= d.start_objective_arcsec
        ('iterations exhausted', 3, True)
        >>> sorted(d.presets_objective_arcsec), d.healthy
        (['rotation', 'three-position', 'two-position'], True)
    """
    plan = _plan(**locals())  # every argument of optimize_scheme, by name (the first statement: nothing else is local yet)
    prob = _problem(plan, parametrize.to_scheme(plan.template, plan.p0, "start"))
    res, results = _optimise(plan, prob)
    best_scheme = parametrize.to_scheme(plan.template, res.params, name)
    presets, outside = _score_presets(plan, prob)
    best_profile = scheme_mod.run_profile(best_scheme)
    health = _health(plan, prob, best_profile)
    if on_failure == "raise" and (not health["positive_definite"] or health["nan"]):
        raise minimizer.DesignError(
            f"covariance: the filter covariance of the designed scheme is unhealthy ({health})",
            "unhealthy covariance",
            res.history,
        )
    limits = [closed_forms.noise_limit_arcsec(plan.spec, x, plan.template.total_s) for x, _, _ in plan.scenarios]
    noise_limit = max(limits) if robust == "max" else float(np.sqrt(np.mean(np.square(limits))))
    settings = _settings(plan, prob, best_scheme, best_profile, health, noise_limit, limits, outside)
    return Design(
        best_scheme,
        res.params,
        plan.template,
        res.history,
        res.stop_reason,
        plan.objective_name,
        presets,
        noise_limit,
        health,
        settings,
        results,
    )


class _Plan(NamedTuple):
    """What :func:`optimize_scheme` validated and built before the optimiser runs (the steps below read it)."""

    template: parametrize.Template
    p0: parametrize.Params
    optimiser: options_mod.Optimiser
    turntable: options_mod.Turntable
    spec: sensor_errors.ImuSpec
    imu_name: str
    site_deg_m: list
    scenarios: list  # (site, latitude deg, IMU scale) per scenario; the site alone is one
    lats: list | None
    scales: list | None
    sway: sway_mod.Sway | None
    window: float
    cfg: kf.RunConfig
    tuning: kf.FilterTuning
    objective_name: str
    of_sigma: Callable
    per_scenario_of_sigma: Callable | None
    source: str
    source_runs: int
    source_seed: int
    robust: str
    level_weight: float
    t_min_s: float
    anytime_mode: str
    on_failure: str
    log: Callable | None
    starts: int
    starts_seed: int
    n_devices: int | None

    @property
    def robust_over(self) -> bool:
        """Whether the design is robust over latitudes or IMU scales (more than the site and the IMU)."""
        return self.lats is not None or self.scales is not None


def _plan(
    *,
    start,
    positions,
    axes,
    objective,
    t_min_s,
    anytime_mode,
    level_weight,
    total_time_s,
    turntable,
    optimiser,
    imu,
    site,
    filter,
    velocity_noise_mps,
    initial_velocity_sigma_mps,
    name,
    on_failure,
    log,
    starts,
    starts_seed,
    execution,
    latitudes_deg,
    robust,
    source,
    source_runs,
    source_seed,
    imu_scales,
    base,
    coarse_window_s,
) -> _Plan:
    """Validate :func:`optimize_scheme`'s options (each error names its keyword and value) and build the design's plan."""
    options_mod.check_turntable(turntable)
    options_mod.check_optimiser(optimiser)
    minimizer.check_on_failure(on_failure)
    n_devices = mc.check_execution(execution).n_devices
    if log is not None and not callable(log):
        raise ValueError(f"log: expected a function of an Iterate or None, got {log!r}")
    if not isinstance(filter, kf.FilterConfig):
        raise ValueError(f"filter: expected a FilterConfig, got {filter!r}")
    if total_time_s is not None:
        total_time_s = validate.positive("total_time_s", total_time_s)
    level_weight = validate.nonnegative("level_weight", level_weight)
    t_min_s = validate.number("t_min_s", t_min_s)
    if not isinstance(name, str) or not name:
        raise ValueError(f"name: expected a non-empty string, got {name!r}")
    if not validate.is_whole(starts) or not 1 <= starts <= MAX_STARTS:
        raise ValueError(f"starts: must be a whole number in 1..{MAX_STARTS}, got {starts!r}")
    starts_seed = validate.seed("starts_seed", starts_seed)
    start_scheme, ax, total_s = _start(start, positions, axes, total_time_s)
    t = parametrize.check_template(parametrize.Template(axes=ax, total_s=total_s, **turntable.template_fields()))
    if start_scheme is not None:
        p0 = parametrize.from_scheme(t, start_scheme)
    elif t.angle_range_rad is None:
        alt = np.pi * (1 - 2 * (np.arange(len(ax)) % 2))  # +180, -180, ... as a start
        p0 = parametrize.Params(jnp.zeros(t.positions), jnp.arctanh(jnp.asarray(alt) / t.max_angle_rad))
    else:  # half the range and back, ... as a start
        p0 = parametrize.Params(jnp.zeros(t.positions), jnp.arctanh(0.5 * (1 - 2 * (jnp.arange(len(ax)) % 2))))
    imu_name = imu if isinstance(imu, str) else "custom"
    spec = imu_files.resolve(imu) if isinstance(imu, str) else imu
    if not isinstance(spec, sensor_errors.ImuSpec):
        raise ValueError(f"imu: expected a preset name, a TOML path or an ImuSpec, got {imu!r}")
    site, site_deg_m = _site(site)
    sites, lats = _latitude_sites(latitudes_deg, site_deg_m)
    validate.one_of("robust", robust, objectives.ROBUST_MODES)
    validate.one_of("source", source, objectives.SOURCES)
    scales = _imu_scales(imu_scales, source)
    source_runs, source_seed = _source_runs(source, source_runs, source_seed)
    sway, lever, window = scheme_runs.base_and_start(base, coarse_window_s)
    cfg = kf.RunConfig(filter=filter, time_s=t.total_s, coarse_window_s=window)
    kf.config.steps(cfg)
    kf.config.coarse_records(cfg)
    objective_name, of_sigma = _objective(objective, cfg.record_hz, t.total_s, t_min_s, anytime_mode, level_weight)
    if window and objective == "anytime":
        raise ValueError(
            f"coarse_window_s: the anytime objective reads its records' times from t = 0, and a coarse start's "
            f"records start after its window ({window:g} s); use objective='final'"
        )
    if source == "true":
        objective_name = f"true-error {objective_name}"
    if source == "per-run":
        objective_name = f"per-run ({source_runs} runs) {objective_name}"
    tuning = kf.make_tuning(
        spec, velocity_noise_mps=velocity_noise_mps, initial_velocity_sigma_mps=initial_velocity_sigma_mps, lever_arm_m=lever
    )
    scenarios = [(x, lat, c) for x, lat in zip(sites or [site], lats or [site_deg_m[0]]) for c in scales or [1.0]]
    per_scenario_of_sigma = None
    if sites or scales:
        per_scenario_of_sigma, of_sigma = of_sigma, objectives.robust_of_sigma(of_sigma, robust)
        over = " and ".join(w for w, on in (("latitudes", sites), ("IMU scales", scales)) if on)
        objective_name = f"{robust} over {over} of {objective_name}"
    return _Plan(
        t,
        p0,
        optimiser,
        turntable,
        spec,
        imu_name,
        site_deg_m,
        scenarios,
        lats,
        scales,
        sway,
        window,
        cfg,
        tuning,
        objective_name,
        of_sigma,
        per_scenario_of_sigma,
        source,
        source_runs,
        source_seed,
        robust,
        level_weight,
        t_min_s,
        anytime_mode,
        on_failure,
        log,
        int(starts),
        starts_seed,
        n_devices,
    )


def _problem(plan: _Plan, sch) -> objectives.Problem:
    """The objective's Problem on scheme ``sch``'s setups (every scenario's).

    With a coarse start, the coarse stage is the one on ``sch``'s window.
    """
    source = (plan.source, plan.source_runs, plan.source_seed)

    def setup_of(truth_spec, x):
        su = scheme_runs.make_scheme_setup(sch, truth_spec, x, plan.tuning, plan.cfg, plan.sway)
        return kf.config.check_start(su, plan.cfg) if plan.sway is not None or plan.window else su

    if plan.robust_over:
        setups = [setup_of(sensor_errors.scaled_constants(plan.spec, c), x) for x, _, c in plan.scenarios]
        return objectives.Problem(plan.template, objectives.stack_setups(setups), plan.cfg, len(plan.scenarios), *source)
    return objectives.Problem(plan.template, setup_of(plan.spec, plan.scenarios[0][0]), plan.cfg, 0, *source)


def _optimise(plan: _Plan, prob: objectives.Problem) -> tuple:
    """The optimiser from ``plan.p0`` (and the drawn starts).

    Returns (the best start's Optimum, one StartResult per start, or () for one start).
    """
    fn = objectives.params_objective(prob, plan.of_sigma)
    t, opt = plan.template, plan.optimiser
    if plan.starts == 1:
        return minimizer.minimize(fn, t, plan.p0, optimiser=opt, log=plan.log, on_failure=plan.on_failure), ()
    distributed.check_same(
        {
            "start": repr(plan.p0),
            "template": repr(t),
            "imu": imu_files.spec_to_dict(plan.spec),
            "site": plan.site_deg_m,
            "run_config": repr(plan.cfg),
            "tuning": repr(plan.tuning),
            "objective": plan.objective_name,
            "level_weight": plan.level_weight,
            "t_min_s": plan.t_min_s,
            "anytime_mode": plan.anytime_mode,
            "method": opt.method,
            "iterations": opt.iterations,
            "learning_rate": opt.learning_rate,
            "tol_arcsec": opt.tol_arcsec,
            "latitudes_deg": plan.lats,
            "imu_scales": plan.scales,
            "source": plan.source,
            **_source_settings(plan),
            "accel_limit_dps2": plan.turntable.accel_limit_dps2,
            "angle_range_deg": plan.turntable.angle_range_deg,
            "robust": plan.robust,
            "starts": plan.starts,
            "starts_seed": plan.starts_seed,
            "devices": plan.n_devices,
        }
    )
    each = _minimize_shared(
        fn,
        t,
        drawn_starts(t, plan.p0, plan.starts, plan.starts_seed),
        plan.log,
        optimiser=opt,
        on_failure=plan.on_failure,
        n_devices=plan.n_devices,
    )
    results = tuple(StartResult(j, r.history[0], r.best, r.stop_reason, len(r.history) - 1) for j, r in enumerate(each))
    return min(each, key=lambda r: r.best.objective_arcsec), results


def _score_presets(plan: _Plan, prob: objectives.Problem) -> tuple:
    """({preset: objective arcsec}, {preset: why it is outside the turntable's limits}) of the presets at the total time.

    Each is scored with the design's objective function; with a coarse start, from its own window's coarse stage.
    """
    presets, outside = {}, {}
    for n in PRESETS:
        try:
            s = scheme_mod.preset(n, plan.template.total_s)
        except ValueError:
            continue
        presets[n] = objectives.scheme_objective(_problem(plan, s) if plan.window else prob, s, plan.of_sigma)
        why = plan.turntable.outside(s)
        if why:
            outside[n] = why
    return presets, outside


def _source_settings(plan: _Plan) -> dict:
    """The per-run objective's runs and seed (no keys for the other sources, whose settings keep theirs)."""
    return {"source_runs": plan.source_runs, "source_seed": plan.source_seed} if plan.source == "per-run" else {}


def _health(plan: _Plan, prob: objectives.Problem, best_profile) -> dict:
    """The filter covariance's health report over the best design's records (the worst scenario's, and run's)."""
    cfg = plan.cfg

    def health_of(su):
        su = su._replace(truth=su.truth._replace(profile=best_profile))
        if plan.source != "per-run":
            return kf.nominal_covariance(su, cfg).health
        return objectives.per_run_results(su, cfg, plan.source_runs, plan.source_seed).health

    if plan.source == "per-run":
        health_of = jax.jit(health_of)
    h = jax.vmap(health_of)(prob.setup) if prob.scenarios else health_of(prob.setup)
    return consistency.health_report(statistics.worst_health(jax.tree.map(lambda a: np.reshape(a, (-1, a.shape[-1])), h)))


def _settings(plan: _Plan, prob, best_scheme, best_profile, health, noise_limit, limits, outside) -> dict:
    """The design's settings, JSON-ready (report.json's ``settings``)."""
    opt, table = plan.optimiser, plan.turntable
    settings = {
        "imu": plan.imu_name,
        "method": opt.method,
        "iterations": opt.iterations,
        "tol_arcsec": opt.tol_arcsec,
        "objective": plan.objective_name,
        "source": plan.source,
        **_source_settings(plan),
        "level_weight": plan.level_weight,
        "t_min_s": plan.t_min_s,
        "anytime_mode": plan.anytime_mode,
        "noise_limit_arcsec": noise_limit,
        "filter_states": kf.state_names(plan.cfg.filter),
        "site_deg_m": plan.site_deg_m,
        "covariance_health": health,
        "starts": plan.starts,
        "starts_seed": plan.starts_seed,
        "turntable": {
            "rate_limit_dps": table.rate_limit_dps,
            "accel_limit_dps2": table.accel_limit_dps2,
            "angle_range_deg": table.angle_range_deg,
        },
        "presets_outside_limits": outside,
    }
    if plan.sway is not None:  # a still base's and a drawn start's settings keep their keys
        settings["base"] = {"sway": sway_mod.to_dict(plan.sway)}
    if plan.window:
        settings["start"] = {
            "mode": "coarse",
            "coarse_method": "inertial",
            "coarse_window_s": plan.window,
            "coarse_covariance": "the start scheme's, held fixed in the design's objective",
            "objective_own_coarse_arcsec": objectives.scheme_objective(_problem(plan, best_scheme), best_scheme, plan.of_sigma),
        }
    if prob.scenarios:
        sig = objectives._sigma_of_profile(prob, best_profile)
        settings.update(
            robust=plan.robust,
            scenarios={
                "latitude_deg": [lat for _, lat, _ in plan.scenarios],
                "imu_scale": [c for _, _, c in plan.scenarios],
                "objective_arcsec": [float(plan.per_scenario_of_sigma(x)) for x in sig],
                "noise_limit_arcsec": limits,
            },
        )
    return settings
