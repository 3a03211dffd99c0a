"""JAX's persistent compilation cache (aligncore.io.compile_cache): where it lives, how it is turned off, and bad caches."""

import os
import warnings

import pytest

from aligncore.io import compile_cache

SMALL_COMPARE = ["compare", "--schemes", "two-position", "--runs", "8", "--time", "60", "--no-figures"]


def test_the_cache_folder_is_per_version_under_the_users_cache(monkeypatch, tmp_path):
    import jax

    monkeypatch.delenv(compile_cache.CACHE_DIR_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compile_cache.cache_dir().parent == tmp_path / "aligncore"
    assert compile_cache.cache_dir().name.startswith(f"jax-{jax.__version__}-jaxlib-")
    monkeypatch.setenv(compile_cache.CACHE_DIR_ENV, str(tmp_path / "mine"))
    assert compile_cache.cache_dir().parent == tmp_path / "mine"


@pytest.mark.parametrize("flag, env, off", [(True, "", True), (False, "1", True), (False, "0", False), (False, "", False)])
def test_no_cache_turns_it_off(monkeypatch, flag, env, off):
    monkeypatch.setenv(compile_cache.NO_CACHE_ENV, env)
    assert compile_cache.disabled(flag) is off
    if off:
        assert compile_cache.enable(flag) is None


def test_a_folder_that_cannot_be_made_is_skipped_with_one_line(monkeypatch, tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    monkeypatch.setenv(compile_cache.CACHE_DIR_ENV, str(tmp_path / "afile"))
    monkeypatch.delenv(compile_cache.NO_CACHE_ENV, raising=False)
    assert compile_cache.enable() is None
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aligncore: warning: compilation cache off"), err


def test_unreadable_entries_clear_the_cache_once_with_a_note(tmp_path, capsys):
    path = tmp_path / "cache"
    path.mkdir()
    (path / "jit_f-123-cache").write_text("truncated")
    with compile_cache.watched(path):
        warnings.warn("Error reading persistent compilation cache entry for 'jit_f': error: incorrect header check")
        warnings.warn("Error reading persistent compilation cache entry for 'jit_g': error: incorrect header check")
        with pytest.warns(UserWarning, match="something else"):
            warnings.warn("something else")
    assert not path.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "2 entries of the compilation cache" in err[0] and "cleared" in err[0], err
    with compile_cache.watched(tmp_path):  # a good run leaves the cache alone
        pass
    assert tmp_path.exists() and capsys.readouterr().err == ""


@pytest.mark.slow
def test_a_second_process_reads_what_the_first_compiled(tmp_path, cli):
    env = {**os.environ, compile_cache.CACHE_DIR_ENV: str(tmp_path / "cache")}
    first = cli([*SMALL_COMPARE, "--out", "a"], tmp_path, env=env)
    assert first.returncode == 0, first.stderr
    entries = sorted(p.name for p in (tmp_path / "cache").rglob("*-cache"))
    kept = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cache").rglob("*.exported")}
    assert entries, "nothing was cached"
    assert sorted(n.split("-")[0] for n in kept) == ["chunk", "nominal_covariance"], kept  # traced programs kept too
    second = cli([*SMALL_COMPARE, "--out", "b"], tmp_path, env=env)
    assert second.returncode == 0 and "compilation cache" not in second.stderr, second.stderr
    assert sorted(p.name for p in (tmp_path / "cache").rglob("*-cache")) == entries  # read back, nothing new compiled
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cache").rglob("*.exported")} == kept  # nothing traced
    for name in ("summary.json", "curves.npz"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


@pytest.mark.slow  # compiles a compare from nothing
def test_without_the_caches_a_compare_writes_the_same_bits(tmp_path, cli):
    cached = cli([*SMALL_COMPARE, "--out", "on"], tmp_path)  # the test session's cache (through the environment)
    assert cached.returncode == 0, cached.stderr
    off = cli([*SMALL_COMPARE, "--out", "off", "--no-cache"], tmp_path)  # plain jit, compiled here
    assert off.returncode == 0, off.stderr
    for name in ("summary.json", "curves.npz"):
        assert (tmp_path / "on" / name).read_bytes() == (tmp_path / "off" / name).read_bytes()


def test_entries_that_cannot_be_written_are_one_warning_line(tmp_path, capsys):
    """Issue 39: a full disk gave about 28 lines of JAX's warnings (with their source lines); now one line."""
    path = tmp_path / "cache"
    path.mkdir()
    with compile_cache.watched(path):
        for name in ("jit_f", "jit_g", "jit_h"):
            warnings.warn(
                f"Error writing persistent compilation cache entry for '{name}': OSError: [Errno 28] No space left on device"
            )
        warnings.warn(
            "aligncore: warning: kept program '/c/programs/chunk-1.exported' could not be written ([Errno 28] No space "
            "left on device); the next process traces again"
        )
        warnings.warn("aligncore: warning: something of aligncore's own")
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "aligncore: warning: something of aligncore's own",
        f"aligncore: warning: 4 programs could not be written to the compilation cache {str(path)!r} (OSError: [Errno 28] "
        "No space left on device); this run compiled them, and the next one compiles them again",
    ], err
    assert path.exists()  # nothing unreadable: the cache stays
