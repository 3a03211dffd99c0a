"""A result folder as one unit: a lock against a second writer, and a manifest written last.

Each file is written atomically (:mod:`aligncore.io.atomic`), but a study writes several:
a kill between ``curves.npz`` and ``summary.json`` would leave halves of two studies side by
side. :func:`writing` first removes ``manifest.json``, then lets the caller write its files,
and writes the manifest (every file's size and SHA-256) only when all are in place; a reader
(:func:`check`) trusts a folder only when the manifest is there and every file matches it.

Why not a sibling folder renamed into place: the folder is also the user's (their own files
and the ``.partial`` checkpoints live in it), ``rename(2)`` cannot replace a folder that is
not empty, and moving the user's files across would itself be a step a kill can interrupt;
the lock is held on the folder's own inode, which a rename would swap under a waiting
writer. So a set is one by its manifest, and **a reader must check it**: read
``summary.json``/``curves.npz`` only from a folder whose ``manifest.json`` exists and lists
them with matching size and SHA-256 (:func:`check`; ``aligncore merge`` does). Without the
manifest, the folder may hold halves of two studies.

The lock (:func:`locked`) is an advisory ``flock`` on the folder itself (nothing is left
behind; the kernel releases it when the process dies, even by SIGKILL). A study holds it from
its first checkpoint to its last file, so two runs on one folder cannot mix their blocks.
"""

import contextlib
import hashlib
import json
import os
import time
from pathlib import Path

from .atomic import atomic_write_text

MANIFEST = "manifest.json"

try:
    import fcntl
except ImportError:  # not POSIX: no advisory locks; the manifest still guards readers
    fcntl = None


@contextlib.contextmanager
def locked(out_dir, wait_s: float = 0.0):
    """Hold the exclusive lock of the existing folder ``out_dir`` inside the ``with`` block.

    Args:
        out_dir: the result folder (must exist).
        wait_s: how long to wait for another holder, s (0: refuse at once).

    Raises:
        ValueError: another process holds the folder for longer than ``wait_s``.
    """
    out = Path(out_dir)
    if fcntl is None:
        yield out
        return
    fd = os.open(out, os.O_RDONLY)
    try:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise ValueError(
                        f"out: {str(out)!r} is in use by another aligncore run; wait for it to finish or choose another --out"
                    ) from None
                time.sleep(0.05)
        yield out
    finally:
        os.close(fd)


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


#: The previous set's manifest while a new set is written: which files a kill left as stale results.
PREVIOUS = ".manifest.previous.json"


def _listed(path: Path) -> dict:
    """The ``files`` of a manifest at ``path`` (name -> bytes, sha256), or {} when it is missing or unreadable."""
    try:
        files = json.loads(path.read_text())["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return files if isinstance(files, dict) else {}


def _unchanged(path: Path, meta) -> bool:
    try:
        return path.is_file() and path.stat().st_size == meta.get("bytes") and _digest(path) == meta.get("sha256")
    except (OSError, AttributeError):
        return False


@contextlib.contextmanager
def writing(out_dir):
    """Write a set of result files into ``out_dir`` as one; the block yields a list to append their names to.

    The old manifest goes first, with the temporary files a killed writer left behind
    (``.NAME.*.tmp``; the caller holds the folder's lock); the new manifest, naming every
    appended file, is written when the block ends without an exception (and its name
    appended to the list last).

    Files of the previous set that the new one does not write again (the figures of an earlier
    study beside a new ``figures=False`` one) are stale results: they are removed before the new
    manifest is written, but only where they still match the previous manifest; any other file
    in the folder is the user's and stays. The previous manifest is kept as ``PREVIOUS`` until the
    new set is complete, so a set whose writing was killed is cleaned up by the next one.
    """
    out = Path(out_dir)
    previous = _listed(out / MANIFEST) or _listed(out / PREVIOUS)
    if previous:
        atomic_write_text(out / PREVIOUS, json.dumps({"files": previous}, indent=1, sort_keys=True) + "\n")
    with contextlib.suppress(FileNotFoundError):
        os.unlink(out / MANIFEST)
    for stale in out.glob(".*.tmp"):
        with contextlib.suppress(OSError):
            stale.unlink()
    names = []
    yield names
    for n, meta in previous.items():
        if n not in names and n != MANIFEST and Path(n).name == n and _unchanged(out / n, meta):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(out / n)
    files = {n: {"bytes": (out / n).stat().st_size, "sha256": _digest(out / n)} for n in names}
    atomic_write_text(out / MANIFEST, json.dumps({"files": files}, indent=1, sort_keys=True) + "\n")
    with contextlib.suppress(FileNotFoundError):
        os.unlink(out / PREVIOUS)
    names.append(MANIFEST)


def check(out_dir, names) -> Path:
    """``out_dir`` if its manifest lists each of ``names`` and every listed file matches; else ValueError.

    The message says which file is missing or changed, or that the set was never completed.
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise ValueError(f"{str(out)!r}: no such folder" if not out.exists() else f"{str(out)!r}: not a folder")
    try:
        files = json.loads((out / MANIFEST).read_text())["files"]
    except FileNotFoundError:
        raise ValueError(
            f"{str(out)!r}: no {MANIFEST}: its results were never completed (interrupted while being "
            "written?); run that study again"
        ) from None
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{str(out / MANIFEST)!r}: unreadable ({type(e).__name__}: {e}); run that study again") from None
    for n in names:
        if n not in files:
            raise ValueError(f"{str(out)!r}: {n} is not in its {MANIFEST}")
    for n, meta in files.items():
        p = out / n
        if not p.is_file() or p.stat().st_size != meta.get("bytes") or _digest(p) != meta.get("sha256"):
            raise ValueError(f"{str(p)!r} does not match {MANIFEST} (changed or replaced after the study wrote it)")
    return out
