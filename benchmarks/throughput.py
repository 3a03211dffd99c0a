"""Monte Carlo throughput: run-steps/s, compile time and peak RSS, against a NumPy loop.

A run-step is one 100 Hz IMU step of one run: nonlinear strapdown truth, `paper` errors,
the 13-state filter. Each configuration runs in its own process (so peak RSS is its own)
and prints one JSON line; the parent prints the table. Usage::

    python benchmarks/throughput.py            # the full matrix (about 15 min on 2 cores)
    python benchmarks/throughput.py --quick    # N = 1000 only
    python benchmarks/throughput.py --profile  # where the time goes
    python benchmarks/throughput.py --cli      # also 10,000 x 600 s through `aligncore compare` with its defaults
    python benchmarks/throughput.py --cli-computed   # only that, with --covariance computed, beside the NumPy loop
    python benchmarks/throughput.py --per-run [--runs N --seconds T --devices 1 2]
        # the per-run covariance mode against the shared one and the NumPy loop, for both model
        # rates (FilterConfig.model_rate), on 1 and 2 devices, in this one run; writes its table
        # to docs/per_run_covariance.md
    python benchmarks/throughput.py --step-profile   # where a per-run step goes (a section of that page)
    python benchmarks/throughput.py --boundaries     # the per-run program with and without kalman.materialize (a section)
    python benchmarks/throughput.py --model-rate-accuracy   # final sigma of model_rate="step" against "sample" (a section)

Rows run in the default per-step noise mode unless NOISE says per-sample.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time

from aligncore.studies import statistics

HERE = os.path.dirname(os.path.abspath(__file__))


def _compare(runs, seconds, cache, out, covariance=None):
    """(wall s, peak RSS MB) of `aligncore compare --schemes three-position` in a new process with the cache folder ``cache``.

    The RSS is the largest of this process's children so far (``RUSAGE_CHILDREN``): that command's own only
    in the first call, which is why :func:`cli_row` reads it there alone.
    """
    env = dict(os.environ, ALIGNCORE_CACHE_DIR=cache)
    cmd = [
        sys.executable,
        "-c",
        "from aligncore.cli import console; console()",
        "compare",
        "--schemes",
        "three-position",
        "--runs",
        str(runs),
        "--time",
        f"{seconds:g}",
        "--out",
        out,
        "--no-figures",
    ] + (["--covariance", covariance] if covariance else [])
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if r.returncode:
        raise RuntimeError(r.stderr[-2000:])
    return wall, max(before, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024.0


def cli_row(runs=10_000, seconds=600.0, covariance=None):
    """Wall time of `aligncore compare --schemes three-position --runs N` with every other default,
    in a new process with an empty compilation cache (so the compile is included), and its peak RSS;
    then the compile a cached second process saves: a 64-run compare with an empty and then a warm cache.
    ``covariance``: the ``--covariance`` option (None: the CLI's default, shared)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        wall, rss = _compare(runs, seconds, os.path.join(d, "cache"), os.path.join(d, "out"), covariance)
        small = os.path.join(d, "small")
        cold, _ = _compare(64, seconds, small, os.path.join(d, "o1"), covariance)
        warm, _ = _compare(64, seconds, small, os.path.join(d, "o2"), covariance)
    return {
        "runs": runs,
        "alignment_s": seconds,
        "wall_s": wall,
        "run_steps_per_s": runs * seconds * 100 / wall,
        "peak_rss_mb": rss,
        "small_cold_wall_s": cold,
        "small_warm_wall_s": warm,
    }


def one(n_runs, mode, devices, seconds, chunk, model_rate="step"):
    import jax

    jax.config.update("jax_enable_x64", True)
    if devices > 1:
        jax.config.update("jax_num_cpu_devices", devices)
    from aligncore import filter as kf
    from aligncore.physics import scheme
    from aligncore.physics import sensor_errors as se
    from aligncore.studies import montecarlo as mc

    setup = kf.make_setup(scheme.preset("three-position", seconds), se.preset("paper"))
    cfg = kf.RunConfig(
        filter=kf.FilterConfig(covariance=mode, model_rate=model_rate),
        time_s=float(seconds),
        noise=os.environ.get("NOISE", "per-step"),
    )
    t0 = time.perf_counter()
    mc.simulate(setup, cfg, min(chunk, n_runs), seed=1, execution=mc.Execution(chunk, devices))
    t_warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    stats = mc.simulate(setup, cfg, n_runs, seed=0, execution=mc.Execution(chunk, devices))
    t_run = time.perf_counter() - t0
    steps = n_runs * cfg.n_samples
    compile_s = max(0.0, t_warm - t_run * min(chunk, n_runs) / n_runs)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(
        json.dumps(
            {
                "runs": n_runs,
                "covariance": mode,
                "model_rate": model_rate,
                "devices": devices,
                "alignment_s": seconds,
                "run_s": t_run,
                "compile_s": compile_s,
                "run_steps_per_s": steps / t_run,
                "peak_rss_mb": rss,
                "final_yaw_sigma_arcsec": float(statistics.sigma_ci(stats.final["euler"])[0][2] * 206264.80624709636),
            }
        )
    )


def numpy_baseline(seconds=20.0):
    """Run-steps/s of the NumPy loop, and its agreement with aligncore on identical increments."""
    import math

    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    sys.path.insert(0, HERE)
    import numpy_baseline as nb

    from aligncore import filter as kf
    from aligncore import units
    from aligncore.physics import earth, frames, scheme
    from aligncore.physics import sensor_errors as se

    site = earth.site()
    g = float(earth.gravity(site.lat_rad, site.height_m))
    sch = scheme.preset("three-position")
    prof = nb.Profile(
        [
            (None, 0, s.duration_s, 0)
            if isinstance(s, scheme.Dwell)
            else ("xyz".index(s.axis), s.angle_rad, s.duration_s, s.ramp_s)
            for s in sch.segments
        ]
    )
    spec = se.preset("paper")
    n = int(seconds * 100)
    rng = np.random.default_rng(0)
    errs = {
        "gb": rng.normal(0, 9.7e-9, 3),
        "gsf": rng.normal(0, 3e-5, 3),
        "gmis": np.zeros((3, 3)),
        "ab": rng.normal(0, 1.96e-4, 3),
        "asf": rng.normal(0, 3e-5, 3),
        "amis": np.zeros((3, 3)),
        "markov0": np.zeros(3),
    }
    sig = {
        "arw": float(spec.gyro_arw_radpsrs[0]),
        "vrw": float(spec.accel_vrw_mpsrs[0]),
        "mphi": math.exp(-0.01 / 3000.0),
        "mdrive": 0.0,
    }
    p0 = np.array(
        [math.radians(0.5), math.radians(0.5), math.radians(1.0), 0.1, 0.1, 0.1] + [9.696e-9] * 3 + [1.96e-4] * 3 + [3e-5]
    )
    phi0 = np.radians([0.5, 0.5, 1.0])
    t0 = time.perf_counter()
    nb.run(prof, n, 100.0, site.lat_rad, site.height_m, g, errs, sig, p0, 1e-4, phi0, rng)
    t_np = time.perf_counter() - t0
    # agreement on identical increments (60 s), against aligncore's log path
    setup = kf.make_setup(scheme.preset("static", 60.0), spec, phi0_rad=jax.numpy.asarray(phi0))
    cfg = kf.RunConfig(time_s=60.0, filter=kf.FilterConfig(covariance="computed"), noise="per-sample")
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(0), cfg)
    c_np = nb.run(
        prof,
        6000,
        100.0,
        site.lat_rad,
        site.height_m,
        g,
        errs,
        sig,
        p0,
        1e-4,
        phi0,
        rng,
        measured=(np.asarray(dth), np.asarray(dv)),
    )
    res = kf.align_increments(
        dth, dv, frames.apply_attitude_error(jax.numpy.eye(3), jax.numpy.asarray(phi0)), site, setup.tuning, cfg
    )
    diff = units.rad_to_arcsec(np.max(np.abs(np.asarray(frames.attitude_error(np.asarray(res.c_n_p[-1]), c_np)))))
    print(json.dumps({"numpy_run_steps_per_s": n / t_np, "numpy_vs_aligncore_max_arcsec": float(diff)}))


def profile(n_runs=800, seconds=600.0):
    """Where the time goes (nominal mode, 1 device): whole runs, runs with the noise draws
    replaced by zeros, and the noise draws alone."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from aligncore import filter as kf
    from aligncore.physics import scheme
    from aligncore.physics import sensor_errors as se
    from aligncore.studies import montecarlo as mc

    setup = kf.make_setup(scheme.preset("three-position", seconds), se.preset("paper"))
    cfg = kf.RunConfig(time_s=float(seconds), noise=os.environ.get("NOISE", "per-step"))
    cov = kf.nominal_covariance(setup, cfg)
    ids = np.arange(n_runs)

    def timed(fn):
        fn()
        t0 = time.perf_counter()
        fn()
        return time.perf_counter() - t0

    full = timed(lambda: mc.run_chunk(setup, cfg, cov, 0, ids))
    real_block, real_step = se.noise_block, se.step_noise_block
    se.noise_block = lambda key, b, n, dtype=None: jnp.zeros((n, se.NOISE_DIM), dtype or jnp.float64)
    se.step_noise_block = lambda key, b, n, dtype=None: jnp.zeros((n, se.STEP_NOISE_DIM), dtype or jnp.float64)
    mc._COMPILED.clear()
    try:
        no_noise = timed(lambda: mc.run_chunk(setup, cfg, cov, 0, ids))
    finally:
        se.noise_block, se.step_noise_block = real_block, real_step
        mc._COMPILED.clear()
    per_step = cfg.noise == "per-step"
    m, n_rec = (10, se.STEP_NOISE_DIM) if per_step else (100, se.NOISE_DIM), cfg.n_samples // 100
    block = se.step_noise_block if per_step else se.noise_block

    @jax.jit
    def draws(keys):
        def one(k):
            return jax.lax.scan(lambda c, b: (c + jnp.sum(block(k, b, m[0])), None), 0.0, jnp.arange(n_rec))[0]

        return jax.vmap(one)(keys)

    keys = jax.vmap(lambda i: mc.run_key(0, i))(jnp.asarray(ids, dtype=jnp.uint32))
    rng = timed(lambda: draws(keys).block_until_ready())
    steps = n_runs * cfg.n_samples
    print(
        json.dumps(
            {
                "runs": n_runs,
                "full_s": full,
                "without_noise_draws_s": no_noise,
                "noise_draws_alone_s": rng,
                "full_run_steps_per_s": steps / full,
                "without_noise_run_steps_per_s": steps / no_noise,
                "noise": cfg.noise,
                "normals_per_s": len(ids) * n_rec * m[0] * m[1] / rng,
            }
        )
    )


PER_RUN_DOC = os.path.join(os.path.dirname(HERE), "docs", "per_run_covariance.md")


def _replace_section(doc: str, heading: str, text: str) -> None:
    """Write ``text`` (starting with ``heading``) into ``doc`` in place of its section ``heading``
    (to the next ``## ``), or at its end."""
    body = open(doc).read() if os.path.exists(doc) else ""
    if heading in body:
        before, after = body.split(heading, 1)
        rest = after.split("\n## ", 1)
        after = "\n## " + rest[1] if len(rest) > 1 else ""
    else:
        before, after = body, ""
    with open(doc, "w") as f:
        f.write(before.rstrip("\n") + "\n\n" + text.rstrip("\n") + "\n" + after)


def per_run_table(runs: int, seconds: float, doc: str | None = PER_RUN_DOC, devices=(1, 2)) -> list:
    """The per-run covariance mode against the shared mode and the NumPy loop, both model rates,
    on ``devices``, measured in this run.

    Each row runs in its own process (``--one``; 2 devices: two emulated CPU devices), chunks of
    up to 512 runs per device. Prints the table with its ratios (per-run / shared at the same model
    rate and device count) and writes it into ``doc`` (the page's head; its ``## `` sections stay).
    """
    import datetime
    import platform

    base = _numpy_row()
    rows = {}
    for rate in ("step", "sample"):
        for mode in ("nominal", "computed"):
            for dev in devices:
                r = subprocess.run(
                    [sys.executable, __file__, "--one", str(runs), mode, str(dev), f"{seconds:g}", "1024", rate],
                    capture_output=True,
                    text=True,
                )
                if r.returncode:
                    raise RuntimeError(r.stderr[-2000:])
                rows[rate, mode, dev] = json.loads(r.stdout.strip().splitlines()[-1])
                print(json.dumps(rows[rate, mode, dev]), file=sys.stderr, flush=True)
    np_rate = base["numpy_run_steps_per_s"]
    lines = [
        "| model rate | covariance | devices | x NumPy | per-run / shared | x shared default | x 1 device | "
        "compile s | run s | peak RSS MB |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for (rate, mode, dev), r in rows.items():
        rate_s = r["run_steps_per_s"]
        vs_shared = rate_s / rows[rate, "nominal", dev]["run_steps_per_s"]
        vs_default = rate_s / rows["step", "nominal", dev]["run_steps_per_s"]
        scaling = rate_s / rows[rate, mode, devices[0]]["run_steps_per_s"]
        name = "shared (nominal)" if mode == "nominal" else "per-run (computed)"
        lines.append(
            f"| {rate} | {name} | {dev} | "
            f"{rate_s / np_rate:.0f} | {vs_shared:.2f} | "
            f"{vs_default:.2f} | {scaling:.2f} | {r['compile_s']:.1f} | {r['run_s']:.1f} | {r['peak_rss_mb']:.0f} |"
        )
    head = (
        f"{runs:,} three-position runs x {seconds:g} s, paper IMU, 13-state filter, 10 Hz updates, per-step noise. "
        "A run-step is one 100 Hz IMU sample of one run; x NumPy: against the NumPy loop (one run, per-run covariance, "
        "per-sample model) in the same run; per-run / shared: against the shared mode at the same model rate and device "
        "count; x shared default: against the shared mode with the default model rate (step)."
    )
    print(head)
    print("\n".join(lines))
    if doc is not None:
        dev_opt = "" if tuple(devices) == (1, 2) else " --devices " + " ".join(map(str, devices))
        cmd = f"python benchmarks/throughput.py --per-run --runs {runs} --seconds {seconds:g}{dev_opt}"
        body = open(doc).read() if os.path.exists(doc) else ""
        kept = body[body.index("\n## ") :] if "\n## " in body else ""  # the page's sections stay
        with open(doc, "w") as f:
            f.write(
                "# Per-run covariance throughput\n\n"
                "The per-run covariance mode (`--covariance computed`) propagates every run's own P. Its Kalman step\n"
                "is written out (`aligncore.filter.kalman`'s fused form: only the 6 rows of Phi that F moves, the predict\n"
                "assembled by blocks, H's selections read as slices, the 3 x 3 innovation covariance's Cholesky unrolled,\n"
                "the Joseph form as B - (B H^T - K R) K^T, the health check an LDL^T pivot test), so a run holds no\n"
                "LAPACK call and a chunk of runs can neither deadlock XLA:CPU nor needs a cap of its own: it runs in the\n"
                "shared mode's chunks (512 runs per CPU device). Its products are written once at a conditional\n"
                "(`kalman.materialize`), because XLA:CPU would otherwise recompute each in every consumer (the section\n"
                "on where a step goes). On several devices each device runs the one-device program on its part of a\n"
                "chunk (`montecarlo.dispatch_chunk`), so run i is the same bits for any device count in both modes.\n\n"
                'The default `FilterConfig(model_rate="step")` forms the error model once per filter step (summed\n'
                'increments, mid-step attitude, `kalman.whole_step`), in both modes; `"sample"` forms it at every IMU\n'
                "sample, the reference (and the default until 2026-12-24). What the choice changes in the sigmas: the\n"
                "section below the table.\n\n"
                "Gradients flow through the per-run mode too: `optimize.per_run_sigma` is the RMS of N runs' own\n"
                'sigma, and `optimize_scheme(..., source="per-run")` designs on it, with `kf.run(..., checkpoint=True)`\n'
                "keeping the reverse pass to one carry per record and run\n"
                "([Scheme design](design.md#designing-on-the-per-run-filter) measures time, memory and the agreement\n"
                "with central differences).\n\n"
                f"Measured {datetime.date.today().isoformat()} on {platform.machine()}, {os.cpu_count()} cores "
                f"(a machine shared with other jobs: only the ratios within one run count), regenerated by\n\n"
                f"    {cmd}\n\n{head}\n\n" + "\n".join(lines) + "\n" + kept
            )
    return [rows, base]


BOUNDARY_SECTION = "## What the boundaries buy"


def boundaries(runs=512, seconds=60.0, repeats=5, doc: str | None = PER_RUN_DOC):
    """The per-run chunk program with and without ``kalman.materialize``'s conditionals, timed interleaved in one process.

    Both model rates; the shared program of the same runs beside them. Each program is compiled
    once, then each is run ``repeats`` times in turn and its best time is kept, so that the
    machine's drift falls on all of them alike. Writes ``BOUNDARY_SECTION`` of ``doc``.
    """
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    from aligncore import filter as kf
    from aligncore.physics import scheme
    from aligncore.physics import sensor_errors as se
    from aligncore.studies import montecarlo as mc

    setup = kf.make_setup(scheme.preset("three-position", seconds), se.preset("paper"))
    ids = jnp.arange(runs, dtype=jnp.uint32)
    kept = kf.kalman.materialize

    def program(cfg, cov=None):
        f = jax.jit(lambda st, cv, i: jax.vmap(lambda r: mc._per_run(st, cfg, cv, mc.run_key(0, r)))(i))
        jax.block_until_ready(f(setup, cov, ids))  # traced (and compiled) now, with materialize as it is now
        return lambda: f(setup, cov, ids)

    progs = {}
    for rate in ("sample", "step"):
        cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed", model_rate=rate), time_s=seconds)
        for name, mat in (("without", lambda x, boundary: x), ("with", kept)):
            kf.kalman.materialize = mat
            progs[rate, name] = program(cfg)
        kf.kalman.materialize = kept
    ncfg = kf.RunConfig(filter=kf.FilterConfig(model_rate="sample"), time_s=seconds)
    progs["sample", "shared"] = program(ncfg, kf.nominal_covariance(setup, ncfg))
    best = dict.fromkeys(progs, float("inf"))
    for _ in range(repeats):
        for k, f in progs.items():
            t0 = time.perf_counter()
            jax.block_until_ready(f())
            best[k] = min(best[k], time.perf_counter() - t0)
    shared = best["sample", "shared"]
    lines = [
        BOUNDARY_SECTION,
        "",
        f"The per-run chunk program ({runs} three-position runs x {seconds:g} s, 13-state filter, 10 Hz updates) with",
        "the conditionals of `kalman.materialize` and without them (`materialize` replaced by the identity before",
        f"tracing), best of {repeats} interleaved runs in one process; the shared program of the same runs beside them.",
        "Measured by `python benchmarks/throughput.py --boundaries`:",
        "",
        "| model rate | per-run, without s | per-run, with s | with / without speed | shared s | per-run with / shared speed |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for rate in ("sample", "step"):
        w, wo = best[rate, "with"], best[rate, "without"]
        lines.append(f"| {rate} | {wo:.3f} | {w:.3f} | {wo / w:.2f} | {shared:.3f} | {shared / w:.2f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if doc is not None and os.path.exists(doc):
        _replace_section(doc, BOUNDARY_SECTION, text)


ACCURACY_SECTION = "## The step model against the sample model"


def model_rate_accuracy(seconds=600.0, doc: str | None = PER_RUN_DOC):
    """Final filter sigma of ``model_rate="step"`` against ``"sample"``, per-run and shared, on the scheme presets (one run each).

    Paper IMU, 13-state filter, 10 Hz updates, key 0; the relative difference of the final sigma of
    pitch, roll and azimuth (E, N, U), and the per-run mode against the shared one at each model rate.
    Writes the table as the section ``ACCURACY_SECTION`` of ``doc``.
    """
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from aligncore import filter as kf
    from aligncore import units
    from aligncore.physics import scheme
    from aligncore.physics import sensor_errors as se

    lines = [
        ACCURACY_SECTION,
        "",
        f"Final filter sigma (E, N, U attitude) after {seconds:g} s, paper IMU, 13-state filter, 10 Hz updates, one run (key 0) "
        "per scheme, regenerated by `python benchmarks/throughput.py --model-rate-accuracy`. step - sample: the "
        'relative change that model_rate="step" makes in each mode; per-run - shared: at the same model rate '
        "(the per-run F reads the run's own attitude, 0.5-1 deg off the truth at the start, and its noisy "
        "increments: the modes differ by 1e-5 on the turning schemes and 1e-2 in level on the static one, "
        "whose level sigma is the accelerometer bias mapped through that attitude; fed the nominal signals they "
        "agree to 5e-10, tests/filter/test_model_rate.py).",
        "",
        "| scheme | sample sigma E, N, U (arcsec, per-run) | step - sample, per-run (arcsec) | step - sample, per-run (rel.) | "
        "step - sample, shared (rel.) | per-run - shared, sample (rel.) | per-run - shared, step (rel.) |",
        "|---|---|---|---|---|---|---|",
    ]
    fmt = lambda a: ", ".join(f"{x:+.1e}" for x in a)  # noqa: E731
    worst = 0.0
    for name in ("static", "two-position", "three-position", "rotation"):
        setup = kf.make_setup(scheme.preset(name, seconds), se.preset("paper"))
        s = {}
        for cov in ("computed", "nominal"):
            for rate in ("sample", "step"):
                cfg = kf.RunConfig(filter=kf.FilterConfig(covariance=cov, model_rate=rate), time_s=float(seconds))
                s[cov, rate] = units.rad_to_arcsec(np.asarray(kf.align(setup, jax.random.PRNGKey(0), cfg).sigma[-1, :3]))
        d = {cov: (s[cov, "step"] - s[cov, "sample"]) / s[cov, "sample"] for cov in ("computed", "nominal")}
        worst = max(worst, float(np.max(np.abs(d["computed"]))))
        lines.append(
            f"| {name} | {', '.join(f'{x:.4f}' for x in s['computed', 'sample'])} | "
            f"{fmt(s['computed', 'step'] - s['computed', 'sample'])} | "
            f"{fmt(d['computed'])} | {fmt(d['nominal'])} | "
            f"{fmt((s['computed', 'sample'] - s['nominal', 'sample']) / s['nominal', 'sample'])} | "
            f"{fmt((s['computed', 'step'] - s['nominal', 'step']) / s['nominal', 'step'])} |"
        )
        print(lines[-1], flush=True)
    lines += ["", f"Largest per-run change from the step model: {worst:.1e} relative.", ""]
    text = "\n".join(lines)
    print(text)
    if doc is not None:
        _replace_section(doc, ACCURACY_SECTION, text)


STEP_SECTION = "## Where a per-run step goes"


def step_profile(batch=512, samples=2000, doc: str | None = PER_RUN_DOC):
    """CPU time per run and IMU sample of the pieces of a per-run step (13-state, ``batch`` runs vmapped).

    Strapdown alone, plus the error model F, Q (``sample_model``), plus the step's Phi and Q
    accumulated in the fused form (``accumulate_rows``) or the dense one (``accumulate``); then per
    filter step (the fused form): F, Q once and ``whole_step`` (``model_rate="step"``), the predict
    (``predict_rows``) and the update (``velocity_gain`` + ``velocity_joseph``), each beside the dense form
    (``predict``; ``gain`` + ``update_covariance``, LAPACK) measured in the same run.
    Writes the tables under ``STEP_SECTION`` of ``doc`` (replacing an older one).
    """
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    from aligncore import filter as kf
    from aligncore.physics import scheme, strapdown
    from aligncore.physics import sensor_errors as se

    fc = kf.FilterConfig(covariance="computed")
    cfg = kf.RunConfig(filter=fc, time_s=60.0)
    setup = kf.make_setup(scheme.preset("three-position", 60.0), se.preset("paper"))
    site, spec = setup.truth.site, setup.tuning.spec
    rows, n = kf.states.dynamic_rows(fc), kf.n_states(fc)
    dth = jnp.full((samples, 3), 1e-5)
    dv = jnp.full((samples, 3), 1e-3) + jnp.array([0.0, 0.0, 0.098])
    nav0 = strapdown.init(jnp.eye(3), site)

    def timed(body, carry0):
        f = jax.jit(jax.vmap(lambda c0: jax.lax.scan(body, c0, (dth, dv))[0]))
        c0 = jax.tree.map(lambda a: jnp.broadcast_to(a, (batch,) + jnp.shape(a)), carry0)
        jax.block_until_ready(f(c0))
        t0 = time.process_time()
        jax.block_until_ready(f(c0))
        return (time.process_time() - t0) / (batch * samples) * 1e9

    def nav_step(nav, xs):
        return strapdown.step(cfg.strapdown_cfg, nav, xs[0], xs[1], 0.01, site)

    def with_model(acc):
        def body(carry, xs):
            nav, m = carry
            F, Q = kf.model.sample_model(fc, spec, site, strapdown.c_n_p(nav), xs[0], xs[1], 0.01)
            return (nav_step(nav, xs), acc(m, F, Q)), None

        return body

    t = {
        "strapdown": timed(lambda nav, xs: (nav_step(nav, xs), None), nav0),
        "+ F, Q": timed(with_model(lambda m, F, Q: (m[0] + F[:6], m[1] + Q[:6])), (nav0, (jnp.zeros((6, n)), jnp.zeros((6, n))))),
        "+ Phi, Q fused (accumulate_rows)": timed(
            with_model(lambda m, F, Q: kf.kalman.accumulate_rows(m, F, Q, 0.01, rows)),
            (nav0, kf.kalman.empty_row_step(rows, n, jnp.float64)),
        ),
        "+ Phi, Q dense (accumulate)": timed(
            with_model(lambda m, F, Q: kf.kalman.accumulate(m, F, Q, 0.01)), (nav0, kf.kalman.empty_step(n, jnp.float64))
        ),
    }
    d = sum(e - s for s, e in rows)
    lines = [
        STEP_SECTION,
        "",
        f"CPU ns per run and IMU sample, {batch} runs vmapped, 13-state filter ({d} dynamic rows), measured by",
        "`python benchmarks/throughput.py --step-profile` (CPU time of all threads):",
        "",
        "| per sample | CPU ns |",
        "|---|---:|",
    ] + [f"| {k} | {v:.0f} |" for k, v in t.items()]
    import numpy as np

    H, R = kf.states.measurement_matrix(fc, jnp.float64), jnp.eye(3, dtype=jnp.float64) * 1e-2
    a = np.random.default_rng(0).normal(size=(n, n))
    P0 = jnp.asarray(a @ a.T / n + np.eye(n))
    c_mid = jnp.eye(3)

    def per_step(body, n_steps=samples // 10):
        f = jax.jit(jax.vmap(lambda P: jax.lax.scan(lambda P, _: (body(P), None), P, None, length=n_steps)[0]))
        Pb = jnp.broadcast_to(P0, (batch, n, n))
        jax.block_until_ready(f(Pb))
        t0 = time.process_time()
        jax.block_until_ready(f(Pb))
        return (time.process_time() - t0) / (batch * n_steps) * 1e9

    def model_once(P):  # F, Q of the step's sums (here perturbed by P so that nothing is hoisted out of the loop)
        F, Q = kf.model.sample_model(fc, spec, site, c_mid, dth[0] * 10 + P[0, 0] * 1e-12, dv[0] * 10, 0.1)
        return P + kf.kalman.whole_step(F, Q, 0.1, rows).q[0, 0] * 1e-30

    model = kf.kalman.whole_step(*kf.model.sample_model(fc, spec, site, c_mid, dth[0] * 10, dv[0] * 10, 0.1), 0.1, rows)

    def update(P):
        K, _, HP = kf.kalman.velocity_gain(P, R)
        return kf.kalman.velocity_joseph(P, K, HP, R)

    def dense_update(P):
        return kf.kalman.update_covariance(P, kf.kalman.gain(P, H, R), H, R)

    dense_model = kf.kalman.StepModel(jnp.eye(n).at[:6].set(model.phi), jnp.zeros((n, n)).at[:6, :6].set(model.q))
    t_step = {
        "F, Q once + whole_step (model_rate=step)": per_step(model_once),
        "predict (predict_rows)": per_step(lambda P: kf.kalman.predict_rows(jnp.zeros(n), P, model, rows)[1]),
        "predict, dense (predict)": per_step(lambda P: kf.kalman.predict(jnp.zeros(n), P, dense_model)[1]),
        "update (velocity_gain + velocity_joseph)": per_step(update),
        "update, dense (gain + update_covariance)": per_step(dense_update),
    }
    lines += ["", "| per filter step (10 samples) | CPU ns |", "|---|---:|"] + [f"| {k} | {v:.0f} |" for k, v in t_step.items()]
    lines += [
        "",
        f"Multiplications per IMU sample: Phi and Q fused {2 * d * d * n + 2 * d**3:,} against {5 * n**3:,} dense; "
        f"per filter step (10 samples) the predict {d * n * n + d * d * n:,} against {2 * n**3:,} and the Joseph update "
        f"about {6 * n * n + 19 * n:,} against {2 * n**3 + 3 * n * n:,}. The strapdown is a few hundred. The covariance still "
        "dominates a per-run step.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if doc is not None and os.path.exists(doc):
        _replace_section(doc, STEP_SECTION, text)


def _numpy_row() -> dict:
    out = subprocess.run([sys.executable, __file__, "--numpy"], capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def cli_computed():
    """``aligncore compare --covariance computed --runs 10000`` through the CLI's other defaults, beside the NumPy loop."""
    base = _numpy_row()
    c = cli_row(covariance="computed")
    print(json.dumps(c), file=sys.stderr, flush=True)
    print(
        f"aligncore compare --covariance computed, three-position, {c['runs']} runs x {c['alignment_s']:g} s, other "
        f"defaults, cold compile cache: {c['wall_s']:.1f} s wall, {c['run_steps_per_s']:.3g} run-steps/s, "
        f"{c['run_steps_per_s'] / base['numpy_run_steps_per_s']:.0f}x the NumPy loop "
        f"({base['numpy_run_steps_per_s']:.3g} run-steps/s), peak RSS {c['peak_rss_mb']:.0f} MB"
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--step-profile", action="store_true", help="CPU time per run-sample of strapdown, F/Q and the Phi/Q accumulation"
    )
    ap.add_argument(
        "--per-run",
        action="store_true",
        help="per-run covariance vs shared vs NumPy, 1 and 2 devices; writes docs/per_run_covariance.md",
    )
    ap.add_argument("--runs", type=int, default=1000, help="runs of --per-run (default 1000)")
    ap.add_argument("--seconds", type=float, default=600.0, help="alignment time of --per-run, s (default 600)")
    ap.add_argument("--devices", type=int, nargs="+", default=[1, 2], help="device counts of --per-run (default 1 2)")
    ap.add_argument(
        "--model-rate-accuracy",
        action="store_true",
        help="final sigma of model_rate step vs sample; a section of docs/per_run_covariance.md",
    )
    ap.add_argument(
        "--boundaries", action="store_true", help="the per-run program with and without kalman.materialize; a section"
    )
    ap.add_argument("--one", nargs="+", metavar="RUNS MODE DEVICES SECONDS CHUNK [MODEL_RATE]")
    ap.add_argument("--numpy", action="store_true")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--profile", action="store_true", help="split the time: noise draws vs the rest")
    ap.add_argument("--cli", action="store_true", help="add the 10,000-run `aligncore compare` row")
    ap.add_argument(
        "--cli-computed",
        action="store_true",
        help="only `aligncore compare --covariance computed --runs 10000` (600 s, other defaults) against the NumPy loop",
    )
    a = ap.parse_args()
    if a.cli_computed:
        cli_computed()
        return
    if a.boundaries:
        boundaries()
        return
    if a.profile:
        profile()
        return
    if a.per_run:
        per_run_table(a.runs, a.seconds, devices=tuple(a.devices))
        return
    if a.model_rate_accuracy:
        model_rate_accuracy()
        return
    if a.step_profile:
        step_profile()
        return
    if a.one:
        one(int(a.one[0]), a.one[1], int(a.one[2]), float(a.one[3]), int(a.one[4]), *a.one[5:6])
        return
    if a.numpy:
        numpy_baseline()
        return
    configs = [
        (1000, "nominal", 1, 600, 1000),
        (1000, "nominal", 2, 600, 1000),
        (1000, "nominal", 1, 60, 1000),
        (1000, "computed", 1, 60, 1000),
        (1000, "computed", 2, 60, 1000),
    ]
    if not a.quick:
        configs += [
            (10000, "nominal", 1, 600, 1000),
            (10000, "nominal", 2, 600, 1000),
            (10000, "computed", 1, 60, 1000),
            (10000, "computed", 2, 60, 1000),
        ]
    rows = []
    base = _numpy_row()
    for c in configs:
        r = subprocess.run([sys.executable, __file__, "--one", *map(str, c)], capture_output=True, text=True)
        if r.returncode:
            print(r.stderr[-2000:], file=sys.stderr)
            continue
        rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(
        f"NumPy float64 loop (one run, 13-state, per-run covariance): {base['numpy_run_steps_per_s']:.3g} run-steps/s; "
        f"agrees with aligncore on identical increments to {base['numpy_vs_aligncore_max_arcsec']:.2e} arcsec"
    )
    print(
        f"{'runs':>6} {'covariance':>10} {'dev':>3} {'align s':>7} {'run-steps/s':>12} "
        f"{'x NumPy':>8} {'compile s':>9} {'run s':>7} {'peak RSS MB':>11}"
    )
    for r in rows:
        print(
            f"{r['runs']:>6} {r['covariance']:>10} {r['devices']:>3} {r['alignment_s']:>7g} {r['run_steps_per_s']:>12.3g} "
            f"{r['run_steps_per_s'] / base['numpy_run_steps_per_s']:>8.0f} {r['compile_s']:>9.1f} "
            f"{r['run_s']:>7.1f} {r['peak_rss_mb']:>11.0f}"
        )
    if a.cli:
        c = cli_row()
        print(json.dumps(c), file=sys.stderr, flush=True)
        print(
            f"aligncore compare, three-position, {c['runs']} runs x {c['alignment_s']:g} s, defaults, cold compile cache: "
            f"{c['wall_s']:.1f} s wall, {c['run_steps_per_s']:.3g} run-steps/s, "
            f"{c['run_steps_per_s'] / base['numpy_run_steps_per_s']:.0f}x NumPy, peak RSS {c['peak_rss_mb']:.0f} MB"
        )
        print(
            f"64 runs x {c['alignment_s']:g} s, new process: {c['small_cold_wall_s']:.1f} s with an empty cache, "
            f"{c['small_warm_wall_s']:.1f} s with the cache the first one wrote"
        )


if __name__ == "__main__":
    main()
