"""Finished Monte Carlo blocks on disk, so an interrupted study resumes where it stopped.

Layout under the output folder: ``.partial/study.json`` (the settings and schemes the
blocks belong to) and ``.partial/<k>/block_<id>.npz`` per scheme k; every file is written
atomically, so a kill at any instant leaves only whole files.
"""

import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np

from .atomic import atomic_write_bytes, atomic_write_text

PARTIAL = ".partial"


def start(out: Path, study: dict, resume: bool) -> Path:
    """The checkpoint folder of ``study``; with ``resume`` it must hold the same study."""
    root = Path(out) / PARTIAL
    meta = root / "study.json"
    if resume:
        if not meta.exists():
            raise ValueError(f"resume: {str(root)!r} holds no interrupted study")
        try:
            old = json.loads(meta.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"resume: {str(meta)!r} is unreadable ({e})") from None
        if old != study:
            diff = sorted(k for k in set(old) | set(study) if old.get(k) != study.get(k))
            raise ValueError(f"resume: the interrupted study was run with other settings ({', '.join(diff)})")
    else:
        if root.exists():
            shutil.rmtree(root)
        root.mkdir(parents=True)
        atomic_write_text(meta, json.dumps(study, indent=1, sort_keys=True) + "\n")
    return root


def saver(root: Path, k: int):
    """A callback ``save(block_id, arrays)`` writing scheme k's finished blocks (name -> array)."""
    d = root / str(k)
    d.mkdir(parents=True, exist_ok=True)

    def save(block_id, arrays: dict):
        buf = io.BytesIO()
        np.savez(buf, allow_pickle=False, **{key: np.asarray(v) for key, v in arrays.items()})  # numbers only, never pickles
        atomic_write_bytes(d / f"block_{block_id}.npz", buf.getvalue())

    return save


def load(root: Path, k: int) -> dict:
    """Finished blocks of scheme k: block id -> the arrays :func:`saver` wrote."""
    out = {}
    for f in sorted((root / str(k)).glob("block_*.npz")):
        try:
            with np.load(f) as z:
                out[int(f.stem.split("_")[1])] = {key: z[key] for key in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise ValueError(
                f"resume: checkpoint {str(f)!r} is unreadable ({type(e).__name__}: {e}); delete that file to "
                "recompute its block, or run the study again without --resume"
            ) from None
    return out


def finish(root: Path) -> None:
    """Remove the checkpoint folder ``root`` of a finished study."""
    shutil.rmtree(root, ignore_errors=True)
