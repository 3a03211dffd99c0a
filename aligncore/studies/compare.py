"""The study a navigation engineer runs first: a Monte Carlo comparison of alignment schemes.

:func:`compare` validates everything, runs each scheme's Monte Carlo (resumable from its
checkpoints when it writes to a folder) and returns a :class:`Study`: its table, figures
and files. The ``aligncore compare`` command is argument parsing plus one call of it.
"""

import json
from pathlib import Path
from typing import Callable, NamedTuple

from .. import filter as kf
from .._base import validate
from ..io import checkpoints, imu_files, output_sets, scheme_files
from ..physics import earth, sensor_errors, signals
from ..physics import scheme as scheme_mod
from ..physics import sway as sway_mod
from . import distributed, outputs, plots
from . import montecarlo as mc
from .scheme_runs import StudyResult, base_and_start, format_table, make_scheme_setup, run_scheme
from .statistics import BlockPartial

DEFAULT_SCHEMES = ("two-position", "rotation", "three-position")


class StudyProgress(NamedTuple):
    """Where a comparison stands, reported once as a scheme starts (done = 0) and after every chunk.

    Scheme ``scheme_index`` of ``n_schemes`` (name ``scheme``): ``done`` of ``total`` runs to
    compute for it after ``elapsed_s`` s (``resumed`` more were read from checkpoints).
    """

    scheme: str
    scheme_index: int
    n_schemes: int
    resumed: int
    done: int
    total: int
    elapsed_s: float

    @property
    def runs_per_s(self) -> float:
        """Runs of this scheme computed per second so far (NaN before any time has passed)."""
        return mc.Progress(self.done, self.total, self.elapsed_s).runs_per_s

    @property
    def remaining_s(self) -> float:
        """Estimated time to finish this scheme's remaining runs, s (NaN before the first run is done)."""
        return mc.Progress(self.done, self.total, self.elapsed_s).remaining_s


class StudyPlan(NamedTuple):
    """What a study runs, validated (:func:`compare` builds it; :func:`_run` runs it).

    Attributes:
        schemes: the schemes (Scheme,), each run ``runs`` times.
        spec: the truth IMU (:class:`~aligncore.physics.sensor_errors.ImuSpec`).
        site: the site (:class:`~aligncore.physics.earth.Site`).
        tuning: the filter's tuning (:class:`~aligncore.filter.FilterTuning`).
        cfg: the runs' settings (:class:`~aligncore.filter.RunConfig`; its ``filter`` is the study's).
        runs: the study's runs per scheme.
        seed: the Monte Carlo's seed.
        run_range: the ``(start, stop)`` the user gave, or None.
        start: the first run id this process computes.
        stop: one past the last.
        execution: chunking and devices (never changes a result).
        settings: summary.json's ``settings``.
        sway: the base's sway, or None (a still base).
    """

    schemes: tuple
    spec: sensor_errors.ImuSpec
    site: earth.Site
    tuning: kf.FilterTuning
    cfg: kf.RunConfig
    runs: int
    seed: int
    run_range: tuple | None
    start: int
    stop: int
    execution: mc.Execution
    settings: dict
    sway: sway_mod.Sway | None


class Study(NamedTuple):
    """A finished comparison (:func:`compare`).

    Attributes:
        results: one :class:`~aligncore.studies.scheme_runs.StudyResult` per scheme, in order.
        settings: the study's settings, JSON-ready (IMU, site, filter, rates, runs, seed).
        filter: the filter's structure.
        files: the files :func:`compare` wrote into its ``out`` folder (none without one).
    """

    results: tuple
    settings: dict
    filter: kf.FilterConfig
    files: tuple = ()

    def table(self) -> str:
        """The Table-2-like text table: final sigmas with 95 % intervals, filter consistency."""
        return format_table(self.results)

    def plot(self, out_dir) -> list:
        """Write the paper's figures 8-13 as PNG files into ``out_dir``; returns their names."""
        out = outputs.check_out_dir(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        return plots.comparison_figures(out, [r.scheme for r in self.results], [r.summary for r in self.results], self.filter)

    def save(self, out_dir, *, figures: bool = True) -> list:
        """Write summary.json, curves.npz (and the figures) into ``out_dir`` as one set; returns the names.

        Under the folder's lock, with ``manifest.json`` last (:mod:`aligncore.io.output_sets`).
        """
        out = outputs.check_out_dir(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        with output_sets.locked(out, wait_s=outputs.SAVE_WAIT_S):
            return outputs.write_outputs(out, self.results, self.settings, self.filter, figures=figures)

    def result(self, name: str) -> StudyResult:
        """The result of the scheme called ``name``."""
        for r in self.results:
            if r.scheme.name == name:
                return r
        raise KeyError(f"scheme: no scheme {name!r} in this study (have {', '.join(r.scheme.name for r in self.results)})")


def _schemes(schemes, time_s, rate_limit_dps):
    if isinstance(schemes, (str, scheme_mod.Scheme)):
        schemes = [schemes]
    out = []
    for s in schemes:
        if isinstance(s, str):
            s = scheme_files.resolve(s.strip(), time_s)
        elif not isinstance(s, scheme_mod.Scheme):
            raise ValueError(f"schemes: expected preset names, TOML paths or Scheme objects, got {s!r}")
        elif time_s is not None and abs(scheme_mod.total_time_s(s) - time_s) > 1e-6 * time_s:
            raise ValueError(f"time_s: scheme {s.name!r} lasts {scheme_mod.total_time_s(s):g} s, not {time_s:g} s")
        out.append(scheme_mod.check_rate_limit(s, rate_limit_dps))
    if not out:
        raise ValueError("schemes: expected at least one scheme")
    seen = {}
    for s in out:
        if s.name in seen:
            same = scheme_files.to_dict(seen[s.name]) == scheme_files.to_dict(s)
            raise ValueError(
                f"schemes: {s.name!r} is listed twice"
                if same
                else f"schemes: two different schemes are both named {s.name!r}; results are kept by name, "
                "so rename one (the TOML key 'name', or the file)"
            )
        seen[s.name] = s
    totals = sorted(scheme_mod.total_time_s(s) for s in out)
    if totals[-1] - totals[0] > 1e-6 * totals[-1]:
        raise ValueError(f"schemes: all schemes must last the same time, got {totals} s")
    return out, totals[-1]


def compare(
    schemes=DEFAULT_SCHEMES,
    *,
    imu="paper",
    runs: int = 500,
    time_s: float | None = None,
    seed: int = 0,
    fs_hz: float = signals.DEFAULT_RATE_HZ,
    site: earth.Site | tuple | None = None,
    filter: kf.FilterConfig = kf.THIRTEEN_STATE,
    velocity_noise_mps: float = kf.DEFAULT_VELOCITY_NOISE_MPS,
    initial_velocity_sigma_mps: float = kf.DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
    rate_limit_dps: float = scheme_mod.DEFAULT_RATE_LIMIT_DPS,
    noise: str = kf.RunConfig().noise,
    run_range: tuple | None = None,
    execution: mc.Execution = mc.Execution(),
    out=None,
    resume: bool = False,
    figures: bool = True,
    progress: Callable[[StudyProgress], None] | None = None,
    base=None,
    coarse_window_s: float | None = None,
    consider: bool = True,
    measurement_noise: bool = True,
) -> Study:
    """Monte Carlo comparison of alignment schemes with one IMU, site and filter.

    Args:
        schemes: preset names, scheme TOML paths or :class:`~aligncore.physics.scheme.Scheme`
            objects, all of one length.
        imu: the IMU (preset name, TOML path or ImuSpec); the truth draws from it and the filter
            believes it.
        runs: Monte Carlo runs per scheme.
        time_s: alignment time, s: presets are scaled to it, files and objects must last it
            (default: the schemes' own, presets 600 s).
        seed: the study's seed (run i: ``fold_in(PRNGKey(seed), i)``, the same in every scheme).
        fs_hz: IMU sample rate, Hz.
        site: the site: an earth.Site or (latitude deg, longitude deg, height m) (default
            :func:`aligncore.physics.earth.site`, the paper's).
        filter: the filter's structure (its ``covariance`` mode included).
        velocity_noise_mps: velocity measurement sigma per update, m/s.
        initial_velocity_sigma_mps: P0 of the velocity error, m/s.
        rate_limit_dps: turntable peak rate limit, deg/s; faster turns are refused.
        noise: how the truth draws its sensor noise, ``"per-step"`` or ``"per-sample"``
            (:class:`~aligncore.filter.RunConfig`; the same law at every filter step).
        run_range: ``(start, stop)``: only these run ids, for a study split over processes.
        execution: chunking and devices (never changes a result).
        out: folder to write summary.json, curves.npz and figures into; finished blocks are
            checkpointed in ``out/.partial`` as they complete. In a study of several processes
            (:func:`aligncore.studies.distributed.initialize`) only process 0 writes (and
            resumes from its checkpoints); every process returns the same Study.
        resume: continue an interrupted study from the checkpoints in ``out/.partial``.
        figures: with ``out``, also write the figures.
        progress: called with a :class:`StudyProgress` as each scheme starts and after each chunk.
        base: the base: None (default) a still one, or one that sways: a base TOML path
            (:mod:`aligncore.io.base_files`) or a :class:`~aligncore.physics.sway.Sway`. Its lever
            arm is also the filter's (the zero-velocity measurement refers to the rotation
            centre), which needs ``filter.specific_force="measured"``; the shared nominal
            covariance follows the nominal swaying attitude.
        coarse_window_s: None (default): the drawn start (the fine filter starts at t = 0 from the
            paper's start error). A window, s: a coarse start: each run's first ``coarse_window_s``
            s of samples go through the inertial-frame coarse stage, and the fine filter starts at
            the window's end from its answer, with the coarse covariance as P0
            (:attr:`aligncore.filter.RunConfig.coarse_window_s`). ``time_s`` is then the whole
            alignment, window included, and the records start after the window.
        consider: every sigma, NEES and NIS from the Schmidt consider covariance of every error
            term of the IMU model (:attr:`aligncore.filter.FilterConfig.consider`; default True): the terms this filter
            does not estimate (misalignments, x/y scale factors, Markov drift) are then covered,
            and the estimate is unchanged. False: the filter's own covariance, which believes
            0.2" in level where the paper's IMU leaves 2".
        measurement_noise: each run's velocity measurement carries white noise of the filter's
            R (``RunConfig.measurement_noise``; default True: the still base's disturbance that
            R describes, so that the NIS is in its band). False: measured exactly.

    Returns:
        The :class:`Study`. Everything is validated before the first run and before ``out`` is
        touched; an interrupted study (KeyboardInterrupt) leaves its checkpoints in place.

    Example:
        >>> import aligncore as ac
        >>> ac.enable_x64()
        >>> study = ac.compare(["two-position"], runs=8, time_s=60.0, imu="ideal")
        >>> study.result("two-position").summary.count
        8
    """
    out_dir = None if out is None else outputs.check_out_dir(out)
    start, stop = mc.check_range(runs, *(run_range or (None, None)))
    runs = int(runs)
    seed = validate.seed("seed", seed)
    if time_s is not None:
        time_s = validate.positive("time_s", time_s)  # NaN never passes, whether or not it applies
    if resume and out_dir is None:
        raise ValueError("resume: needs the folder of the interrupted study (out)")
    if not isinstance(filter, kf.FilterConfig):
        raise ValueError(f"filter: expected a FilterConfig, got {filter!r}")
    for name, value in (("consider", consider), ("measurement_noise", measurement_noise)):
        if not isinstance(value, bool):
            raise ValueError(f"{name}: expected True or False, got {value!r}")
    if filter.consider and not consider:
        raise ValueError("consider: False, but filter.consider is True; give one of them")
    filter = filter._replace(consider=consider)
    mc.check_execution(execution)
    sch, total_s = _schemes(schemes, time_s, rate_limit_dps)
    imu_name = imu if isinstance(imu, str) else "custom"
    spec = imu_files.resolve(imu) if isinstance(imu, str) else imu
    if not isinstance(spec, sensor_errors.ImuSpec):
        raise ValueError(f"imu: expected a preset name, a TOML path or an ImuSpec, got {imu!r}")
    site = earth.check_alignment_latitude(earth.as_site(site))
    sway, lever, window = base_and_start(base, coarse_window_s)
    tuning = kf.make_tuning(
        spec, velocity_noise_mps=velocity_noise_mps, initial_velocity_sigma_mps=initial_velocity_sigma_mps, lever_arm_m=lever
    )
    cfg = kf.RunConfig(
        filter=filter, time_s=total_s, fs_hz=fs_hz, noise=noise, coarse_window_s=window, measurement_noise=measurement_noise
    )
    kf.config.steps(cfg)
    kf.config.coarse_records(cfg)
    for s in sch:
        scheme_mod.check_sampling(s, cfg.fs_hz)
    kf.config.check_start(make_scheme_setup(sch[0], spec, site, tuning, cfg, sway), cfg)
    # devices: of the whole study, so that processes x devices each give the summary of one process with them all
    settings = outputs.settings_dict(
        spec, site, tuning, cfg, runs, seed, execution.chunk_size, execution.n_devices * distributed.process_count(), imu_name
    )
    if sway is not None:  # a still base's settings keep their keys
        settings["base"] = {"sway": sway_mod.to_dict(sway)}
    if window:  # so do the drawn start's
        settings["start"] = {"mode": "coarse", "coarse_method": "inertial", "coarse_window_s": window}

    study_plan = StudyPlan(tuple(sch), spec, site, tuning, cfg, runs, seed, run_range, start, stop, execution, settings, sway)

    def run(root=None):
        return _run(study_plan, progress, root)

    plan = {k: v for k, v in settings.items() if k not in ("chunk_size", "devices")}
    plan.update(schemes=[scheme_files.to_dict(s) for s in sch], run_range=[run_range and start, run_range and stop])
    distributed.check_same({**json.loads(json.dumps(plan)), "devices": execution.n_devices, "resume": resume})
    if out_dir is None or not distributed.is_writer():
        return run()
    out_dir.mkdir(parents=True, exist_ok=True)
    with output_sets.locked(out_dir):
        root = checkpoints.start(out_dir, json.loads(json.dumps(plan)), resume)
        study = run(root)
        study = study._replace(files=tuple(outputs.write_outputs(out_dir, study.results, settings, filter, figures=figures)))
        checkpoints.finish(root)
    return study


def _run(plan: StudyPlan, progress=None, root=None):
    """Every scheme's Monte Carlo of ``plan`` (resuming and checkpointing its blocks in ``root``), as a Study."""
    sch = plan.schemes
    results = []
    for i, s in enumerate(sch):
        done = _resumed_blocks(root, i) if root is not None else {}
        resumed = sum(p.count for p in done.values())
        report = None
        if progress is not None:
            todo = plan.stop - plan.start - resumed

            def report(p, name=s.name, i=i, resumed=resumed):
                progress(StudyProgress(name, i, len(sch), resumed, p.done, p.total, p.elapsed_s))

            report(mc.Progress(0, todo, 0.0))
        results.append(
            run_scheme(
                s,
                plan.spec,
                plan.site,
                plan.tuning,
                plan.cfg,
                plan.runs,
                seed=plan.seed,
                run_range=plan.run_range,
                execution=plan.execution,
                progress=report,
                on_block=None if root is None else _saver(root, i),
                done_blocks=done,
                sway=plan.sway,
            )
        )
    return Study(tuple(results), plan.settings, plan.cfg.filter)


def _resumed_blocks(root, i) -> dict:
    """Scheme i's finished blocks in the checkpoint folder ``root``; ValueError naming a bad file."""
    out = {}
    for b, arrays in checkpoints.load(root, i).items():
        try:
            out[b] = BlockPartial.from_npz(arrays)
        except (KeyError, ValueError, TypeError) as e:
            raise ValueError(
                f"resume: checkpoint {str(root / str(i) / f'block_{b}.npz')!r} does not hold a block of this study "
                f"({type(e).__name__}: {e}); delete that file to recompute it"
            ) from None
    return out


def _saver(root, i):
    save = checkpoints.saver(root, i)
    return lambda block_id, partial: save(block_id, partial.to_npz())


def checkpoint_folder(out) -> Path:
    """Where :func:`compare` keeps the finished blocks of a study writing to ``out``."""
    return Path(out) / checkpoints.PARTIAL
