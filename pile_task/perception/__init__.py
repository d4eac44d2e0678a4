"""Facet perception (Katz et al., section IV): facets from depth, Table I features, figures.

Plain numpy in and out, so a real sensor's frames work the same as the simulator's.
"""

from pile_task.perception.facets import (
    FacetConfig,
    FacetSegmentation,
    compute_discontinuities,
    detect_facets,
    estimate_normals,
    fit_plane_ransac,
    normals_to_image,
    segment_scene,
)
from pile_task.perception.features import (
    FeatureConfig,
    facet_features,
    match_facets,
    move_match,
    scene_points_from_depth,
)

__all__ = [
    "FacetConfig",
    "FacetSegmentation",
    "FeatureConfig",
    "compute_discontinuities",
    "detect_facets",
    "estimate_normals",
    "facet_features",
    "fit_plane_ransac",
    "match_facets",
    "move_match",
    "normals_to_image",
    "scene_points_from_depth",
    "segment_scene",
]
