"""bench/bench_interaction.py: the free-motion upper bound skips only free moves at rest."""

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "bench_interaction", Path(__file__).resolve().parents[2] / "bench" / "bench_interaction.py")
bench = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = bench  # (its dataclass looks its module up there)
_SPEC.loader.exec_module(bench)


class _Art:
    def __init__(self):
        self.q = np.zeros(15)
        self.qd = np.ones(15)

    def get_qpos(self):
        return self.q

    def set_qpos(self, q):
        self.q = np.array(q)

    def set_qvel(self, v):
        self.qd = np.array(v)


class _Driver:
    """The attributes of ArmDriver the patch touches; ``follow`` plays every row."""

    def __init__(self, speeds):
        self.played = []
        self.log = SimpleNamespace(phases=[])
        self.u = SimpleNamespace(object_speeds=lambda: np.asarray(speeds, float))
        self.config = SimpleNamespace(rest_speed_m_s=0.02)
        self._articulation = _Art()
        self.targets = None
        self.agent = SimpleNamespace(set_joint_targets=lambda a: setattr(self, "targets", a))
        self.q_cmd = np.zeros(7)

    def action(self):
        return np.concatenate([self.q_cmd, np.zeros(4)])

    def follow(self, positions):
        self.played.extend(np.asarray(positions).tolist())


def test_free_moves_at_rest_end_at_the_last_waypoint_and_nothing_else_does():
    class D(_Driver):
        pass

    bench._teleport_free_moves(D)
    path = np.linspace(0, 1, 5)[:, None] * np.arange(1, 8)[None, :]
    d = D(speeds=[0.0, 0.01])
    d.follow(path)  # to the launch pose, the pile at rest: skipped
    assert d.played == [] and np.allclose(d._articulation.q[:7], path[-1])
    assert np.all(d._articulation.qd == 0) and np.allclose(d.q_cmd, path[-1]) and d.targets is not None
    d.log.phases.append((1.0, "lift"))
    d.follow(path)  # the carry to the bin, the object in the hand: played
    assert len(d.played) == 5
    d.log.phases.append((2.0, "return"))
    d.follow(path)  # back to the perceive pose at rest: skipped
    assert len(d.played) == 5
    moving = D(speeds=[0.0, 0.5])
    moving.follow(path)  # the pile still moving: played
    assert len(moving.played) == 5


def test_a_tier_times_the_first_piles_of_its_train_bank():
    from pile_task.banks import load_bank
    from pile_task.banks.tiers import shipped_bank_path

    train = load_bank(shipped_bank_path("dense-30", "train")).seeds()
    assert bench._seeds(bench.BenchArgs(seeds=3, suite="dense-30")) == train[:3]
    assert bench._seeds(bench.BenchArgs(seeds=2)) == [0, 1]
    with pytest.raises(ValueError, match="expected --seeds in"):
        bench._seeds(bench.BenchArgs(seeds=10**6, suite="dense-30"))
