"""The docs site's API reference documents every public name, and only those (as tests/test_api.py pins the README)."""

import re
import sys
from pathlib import Path

import pytest
from test_prose import resolves

import aligncore as ac
import optimize

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _documented(page):
    """What each ``::: dotted.name`` line of the page names (mkdocstrings' directive), resolved."""
    targets = re.findall(r"^::: ([\w.]+)$", (DOCS / "api" / page).read_text(), flags=re.MULTILINE)
    assert len(targets) == len(set(targets))
    objects = {t: resolves(t, value=True) for t in targets}
    assert all(o is not None for o in objects.values()), [t for t, o in objects.items() if o is None]
    return objects


@pytest.mark.parametrize("package,page", [(ac, "aligncore.md"), (optimize, "optimize.md")])
def test_the_api_reference_is_the_packages_all(package, page):
    documented = _documented(page)
    public = {n: getattr(package, n) for n in package.__all__ if type(getattr(package, n)).__name__ != "module"}
    assert {id(o) for o in documented.values()} == {id(o) for o in public.values()}, sorted(
        set(public) - {t.rpartition(".")[2] for t in documented}
    )


def test_a_name_left_out_of_the_reference_is_found(tmp_path, monkeypatch):
    page = (DOCS / "api" / "optimize.md").read_text().replace("::: optimize.minimize\n", "")
    (tmp_path / "api").mkdir()
    (tmp_path / "api" / "optimize.md").write_text(page)
    monkeypatch.setattr(sys.modules[__name__], "DOCS", tmp_path)
    with pytest.raises(AssertionError, match="minimize"):
        test_the_api_reference_is_the_packages_all(optimize, "optimize.md")


def test_the_guides_file_examples_are_what_the_readers_take():
    import numpy as np

    from aligncore.io import imu_files, scheme_files
    from aligncore.physics import scheme, sensor_errors

    blocks = re.findall(r"```toml\n(.*?)```", (DOCS / "guide.md").read_text(), flags=re.DOTALL)
    assert len(blocks) == 2
    assert scheme_files.dumps(scheme_files.loads(blocks[0])) == scheme_files.dumps(scheme.preset("two-position"))
    shown, paper = imu_files.loads(blocks[1]), sensor_errors.preset("paper")
    for a, b in zip(shown, paper):
        np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-6)
