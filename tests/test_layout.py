"""The package's three parts: the method (tdcr_lite's own modules) never imports the paper's reproduction
(tdcr_lite.paper) or the course's tools (tdcr_lite.course), and the course never imports the paper. The command line
(cli, __main__) is the front door to all three. The studies beside the package (studies/) import it; no module of
the package imports a study (a study's command reaches the command line as an entry point)."""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "tdcr_lite"
ENTRY_POINTS = {"cli.py", "__main__.py"}


def imported_modules(path: Path, root: Path = PACKAGE) -> set:
    """Absolute names of every module a file of the package at root imports (relative imports resolved;
    `from X import y` also yields X.y, since y may be a module)."""
    package = ["tdcr_lite"] + list(path.relative_to(root).parent.parts)
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            names.add(module)
            names |= {f"{module}.{a.name}" for a in node.names}
    return names


def violations(part: Path, forbidden: tuple) -> list:
    return [f"{p.relative_to(PACKAGE.parent)} imports {m}" for p in sorted(part.glob("*.py"))
            if p.name not in ENTRY_POINTS for m in sorted(imported_modules(p))
            if any(m == f or m.startswith(f + ".") for f in forbidden)]


def test_the_method_imports_neither_the_paper_nor_the_course():
    assert violations(PACKAGE, ("tdcr_lite.paper", "tdcr_lite.course")) == []


def test_the_course_does_not_import_the_paper():
    assert violations(PACKAGE / "course", ("tdcr_lite.paper",)) == []


def test_the_rule_sees_relative_and_absolute_imports(tmp_path, monkeypatch):
    """The check itself: a method module importing the paper, either way, is caught."""
    for source in ("from .paper import config\n", "from . import paper\n", "import tdcr_lite.paper.config\n",
                   "from tdcr_lite.course.widgets import segment\n"):
        fake = PACKAGE / "_layout_probe.py"
        monkeypatch.setattr(Path, "glob", lambda self, pattern: iter([fake]))
        monkeypatch.setattr(Path, "read_text", lambda self, *a, **k: source)
        assert violations(PACKAGE, ("tdcr_lite.paper", "tdcr_lite.course")), source


@pytest.mark.parametrize("part", ["paper", "course"])
def test_each_part_is_a_package(part):
    assert (PACKAGE / part / "__init__.py").is_file()


def test_nothing_imports_the_front_door():
    """The command line only parses and dispatches: no module of the package (but `__main__`) builds on it, so its
    logic cannot hide there."""
    users = [f"{p.relative_to(PACKAGE.parent)}" for p in sorted(PACKAGE.rglob("*.py")) if p.name != "__main__.py"
             and p.name != "cli.py" and any(m == "tdcr_lite.cli" or m.startswith("tdcr_lite.cli.")
                                            for m in imported_modules(p))]
    assert users == []


def import_cycles(package: Path = PACKAGE) -> list:
    """Every import circle among the package's modules (function-level imports included), each as the sorted list
    of the modules on it: the strongly connected components of the import graph with more than one module."""
    paths = {".".join(p.relative_to(package.parent).with_suffix("").parts).removesuffix(".__init__"): p
             for p in package.rglob("*.py")}
    graph = {m: sorted(i for i in imported_modules(p, package) if i in paths and i != m) for m, p in paths.items()}
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while not component or component[-1] != v:
                component.append(stack.pop())
                on.discard(component[-1])
            if len(component) > 1:
                out.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    assert import_cycles() == []


def test_the_circle_check_finds_a_circle(tmp_path):
    package = tmp_path / "tdcr_lite"
    (package / "paper").mkdir(parents=True)
    for name, source in (("__init__.py", ""), ("a.py", "from .paper import b\n"), ("paper/__init__.py", ""),
                         ("paper/b.py", "def f():\n    from ..c import g\n"), ("c.py", "from . import a\n")):
        (package / name).write_text(source)
    assert import_cycles(package) == [["tdcr_lite.a", "tdcr_lite.c", "tdcr_lite.paper.b"]]


def test_the_main_job_holds_the_paper_s_stages_and_no_study():
    """Table I, Fig. 1-5, the ablation, the start, the setpoint hold, the calibration, the dataset check and the
    retrain live in tdcr_lite.paper; every study (the claims table among them) lives in studies/."""
    main_job = {p.stem for p in (PACKAGE / "paper").glob("*.py")}
    assert main_job >= {"reproduce", "table1", "setpoint", "sweeps", "jacobian_sweep", "retrain"}
    assert "claims" not in main_job and (STUDIES_ROOT / "claims.py").is_file()


STUDIES_ROOT = PACKAGE.parent / "studies"


def test_the_package_never_imports_the_studies_beside_it():
    found = [f"{p.relative_to(PACKAGE.parent)} imports {m}" for p in sorted(PACKAGE.rglob("*.py"))
             for m in sorted(imported_modules(p)) if m == "studies" or m.startswith("studies.")]
    assert found == []
    moved = ("seeds", "breakdown", "heldout", "diversity", "seed_tuning", "tuning", "oracle_floor", "mpc", "oracle",
             "claims")
    assert all((STUDIES_ROOT / f"{m}.py").is_file() for m in moved)
    assert not any((PACKAGE / "paper" / f"{m}.py").exists() or (PACKAGE / f"{m}.py").exists() for m in moved)


def test_every_study_command_is_an_entry_point_the_parser_finds():
    """pyproject.toml's tdcr_lite.commands entry points name existing add_command functions of studies/, and the
    installed package's parser has each command."""
    import importlib
    import tomllib

    from tdcr_lite.cli import COMMANDS_GROUP, build_parser

    points = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["project"]["entry-points"][COMMANDS_GROUP]
    commands = build_parser()._subparsers._group_actions[0].choices
    for name, target in points.items():
        module, function = target.split(":")
        assert module.startswith("studies.") and callable(getattr(importlib.import_module(module), function)), target
        assert name in commands, name


def test_no_notebook_imports_a_study():
    """The course calls the package; the studies' numbers reach it as stored files."""
    import json

    found = []
    for nb in sorted((PACKAGE.parent / "notebooks").glob("*.ipynb")):
        for cell in json.loads(nb.read_text())["cells"]:
            if cell["cell_type"] == "code":
                found += [f"{nb.name}: {line.strip()}" for line in "".join(cell["source"]).splitlines()
                          if line.strip().startswith(("import studies", "from studies"))]
    assert found == []
