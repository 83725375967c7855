"""The package's three parts: the method (tdcr_lite's own modules) never imports the paper's reproduction
(tdcr_lite.paper) or the course's tools (tdcr_lite.course), and the course never imports the paper. The command line
(cli, __main__) is the front door to all three."""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "tdcr_lite"
ENTRY_POINTS = {"cli.py", "__main__.py"}


def imported_modules(path: Path) -> set:
    """Absolute names of every module a file imports (relative imports resolved; `from X import y` also yields
    X.y, since y may be a module)."""
    package = ["tdcr_lite"] + list(path.relative_to(PACKAGE).parent.parts)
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
