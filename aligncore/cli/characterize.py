"""``aligncore characterize LOG.csv``: the noise terms of a still IMU from its log, and the IMU spec they make.

Self-contained (its options, its command): it parses and makes one call of
:func:`aligncore.studies.characterize.characterize`.
"""

import sys

from ..io.logs import GAP_MODES
from ..studies import characterize as characterize_mod
from ..studies import outputs
from .args import api_default


def add_command(sub):
    """Add the ``characterize`` subcommand to the subparsers ``sub``."""
    c = sub.add_parser("characterize", help="Allan deviation of a static IMU log: fitted noise terms and an IMU spec (imu.toml)")
    c.add_argument("log", help="IMU log CSV of a still IMU (t,dtheta_x..z,dv_x..z)")
    c.add_argument("--out", default="out/characterize", help="output directory: imu.toml, allan.json, fig_allan.png")
    c.add_argument(
        "--base-spec",
        default=None,
        help="IMU preset or TOML file whose turn-on biases, scale factors and misalignments (which a static "
        "log cannot measure) imu.toml keeps (default: zero, stated in imu.toml)",
    )
    c.add_argument(
        "--gaps",
        default=api_default(characterize_mod.characterize, "gaps"),
        choices=GAP_MODES,
        help="a gap or timing fault in the time stamps: refuse it (default) or use only the rows before the first one",
    )
    c.add_argument("--no-figures", action="store_true", help="write imu.toml and allan.json only, not fig_allan.png")
    c.set_defaults(func=cmd_characterize)


def cmd_characterize(args):
    """Characterize a static log and write its output set."""
    out = outputs.check_out_dir(args.out)
    res = characterize_mod.characterize(args.log, base_spec=args.base_spec, gaps=args.gaps)
    written = res.save(out, figure=not args.no_figures)
    for axis in characterize_mod.AXES:
        t = res.summary["axes"][axis]["terms"]
        w, m = t["white"], t["markov"]
        line = f"{axis}: white {w['value']:.4g} {w['unit']} [{w['lo']:.4g}, {w['hi']:.4g}]"
        if m["resolved"]:
            line += (
                f"; Markov {m['value']:.4g} {m['unit']} [{m['lo']:.4g}, {m['hi']:.4g}], tau {m['tau_s']:.4g} s "
                f"[{m['tau_lo_s']:.4g}, {m['tau_hi_s']:.4g}]"
            )
        print(line)
    for note in res.notes:
        print(f"aligncore characterize: note: {note}", file=sys.stderr)
    given = [k for k, s in res.sources.items() if s != "measured"]
    print(
        f"measured: {', '.join(k for k, s in res.sources.items() if s == 'measured')}; "
        + (f"given by {res.base}: " if res.base else "zero (no --base-spec): ")
        + ", ".join(given)
    )
    print(f"wrote {', '.join(written)} to {out}")
    return 0
