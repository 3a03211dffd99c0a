"""What the tests share besides fixtures: short schemes, and the CLI in this process or as a subprocess."""

import math
import subprocess
import sys

from aligncore.physics import scheme

#: 30 s: dwell, half a turn, dwell (Monte Carlo and bad-input tests).
SHORT_SCHEME = scheme.Scheme("short", [scheme.Dwell(10.0), scheme.Rotate("z", math.pi, 5.0), scheme.Dwell(15.0)])
#: 120 s two-position with a 40 s first dwell (coarse alignment over 30 s fits in it).
LOG_SCHEME = scheme.Scheme("short", [scheme.Dwell(40.0), scheme.Rotate("z", math.pi, 10.0), scheme.Dwell(70.0)])


def run_cli(args, cwd, module="aligncore.cli", timeout=600, **kw):
    """``python -m <module> args...`` in ``cwd``; the CompletedProcess with text stdout and stderr."""
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout, **kw)


def run_main(main, args, capsys):
    """A command's entry point ``main(args)`` in this process: (exit code, stdout, stderr) as ``capsys`` caught them."""
    capsys.readouterr()
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err
