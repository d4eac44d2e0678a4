"""bench/trace_object.py: the actions that moved a watched object (a fake session)."""

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "trace_object", Path(__file__).resolve().parents[2] / "bench" / "trace_object.py")
trace = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = trace
_SPEC.loader.exec_module(trace)


class _Session:
    """Two objects; each action moves object 1 by the planned step."""

    def __init__(self, steps):
        self.positions = np.array([[0.5, 0.0, 0.02], [0.89, 0.1, 0.02]])
        self.steps = list(steps)
        u = SimpleNamespace(object_positions=lambda: self.positions,
                            layout=SimpleNamespace(robot_base_m=(0.0, 0.0, 0.0)))
        self.env = SimpleNamespace(unwrapped=u)

    def execute(self, facet_index, action):
        self.positions = self.positions + np.array([[0, 0, 0], self.steps.pop(0)])
        return SimpleNamespace(target=0, status="execution_failure", failure="slipped_on_lift")


def test_only_the_actions_that_moved_the_watched_object_are_reported():
    s = _Session([(0.001, 0.0, 0.0), (0.08, 0.24, 0.0)])
    moves = trace.watch_moves(s, watch=1, min_move_m=0.01)
    s.execute(0, "grasp_s")
    s.execute(3, "grasp_p")
    assert len(moves) == 1
    m = moves[0]
    assert m["action"] == "grasp_p" and m["failure"] == "slipped_on_lift"
    assert m["before"] == [0.891, 0.1, 0.02] and m["r_after_m"] == pytest.approx(np.hypot(0.971, 0.34), abs=1e-3)


def test_a_seed_or_object_the_bank_does_not_hold_is_refused():
    bank = Path(__file__).resolve().parents[2] / "assets" / "banks" / "hard-train.bank.json.gz"
    with pytest.raises(ValueError, match="expected a seed of this bank"):
        trace.main(trace.TraceArgs(bank=bank, seed=1))
    with pytest.raises(ValueError, match="expected --watch"):
        trace.main(trace.TraceArgs(bank=bank, seed=15500000, watch=99))
