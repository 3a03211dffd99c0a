"""Merging the parts of a split study: schemes are identified by their segments, missing runs are said."""

import json
import math

import pytest

import aligncore as ac
from aligncore.io import output_sets
from aligncore.physics import scheme

OPTS = dict(runs=108, time_s=60.0, imu="ideal", execution=ac.Execution(chunk_size=8), figures=False)


def _part(out, run_range, schemes=("two-position",), **kw):
    return ac.compare(list(schemes), run_range=run_range, out=out, **{**OPTS, **kw})


def _twin(name="two-position"):
    """A scheme called like the preset, but turning the other way."""
    s = scheme.preset("two-position", 60.0)
    segs = [
        scheme.Rotate(g.axis, -g.angle_rad, g.duration_s, g.ramp_s) if isinstance(g, scheme.Rotate) else g for g in s.segments
    ]
    return scheme.Scheme(name, segs)


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    d = tmp_path_factory.mktemp("parts")
    _part(d / "a", (0, 100))
    _part(d / "b", (100, 108))
    _part(d / "twin", (100, 108), schemes=[_twin()])
    _part(d / "renamed", (100, 108), schemes=[_twin("other")])
    return d


@pytest.mark.slow
def test_a_merged_study_is_a_part_like_any_other(parts, tmp_path):
    whole = ac.merge_studies([parts / "a", parts / "b"])
    assert whole.settings["missing_runs"] == []
    ac.compare(["two-position"], run_range=(0, 50 * 2), out=tmp_path / "first", **OPTS)
    first = ac.merge_studies([tmp_path / "first"])
    first.save(tmp_path / "merged", figures=False)
    again = ac.merge_studies([tmp_path / "merged", parts / "b"])
    assert again.table() == whole.table()
    assert again.settings["merged_from"] == [str(tmp_path / "first"), str(parts / "b")]


def test_a_merge_of_some_parts_names_the_missing_runs(parts, tmp_path):
    study = ac.merge_studies([parts / "b"])
    assert study.settings["missing_runs"] == [[0, 100]]
    study.save(tmp_path, figures=False)
    assert json.loads((tmp_path / "summary.json").read_text())["settings"]["missing_runs"] == [[0, 100]]


def test_two_schemes_under_one_name_are_not_merged(parts):
    with pytest.raises(ValueError, match=r"merge: scheme 'two-position' of .*twin' has other segments"):
        ac.merge_studies([parts / "a", parts / "twin"])


def test_parts_with_other_schemes_are_refused_by_name(parts):
    with pytest.raises(ValueError, match=r"merge: .*renamed' holds the schemes \['other'\], .*a' holds \['two-position'\]"):
        ac.merge_studies([parts / "a", parts / "renamed"])


def test_a_part_whose_outputs_were_not_completed_is_refused(parts, tmp_path):
    import shutil

    shutil.copytree(parts / "b", tmp_path / "b")
    (tmp_path / "b" / "manifest.json").unlink()
    with pytest.raises(ValueError, match=r"merge: .*b': no manifest\.json"):
        ac.merge_studies([parts / "a", tmp_path / "b"])


def test_a_truncated_curves_file_in_a_part_is_named(parts, tmp_path):
    """Issue 39: a part killed while writing curves.npz names that file, not only the folder's missing manifest."""
    import shutil

    shutil.copytree(parts / "b", tmp_path / "b")
    (tmp_path / "b" / "manifest.json").unlink()
    curves = tmp_path / "b" / "curves.npz"
    curves.write_bytes(curves.read_bytes()[:1000])
    with pytest.raises(ValueError, match=r"merge: curves file '.*b/curves\.npz': cannot read .*; .*b': no manifest\.json"):
        ac.merge_studies([parts / "a", tmp_path / "b"])


def test_a_one_run_part_has_finite_intervals(tmp_path):
    study = ac.compare(["two-position"], run_range=(100, 101), **{**OPTS, "runs": 101, "figures": True})
    f = study.result("two-position").final["yaw"]
    assert study.result("two-position").summary.count == 1
    assert all(math.isfinite(x) for x in (f["mean"], f["rms"], *f["rms_ci95"]))
    assert f["rms_ci95"][0] < f["rms"] < f["rms_ci95"][1]


def test_two_schemes_under_one_name_are_refused_in_one_study():
    with pytest.raises(ValueError, match=r"schemes: two different schemes are both named 'two-position'"):
        ac.compare(["two-position", _twin()], runs=8, time_s=60.0)
    with pytest.raises(ValueError, match=r"schemes: 'two-position' is listed twice"):
        ac.compare(["two-position", "two-position"], runs=8, time_s=60.0)


def test_a_study_on_a_folder_in_use_is_refused_before_it_runs(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with output_sets.locked(out):
        with pytest.raises(ValueError, match=r"out: .* is in use by another aligncore run"):
            ac.compare(["two-position"], out=out, **{**OPTS, "runs": 8})
    assert list(out.iterdir()) == []
