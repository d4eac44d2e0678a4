"""Segmentation metrics on constructed masks."""

import numpy as np
import pytest

from eval.perception_eval import frame_metrics


def test_perfect_segmentation():
    ids = -np.ones((40, 40), int)
    ids[5:20, 5:20] = 0
    ids[22:35, 10:30] = 1
    masks = [ids == 0, ids == 1]
    m = frame_metrics(masks, ids, min_object_px=50, tolerance_px=1)
    assert m["facets"] == 2 and m["under_segmented"] == 0.0 and m["coverage"] == 1.0
    assert m["boundary_f"] == pytest.approx(1.0)


def test_a_facet_spanning_two_objects_is_under_segmentation():
    ids = -np.ones((40, 40), int)
    ids[5:20, 5:20] = 0
    ids[5:20, 20:35] = 1
    masks = [(ids >= 0)]  # one facet over both touching objects
    m = frame_metrics(masks, ids, min_object_px=50)
    assert m["under_segmented"] == 1.0
    assert m["coverage"] == 0.0
    assert m["boundary_recall"] < 1.0


def test_over_segmentation_keeps_coverage_but_costs_precision():
    ids = -np.ones((40, 40), int)
    ids[5:35, 5:35] = 0
    masks = [np.zeros_like(ids, bool), np.zeros_like(ids, bool)]
    masks[0][5:35, 5:20] = True
    masks[1][5:35, 20:35] = True
    m = frame_metrics(masks, ids, min_object_px=50, tolerance_px=1)
    assert m["under_segmented"] == 0.0 and m["coverage"] == 1.0
    assert m["boundary_recall"] == pytest.approx(1.0) and m["boundary_precision"] < 1.0


def test_shape_mismatch_is_refused():
    with pytest.raises(ValueError, match="expected facet masks"):
        frame_metrics([np.zeros((3, 3), bool)], -np.ones((4, 4), int))


@pytest.mark.parametrize("kw, match", [({"tolerance_px": -1}, "--tolerance-px an integer >= 0"),
                                       ({"purity_min": 2.0}, r"--purity-min in \(0, 1\]"),
                                       ({"min_object_px": -1}, "--min-object-px an integer >= 1"),
                                       ({"piles": 0}, "--piles an integer >= 1"), ({"seed": -1}, "--seed in")])
def test_bad_arguments_are_refused_before_any_pile(kw, match):
    """--tolerance-px -1 failed inside numpy after the simulation; --purity-min 2 reported 100 %
    under-segmented."""
    from eval.perception_eval import PerceptionEvalArgs, main

    with pytest.raises(ValueError, match=match):
        main(PerceptionEvalArgs(progress=False, **kw))
