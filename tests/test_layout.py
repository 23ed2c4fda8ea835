"""The layout's rule: folders by what they know, lower layers never import upper ones, no
import circles (the contracts in pyproject.toml's [tool.importlinter], run by lint-imports)."""
import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def test_the_import_contracts_hold():
    proc = subprocess.run([str(LINT), "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "4 kept, 0 broken" in proc.stdout


def _imports(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            yield node.level, node.module
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield 0, alias.name


def test_the_library_uses_absolute_imports_and_the_chapters_only_the_public_layers():
    """Absolute imports make every file's layer visible at its top; chapter scripts are
    clients of the library and the replication, never of its plumbing (runtime, stages)."""
    relative = [str(p.relative_to(ROOT)) for p in (ROOT / "pipeline").rglob("*.py")
                if any(level for level, _ in _imports(p))]
    assert relative == []
    plumbing = [(p.name, m) for p in (ROOT / "chapters").glob("*.py") for _, m in _imports(p)
                if m.startswith(("pipeline.stages", "pipeline.cli"))]
    assert plumbing == []


def test_importing_the_study_api_loads_no_heavy_dependency():
    """`from pipeline import run_study` stays cheap: python-control, matplotlib, numba,
    pandas and rerun are imported where first needed, not at import."""
    code = ("import sys; from pipeline import run_study, Study, Lqr; "
            "print(' '.join(m for m in ('control', 'matplotlib', 'numba', 'pandas', 'rerun', "
            "'scipy.integrate', 'scipy.optimize') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, check=True)
    assert proc.stdout.strip() == ""
