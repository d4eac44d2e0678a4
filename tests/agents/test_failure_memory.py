"""FailureMemory: a pair that failed on an unmoved facet is tried last (the heuristic here;
the SVM agents in test_svm.py)."""

from __future__ import annotations

import numpy as np

from agents.base import FailureMemory
from agents.baselines import HeuristicAgent
from pile_task.types import FEATURE_NAMES, CandidateSet, Facet, Outcome


def _facet(i, cog, normal=(0.0, 0.0, 1.0)):
    return Facet(mask=np.zeros((2, 2), bool), points_world=np.zeros((0, 3)), cog=np.asarray(cog, float),
                 axes=np.array([[1.0, 0, 0], [0, 1.0, 0]]), lengths=np.array([0.08, 0.04]),
                 normal=np.asarray(normal, float), frame_id=0, index=i)


def _cands(cogs):
    facets = [_facet(i, c) for i, c in enumerate(cogs)]
    feats = np.zeros((len(facets), len(FEATURE_NAMES)))
    feats[:, FEATURE_NAMES.index("height")] = [c[2] for c in cogs]
    return CandidateSet(facets=facets, features=feats, in_graspable_zone=np.ones(len(facets), bool), frame_id=0)


def test_failed_pair_on_an_unmoved_facet_goes_last_and_moved_facets_are_forgiven():
    m = FailureMemory()
    c = _cands([(0.6, 0.0, 0.05), (0.5, 0.1, 0.03)])
    pairs = [(0, "grasp_s"), (0, "grasp_p"), (1, "grasp_s")]
    assert m.demote(pairs, c) == pairs
    m.record(c, 0, "grasp_s", Outcome(status="execution_failure", action="grasp_s"))
    m.record(c, 1, "grasp_s", Outcome(status="success", action="grasp_s"))  # not kept
    assert len(m) == 1
    # the next frame: facet 0 moved by 5 mm (the same), facet 1 unchanged
    c2 = _cands([(0.605, 0.0, 0.05), (0.5, 0.1, 0.03)])
    assert m.demote(pairs, c2) == [(0, "grasp_p"), (1, "grasp_s"), (0, "grasp_s")]
    # moved by 5 cm: a new situation, tried again in its place
    c3 = _cands([(0.65, 0.0, 0.05), (0.5, 0.1, 0.03)])
    assert m.demote(pairs, c3) == pairs
    m.clear()
    assert m.demote(pairs, c2) == pairs


def test_heuristic_stops_repeating_a_failed_grasp():
    agent = HeuristicAgent()
    c = _cands([(0.6, 0.0, 0.05), (0.5, 0.1, 0.03)])
    first = agent.rank(c)[0]
    agent.observe(c, first[0], first[1], Outcome(status="execution_failure", action=first[1]))
    assert agent.rank(c)[0] != first
    assert agent.rank(c)[-1] == first
    agent.reset(0)
    assert agent.rank(c)[0] == first
    plain = HeuristicAgent(avoid_repeats=False)
    plain.observe(c, first[0], first[1], Outcome(status="execution_failure", action=first[1]))
    assert plain.rank(c)[0] == first
