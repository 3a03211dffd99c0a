"""What a wheel holds: every package of the tree, not only the top-level ones."""

import fnmatch
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_of_the_tree_is_in_the_wheel():
    # setuptools' explicit `packages = [...]` takes no subpackage: such a wheel held aligncore/*.py
    # and nothing of filter/, physics/, ...
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "packages" not in config or config["packages"] == {"find": config["packages"]["find"]}
    include = config["packages"]["find"]["include"]
    packages = sorted(
        ".".join(p.parent.relative_to(ROOT).parts) for top in ("aligncore", "optimize") for p in (ROOT / top).rglob("__init__.py")
    )
    assert {"aligncore.filter", "aligncore._base", "optimize"} <= set(packages)
    assert [p for p in packages if not any(fnmatch.fnmatchcase(p, pat) for pat in include)] == []
