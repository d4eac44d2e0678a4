"""The ground floor (pile_task) imports nothing from the floors above it."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ABOVE = ("agents", "train", "eval")


def _imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module


@pytest.mark.parametrize("path", sorted((ROOT / "pile_task").rglob("*.py")),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_pile_task_imports_nothing_above_it(path):
    bad = [(n, m) for n, m in _imports(path) if m.split(".")[0] in ABOVE]
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"
