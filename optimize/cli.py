"""The ``aligncore`` command: aligncore's subcommands plus ``optimize`` (this package sits on
top of aligncore, which never imports it)."""

import sys

from aligncore.cli import args as core_cli
from aligncore.cli import main as core_main


def _template(args):
    from aligncore import units
    from aligncore.io import scheme_files
    from aligncore.physics import scheme

    from . import parametrize

    if args.start is not None:
        start = scheme_files.resolve(args.start, args.total_time)
        axes = tuple(s.axis for s in start.segments if isinstance(s, scheme.Rotate))
        if not axes:
            raise core_cli.CliError(f"from: scheme {args.start!r} has no turns to design around")
    else:
        k = core_cli.positive_int("positions", args.positions)
        axes = tuple(a.strip() for a in (args.axes or ",".join(["z"] * (k - 1))).split(","))
        if len(axes) != k - 1:
            raise core_cli.CliError(f"axes: {k} positions need {k - 1} axes, got {args.axes!r}")
        start = None
    t = parametrize.check_template(parametrize.Template(
        axes=axes, total_s=args.total_time or 600.0, rate_limit_radps=units.deg_to_rad(args.rate_limit),
        min_dwell_s=args.min_dwell))
    if start is not None:
        p0 = parametrize.from_scheme(t, start)
    else:
        import jax.numpy as jnp
        import numpy as np

        alt = np.pi * (1 - 2 * (np.arange(len(axes)) % 2))  # +180, -180, ... as a start
        p0 = parametrize.Params(jnp.zeros(t.positions), jnp.arctanh(jnp.asarray(alt) / t.max_angle_rad))
    return t, p0


def cmd_optimize(args):
    """Design a scheme by the gradient of its azimuth covariance."""


    from aligncore import filter as kf
    from aligncore.io import imu_files, scheme_files
    from aligncore.io.atomic import atomic_write_text
    from aligncore.physics import scheme
    from aligncore.studies import closed_forms, consistency, outputs

    from . import design, objectives, parametrize

    out = outputs.check_out_dir(args.out)
    spec = imu_files.resolve(args.imu)
    site = core_cli.site(args)
    t, p0 = _template(args)
    iters = core_cli.positive_int("iterations", args.iterations)
    fcfg = core_cli.filter_config(args, "nominal")
    cfg = kf.RunConfig(filter=fcfg, time_s=t.total_s)
    tuning = core_cli.tuning(args, spec)
    base = kf.make_setup(parametrize.to_scheme(t, p0, "start"), spec, site=site, tuning=tuning)
    prob = objectives.Problem(t, base, cfg)
    if args.objective == "final":
        fn = lambda p: objectives.final(prob, p, args.level_weight)  # noqa: E731
    else:
        fn = lambda p: objectives.anytime(prob, p, args.t_min, args.anytime_mode, args.level_weight)  # noqa: E731

    def log(it):
        print(f"  iter {it.iteration:3d}: {it.objective_arcsec:8.3f} arcsec  dwells {it.dwells_s} s  angles {it.angles_deg} deg  "
              f"({it.elapsed_s:.0f} s)", file=sys.stderr, flush=True)

    try:
        best, hist = design.optimize(fn, t, p0, args.method, iters, args.learning_rate, log)
    except KeyboardInterrupt:
        print(f"aligncore optimize: interrupted; nothing written, earlier files in {out} are untouched", file=sys.stderr)
        return 130
    best_scheme = parametrize.to_scheme(t, best, args.name)
    presets = {}
    for name in ("two-position", "rotation", "three-position"):
        try:
            s = scheme.preset(name, t.total_s)
        except ValueError:
            continue
        su = base._replace(truth=base.truth._replace(profile=scheme.to_profile(s)))
        sig = kf.nominal_covariance(su, cfg, substeps=1).sigma  # as objectives.filter_sigma evaluates it
        if args.objective == "final":
            v = objectives.final_of_sigma(sig, args.level_weight)
        else:
            v = objectives.anytime_of_sigma(sig, cfg.record_hz, args.t_min, args.anytime_mode, args.level_weight)
        presets[name] = float(v)

    best_setup = base._replace(truth=base.truth._replace(profile=scheme.to_profile(best_scheme)))
    health = consistency.health_report(kf.nominal_covariance(best_setup, cfg).health)
    if not health["positive_definite"] or health["nan"]:
        raise ValueError(f"optimize: the filter covariance of the designed scheme is unhealthy ({health})")
    settings = {"imu": args.imu, "method": args.method, "iterations": iters, "objective": args.objective,
                "level_weight": args.level_weight, "t_min_s": args.t_min, "anytime_mode": args.anytime_mode,
                "noise_limit_arcsec": closed_forms.noise_limit_arcsec(spec, site, t.total_s),
                "filter_states": kf.state_names(fcfg), "site_deg_m": [args.lat, args.lon, args.height],
                "covariance_health": health}
    out.mkdir(parents=True, exist_ok=True)
    scheme_files.save(best_scheme, out / "scheme.toml")
    atomic_write_text(out / "report.json", design.report(t, hist, best_scheme, presets, args.objective, settings))
    _figures(out, hist, best_scheme, scheme.preset("three-position", t.total_s) if t.total_s > 40 else None)
    best_v = min(h.objective_arcsec for h in hist)
    print(f"optimized {args.objective} objective: {best_v:.3f} arcsec (start {hist[0].objective_arcsec:.3f}); presets: "
          + ", ".join(f"{k} {v:.3f}" for k, v in presets.items()) + f"; noise limit {settings['noise_limit_arcsec']:.2f}")
    print(f"wrote scheme.toml, report.json, fig_objective_history.png, fig_profile.png to {out}")
    return 0


def _figures(out, hist, best_scheme, paper_scheme):
    import io

    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from aligncore import units
    from aligncore.io.atomic import atomic_write_bytes
    from aligncore.physics import scheme

    def save(fig, name):
        FigureCanvasAgg(fig)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
        atomic_write_bytes(out / name, buf.getvalue())

    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    ax.plot([h.iteration for h in hist], [h.objective_arcsec for h in hist], "o-")
    ax.set_xlabel("iteration")
    ax.set_ylabel("objective [arcsec]")
    ax.grid(alpha=0.3)
    save(fig, "fig_objective_history.png")
    fig = Figure(figsize=(8, 4))
    ax = fig.subplots()
    for s, style in ((best_scheme, "-"), (paper_scheme, "--")):
        if s is None:
            continue
        p = scheme.to_profile(s)
        tt = np.linspace(0, scheme.total_time_s(s), 6001)
        ax.plot(tt, units.rad_to_deg(np.asarray(scheme.table_angles(p, tt))).sum(-1), style, label=s.name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("turntable angle [deg]")
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, "fig_profile.png")


def add_command(sub):
    """Add the ``optimize`` subcommand to aligncore's subparsers ``sub`` (the entry point
    ``aligncore.commands: optimize`` through which the core CLI finds it)."""
    o = sub.add_parser("optimize", help="design a scheme by the gradient of its azimuth covariance")
    g = o.add_mutually_exclusive_group()
    g.add_argument("--from", dest="start", default=None, help="start from a preset or scheme TOML (its turn axes make the template)")
    g.add_argument("--positions", default="3", help="number of dwell positions (default 3)")
    o.add_argument("--axes", default=None, help="turn axes, comma-separated (default z,z,...)")
    o.add_argument("--objective", default="final", choices=("final", "anytime"))
    o.add_argument("--t-min", type=float, default=300.0, help="anytime: earliest stop time, s")
    o.add_argument("--anytime-mode", default="mean", choices=("mean", "max"))
    o.add_argument("--level-weight", type=float, default=0.0)
    o.add_argument("--total-time", type=float, default=None, help="s (default: the start scheme's, or 600)")
    core_cli.add_rate_limit(o)
    o.add_argument("--min-dwell", type=float, default=10.0, help="s")
    o.add_argument("--method", default="lbfgs", choices=("lbfgs", "adam"))
    o.add_argument("--learning-rate", type=float, default=0.05, help="adam only")
    o.add_argument("--iterations", default="25")
    o.add_argument("--imu", default="paper")
    o.add_argument("--name", default="optimized")
    o.add_argument("--out", default="out/optimize")
    core_cli.add_site(o)
    core_cli.add_filter(o)
    o.set_defaults(func=cmd_optimize)


def main(argv=None):
    """aligncore's CLI with this package's command, whether or not its entry point is installed."""
    return core_main.main(argv, parser=core_main.build_parser(extra_commands=(add_command,)))


if __name__ == "__main__":
    sys.exit(main())
