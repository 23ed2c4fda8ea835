"""The API reference (``make docs``): its docstring examples run, its pages render cleanly.

The modules are the ones the Makefile's ``API_MODULES`` names (the study layer and the
control library) with their submodules.
"""
import doctest
import importlib
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def api_modules(pages_only=False):
    """The Makefile's ``API_MODULES`` and every submodule of them, by name (``pages_only``:
    those pdoc gives a page: a package with ``__all__`` is one page, its public names)."""
    line = next(l for l in (ROOT / "Makefile").read_text().splitlines()
                if l.startswith("API_MODULES"))
    names = line.split(":=", 1)[1].split()
    out = []
    for name in names:
        out.append(name)
        package = importlib.import_module(name)
        if hasattr(package, "__path__") and not (pages_only and hasattr(package, "__all__")):
            out += [f"{name}.{m.name}" for m in pkgutil.iter_modules(package.__path__)]
    return out


def test_the_reference_covers_the_study_layer_and_the_control_library():
    names = api_modules()
    assert "pipeline.study" in names and "pipeline.control.simulate" in names


@pytest.mark.parametrize("name", api_modules())
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    failures, _ = doctest.testmod(module, optionflags=doctest.ELLIPSIS)[:2]
    assert failures == 0


def test_examples_exist_where_a_reader_starts():
    tried = sum(doctest.testmod(importlib.import_module(n), optionflags=doctest.ELLIPSIS,
                                report=False).attempted
                for n in ("pipeline.study", "pipeline.control.design",
                          "pipeline.control.switching", "pipeline.control.simulate"))
    assert tried >= 20


# Marks a numpydoc docstring leaves in pdoc's page when it is written so pdoc misreads it:
# an inline literal broken over two lines, an rST role pdoc does not know.
LEFTOVER = re.compile(r"``|:(func|class|mod|meth|attr|data|obj):`")
# Modules whose page is known to show such marks (strict: a fixed one must leave the list).
BROKEN = {}


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    pytest.importorskip("pdoc")
    out = tmp_path_factory.mktemp("api")
    line = next(l for l in (ROOT / "Makefile").read_text().splitlines()
                if l.startswith("API_MODULES"))
    subprocess.run([sys.executable, "-m", "pdoc", "--docformat", "numpy", "-t",
                    "pipeline/present/templates/pdoc", "-o", str(out),
                    *line.split(":=", 1)[1].split()], check=True, cwd=ROOT)
    return out


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(
    strict=True, reason=BROKEN[n])) if n in BROKEN else n for n in api_modules(pages_only=True)])
def test_page_shows_no_rst_marks(pages, name):
    page = pages / (name.replace(".", "/") + ".html")
    assert page.is_file()
    text = re.sub(r"<(pre|script|style)\b.*?</\1>", " ", page.read_text(), flags=re.S)
    text = re.sub(r"<[^>]+>", " ", text)
    bad = [text[max(0, m.start() - 40):m.end() + 40] for m in LEFTOVER.finditer(text)]
    assert not bad, bad[:3]


LISTS = {"Parameters", "Returns", "Raises", "Yields", "Attributes", "Other Parameters", "Warns"}


def prose_in_lists(module):
    """Paragraphs a docstring puts, unindented, inside a Parameters/Returns/Raises list:
    pdoc renders each of their lines as an entry of the list (put them before the list)."""
    import ast
    tree = ast.parse(Path(module.__file__).read_text(encoding="utf-8"))
    bad = []
    for node in ast.walk(tree):
        if not isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.Module)):
            continue
        lines, section = (ast.get_docstring(node) or "").splitlines(), None
        for i, line in enumerate(lines):
            if i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip()):
                section = line.strip()
            elif (section in LISTS and line and not line.startswith(" ")
                  and not re.fullmatch(r"-{3,}", line.strip()) and not lines[i - 1].strip()):
                bad.append(f"{getattr(node, 'name', '<module>')}: {line[:60]}")
    return bad


BROKEN_LISTS = {}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(
    strict=True, reason=BROKEN_LISTS[n])) if n in BROKEN_LISTS else n for n in api_modules()])
def test_no_paragraph_inside_a_parameter_list(name):
    assert prose_in_lists(importlib.import_module(name)) == []
