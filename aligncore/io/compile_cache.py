"""JAX's persistent compilation cache: compile once per machine (the CLI turns it on; :func:`enable` from Python).

A command's programs are compiled by XLA in every new process (6-10 s for ``compare``);
with the cache a second process reads them back. The cache lives in the user's cache
folder, one subfolder per JAX/jaxlib version (a cache of another version is never read):
``$ALIGNCORE_CACHE_DIR``, else ``$XDG_CACHE_HOME/aligncore``, else ``~/.cache/aligncore``.
``--no-cache`` (or ``ALIGNCORE_NO_CACHE=1``) turns it off. With it on, the Monte Carlo's
traced programs are kept in the same folder (:mod:`aligncore.io.programs`, beside this module), so a second
process does not trace or lower them either.

A cache that cannot be used is never an error: a folder that cannot be made or written is
skipped with a one-line warning, and an unreadable entry (a truncated or foreign file; JAX
then recompiles, but keeps the bad entry and warns on every later run) clears the cache
once the command ends, with a one-line note.
"""

import contextlib
import os
import shutil
import sys
import warnings
from pathlib import Path

#: Environment variables: the cache's root folder, and a switch that turns the cache off.
CACHE_DIR_ENV, NO_CACHE_ENV = "ALIGNCORE_CACHE_DIR", "ALIGNCORE_NO_CACHE"

_READ_ERROR = "Error reading persistent compilation cache entry"
_WRITE_ERROR = "Error writing persistent compilation cache entry"
_KEPT, _NOT_WRITTEN = "aligncore: warning: kept program", "could not be written"


def cache_root() -> Path:
    """The root folder of aligncore's caches (see the module docstring)."""
    if os.environ.get(CACHE_DIR_ENV):
        return Path(os.environ[CACHE_DIR_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "aligncore"


def cache_dir() -> Path:
    """The folder of this JAX and jaxlib version's compiled programs."""
    import jax
    from jaxlib.version import __version__ as jaxlib_version

    return cache_root() / f"jax-{jax.__version__}-jaxlib-{jaxlib_version}"


def disabled(no_cache: bool = False) -> bool:
    """Whether the cache is off: ``--no-cache`` or ``ALIGNCORE_NO_CACHE`` set to anything but ``0`` or empty."""
    return no_cache or os.environ.get(NO_CACHE_ENV, "") not in ("", "0")


def enable(no_cache: bool = False) -> Path | None:
    """Point JAX's persistent cache at :func:`cache_dir`; the folder, or None when off or unusable."""
    if disabled(no_cache):
        return None
    path = cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
        if not os.access(path, os.W_OK | os.X_OK):
            raise PermissionError(13, "not writable", str(path))
    except OSError as e:
        print(
            f"aligncore: warning: compilation cache off ({e.strerror or e}: {str(path)!r}); every run compiles", file=sys.stderr
        )
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


def _why(text: str) -> str:
    """The cause in a warning of an entry not written (``OSError: [Errno 28] No space left on device``), cut short."""
    if _WRITE_ERROR in text:
        why = text.split("': ", 1)[-1]
    else:
        why = text.split(f"{_NOT_WRITTEN} (", 1)[-1].rsplit(")", 1)[0]
    return why if len(why) <= 160 else why[:160] + "..."


@contextlib.contextmanager
def watched(path: Path | None):
    """Run the block; if JAX could not read an entry of the cache ``path``, clear it afterwards, with a note.

    JAX's own warning for each unreadable entry is replaced by that one note; its warnings for
    each entry it could not write (a full disk), and the kept programs' own, by one warning line
    at the end. Every other warning of aligncore's (``aligncore: ...``) is printed as its one line,
    without Python's source line.
    """
    if path is None:
        yield
        return
    seen, unwritten = [], []
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        text = str(message)
        if _READ_ERROR in text:
            seen.append(text)
        elif _WRITE_ERROR in text or (text.startswith(_KEPT) and _NOT_WRITTEN in text):
            unwritten.append(text)
        elif text.startswith("aligncore:"):
            print(text, file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("always", message=_READ_ERROR)
            warnings.filterwarnings("always", message=_WRITE_ERROR)
            warnings.showwarning = show
            yield
    finally:
        warnings.showwarning = shown
        if unwritten:
            print(
                f"aligncore: warning: {len(unwritten)} programs could not be written to the compilation cache "
                f"{str(path)!r} ({_why(unwritten[0])}); this run compiled them, and the next one compiles them again",
                file=sys.stderr,
            )
        if seen:
            shutil.rmtree(path, ignore_errors=True)
            print(
                f"aligncore: note: {len(seen)} entries of the compilation cache {str(path)!r} were unreadable "
                "(recompiled); the cache was cleared and fills again on the next run",
                file=sys.stderr,
            )
