"""A design on the filter's sigma against one on the true error, held against a Monte Carlo.

    python benchmarks/design_sources.py [--misalignment-arcsec 30] [--sf-ppm 300] [--runs 4000] [--paper]

For one IMU (the paper's Table 1 with every misalignment and scale factor set to the given
sizes; ``--paper``: Table 1 as it is) it designs a 600 s scheme from three-position twice,
``optimize_scheme(source="filter")`` and ``source="true"``. It prints each design's scheme, its
filter sigma, its true-error RMS and the largest sources of the covariance analysis's budget,
the presets' true RMS, then a Monte Carlo of both designs over the same runs (yaw RMS with
95 % intervals, and the paired mean of the e^2 differences). Wall times are printed beside
them (compile included).
"""

import argparse
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--misalignment-arcsec", type=float, default=30.0, help="every gyro and accel misalignment, arcsec")
    ap.add_argument("--sf-ppm", type=float, default=300.0, help="every gyro and accel scale factor, ppm")
    ap.add_argument("--paper", action="store_true", help="the paper's Table 1 IMU as it is")
    ap.add_argument("--runs", type=int, default=4000)
    ap.add_argument("--devices", default="auto")
    args = ap.parse_args()

    from aligncore.cli import args as cli_args

    cli_args.start_devices(args.devices)
    import aligncore as ac

    ac.enable_x64()
    import jax
    import numpy as np

    import optimize
    from aligncore import filter as kf
    from aligncore.physics import sensor_errors as se
    from aligncore.studies import covariance_analysis as ca
    from aligncore.studies import montecarlo as mc
    from optimize import check

    edge = dict(se.PAPER_TABLE_1)
    if not args.paper:
        edge.update(
            gyro_misalignment_arcsec=args.misalignment_arcsec,
            accel_misalignment_arcsec=args.misalignment_arcsec,
            gyro_sf_ppm=args.sf_ppm,
            accel_sf_ppm=args.sf_ppm,
        )
    spec = se.make_spec(**edge)
    print("IMU:", edge)
    arcsec = ac.units.rad_to_arcsec
    designs = []
    for source in ("filter", "true"):
        t0 = time.perf_counter()
        d = optimize.optimize_scheme(
            "three-position", optimiser=optimize.SWEEP_OPTIMISER, name=f"design-{source}", imu=spec, source=source
        )
        wall = time.perf_counter() - t0
        a = ca.analyse(kf.make_setup(d.scheme, spec), kf.RunConfig())
        budget = sorted(ca.error_budget(a, per_axis=False).items(), key=lambda kv: -kv[1])[:4]
        print(
            f"design on {source}: dwells {d.best.dwells_s} s, turns {d.best.angles_deg} deg; filter sigma "
            f"{arcsec(float(a.filter_sigma[-1, 2])):.3f}, true RMS {arcsec(float(ca.rms(a)[-1, 2])):.3f} arcsec; "
            f"{wall:.0f} s, {len(d.history) - 1} iterations ({d.stop_reason})"
        )
        print("   largest sources:", ", ".join(f"{k} {arcsec(np.sqrt(v)):.2f}" for k, v in budget))
        print(f"   presets by the {source} objective:", ", ".join(f"{k} {v:.2f}" for k, v in d.presets_objective_arcsec.items()))
        designs.append(d)
    t0 = time.perf_counter()
    st = ac.compare(
        [d.scheme for d in designs],
        runs=args.runs,
        time_s=600.0,
        imu=spec,
        execution=mc.Execution(None, len(jax.local_devices())),
        figures=False,
    )
    a, b = st.results
    for d, r in zip(designs, st.results):
        lo, hi = r.final["yaw"]["rms_ci95"]
        print(f"Monte Carlo {d.scheme.name}: yaw RMS {r.final['yaw']['rms']:.2f} [{lo:.2f}, {hi:.2f}] arcsec ({args.runs} runs)")
    p = check.paired_comparison(b.stats.final["euler"][:, 2], a.stats.final["euler"][:, 2])
    print(
        f"paired, true design minus filter design: {p['ms_diff_arcsec2']:+.1f} arcsec^2 "
        f"[{p['ms_diff_ci95'][0]:+.1f}, {p['ms_diff_ci95'][1]:+.1f}], RMS ratio {p['rms_ratio']:.3f} "
        f"({time.perf_counter() - t0:.0f} s)"
    )


if __name__ == "__main__":
    main()
