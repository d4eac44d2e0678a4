"""A command that needs an optional extra which is not installed says in one line which to
install, with exit status 1 (the extra's modules hidden from a fresh process)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from pile_task.extras import EXTRAS, MissingExtraError, require_extra


def _pile_without(modules: list[str], *argv: str) -> subprocess.CompletedProcess:
    hide = "".join(f"sys.modules[{m!r}] = None; " for m in modules)
    code = f"import sys; {hide}from pile_task.cli import run; run({list(argv)!r})"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("modules, argv, line", [
    (["fastapi"], ["operate"], "pile operate: error: MissingExtraError: pile operate needs the optional extra "
                               "'operate': pip install 'pile-task[operate]' (no module named 'fastapi')"),
    (["minari"], ["dataset", "export", "--runs", "runs/none"],
     "pile dataset: error: MissingExtraError: pile dataset needs the optional extra 'offline': pip install "
     "'pile-task[offline]' (no module named 'minari')"),
    (["ray"], ["eval", "--backend", "ray", "--agents", "heuristic", "--trials", "1"],
     "pile eval: error: MissingExtraError: --backend ray needs the optional extra 'ray': pip install "
     "'pile-task[ray]' (no module named 'ray')"),
    (["ray"], ["label", "--backend", "ray", "--scenes", "1"],
     "pile label: error: MissingExtraError: --backend ray needs the optional extra 'ray': pip install "
     "'pile-task[ray]' (no module named 'ray')"),
])
def test_a_missing_extra_is_named_in_one_line(modules, argv, line):
    res = _pile_without(modules, *argv)
    assert res.returncode == 1, res.stderr
    assert res.stderr.strip().splitlines() == [f"{line} (PILE_TRACEBACK=1 shows the traceback)"]


def test_require_extra_knows_its_extras():
    require_extra("docs", "make docs")  # installed here
    with pytest.raises(ValueError, match="expected an extra in"):
        require_extra("gpu", "x")
    assert set(EXTRAS) == {"operate", "ray", "docs", "offline"} and issubclass(MissingExtraError, ImportError)
