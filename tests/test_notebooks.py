"""Every notebook runs top to bottom with small sizes (its first code cell replaced)."""

import ast
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
SMALL = {
    "01_error_terms": {"ALIGNMENT_TIME_S": 120.0, "SAMPLE_RATE_HZ": 100.0},
    "02_scheme_comparison": {"N_RUNS": 16, "ALIGNMENT_TIME_S": 120.0},
    "03_scheme_design": {"ALIGNMENT_TIME_S": 120.0, "GRID": 2, "ITERATIONS": 2, "N_RUNS": 8},
    "04_error_budget": {"ALIGNMENT_TIME_S": 120.0},
    "05_design_for_practice": {"ALIGNMENT_TIME_S": 120.0, "TIMES": "120,180", "ITERATIONS": 1, "N_RUNS": 8},
}


PUBLIC = {"aligncore", "optimize"}


def test_notebooks_use_only_the_public_api():
    """Notebooks import the packages, never their modules, and use only the names in ``__all__``."""
    import aligncore
    import optimize

    exported = {"aligncore": set(aligncore.__all__), "optimize": set(optimize.__all__)}
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        aliases = {}
        for cell in (c for c in nb.cells if c.cell_type == "code"):
            tree = ast.parse(cell.source)
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    for a in node.names:
                        if a.name.split(".")[0] in PUBLIC:
                            assert a.name in PUBLIC, f"{path.name}: imports the module {a.name}"
                            aliases[a.asname or a.name] = a.name
                elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in PUBLIC:
                    assert node.module in PUBLIC, f"{path.name}: imports from the module {node.module}"
                    bad = [a.name for a in node.names if a.name not in exported[node.module]]
                    assert not bad, f"{path.name}: {node.module} does not export {bad}"
            for node in ast.walk(tree):
                if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
                    assert node.attr in exported[aliases[node.value.id]], (
                        f"{path.name}: {node.value.id}.{node.attr} is not public"
                    )


def test_every_notebook_is_listed():
    assert sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb")) == sorted(SMALL)


@pytest.mark.slow  # a kernel process each, 8-12 s for 01-04 and 1.5 min for 05 with a warm cache
@pytest.mark.parametrize("name", sorted(SMALL))
def test_notebook_runs_with_small_sizes(name, tmp_path):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "code")
    sizes = {t.id for node in ast.parse(first.source).body if isinstance(node, ast.Assign) for t in node.targets}
    assert sizes == set(SMALL[name]), f"first code cell of {name} sets {sorted(sizes)}"
    # committed executed, with its full-size figures (they show on a code host without running)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code), f"{name}: committed with unexecuted cells"
    assert any("image/png" in o.get("data", {}) for c in code for o in c.get("outputs", [])), f"{name}: committed without figures"
    # the test session's compilation cache (its folder comes through the environment)
    first.source = "\n".join(
        ["from aligncore.io import compile_cache", "compile_cache.enable()"] + [f"{k} = {v!r}" for k, v in SMALL[name].items()]
    )
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
