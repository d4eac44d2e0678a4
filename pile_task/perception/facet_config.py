"""The settings of the facet pipeline (:func:`pile_task.perception.facets.detect_facets`),
checked when they are made."""

from __future__ import annotations

from dataclasses import dataclass

from pile_task.config_checks import check_bool, check_non_negative, check_order, check_positive, integer_at_least

__all__ = ["FacetConfig"]


@dataclass(frozen=True)
class FacetConfig:
    """Parameters of :func:`detect_facets`.

    Attributes
    ----------
    discontinuity_m : float
        A pixel whose depth differs from one of its 8 neighbours by more than this (metres)
        is a depth discontinuity (the paper's 2 cm).
    scale : int
        Normals and mean-shift run on an image ``scale`` times smaller per side (1 = full).
    normal_window_px : int
        Side of the square neighbourhood of the plane fit, in working-resolution pixels
        (odd). At ``scale`` 2 and 1 m, 5 px cover about 2 cm.
    normal_min_fraction : float
        A normal needs at least this fraction of its neighbourhood with valid depth.
    meanshift_spatial_px : int
        Spatial window radius of ``cv2.pyrMeanShiftFiltering`` (working pixels).
    meanshift_colour : float
        Colour window radius of the mean shift, in 8-bit levels (1 level = 180/255 deg).
    colour_edge_levels : int
        Neighbouring pixels of the filtered image whose colours differ by more than this
        (largest channel difference, 8-bit levels) are separated; smaller steps are
        continuous surface, so gently curved facets stay whole.
    support_distance_m : float
        Points closer than this to the support plane, or below it, are support (metres).
    ransac_iterations : int
        Plane hypotheses tried when no support plane is given.
    ransac_threshold_m : float
        Inlier distance of a RANSAC plane hypothesis (metres).
    ransac_sample_points : int
        Points scored per hypothesis (a random subset of the valid points).
    ransac_max_range_m : float
        Only points closer than this to the camera (metres) take part in the RANSAC fit,
        so a far floor or wall cannot win over the table.
    ransac_stride_px : int
        The RANSAC fit sees every ``ransac_stride_px``-th pixel per row and column.
    ransac_seed : int
        Seed of the RANSAC generator (the result is deterministic).
    support_candidates : int
        Without a given support plane, when the largest RANSAC plane is not clearly the
        support (see ``support_stand_height_m``), up to this many large planes are fitted one
        after another (RANSAC on what the earlier ones left), ...
    support_min_share : float
        ... each holding at least this share of the sampled points; the support is the
        highest of those parallel to the largest with objects standing on it (a floor seen
        beside a table holds more points than the table; the objects stand on the table):
        :func:`pile_task.perception.support.choose_support_plane`.
    support_rise_m : float
        A point stands on a candidate plane when between this and ``support_stand_height_m``
        above it, over the plane's footprint (metres): above the depth noise of a far floor.
    support_stand_height_m : float
        Height above a plane within which points stand on it (metres); the largest plane is
        kept at once when most points above it lie within this height.
    min_pixels : int
        Facets with fewer full-resolution pixels are dropped.
    sliver_pixels : int
        Colour regions smaller than this (working pixels) are unlabelled before the labels
        grow back, so their larger neighbours absorb them: blurred normals along a crease
        make such slivers.
    regrow_px : int
        Full-resolution pixels by which labels grow back into unlabelled, non-blocked pixels
        (region borders lost at the coarse resolution).
    regrow_plane_m : float
        A pixel regrows into a label only within this distance of the label's plane
        (metres).
    residual_min_pixels : int
        Unlabelled, non-blocked regions (full-resolution pixels) at least this large whose
        border touches facets on at most ``residual_max_contact`` of its length become facets
        of their own: thin curved objects, whose colour regions are all slivers (0 disables).
    residual_max_contact : float
        See ``residual_min_pixels``.
    axis_tolerance_m : float
        A point is "on" an axis when its in-plane distance to the axis line through the COG
        is below this (metres); the axis length is the span of those points.
    planarity_ratio : float
        A facet whose smallest point variance is below this fraction of the middle one is
        planar and takes its PCA normal; otherwise the mean of its pixel normals.
    use_colour_edges : bool
        When an RGB image is given, also separate facets along long colour edges
        (:func:`pile_task.perception.colour.colour_edges`): touching objects of different
        colours split where depth and normals run on smoothly. Not in the paper (depth only).
    colour_edge_delta_e : float
        Colour difference (Lab, lightness weighted by ``colour_edge_lightness_weight``) of
        an edge.
    colour_edge_min_px : int
        Shorter edges (connected pixels) are texture and are dropped.
    colour_edge_lightness_weight : float
        See ``colour_edge_delta_e``.
    """

    discontinuity_m: float = 0.02
    scale: int = 2
    normal_window_px: int = 5
    normal_min_fraction: float = 0.5
    meanshift_spatial_px: int = 4
    # Tuned on simulated paper10 piles with Kinect noise: the wider colour window and steps
    # cover far more of each object with a pure facet for a few more under-segmented ones, and
    # curved surfaces (balls, cans) stay whole (docs/experiments/perception.md).
    meanshift_colour: float = 12.0
    colour_edge_levels: int = 45
    support_distance_m: float = 0.006
    ransac_iterations: int = 200
    ransac_threshold_m: float = 0.01
    ransac_sample_points: int = 3000
    ransac_max_range_m: float = 2.5
    ransac_stride_px: int = 4
    ransac_seed: int = 0
    support_candidates: int = 5
    support_min_share: float = 0.05
    support_rise_m: float = 0.03
    support_stand_height_m: float = 0.3
    min_pixels: int = 80
    sliver_pixels: int = 8
    regrow_px: int = 7
    regrow_plane_m: float = 0.008
    residual_min_pixels: int = 150
    residual_max_contact: float = 0.25
    axis_tolerance_m: float = 0.005
    planarity_ratio: float = 0.05
    use_colour_edges: bool = True
    colour_edge_delta_e: float = 20.0
    colour_edge_min_px: int = 60
    colour_edge_lightness_weight: float = 0.5

    def __post_init__(self) -> None:
        # Checked here, not where the pipeline trips on them: a zero stride failed as "slice
        # step cannot be zero", a NaN distance silently kept the table as a facet.
        check_positive(self, ("discontinuity_m", "normal_min_fraction", "meanshift_colour", "support_distance_m",
                              "ransac_threshold_m", "ransac_max_range_m", "support_min_share",
                              "support_rise_m", "support_stand_height_m", "regrow_plane_m", "axis_tolerance_m",
                              "colour_edge_delta_e"))
        check_non_negative(self, ("residual_max_contact", "planarity_ratio", "colour_edge_lightness_weight"))
        for name in ("normal_min_fraction", "support_min_share", "residual_max_contact", "planarity_ratio"):
            if getattr(self, name) > 1:
                raise ValueError(f"expected FacetConfig.{name} a fraction <= 1, got {getattr(self, name)!r}")
        for name, low in (("scale", 1), ("meanshift_spatial_px", 1), ("colour_edge_levels", 0),
                          ("ransac_iterations", 1), ("ransac_sample_points", 3), ("ransac_stride_px", 1),
                          ("ransac_seed", 0), ("support_candidates", 1), ("min_pixels", 0),
                          ("sliver_pixels", 0), ("regrow_px", 0), ("residual_min_pixels", 0),
                          ("colour_edge_min_px", 0)):
            integer_at_least(f"FacetConfig.{name}", getattr(self, name), low)
        w = integer_at_least("FacetConfig.normal_window_px", self.normal_window_px, 3)
        if w % 2 == 0:
            raise ValueError(f"expected FacetConfig.normal_window_px odd, got {w}")
        check_bool(self, ("use_colour_edges",))
        check_order(self, "support_distance_m", "support_stand_height_m")
        check_order(self, "support_rise_m", "support_stand_height_m")


#: The default settings (one shared instance: a FacetConfig is frozen).
DEFAULT_FACET_CONFIG = FacetConfig()
