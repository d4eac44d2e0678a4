"""The perception settings refuse bad values when made, by name, instead of failing deep in
the pipeline (a zero stride: "slice step cannot be zero") or silently changing it (a NaN
support distance kept the table as a facet; "no" switched the colour cue on)."""

import numpy as np
import pytest

from pile_task.perception.facets import FacetConfig, detect_facets
from pile_task.perception.features import FeatureConfig


@pytest.mark.parametrize("kw, match", [
    ({"ransac_stride_px": 0}, "ransac_stride_px an integer >= 1"),
    ({"scale": 2.5}, "scale an integer"),
    ({"normal_window_px": 5.0}, "normal_window_px an integer"),
    ({"normal_window_px": 4}, "normal_window_px odd"),
    ({"regrow_px": -1}, "regrow_px an integer >= 0"),
    ({"ransac_seed": -1}, "ransac_seed an integer >= 0"),
    ({"ransac_sample_points": 0}, "ransac_sample_points an integer >= 3"),
    ({"support_distance_m": float("nan")}, "support_distance_m a finite number"),
    ({"ransac_threshold_m": float("nan")}, "ransac_threshold_m a finite number"),
    ({"discontinuity_m": float("nan")}, "discontinuity_m a finite number"),
    ({"discontinuity_m": 0.0}, "discontinuity_m > 0"),
    ({"normal_min_fraction": 1.5}, "normal_min_fraction a fraction <= 1"),
    ({"use_colour_edges": "no"}, "use_colour_edges a bool"),
    ({"support_stand_height_m": 0.001}, "support_distance_m <= support_stand_height_m"),
])
def test_bad_facet_settings_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        FacetConfig(**kw)


@pytest.mark.parametrize("kw, match", [
    ({"n_cylinders": 0}, "n_cylinders an integer >= 1"),
    ({"n_cylinders": 8.0}, "n_cylinders an integer"),
    ({"n_cylinders": 6}, "n_cylinders 8"),
    ({"cylinder_radius_m": 0.0}, "cylinder_radius_m > 0"),
    ({"cylinder_radius_m": float("nan")}, "cylinder_radius_m a finite number"),
    ({"cylinder_radius_m": 1e-12}, "cylinder_radius_m >= 0.001"),
    ({"match_position_m": 0.0}, "match_position_m > 0"),
    ({"match_min_score": 2.0}, "match_min_score a similarity <= 1"),
    ({"moved_m": -0.1}, "moved_m >= 0"),
])
def test_bad_feature_settings_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        FeatureConfig(**kw)


def test_numpy_numbers_are_good_settings_and_other_configs_are_refused():
    FacetConfig(scale=np.int64(2), discontinuity_m=np.float64(0.02))
    FeatureConfig(n_cylinders=np.int64(8), cylinder_radius_m=np.float32(0.005))
    K = np.array([[525.0, 0, 4], [0, 525.0, 4], [0, 0, 1]])
    with pytest.raises(ValueError, match="expected config a FacetConfig, got dict"):
        detect_facets(np.ones((8, 8)), K, np.eye(4), config={"scale": 2})
