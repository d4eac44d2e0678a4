"""The value types agents see: a CandidateSet refuses what it cannot stand for."""

import numpy as np
import pytest

from pile_task.types import CandidateSet, Facet


def _facets(n):
    return [Facet(mask=np.zeros((2, 2), bool), points_world=np.zeros((1, 3)), cog=np.zeros(3),
                  axes=np.eye(3)[:2], lengths=np.array([0.1, 0.05]), normal=np.array([0, 0, 1.0]),
                  index=i) for i in range(n)]


def test_a_good_candidate_set_and_its_pairs():
    c = CandidateSet(_facets(2), np.zeros((2, 41)), [True, 0])
    assert len(c) == 2 and c.in_graspable_zone.dtype == bool and c.in_graspable_zone.tolist() == [True, False]
    assert len(c.pairs()) == 8


@pytest.mark.parametrize("value, where", [(np.nan, r"nan in row 1 \(height\)"), (np.inf, r"inf in row 1 \(height\)")])
def test_non_finite_features_are_refused_by_row_and_name(value, where):
    """A NaN height ranked its facet last for the heuristic (inf: first) and failed inside
    scikit-learn for the SVM agents, naming no facet."""
    X = np.zeros((3, 41))
    X[1, 3] = value
    with pytest.raises(ValueError, match=rf"expected finite features, got {where}"):
        CandidateSet(_facets(3), X, [True] * 3)


@pytest.mark.parametrize("facets, zone, match", [
    ([1, 2], [True, True], "a list of Facet, got a list holding a int"),
    ("ab", [True, True], "a list of Facet, got str"),
    (None, [True], "a list of Facet, got NoneType"),
    (_facets(2), ["no", "no"], "in_graspable_zone booleans"),   # was: all True
    (_facets(2), [0.5, 1.0], "in_graspable_zone booleans"),
    (_facets(2), [2, 1], "in_graspable_zone booleans"),
    (_facets(2), [True], r"in_graspable_zone of shape \(2,\)"),
])
def test_bad_facets_and_zone_flags_are_refused(facets, zone, match):
    n = len(facets) if isinstance(facets, (list, str)) else 1
    with pytest.raises(ValueError, match=match):
        CandidateSet(facets, np.zeros((n, 41)), zone)


def test_objects_beyond_the_workspace_are_lost_as_those_on_the_floor() -> None:
    from pile_task.types import objects_lost

    assert objects_lost({"on_floor": 1, "in_bin": 0, "on_table": 2, "total": 3}) == 1  # a session without the key
    assert objects_lost({"on_floor": 1, "out_of_workspace": 2, "in_bin": 0, "on_table": 0, "total": 3}) == 3
