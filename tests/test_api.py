"""The public API is what the README documents: __all__ pinned to its tables, and usable as shown."""

import re
from pathlib import Path

import aligncore as ac
import optimize

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _documented(heading_cell):
    """Backticked names in the first column of the README table whose header starts with ``heading_cell``."""
    lines = README.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {heading_cell} |"))
    names = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        names += re.findall(r"`([A-Za-z_][A-Za-z0-9_]*)`", line.split("|")[1])
    return names


def test_aligncore_all_is_what_the_readme_documents():
    documented = _documented("name")
    assert len(documented) == len(set(documented))
    assert sorted(documented) == sorted(ac.__all__)
    assert all(hasattr(ac, n) for n in ac.__all__)


def test_optimize_all_is_what_the_readme_documents():
    documented = _documented("`optimize` name")
    assert sorted(documented) == sorted(optimize.__all__)
    assert all(hasattr(optimize, n) for n in optimize.__all__)


def test_public_types_refuse_bad_values():
    import pytest

    for build, msg in ((lambda: ac.Dwell(-5.0), "duration_s: must be > 0, got -5"),
                       (lambda: ac.Rotate("z", 0.0, 10.0), "angle_rad: a rotation needs a non-zero angle"),
                       (lambda: ac.Scheme("s", []), "segments: scheme 's' has no segments"),
                       (lambda: ac.RunConfig(time_s=float("nan")), "time_s: must be finite"),
                       (lambda: ac.FilterConfig(update_hz=-1.0), "filter.update_hz: must be > 0"),
                       (lambda: ac.Execution(chunk_size=2.5), "chunk_size: must be a whole number >= 1")):
        with pytest.raises(ValueError, match=re.escape(msg)):
            build()


def test_compare_in_a_few_lines(tmp_path):
    seen = []
    study = ac.compare(["two-position", "static"], imu="paper", runs=8, time_s=60.0, progress=seen.append)
    assert [r.scheme.name for r in study.results] == ["two-position", "static"]
    assert "two-position" in study.table() and "static" in study.table()
    assert [(p.scheme, p.done) for p in seen] == [("two-position", 0), ("two-position", 8), ("static", 0), ("static", 8)]
    assert seen[1].runs_per_s > 0 and seen[1].remaining_s == 0
    written = study.save(tmp_path / "out", figures=False)
    assert sorted(written) == ["curves.npz", "summary.json"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["curves.npz", "summary.json"]


def test_result_json_stays_strict_when_a_figure_is_not_finite(tmp_path):
    """The ideal IMU (a singular P0 of the sensor states) has no full-state NEES: null, and the file says so."""
    import json

    ac.compare(["two-position"], imu="ideal", runs=8, time_s=60.0, out=tmp_path / "out", figures=False)
    text = (tmp_path / "out" / "summary.json").read_text()
    data = json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(f"non-strict JSON: {c}")))
    paths = [v["path"] for v in data["non_finite_values"]]
    assert paths and all(p.startswith("/schemes/two-position/") for p in paths)
    assert any("full-state NEES" in p for p in paths), paths
