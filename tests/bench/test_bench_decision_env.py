"""bench/bench_decision_env.py: the rows it takes are valid, and a real one-worker run counts
its steps."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "bench_decision_env", Path(__file__).resolve().parents[2] / "bench" / "bench_decision_env.py")
bench = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = bench  # (its dataclass looks its module up there)
_SPEC.loader.exec_module(bench)


def test_rows_are_the_first_or_a_valid_one():
    masks = np.array([[True, False, True], [False, False, True]])
    assert bench._rows(masks, None).tolist() == [0, 0]
    rng = np.random.default_rng(0)
    for _ in range(20):
        rows = bench._rows(masks, rng)
        assert masks[np.arange(2), rows].all()


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="expected --steps >= 1"):
        bench.main(bench.DecisionEnvBenchArgs(steps=0))
    with pytest.raises(ValueError, match="worker counts >= 1"):
        bench.main(bench.DecisionEnvBenchArgs(workers=[0]))
    with pytest.raises(ValueError, match="expected a backend"):
        bench.main(bench.DecisionEnvBenchArgs(backend="slurm"))


@pytest.mark.sim
@pytest.mark.slow
def test_one_worker_times_its_steps():
    out = bench.main(bench.DecisionEnvBenchArgs(workers=[1], steps=2, num_objects=3))
    (row,) = out["rows"]
    assert row["env_steps"] == 2 and row["steps_per_s"] > 0
    assert "| 1 | 2 |" in out["markdown"]
