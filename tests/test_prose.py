"""Prose cannot go stale: every ``aligncore.…``/``optimize.…`` dotted name and every repository path that
the docstrings, notebooks, README, CONTRIBUTING, docs, benchmarks and tests name resolves.

A dotted name resolves when its longest importable module prefix imports and the rest are attributes
(``getattr`` one after the other). The short forms resolve too: a quoted ``module.name`` whose first part
is a module of the two packages (``scheme.turntable_dcm``), a public name (``Design.save``) or, in a
module, one of its globals (``kf.align_increments``), and a Sphinx role (``:func:`minimize```) from the
module that holds it. A repository path is one that starts with a top-level folder of the repository
(``aligncore/``, ``tests/``, ``docs/``, ...) and must exist; a Markdown link's relative target must exist
beside the file that holds it. CHANGELOG.md is history and is not checked.
"""

import importlib
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOP = ("aligncore", "optimize", "tests", "benchmarks", "docs", "notebooks", ".ci")

DOTTED = re.compile(r"(?<![\w./-])(?:aligncore|optimize)(?:\.[A-Za-z_]\w*)+")  # not docs/api/optimize.md
PATH = re.compile(r"(?<![\w./-])(?:" + "|".join(re.escape(t) for t in TOP) + r")/[\w./-]*\w")
LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)\s]*)?\)")

# double backticks in docstrings, single ones in Markdown; the first part a lowercase or capitalised name
QUOTED = re.compile(r"(?<![\w`])``?((?:[A-Za-z_]\w*)(?:\.[A-Za-z_]\w*)+)(?:\(\S*?\))?``?(?!`)")
ROLE = re.compile(r":(func|meth|class|exc|mod|data|attr|obj):`~?\.?([\w.]+)`")

# dotted names that are not Python objects: entry-point groups, file names
NOT_PYTHON = {"aligncore.commands"}
FILE_SUFFIXES = {"json", "txt", "toml", "csv", "npz", "png", "md", "py", "ipynb", "yml", "yaml", "cfg"}


def _short_heads():
    """Every module's last name in the two packages, and their public names, each to what it may be."""
    heads = {}
    for package in ("aligncore", "optimize"):
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            parts = parts[:-1] if parts[-1] == "__init__" else parts
            heads.setdefault(parts[-1], []).append(".".join(parts))
        module = importlib.import_module(package)
        for name in module.__all__:
            heads.setdefault(name, []).append(f"{package}.{name}")
    return heads


_HEADS = {}


def resolves(dotted, value=False):
    """Whether ``dotted`` (e.g. ``aligncore.filter.align_recorded``) is a module or an attribute chain below one.

    With ``value``: what it names, or None.
    """
    parts = dotted.split(".")
    for n in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:n]))
        except ImportError:
            continue
        obj = _attrs(obj, parts[n:])
        return obj if value else obj is not None
    return None if value else False


def _attrs(obj, names):
    for attr in names:
        try:
            obj = getattr(obj, attr)
        except AttributeError:
            return None
    return obj


def _role_target(role, target, module):
    """What a Sphinx role's target names, seen from ``module``, or None.

    Looked up in the module's globals, its package, the package's other modules, the two packages' tops,
    absolutely, and for a bare method or attribute, on the module's classes.
    """
    first, *rest = target.split(".")
    starts = []
    if module is not None:
        scope = [module]
        is_package = hasattr(module, "__path__")
        package = module if is_package else importlib.import_module(module.__name__.rpartition(".")[0])
        scope.append(package)
        scope += [
            importlib.import_module(f"{package.__name__}.{f.stem}")
            for f in sorted(Path(package.__file__).parent.glob("*.py"))
            if f.stem not in ("__init__", "__main__")
        ]
        scope += [importlib.import_module("aligncore"), importlib.import_module("optimize")]
        starts = [vars(s)[first] for s in scope if first in vars(s)]
        if not rest and role in ("meth", "attr"):
            starts += [getattr(c, first) for c in vars(module).values() if isinstance(c, type) and first in vars(c)]
    kind = {
        "func": callable,
        "meth": callable,
        "class": lambda o: isinstance(o, type),
        "exc": lambda o: isinstance(o, type),
        "mod": lambda o: type(o).__name__ == "module",
    }.get(role)
    for obj in [*(_attrs(s, rest) for s in starts), resolves(target, value=True)]:
        if obj is not None and (kind is None or kind(obj)):
            return obj
    return None


def stale_names(text, where, base=ROOT, module=None, markdown=True):
    """The dotted names and repository paths in ``text`` that do not resolve, each as ``'where: name'``.

    Args:
        text: prose or source text.
        where: what to call the text in the report (a file, a notebook cell).
        base: the folder a Markdown link's relative target is read from.
        module: the module whose source ``text`` is, for its globals and its Sphinx roles; None: prose
            or a script.
        markdown: whether ``text`` is Markdown, whose links are checked (not Python source).
    """
    bad = []
    heads = _HEADS or _HEADS.update(_short_heads()) or _HEADS
    own = vars(module) if module is not None else {}
    if module is not None:  # in a module: its imported modules, its package's modules and the public names
        package = module.__name__.rpartition(".")[0]
        mine = module.__name__.rpartition(".")[2]
        heads = {
            h: [c for c in cs if c.rpartition(".")[0] in (package, "aligncore", "optimize") and h != mine]
            for h, cs in heads.items()
        }
    for name in sorted(set(QUOTED.findall(text))):
        first, _, rest = name.partition(".")
        if first in ("aligncore", "optimize") or rest.rpartition(".")[2] in FILE_SUFFIXES:
            continue  # the DOTTED check below; file names (``scheme.toml``)
        starts = [own[first]] if first in own and type(own[first]).__name__ == "module" else []
        starts += [resolves(h, value=True) for h in heads.get(first, [])] if first not in own else []
        if starts and all(_attrs(s, rest.split(".")) is None for s in starts if s is not None):
            bad.append(f"{where}: {name}")
    for role, target in sorted(set(ROLE.findall(text))) if module is not None else ():
        if _role_target(role, target, module) is None:
            bad.append(f"{where}: :{role}:`{target}`")
    for name in sorted(set(DOTTED.findall(text))):
        if name not in NOT_PYTHON and name.rpartition(".")[2] not in FILE_SUFFIXES and not resolves(name):
            bad.append(f"{where}: {name}")
    for match in PATH.finditer(text):
        path, after = match.group().rstrip("."), text[match.end() : match.end() + 1]
        looks_like_one = "." in path.rpartition("/")[2] or after == "/"  # a file, or a folder named as one
        template = after in ("{", "*") or text[match.end() : match.end() + 2] in ("/{", "/*")
        if looks_like_one and not template and not (ROOT / path).exists():
            bad.append(f"{where}: {path}")  # not a template (``f"aligncore/cores/{p}"``, ``logs_*.npz``)
    for target in sorted(set(LINK.findall(text))) if markdown else ():
        if "://" not in target and not target.startswith("mailto:") and not (base / target).exists():
            bad.append(f"{where}: link {target}")
    return bad


def _sources():
    """(where, text, folder, module, markdown) of every module, script, page and notebook cell."""
    for package in ("aligncore", "optimize"):
        for path in sorted((ROOT / package).rglob("*.py")):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
            module = None if path.stem == "__main__" else importlib.import_module(name)  # __main__ runs the CLI
            yield path.relative_to(ROOT).as_posix(), path.read_text(), path.parent, module, False
    scripts = [*sorted((ROOT / "benchmarks").rglob("*.py")), *sorted((ROOT / "tests").rglob("*.py"))]
    for path in scripts:  # read, never imported; this file plants stale names on purpose
        if path != Path(__file__).resolve():
            yield path.relative_to(ROOT).as_posix(), path.read_text(), path.parent, None, False
    pages = [
        ROOT / "README.md",
        ROOT / "CONTRIBUTING.md",
        *sorted((ROOT / "docs").rglob("*.md")),
        *sorted((ROOT / "benchmarks").rglob("*.md")),
    ]
    for path in pages:
        if path.exists():
            yield path.relative_to(ROOT).as_posix(), path.read_text(), path.parent, None, True
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        for i, cell in enumerate(json.loads(path.read_text())["cells"]):
            where = f"{path.relative_to(ROOT).as_posix()} cell {i}"
            yield where, "".join(cell["source"]), path.parent, None, cell["cell_type"] == "markdown"


def test_every_name_and_path_in_the_prose_resolves():
    checked = list(_sources())
    assert len(checked) > 100  # the sources are found: every module, page and notebook cell
    bad = sorted({b for where, text, base, module, md in checked for b in stale_names(text, where, base, module, md)})
    assert not bad, "stale names in the prose:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    "planted",
    [
        "see `align.align_log_auto`",
        "optimize.no_such_name",
        "aligncore.analysis",
        "written by benchmarks/no_such_script.py",
        "[the guide](no_such_page.md)",
    ],
)
def test_a_planted_stale_name_is_found(planted):
    text = f"Some prose naming `aligncore.filter.align_recorded` and tests/test_prose.py, then {planted}."
    assert stale_names(text, "planted") and all(b.startswith("planted: ") for b in stale_names(text, "planted"))
    assert stale_names("Prose naming `aligncore.filter.align_recorded`, optimize.minimize and tests/test_prose.py.", "ok") == []
