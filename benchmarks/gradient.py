"""Value and gradient of the final azimuth sigma of a 600 s scheme (13-state filter, 10 Hz):
time after compile, compile time, reverse-mode memory and agreement with central differences.

    python benchmarks/gradient.py

Each measurement runs in its own process; memory is the peak RSS of value+gradient minus
that of the value alone, so it is what reverse mode adds. Times are also given as the
ratio to the forward value in the same process.
"""

import json
import resource
import subprocess
import sys
import time


def measure(what, checkpoint):
    import jax

    jax.config.update("jax_enable_x64", True)
    from aligncore import filter as kf
    from aligncore import units
    from aligncore.physics import scheme
    from aligncore.physics import sensor_errors as se
    from optimize import objectives
    from optimize import parametrize as pz

    t = pz.check_template(pz.Template(axes=("z", "z")))
    prob = objectives.Problem(t, kf.make_setup(scheme.preset("three-position"), se.preset("paper")), kf.RunConfig())
    p = pz.from_scheme(t, scheme.preset("three-position"))

    def f(q):
        prof = pz.to_profile(t, q)
        setup = prob.setup._replace(truth=prob.setup.truth._replace(profile=prof))
        return units.rad_to_arcsec(kf.nominal_covariance(setup, prob.cfg, substeps=1, checkpoint=checkpoint).sigma[-1, 2])

    fn = jax.jit(f) if what == "value" else jax.jit(jax.value_and_grad(f))
    t0 = time.perf_counter()
    jax.block_until_ready(fn(p))
    first = time.perf_counter() - t0
    runs = []
    for i in range(3):
        q = p._replace(dwell_logits=p.dwell_logits + 1e-3 * (i + 1))
        t0 = time.perf_counter()
        jax.block_until_ready(fn(q))
        runs.append(time.perf_counter() - t0)
    mem = fn.lower(p).compile().memory_analysis()
    out = {
        "what": what,
        "checkpoint": checkpoint,
        "run_s": min(runs),
        "compile_s": first - min(runs),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "xla_temp_mb": getattr(mem, "temp_size_in_bytes", float("nan")) / 2**20,
    }
    if what == "grad":
        v, g = fn(p)
        h = 1e-5
        worst = 0.0
        for field in ("dwell_logits", "angle_raw"):
            arr = getattr(p, field)
            for j in range(arr.shape[0]):
                fd = (f(p._replace(**{field: arr.at[j].add(h)})) - f(p._replace(**{field: arr.at[j].add(-h)}))) / (2 * h)
                gj = float(getattr(g, field)[j])
                worst = max(worst, abs(gj - float(fd)) / max(abs(float(fd)), 1e-3))
        out["max_rel_err_vs_fd"] = worst
    print(json.dumps(out))


def main():
    if len(sys.argv) > 1:
        measure(sys.argv[1], sys.argv[2] == "1")
        return
    rows = {}
    for what, ck in (("value", "1"), ("grad", "1"), ("grad", "0")):
        r = subprocess.run([sys.executable, __file__, what, ck], capture_output=True, text=True, check=True)
        rows[what, ck] = json.loads(r.stdout.strip().splitlines()[-1])
    v, g, g0 = rows["value", "1"], rows["grad", "1"], rows["grad", "0"]
    print(f"value: {v['run_s']:.3f} s after a {v['compile_s']:.1f} s compile")
    print(
        f"value+gradient (checkpointed): {g['run_s']:.3f} s ({g['run_s'] / v['run_s']:.1f}x the value) "
        f"after a {g['compile_s']:.1f} s compile; "
        f"reverse-mode memory {g['peak_rss_mb'] - v['peak_rss_mb']:.0f} MB of RSS, XLA temporaries {g['xla_temp_mb']:.0f} MB "
        f"(value: {v['xla_temp_mb']:.0f} MB); gradient vs central differences: max rel. error {g['max_rel_err_vs_fd']:.1e}"
    )
    print(
        f"value+gradient (no checkpoint): {g0['run_s']:.3f} s, "
        f"reverse-mode memory {g0['peak_rss_mb'] - v['peak_rss_mb']:.0f} MB of RSS, "
        f"XLA temporaries {g0['xla_temp_mb']:.0f} MB"
    )


if __name__ == "__main__":
    main()
