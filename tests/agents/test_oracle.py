"""The privileged look-ahead agent with a fake simulator callable."""

import numpy as np
import pytest

from agents.baselines import AllRandomAgent, HeuristicAgent
from agents.oracle import OracleAgent
from pile_task.types import N_FEATURES, CandidateSet, Facet, Outcome


def candidates(n=3):
    facets = [
        Facet(
            mask=np.zeros((4, 4), bool),
            points_world=np.zeros((1, 3)),
            cog=np.zeros(3),
            axes=np.eye(3)[:2],
            lengths=np.array([0.1, 0.05]),
            normal=np.array([0.0, 0.0, 1.0]),
        )
        for _ in range(n)
    ]
    feats = np.zeros((n, N_FEATURES))
    feats[:, 3] = np.arange(n)[::-1]  # facet 0 is the topmost
    return CandidateSet(facets, feats, np.ones(n, bool))


class FakeSim:
    """Succeeds on the given pairs and records what it was asked."""

    def __init__(self, good):
        self.good = set(good)
        self.calls = []

    def __call__(self, facet_index, action):
        self.calls.append((facet_index, action))
        return (facet_index, action) in self.good


def test_unbound_rank_is_a_clear_error():
    with pytest.raises(RuntimeError, match="bind"):
        OracleAgent().rank(candidates())


def test_first_success_goes_first_then_the_base_order():
    c = candidates()
    base = HeuristicAgent().rank(c)
    target = base[2]
    sim = FakeSim([target, base[4]])
    agent = OracleAgent(budget=8).bind(sim)
    r = agent.rank(c)
    assert r[0] == target
    assert r[1:] == [p for p in base if p != target]
    assert sim.calls == base[:3]  # stops at the first success
    assert agent.last_tries == 3 and agent.total_tries == 3


def test_no_success_within_budget_keeps_base_order():
    c = candidates()
    base = HeuristicAgent().rank(c)
    sim = FakeSim([base[5]])
    agent = OracleAgent(sim, budget=4)
    assert agent.rank(c) == base
    assert sim.calls == base[:4]
    assert agent.last_tries == 4
    agent.rank(c)
    assert agent.total_tries == 8
    agent.reset(0)
    assert agent.total_tries == 0


def test_base_agent_is_reseeded_and_observed():
    c = candidates(4)

    class Recorder(AllRandomAgent):
        seen = []

        def observe(self, candidates, facet_index, action, outcome):
            self.seen.append((facet_index, action, outcome.status))

    base = Recorder()
    agent = OracleAgent(FakeSim([]), base=base, budget=1)
    agent.reset(11)
    first = agent.rank(c)
    agent.reset(11)
    assert agent.rank(c) == first
    agent.observe(c, 1, "push", Outcome(status="success", action="push"))
    assert base.seen == [(1, "push", "success")]


def test_bad_arguments():
    with pytest.raises(ValueError, match="budget"):
        OracleAgent(budget=0)
    with pytest.raises(ValueError, match="callable"):
        OracleAgent().bind("not callable")
    agent = OracleAgent(lambda i, a: "yes")
    with pytest.raises(ValueError, match="bool"):
        agent.rank(candidates())
    assert OracleAgent(lambda i, a: np.bool_(True)).rank(candidates())[0] == (0, "grasp_s")
