"""What type checkers and IDEs read of ``aligncore`` is what it exports at runtime.

``aligncore/__init__.py`` exports its names lazily (``__getattr__``, so that ``import aligncore``
does not load JAX); its ``if TYPE_CHECKING:`` block spells the same exports as eager imports for
pyright, mypy and IDEs. These tests keep the two from drifting apart.
"""

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import aligncore as ac

INIT = Path(ac.__file__)


def _type_checking_imports(source=None):
    """``{public name: (module, attribute)}`` of the ``if TYPE_CHECKING:`` block of aligncore/__init__.py (or ``source``)."""
    tree = ast.parse(INIT.read_text() if source is None else source)
    blocks = [
        node
        for node in tree.body
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"
    ]
    assert len(blocks) == 1, "aligncore/__init__.py: expected one `if TYPE_CHECKING:` block"
    names = {}
    for stmt in blocks[0].body:
        assert isinstance(stmt, ast.ImportFrom) and stmt.level == 1, ast.unparse(stmt)
        for alias in stmt.names:
            # `import x as x`: the form pyright takes as a re-export
            assert alias.asname is not None, f"{ast.unparse(stmt)}: write `... as NAME` (a re-export)"
            assert alias.asname not in names, f"{alias.asname} imported twice"
            names[alias.asname] = (stmt.module, alias.name)
    return names


def _public_module_definitions():
    """Public names that aligncore/__init__.py itself defines (functions, assignments), eagerly."""
    names = set()
    for node in ast.parse(INIT.read_text()).body:
        if isinstance(node, ast.FunctionDef):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return {n for n in names if not n.startswith("_")}


def test_type_checking_names_are_all():
    assert set(_type_checking_imports()) | _public_module_definitions() == set(ac.__all__)
    assert not set(_type_checking_imports()) & _public_module_definitions()


def test_type_checking_names_are_the_lazy_objects():
    for name, (module, attr) in _type_checking_imports().items():
        if module is None:  # from . import physics as physics
            static = importlib.import_module(f"aligncore.{attr}")
        else:
            static = getattr(importlib.import_module(f"aligncore.{module}"), attr)
        assert getattr(ac, name) is static, f"aligncore.{name}: the TYPE_CHECKING import names another object"


def test_the_block_is_not_run_and_import_stays_light():
    """The block is for checkers only: a plain ``import aligncore`` loads neither JAX nor a subpackage."""
    script = (
        "import sys, aligncore\n"
        "loaded = sorted(m for m in sys.modules if m == 'jax' or m.startswith(('jax.', 'aligncore.')))\n"
        "print(loaded)"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, env={"PYTHONPATH": str(INIT.parents[1])}
    ).stdout
    assert out.strip() == "[]"


def test_the_check_fails_on_a_stale_name():
    """A planted mismatch (a TYPE_CHECKING line left behind by a renamed export) is caught."""
    planted = INIT.read_text().replace("resolve as load_imu\n", "resolve as load_imu_file\n", 1)
    assert planted != INIT.read_text()
    names = set(_type_checking_imports(planted)) | _public_module_definitions()
    assert names ^ set(ac.__all__) == {"load_imu", "load_imu_file"}


def _jaxtyped_in_ci(text):
    """The modules of ``JAXTYPED=...`` in .ci/run's text (backslash-continued lines)."""
    value = text.replace("\\\n", "").split("JAXTYPED=", 1)[1].split("\n", 1)[0]
    return set(value.split(","))


def test_the_jaxtyping_hook_covers_the_annotated_modules():
    """.ci/run's jaxtyping hook names exactly the modules whose signatures carry jaxtyping annotations."""
    root = INIT.parents[1]
    annotated = {
        ".".join(p.relative_to(root).with_suffix("").parts)
        for p in (root / "aligncore").rglob("*.py")
        if "from jaxtyping import" in p.read_text()
    }
    ci = (root / ".ci" / "run").read_text()
    assert len(annotated) >= 10
    assert _jaxtyped_in_ci(ci) == annotated
    planted = ci.replace("aligncore.filter.runs\n", "aligncore.filter.run\n", 1)
    assert planted != ci and _jaxtyped_in_ci(planted) != annotated
