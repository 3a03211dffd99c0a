"""The result folder as one unit: its lock and its manifest."""

import subprocess
import sys
import textwrap

import pytest

from aligncore.io import output_sets


def test_a_second_holder_is_refused_and_the_lock_is_free_after(tmp_path):
    with output_sets.locked(tmp_path):
        with pytest.raises(ValueError, match=r"out: .* is in use by another aligncore run"):
            with output_sets.locked(tmp_path):
                pass
    with output_sets.locked(tmp_path):  # released
        pass


def test_the_lock_of_a_killed_process_is_released(tmp_path):
    code = textwrap.dedent(f"""
        import sys, time
        from aligncore.io import output_sets
        with output_sets.locked({str(tmp_path)!r}):
            print("held", flush=True)
            time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(ValueError, match="in use"):
            with output_sets.locked(tmp_path, wait_s=0.2):
                pass
    finally:
        proc.kill()
        proc.wait()
    with output_sets.locked(tmp_path, wait_s=5.0):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # the lock leaves nothing behind


def _write(out, files):
    with output_sets.writing(out) as written:
        for name, text in files.items():
            (out / name).write_text(text)
            written.append(name)
    return written


def test_the_manifest_is_written_last_and_checked_on_read(tmp_path):
    assert _write(tmp_path, {"summary.json": "{}", "curves.npz": "x"}) == ["summary.json", "curves.npz", "manifest.json"]
    assert output_sets.check(tmp_path, ["summary.json", "curves.npz"]) == tmp_path
    (tmp_path / "curves.npz").write_text("y")  # the new study's curves beside the old summary
    with pytest.raises(ValueError, match=r"curves\.npz' does not match manifest\.json"):
        output_sets.check(tmp_path, ["summary.json"])
    with pytest.raises(ValueError, match=r"other\.npz is not in its manifest\.json"):
        _write(tmp_path, {"curves.npz": "y"})
        output_sets.check(tmp_path, ["other.npz"])


def test_a_set_interrupted_while_written_has_no_manifest(tmp_path):
    (tmp_path / ".curves.npz.x1y2.tmp").write_text("left by a killed writer")
    _write(tmp_path, {"summary.json": "old"})
    assert not (tmp_path / ".curves.npz.x1y2.tmp").exists()
    with pytest.raises(KeyboardInterrupt):
        with output_sets.writing(tmp_path) as written:
            (tmp_path / "curves.npz").write_text("new")
            written.append("curves.npz")
            raise KeyboardInterrupt
    assert not (tmp_path / "manifest.json").exists()
    with pytest.raises(ValueError, match=r"no manifest\.json: its results were never completed"):
        output_sets.check(tmp_path, ["summary.json"])


def test_files_of_the_previous_set_that_the_new_one_does_not_write_are_removed(tmp_path):
    """Issue 39: an earlier study's figures do not stay beside a new figure-less one; the user's files stay."""
    _write(tmp_path, {"summary.json": "old", "curves.npz": "old", "fig_a.png": "old figure", "fig_b.png": "old figure"})
    (tmp_path / "notes.txt").write_text("the user's own")
    (tmp_path / "fig_b.png").write_text("edited by the user after the study")  # no longer the study's file
    assert _write(tmp_path, {"summary.json": "new", "curves.npz": "new"}) == ["summary.json", "curves.npz", "manifest.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curves.npz", "fig_b.png", "manifest.json", "notes.txt", "summary.json"]
    assert output_sets.check(tmp_path, ["summary.json", "curves.npz"]) == tmp_path


def test_a_set_killed_while_written_is_cleaned_up_by_the_next(tmp_path):
    _write(tmp_path, {"summary.json": "old", "fig_a.png": "old figure"})
    with pytest.raises(KeyboardInterrupt):
        with output_sets.writing(tmp_path) as written:
            (tmp_path / "summary.json").write_text("half")
            written.append("summary.json")
            raise KeyboardInterrupt
    assert (tmp_path / output_sets.PREVIOUS).exists()  # the killed writer's record of the old set
    _write(tmp_path, {"summary.json": "new"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["manifest.json", "summary.json"]
