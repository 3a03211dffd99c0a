"""Ctrl-C at any moment of a command: exit 130 with one message, never a traceback or a crash."""

import signal
import subprocess
import sys
import time

import pytest

COMPARE = ["compare", "--runs", "200", "--time", "60", "--no-figures", "--out", "out"]


def _interrupt(argv, cwd, delay_s):
    proc = subprocess.Popen(
        [sys.executable, "-m", "aligncore.cli", *argv], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.3, 1.0, 2.0, 2.5, 3.0, 3.5])
def test_ctrl_c_while_importing_compiling_or_running_exits_130(tmp_path, delay_s):
    """Before the console took over Ctrl-C, 1-3.5 s in (imports, XLA compiling) gave a KeyboardInterrupt
    traceback, a lost interrupt (the study ran on; JAX's gc callback swallowed it) or SIGSEGV at
    interpreter shutdown (5 of 12 tries); 0.3 s in (jaxlib loading) once SIGABRT, until an interrupt
    inside an import ended the process there. Not earlier: before the console's first line runs,
    Python's own handler would print a traceback, and a busy machine can take that long to get there."""
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "summary.json").write_text("earlier")
    rc, err = _interrupt(COMPARE, tmp_path, delay_s)
    assert rc == 130, err[-2000:]
    assert "Traceback" not in err and "interrupted" in err.strip().splitlines()[-1], err[-2000:]
    assert (tmp_path / "out" / "summary.json").read_text() == "earlier"


def test_ctrl_c_inside_an_import_exits_130_without_raising_into_it(tmp_path):
    """An exception raised into a C extension's initialisation aborts the process or turns into an
    ImportError traceback: Ctrl-C 0.15-0.3 s into ``aligncore compare`` (jaxlib loading) did so in 6 of
    30 tries, once in CI. So an interrupt inside any import ends the process there, raising nothing."""
    (tmp_path / "interrupted_module.py").write_text(
        "import os, signal, time\nos.kill(os.getpid(), signal.SIGINT)\ntime.sleep(2)\nprint('import went on')\n"
    )
    script = (
        "import signal, aligncore.cli as cli\nsignal.signal(signal.SIGINT, cli._on_sigint)\n"
        "try:\n    import interrupted_module\nexcept KeyboardInterrupt:\n    print('raised into the import')\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert (proc.returncode, proc.stdout) == (130, ""), (proc.returncode, proc.stdout, proc.stderr)
    assert proc.stderr.strip() == "aligncore: interrupted"


def test_a_lost_interrupt_still_ends_the_command_after_the_grace(tmp_path):
    """An interrupt swallowed where it was raised (XLA's C++ calling back into Python clears it without a
    trace; once a CI run's optimize went on for all 500 iterations): the process ends with 130 once
    INTERRUPT_GRACE_S has passed, instead of running on and replacing the files it was stopped to keep."""
    script = (
        "import os, signal, time, aligncore.cli as cli\ncli.INTERRUPT_GRACE_S = 0.5\n"
        "signal.signal(signal.SIGINT, cli._on_sigint)\n"
        "try:\n    os.kill(os.getpid(), signal.SIGINT)\n    time.sleep(5)\nexcept KeyboardInterrupt:\n    pass  # lost\n"
        "time.sleep(20)\nprint('ran on')\n"
    )
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert (proc.returncode, proc.stdout, proc.stderr.strip()) == (130, "", "aligncore: interrupted")
    assert time.monotonic() - t0 < 15.0
