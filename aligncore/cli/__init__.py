"""The ``aligncore`` command line: argument parsing on top of the public Python API.

:func:`main` runs a command in-process (tests, other programs); :func:`console` is the
installed ``aligncore`` executable: it takes over Ctrl-C before JAX is loaded.
"""

import importlib
import os
import signal
import sys
import threading

#: Exit status of an interrupted command (128 + SIGINT), as shells report it.
INTERRUPTED = 130
#: Seconds a command has after the first Ctrl-C to end by itself; past them the process exits with
#: :data:`INTERRUPTED`. An interrupt can be lost in code that swallows exceptions without a trace
#: (a callback from XLA's C++ into Python); the command then ran on to the end, replacing the files it
#: was stopped to keep (one clean-clone CI run: ``optimize`` ran all 500 iterations after the Ctrl-C).
INTERRUPT_GRACE_S = 10.0
_INTERRUPTED_LINE = "\naligncore: interrupted\n"


def main(argv=None, parser=None) -> int:
    """Run a subcommand in this process and return its exit status (see :func:`aligncore.cli.parser.main`)."""
    from .parser import main as run

    return run(argv, parser)


def build_parser(extra_commands=None):
    """The argument parser of every command (see :func:`aligncore.cli.parser.build_parser`)."""
    from .parser import build_parser as build

    return build(extra_commands)


#: Functions that Python calls with any exception they raise ignored ("Exception ignored in ..."):
#: an interrupt raised inside one would be lost, so it is delivered again a moment later.
_SWALLOWING = ("_xla_gc_callback", "__del__")


def _in_stack(frame, matches) -> bool:
    while frame is not None:
        if matches(frame.f_code):
            return True
        frame = frame.f_back
    return False


def _in_swallowing_call(code) -> bool:
    return code.co_name in _SWALLOWING


def _in_import(code) -> bool:
    return code.co_filename.startswith("<frozen importlib")


def _exit_interrupted():
    os.write(2, _INTERRUPTED_LINE.encode())
    os._exit(INTERRUPTED)


def _on_sigint(signum, frame):
    if _in_stack(frame, _in_import):
        # An exception raised into a C extension's initialisation (jaxlib's) aborts the process
        # (SIGABRT) or becomes an ImportError traceback. Files are written atomically, so ending
        # here loses nothing already written.
        _exit_interrupted()
    if _in_stack(frame, _in_swallowing_call):
        threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
        return
    if _on_sigint.seen:
        # A second Ctrl-C: the first was swallowed by code that ignores exceptions (JAX's
        # garbage-collection callback does), or the user does not want to wait. Every file is
        # written atomically, and an unfinished result set has no manifest.
        _exit_interrupted()
    _on_sigint.seen = True
    grace = threading.Timer(INTERRUPT_GRACE_S, _exit_interrupted)
    grace.daemon = True
    grace.start()
    raise KeyboardInterrupt


_on_sigint.seen = False


def console(argv=None, parser=None) -> int:
    """The ``aligncore`` executable: :func:`main` with Ctrl-C ending in exit status 130, never a crash.

    An interrupt at any moment (while Python imports JAX, while XLA compiles, during a run)
    ends the process with 130 and the command's own message, without the interpreter's
    shutdown: XLA's compiler threads can still be running then, and tearing the interpreter
    down under them crashed it with SIGSEGV in one of four tries. A command that has not ended
    :data:`INTERRUPT_GRACE_S` after the first Ctrl-C (its interrupt was lost, or its cleanup
    hangs) is ended then, with 130 and ``aligncore: interrupted``; every file is written
    atomically and a result set's manifest last, so nothing written before is lost.
    """
    signal.signal(signal.SIGINT, _on_sigint)
    try:
        rc = main(argv, parser)
    except KeyboardInterrupt:
        sys.stderr.write(_INTERRUPTED_LINE)
        rc = INTERRUPTED
    if rc == INTERRUPTED or _on_sigint.seen:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    return rc


def __getattr__(name):
    if name in ("args", "commands", "parser"):
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'aligncore.cli' has no attribute {name!r}")
