"""Command-line front end: ``aligncore SUBCOMMAND``.

Units at this edge: degrees, arcseconds, seconds, Hz. Bad input exits with code 2 and
a one-line message naming the field and the value, never a traceback.
"""

import argparse
import sys


class CliError(ValueError):
    """A bad command-line value; printed as one line, exit code 2."""


def _floats(field, text, n):
    parts = text.split(",")
    if len(parts) != n:
        raise CliError(f"{field}: expected {n} comma-separated numbers, got {text!r}")
    from . import validate

    return [validate.number(f"{field}[{i}]", p) for i, p in enumerate(parts)]


def _add_site(p):
    p.add_argument("--lat", type=float, default=34.2, help="latitude, deg (default 34.2)")
    p.add_argument("--lon", type=float, default=108.9, help="longitude, deg (default 108.9)")
    p.add_argument("--height", type=float, default=400.0, help="height, m (default 400)")


def _site(args):
    from . import earth

    return earth.site(args.lat, args.lon, args.height)


def cmd_simulate(args):
    """One free-inertial run through a scheme: how far the attitude drifts from the truth."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from . import frames, imu, scheme, sensor_errors, simulate, units

    sch = scheme.resolve(args.scheme)
    spec = sensor_errors.resolve(args.imu)
    site = _site(args)
    att = np.radians(_floats("attitude", args.attitude, 3))
    n = imu.num_samples(scheme.total_time_s(sch), args.rate)
    truth = simulate.Truth(scheme.to_profile(sch), site, frames.euler_to_dcm(jnp.asarray(att)))
    rec = simulate.free_run(truth, spec, jax.random.PRNGKey(args.seed), jnp.zeros(3), n_samples=n, fs_hz=args.rate)
    phi = units.rad_to_arcsec(np.asarray(rec.phi_rad))
    eul = units.rad_to_arcsec(np.asarray(rec.euler_err_rad))
    v = np.asarray(rec.v_n_mps)
    print(f"scheme {sch.name}: {len(sch.segments)} segments, {scheme.total_time_s(sch):g} s at {args.rate:g} Hz; "
          f"imu {args.imu}; seed {args.seed}")
    print("free inertial attitude from a perfect start (no filter):")
    print(f"  final phi E, N, U      [arcsec]: {phi[-1, 0]:10.3f} {phi[-1, 1]:10.3f} {phi[-1, 2]:10.3f}")
    print(f"  final pitch, roll, yaw [arcsec]: {eul[-1, 0]:10.3f} {eul[-1, 1]:10.3f} {eul[-1, 2]:10.3f}")
    print(f"  max |phi|              [arcsec]: {np.abs(phi).max(0)[0]:10.3f} {np.abs(phi).max(0)[1]:10.3f} {np.abs(phi).max(0)[2]:10.3f}")
    print(f"  final v E, N, U           [m/s]: {v[-1, 0]:10.4f} {v[-1, 1]:10.4f} {v[-1, 2]:10.4f}")
    return 0


def build_parser():
    p = argparse.ArgumentParser(prog="aligncore", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="one free-inertial run through a scheme, with a printed summary")
    s.add_argument("--scheme", default="three-position", help="preset name or scheme TOML file")
    s.add_argument("--imu", default="paper", help="IMU preset (paper, ideal) or IMU TOML file")
    s.add_argument("--attitude", default="0,0,0", help="body pitch,roll,yaw in deg")
    s.add_argument("--rate", type=float, default=100.0, help="IMU sample rate, Hz")
    s.add_argument("--seed", type=int, default=0)
    _add_site(s)
    s.set_defaults(func=cmd_simulate)
    return p


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    from . import enable_x64

    enable_x64()
    try:
        return args.func(args)
    except ValueError as e:  # includes CliError
        print(f"aligncore {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
