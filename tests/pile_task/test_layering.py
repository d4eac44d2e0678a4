"""The floors import nothing from the floors above them: pile_task (the ground floor) nothing
from agents, train or eval; agents nothing from train or eval. The one composition root is
``pile_task/cli.py``, which names the upper floors' commands as ``"module:attribute"``
strings and imports a command's module only when that command runs."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ABOVE = {"pile_task": ("agents", "train", "eval"), "agents": ("train", "eval")}
#: the CLI's registry of subcommands: the one place a lower floor names an upper one
COMPOSITION_ROOT = ROOT / "pile_task" / "cli.py"


def _imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module


def _files():
    return [(floor, p) for floor in ABOVE for p in sorted((ROOT / floor).rglob("*.py"))]


@pytest.mark.parametrize("floor, path", _files(), ids=lambda x: x if isinstance(x, str) else str(x.relative_to(ROOT)))
def test_a_floor_imports_nothing_above_it(floor, path):
    bad = [(n, m) for n, m in _imports(path) if m.split(".")[0] in ABOVE[floor]]
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"
    if path != COMPOSITION_ROOT:  # nor reaches them through importlib and a string
        text = path.read_text(encoding="utf-8")
        refs = re.findall(rf"[\"']((?:{'|'.join(ABOVE[floor])})\.[a-z_.]+:[A-Za-z_]+)[\"']", text)
        assert not refs, f"{path.relative_to(ROOT)} names {refs}"
