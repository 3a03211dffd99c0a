"""Traced programs kept on disk: read back without tracing, the same bits, and never an error."""

import warnings
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore.io import programs


class Out(NamedTuple):
    s: jax.Array
    none: None
    n: jax.Array


def _counted():
    traces = []

    def f(x, y):
        traces.append(1)
        return {"out": Out(jnp.sin(x) * y["a"], None, jnp.cumsum(x) @ y["m"]), "k": x.sum()}

    return f, traces


def _args(n=5):
    x = jnp.linspace(0.1, 1.0, n)
    return x, {"a": np.float64(3.0), "m": np.arange(n * 2.0).reshape(n, 2)}


def _same_bits(a, b):
    la, ta = jax.tree.flatten(a)
    lb, tb = jax.tree.flatten(b)
    return ta == tb and all(np.array_equal(np.asarray(u), np.asarray(v)) for u, v in zip(la, lb))


@pytest.fixture
def kept(tmp_path, monkeypatch):
    monkeypatch.setattr(programs, "folder", lambda: tmp_path / "programs")
    return tmp_path / "programs"


def test_a_kept_program_is_read_back_without_tracing_and_gives_the_bits_of_jit(kept):
    f, traces = _counted()
    ref = jax.jit(f)(*_args())
    first = programs.jit_on_disk("f", f, "static")(*_args())
    assert len(traces) == 2 and len(list(kept.glob("f-*.exported"))) == 1
    again = programs.jit_on_disk("f", f, "static")  # as in a new process: a new wrapper, nothing traced
    assert _same_bits(again(*_args()), ref) and _same_bits(first, ref)
    assert len(traces) == 2
    again(*_args(7))  # another shape: another program
    assert len(traces) == 3 and len(list(kept.glob("f-*.exported"))) == 2


@pytest.mark.parametrize("change", ["static", "source", "dtype"])
def test_anything_that_shapes_the_trace_gives_another_program(kept, monkeypatch, change):
    f, traces = _counted()
    programs.jit_on_disk("f", f, "static")(*_args())
    x, y = _args()
    if change == "static":
        programs.jit_on_disk("f", f, "other static")(x, y)
    elif change == "source":
        monkeypatch.setattr(programs, "_source_digest", lambda: "an edited module")
        programs.jit_on_disk("f", f, "static")(x, y)
    else:
        programs.jit_on_disk("f", f, "static")(x.astype(jnp.float32), y)
    assert len(traces) == 2 and len(list(kept.glob("f-*.exported"))) == 2


def test_inside_a_transformation_it_is_plain_jit(kept):
    f, traces = _counted()
    g = programs.jit_on_disk("f", f, "static")
    x, y = _args()
    grad = jax.grad(lambda x: g(x, y)["k"] + g(x, y)["out"].s.sum())(x)
    np.testing.assert_allclose(grad, 1.0 + 3.0 * np.cos(x), rtol=1e-14)
    assert not kept.exists()


@pytest.mark.parametrize("damage", [b"", b"not a program", None])
def test_an_unreadable_or_foreign_program_is_traced_again_and_replaced(kept, damage):
    f, traces = _counted()
    programs.jit_on_disk("f", f, "static")(*_args())
    (path,) = kept.glob("f-*.exported")
    if damage is None:  # a readable entry of another key under this name
        programs.jit_on_disk("f", f, "other")(*_args())
        other = next(p for p in kept.glob("f-*.exported") if p != path)
        path.write_bytes(other.read_bytes())
    else:
        path.write_bytes(damage)
    with pytest.warns(UserWarning, match=f"kept program {str(path)!r} is unreadable"):
        out = programs.jit_on_disk("f", f, "static")(*_args())
    assert _same_bits(out, jax.jit(f)(*_args()))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        programs.jit_on_disk("f", f, "static")(*_args())  # replaced: read back quietly


def test_a_folder_that_cannot_be_written_warns_and_runs(tmp_path, monkeypatch):
    (tmp_path / "afile").write_text("x")
    monkeypatch.setattr(programs, "folder", lambda: tmp_path / "afile" / "programs")
    f, _ = _counted()
    with pytest.warns(UserWarning, match="could not be written"):
        out = programs.jit_on_disk("f", f, "static")(*_args())
    assert _same_bits(out, jax.jit(f)(*_args()))


def test_it_follows_the_persistent_cache_and_is_off_without_it():
    root = jax.config.jax_compilation_cache_dir
    assert root and programs.folder() == Path(root) / programs.FOLDER  # the tests turn the cache on (conftest)
    try:
        jax.config.update("jax_compilation_cache_dir", None)
        assert programs.folder() is None
    finally:
        jax.config.update("jax_compilation_cache_dir", root)


def test_an_error_of_the_function_is_raised_and_what_export_cannot_keep_runs_as_jit(kept, monkeypatch):
    def bad(x):
        raise ValueError("x: refused")

    with pytest.raises(ValueError, match="x: refused"):
        programs.jit_on_disk("bad", bad, "static")(jnp.ones(3))

    def no_export(fun):
        raise TypeError("cannot serialise this")

    monkeypatch.setattr(jax.export, "export", no_export)
    f, traces = _counted()
    g = programs.jit_on_disk("f", f, "static")
    with pytest.warns(UserWarning, match="'f' is not kept on disk.*cannot serialise this"):
        out = g(*_args())
    assert _same_bits(out, jax.jit(f)(*_args())) and _same_bits(g(*_args()), out) and not kept.exists()


def test_a_kept_program_with_a_flipped_bit_is_traced_again_with_one_warning(kept):
    """Issue 39: a changed payload (the earth rate altered inside it gave other results, exit 0) fails its digest."""
    import pickle

    f, traces = _counted()
    ref = programs.jit_on_disk("f", f, "static")(*_args())
    (path,) = kept.glob("f-*.exported")
    entry = pickle.loads(path.read_bytes())
    payload = bytearray(entry["payload"])
    payload[len(payload) // 2] ^= 0x01  # one bit, deep inside the serialised program
    damaged = pickle.dumps({**entry, "payload": bytes(payload)})
    path.write_bytes(damaged)
    with pytest.warns(UserWarning, match=r"kept program .* is unreadable \(ValueError: its SHA-256 does not match") as w:
        out = programs.jit_on_disk("f", f, "static")(*_args())
    assert len(w) == 1 and "\n" not in str(w[0].message)
    assert _same_bits(out, ref) and path.read_bytes() != damaged  # traced again, and replaced:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        programs.jit_on_disk("f", f, "static")(*_args())


def test_the_key_does_not_hold_the_cache_folder(tmp_path):
    """Issue 39: a cache folder moved (ALIGNCORE_CACHE_DIR following it) keeps its programs' keys."""
    root = jax.config.jax_compilation_cache_dir
    leaves, treedef = jax.tree.flatten(_args())
    keys = []
    try:
        for where in ("a", "moved/b"):
            jax.config.update("jax_compilation_cache_dir", str(tmp_path / where))
            keys.append(programs.key("f", "static", leaves, treedef))
    finally:
        jax.config.update("jax_compilation_cache_dir", root)
    assert keys[0] == keys[1]
