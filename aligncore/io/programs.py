"""Traced programs kept on disk, so that a new process skips tracing and lowering (``jax.export``).

JAX's persistent compilation cache skips XLA's compile in a new process, but every process
still traces and lowers each program: about 2 s of the 2.5 s a warm ``compare`` spends
compiling. :func:`jit_on_disk` keeps the lowered program of a function as a
``jax.export.Exported``, in the folder ``programs/`` of JAX's persistent cache, and a later
process calls it without tracing. It is on exactly when JAX's persistent cache is
(``jax_compilation_cache_dir`` set: the CLI sets it, :func:`aligncore.io.compile_cache.enable`
from Python), so ``--no-cache`` turns off both.

A kept program is used only for a key that fixes its trace: the function's name and static
settings, the structure, shapes, dtypes and shardings of its arguments, the source of every
module of ``aligncore``, the versions of Python, JAX, jaxlib and NumPy, every JAX setting
and the devices. An edit to any module therefore traces again. The key holds nothing of where
the folder is (JAX's cache settings are left out), so a cache folder moved with
``ALIGNCORE_CACHE_DIR`` is used as it is. A program is written atomically, with the SHA-256 of
its payload checked on reading; one that cannot be read or does not match (a truncated, foreign
or changed file: a flipped bit would otherwise change results silently) is traced again and
replaced, with a one-line warning, never an error. Arguments that are tracers (the function called
inside ``jit``, ``grad`` or ``vmap``) and studies of several processes skip the disk: the
call is then plain ``jax.jit``, as it is for a program that ``jax.export`` cannot serialise (with a
warning).

The entries hold pickled pytree structures, so the folder is trusted as JAX's own cache
folder is (its entries are compiled machine code).
"""

import functools
import hashlib
import pickle
import platform
import sys
import warnings
from pathlib import Path
from typing import Callable, Hashable

import jax
import jax.core
import numpy as np
from jaxlib.version import __version__ as jaxlib_version

from .atomic import atomic_write_bytes

#: The folder of kept programs inside JAX's persistent cache folder.
FOLDER = "programs"
_FORMAT = 2  # 2: the payload carries its SHA-256
_SUFFIX = ".exported"


def folder() -> Path | None:
    """Where programs are kept now: ``programs/`` in JAX's persistent cache folder.

    None when that cache is off, or when this JAX lacks what the key or the files need.
    """
    root = getattr(jax.config, "jax_compilation_cache_dir")  # a holder attribute that the stubs lack; read() refuses it
    if not root:
        return None
    try:
        from jax._src.config import trace_context  # noqa: F401  (the thread-local settings of the key)
        from jax._src.export import serialization  # noqa: F401  (needs flatbuffers)
    except ImportError:
        return None
    return Path(root) / FOLDER


@functools.cache
def _source_digest() -> str:
    """SHA-256 of every module of the ``aligncore`` package (relative path and bytes)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


#: JAX settings of its persistent cache: where it is and what it keeps, never what a trace is. The
#: folder's own path in the key would trace every program again once the folder moves.
CACHE_SETTINGS = frozenset(
    {
        "jax_compilation_cache_dir",
        "jax_enable_compilation_cache",
        "jax_compilation_cache_max_size",
        "jax_persistent_cache_min_compile_time_secs",
        "jax_persistent_cache_min_entry_size_bytes",
        "jax_raise_persistent_cache_errors",
        "jax_explain_cache_misses",
    }
)


def _settings() -> str:
    """Every JAX setting but :data:`CACHE_SETTINGS`, global and thread-local (objects printed with an address only by type)."""
    from jax._src import config as jax_config

    def show(v):
        r = repr(v)
        return type(v).__name__ if " at 0x" in r else r

    local = tuple(show(v) for v in jax_config.trace_context())
    return repr((sorted((k, show(v)) for k, v in jax.config.values.items() if k not in CACHE_SETTINGS), local))


def _leaf_signature(x) -> str:
    """Shape, dtype and weak type (``jax.typeof``), and the sharding with its devices in order.

    A leaf on one device signs as on any one device: a one-device program is the same on each
    (a study runs it on every device, :func:`aligncore.studies.montecarlo.dispatch_chunk`), so one
    kept program serves them all.
    """
    sharding = getattr(x, "sharding", None)
    if isinstance(sharding, jax.sharding.SingleDeviceSharding):
        return f"{jax.typeof(x)!r}|one device"
    mesh = getattr(sharding, "mesh", None)
    if mesh is not None:
        devices = tuple(d.id for d in mesh.devices.flat)
    else:
        devices = tuple(sorted(d.id for d in sharding.device_set)) if sharding is not None else ()
    return f"{jax.typeof(x)!r}|{sharding!r}|{devices}"


def key(name: str, static: Hashable, leaves, treedef) -> str:
    """The hex key of ``name`` with the static settings ``static`` for these argument leaves and structure."""
    parts = [
        f"format {_FORMAT}",
        name,
        repr(static),
        str(treedef),
        *map(_leaf_signature, leaves),
        _source_digest(),
        sys.version,
        platform.machine(),
        jax.__version__,
        jaxlib_version,
        np.__version__,
        _settings(),
        repr([(d.platform, d.device_kind, d.id, d.process_index) for d in jax.devices()]),
    ]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _read(path: Path, want_key: str):
    """(Exported, output structure) from ``path``, or None when the file is missing or unreadable (with a warning)."""
    try:
        data = path.read_bytes()
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as e:
        warnings.warn(f"aligncore: warning: kept program {str(path)!r} could not be read ({e}); traced again", stacklevel=4)
        return None
    try:
        entry = pickle.loads(data)
        if entry["format"] != _FORMAT or entry["key"] != want_key:
            raise ValueError("it holds another program")
        payload = entry["payload"]
        if hashlib.sha256(payload).hexdigest() != entry["sha256"]:
            raise ValueError("its SHA-256 does not match: changed on disk")
        out_tree, exported = pickle.loads(payload)
        return jax.export.deserialize(bytearray(exported)), out_tree
    except Exception as e:  # any unreadable entry is traced again, never an error
        warnings.warn(
            f"aligncore: warning: kept program {str(path)!r} is unreadable ({type(e).__name__}: {e}); traced again and replaced",
            stacklevel=4,
        )
        return None


def _write(path: Path, want_key: str, exported, out_tree) -> None:
    payload = pickle.dumps((out_tree, bytes(exported.serialize())))
    entry = {"format": _FORMAT, "key": want_key, "sha256": hashlib.sha256(payload).hexdigest(), "payload": payload}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, pickle.dumps(entry))
    except OSError as e:
        warnings.warn(
            f"aligncore: warning: kept program {str(path)!r} could not be written ({e}); the next process traces again",
            stacklevel=4,
        )


def _export(fun: Callable, treedef, leaves):
    """(Exported, output structure) of ``fun`` on the arguments ``unflatten(treedef, leaves)``, taking flat leaves."""
    out_tree = []

    def flat(*xs):
        out, tree = jax.tree.flatten(fun(*jax.tree.unflatten(treedef, xs)))
        out_tree.append(tree)
        return tuple(out)

    exported = jax.export.export(jax.jit(flat))(*leaves)
    return exported, out_tree[0]


def jit_on_disk(name: str, fun: Callable, static: Hashable) -> Callable:
    """``jax.jit(fun)``, with its traced program kept on disk while JAX's persistent cache is on.

    Args:
        name: a name for the program's files (letters, digits, ``_``).
        fun: a pure function of array pytrees; everything else that shapes its trace must be in
            ``static`` or in the source of ``aligncore``.
        static: the settings closed over by ``fun`` (hashable, with a ``repr`` that holds them all).

    Returns:
        A function with ``fun``'s signature and results. On disk or not, it runs the same
        lowered program, so its results are the same bits.
    """
    jitted = jax.jit(fun)
    loaded = {}  # key -> (jitted call of the Exported, output structure), or None: plain jit

    def call(*args):
        where = folder()
        leaves, treedef = jax.tree.flatten(args)
        if where is None or jax.process_count() > 1 or any(isinstance(x, jax.core.Tracer) for x in leaves):
            return jitted(*args)
        k = key(name, static, leaves, treedef)
        if k not in loaded:
            path = where / f"{name}-{k[:40]}{_SUFFIX}"
            entry = _read(path, k)
            if entry is None:
                try:
                    entry = _export(fun, treedef, leaves)
                except Exception as e:  # what export cannot keep runs as plain jit
                    out = jitted(*args)  # an error of fun's own is raised here again
                    warnings.warn(f"aligncore: program {name!r} is not kept on disk ({type(e).__name__}: {e})", stacklevel=2)
                    loaded[k] = None
                    return out
                _write(path, k, *entry)
            loaded[k] = jax.jit(entry[0].call), entry[1]
        if loaded[k] is None:
            return jitted(*args)
        run, out_tree = loaded[k]
        return jax.tree.unflatten(out_tree, run(*leaves))

    return call
