"""Rewrite README's generated Fidelity block (between ``<!-- fidelity:begin`` and
``<!-- fidelity:end -->``) from the comparison and claims CSVs: by default the golden ones
(``tests/golden/``), or a ``reports/`` folder given as the argument.

    python chapters/fidelity.py            # from tests/golden
    python chapters/fidelity.py reports    # from a full run
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from pipeline.replication import summary

ROOT = Path(__file__).resolve().parents[1]


def block(source=None):
    if source is not None:
        return summary.fidelity_from_reports(Path(source))
    with tempfile.TemporaryDirectory() as tmp:
        return summary.fidelity_from_reports(summary.golden_reports(ROOT / "tests/golden", tmp))


def rewrite(readme, text):
    s = readme.read_text(encoding="utf-8")
    a = s.index(summary.FIDELITY_BEGIN)
    b = s.index(summary.FIDELITY_END) + len(summary.FIDELITY_END)
    readme.write_text(s[:a] + text + s[b:], encoding="utf-8")


if __name__ == "__main__":
    rewrite(ROOT / "README.md", block(sys.argv[1] if len(sys.argv) > 1 else None))
    print("README.md: Fidelity block rewritten")
