"""Value and gradient of the final azimuth sigma of a scheme (13-state filter, 10 Hz): time after
compile, compile time, reverse-mode memory and agreement with central differences, for the
nominal filter covariance and for the per-run source (the RMS of N Monte Carlo runs' own sigma).

    python benchmarks/gradient.py [--runs 8] [--skip-unchecked]

Cases: the nominal covariance over 600 s (still base, drawn start); the per-run source over 600 s
(still base, drawn start); the per-run source over 300 s on a swaying base (2/3/1 deg at 6/8/10 s,
lever arm [0.3, 0.5, 1.0] m) from a 60 s coarse start. Each measurement runs in its own process;
memory is the peak RSS of value+gradient minus that of the value alone, so it is what reverse
mode adds. Times are also given as the ratio to the forward value in the same case.
"""

import argparse
import json
import resource
import subprocess
import sys
import time

SWAY = dict(amplitude_deg=[2.0, 3.0, 1.0], period_s=[6.0, 8.0, 10.0], phase_deg=[0.0, 30.0, 60.0], lever_arm_m=[0.3, 0.5, 1.0])
CASES = {
    "nominal, still, 600 s": dict(source="filter", time_s=600.0, moving=False),
    "per-run, still, 600 s": dict(source="per-run", time_s=600.0, moving=False),
    "per-run, swaying + coarse 60 s, 300 s": dict(source="per-run", time_s=300.0, moving=True),
}


def measure(case, what, checkpoint, runs):
    import aligncore as ac

    ac.enable_x64()
    import jax

    from aligncore import filter as kf
    from aligncore.physics import scheme
    from aligncore.physics import sensor_errors as se
    from aligncore.physics import sway as sw
    from aligncore.studies import scheme_runs
    from optimize import objectives
    from optimize import parametrize as pz

    c = CASES[case]
    T = c["time_s"]
    start = scheme.preset("three-position", T)
    t = pz.check_template(pz.Template(axes=("z", "z"), total_s=T))
    spec = se.preset("paper")
    if c["moving"]:
        sway, lever, window = scheme_runs.base_and_start(sw.make_sway(**SWAY), 60.0)
        cfg = kf.RunConfig(filter=kf.FilterConfig(specific_force="measured"), time_s=T, coarse_window_s=window)
        setup = scheme_runs.make_scheme_setup(start, spec, None, kf.make_tuning(spec, lever_arm_m=lever), cfg, sway)
        setup = kf.config.check_start(setup, cfg)
    else:
        setup, cfg = kf.make_setup(start, spec), kf.RunConfig(time_s=T)
    per_run = c["source"] == "per-run"
    prob = objectives.Problem(t, setup, cfg, source=c["source"], runs=runs if per_run else 0)
    p = pz.from_scheme(t, start)

    def f(q):
        return objectives.final_of_sigma(objectives._sigma_of_profile(prob, pz.to_profile(t, q), checkpoint=checkpoint))

    fn = jax.jit(f) if what == "value" else jax.jit(jax.value_and_grad(f))
    t0 = time.perf_counter()
    jax.block_until_ready(fn(p))
    first = time.perf_counter() - t0
    times = []
    for i in range(2):
        q = p._replace(dwell_logits=p.dwell_logits + 1e-3 * (i + 1))
        t0 = time.perf_counter()
        jax.block_until_ready(fn(q))
        times.append(time.perf_counter() - t0)
    mem = fn.lower(p).compile().memory_analysis()
    out = {
        "run_s": min(times),
        "compile_s": first - min(times),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "xla_temp_mb": getattr(mem, "temp_size_in_bytes", float("nan")) / 2**20,
    }
    if what == "grad" and checkpoint:
        v, g = fn(p)
        f_jit = jax.jit(f)
        h = 1e-5
        worst = 0.0
        for field in ("dwell_logits", "angle_raw"):
            arr = getattr(p, field)
            for j in range(arr.shape[0]):
                up, dn = f_jit(p._replace(**{field: arr.at[j].add(h)})), f_jit(p._replace(**{field: arr.at[j].add(-h)}))
                fd = float((up - dn) / (2 * h))
                worst = max(worst, abs(float(getattr(g, field)[j]) - fd) / max(abs(fd), 1e-3))
        out.update(value_arcsec=float(v), max_rel_err_vs_fd=worst)
        if per_run:  # the same objective and gradient from the nominal covariance, for comparison
            nominal = prob._replace(source="filter", runs=0)
            fn_nom = jax.jit(
                jax.value_and_grad(
                    lambda q: objectives.final_of_sigma(objectives._sigma_of_profile(nominal, pz.to_profile(t, q)))
                )
            )
            vn, gn = fn_nom(p)
            flat = lambda x: jax.numpy.concatenate([x.dwell_logits, x.angle_raw])  # noqa: E731
            out.update(
                nominal_arcsec=float(vn),
                grad_rel_diff_vs_nominal=float(jax.numpy.linalg.norm(flat(g) - flat(gn)) / jax.numpy.linalg.norm(flat(gn))),
            )
    print(json.dumps(out))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8, help="Monte Carlo runs of the per-run source")
    ap.add_argument("--skip-unchecked", action="store_true", help="leave out value+gradient without checkpoints")
    ap.add_argument("--measure", nargs=4, metavar=("CASE", "WHAT", "CHECKPOINT", "RUNS"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.measure:
        case, what, ck, runs = args.measure
        measure(case, what, ck == "1", int(runs))
        return
    print(f"per-run source: {args.runs} runs; times on this machine, ratios within a case\n")
    print(
        "| case | value s | value+gradient s (x value) | compile s (value, gradient) | reverse-mode RSS MB "
        "| XLA temp MB (value, gradient) | no checkpoint: s, RSS MB, XLA temp MB | gradient vs central differences "
        "| objective, nominal objective, gradient vs nominal |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for case in CASES:
        rows = {}
        for what, ck in (("value", "1"), ("grad", "1")) + ((("grad", "0"),) if not args.skip_unchecked else ()):
            cmd = [sys.executable, __file__, "--measure", case, what, ck, str(args.runs)]
            r = subprocess.run(cmd, capture_output=True, text=True, check=True)
            rows[what, ck] = json.loads(r.stdout.strip().splitlines()[-1])
        v, g = rows["value", "1"], rows["grad", "1"]
        g0 = rows.get(("grad", "0"))
        unchecked = (
            "-" if g0 is None else f"{g0['run_s']:.2f}, {g0['peak_rss_mb'] - v['peak_rss_mb']:.0f}, {g0['xla_temp_mb']:.0f}"
        )
        vs_nominal = (
            f"{g['value_arcsec']:.3f}″, {g['nominal_arcsec']:.3f}″, {g['grad_rel_diff_vs_nominal']:.1e}"
            if "nominal_arcsec" in g
            else f"{g['value_arcsec']:.3f}″, -, -"
        )
        print(
            f"| {case} | {v['run_s']:.2f} | {g['run_s']:.2f} ({g['run_s'] / v['run_s']:.1f}x) | "
            f"{v['compile_s']:.1f}, {g['compile_s']:.1f} | {g['peak_rss_mb'] - v['peak_rss_mb']:.0f} | "
            f"{v['xla_temp_mb']:.0f}, {g['xla_temp_mb']:.0f} | {unchecked} | {g['max_rel_err_vs_fd']:.1e} | {vs_nominal} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
