"""Geometry of the work cell and the named pile layouts (world frame, metres; the table top
is z = 0)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pile_task.constants import RIM_HEIGHT_M


@dataclass(frozen=True)
class CellLayout:
    """Where the table, bin, robot, pile and camera are.

    The robot base (``wam_base``) sits on a pedestal at the table's near edge, at the world
    origin; +x points across the table away from the robot.
    """

    table_height_m: float = 0.75
    #: table top rectangle (x_min, x_max, y_min, y_max)
    table_xy_m: tuple[float, float, float, float] = (0.15, 1.15, -0.45, 0.55)
    #: bin: centre (x, y), inner size (x, y), wall height above its floor, floor z
    bin_center_xy_m: tuple[float, float] = (0.40, -0.66)
    bin_inner_m: tuple[float, float] = (0.40, 0.32)
    bin_wall_height_m: float = 0.16
    bin_floor_z_m: float = -0.08
    #: objects are dropped from up to this height above the pile's top (the pile's place
    #: and size are a :class:`PileLayout`)
    drop_height_m: float = 0.22
    #: camera: eye and look-at target
    camera_eye_m: tuple[float, float, float] = (1.05, 0.0, 0.92)
    camera_target_m: tuple[float, float, float] = (0.62, 0.0, 0.0)
    robot_base_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: the reach rim (pile layouts with ``reach_rim``): a low wall on the table top along the
    #: arc of this radius around the robot base (its inner face), its height and thickness, m
    reach_rim_radius_m: float = 0.92
    #: ... and the inner rim's outer face, on the arc of this radius (the graspable zone's
    #: inner edge, 0.265 m, less a thin object's half width), m
    reach_rim_inner_radius_m: float = 0.26
    #: the outer rim's height and the inner rim's, m
    reach_rim_height_m: float = RIM_HEIGHT_M
    reach_rim_inner_height_m: float = RIM_HEIGHT_M
    reach_rim_thickness_m: float = 0.02
    #: where the workspace ends, m from the robot base (horizontal), or None (the table's
    #: edge): an object on the table whose frame lies farther out has left the workspace,
    #: as one on the floor has (``PileClear-v1``'s status "out"). The dense cells end it at
    #: the outer rim's outer face: an object shot over the rim lies where no grasp or pull
    #: reaches, so a pile that held it could never be cleared, for a reason that is not the
    #: order of the actions.
    workspace_radius_m: float | None = None

    def in_bin(self, p: np.ndarray) -> np.ndarray:
        """Whether points (..., 3) lie inside the bin's volume."""
        cx, cy = self.bin_center_xy_m
        hx, hy = self.bin_inner_m[0] / 2, self.bin_inner_m[1] / 2
        top = self.bin_floor_z_m + self.bin_wall_height_m
        return ((np.abs(p[..., 0] - cx) <= hx + 0.01) & (np.abs(p[..., 1] - cy) <= hy + 0.01)
                & (p[..., 2] >= self.bin_floor_z_m - 0.02) & (p[..., 2] <= top + 0.05))

    def on_table(self, p: np.ndarray) -> np.ndarray:
        """Whether points (..., 3) lie over the table top and within half a metre of its height
        (from 5 cm below it: an object resting on it), world frame, m."""
        x0, x1, y0, y1 = self.table_xy_m
        return ((p[..., 0] >= x0) & (p[..., 0] <= x1) & (p[..., 1] >= y0) & (p[..., 1] <= y1)
                & (p[..., 2] > -0.05) & (p[..., 2] < 0.5))

    def out_of_workspace(self, p: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Whether points (..., 3) lie horizontally beyond ``workspace_radius_m`` (grown by
        ``margin_m``) from the robot base (all False when the cell has no such radius), world
        frame, m."""
        p = np.asarray(p, dtype=float)
        if self.workspace_radius_m is None:
            return np.zeros(p.shape[:-1], dtype=bool)
        d = np.linalg.norm(p[..., :2] - np.asarray(self.robot_base_m[:2]), axis=-1)
        return d > self.workspace_radius_m + margin_m

    def on_floor(self, p: np.ndarray) -> np.ndarray:
        """Whether points (..., 3) lie less than 0.3 m above the floor (the table top is z = 0)."""
        return p[..., 2] < -self.table_height_m + 0.3


#: The named cells (``PileClear-v1``'s ``cell``): "standard" is the paper's; "large-bin" has
#: a bin twice the volume, a little further out, for the dense tiers' 20 and 30 objects, and
#: its workspace ends at the outer rim's outer face (``workspace_radius_m``).
CELLS: dict[str, CellLayout] = {
    "standard": CellLayout(),
    "large-bin": CellLayout(bin_center_xy_m=(0.40, -0.72), bin_inner_m=(0.50, 0.40), bin_wall_height_m=0.20,
                            workspace_radius_m=0.94),
}


def cell_layout(name: str) -> CellLayout:
    """The :class:`CellLayout` called ``name`` (:data:`CELLS`)."""
    try:
        return CELLS[name]
    except (KeyError, TypeError):
        raise ValueError(f"expected a cell in {sorted(CELLS)}, got {name!r}") from None


#: The Kinect v1 default intrinsics at 640x480 (facts sheet: fx = fy = 525).
KINECT_K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])
KINECT_SIZE = (640, 480)


#: The farthest horizontal distance from the robot base (m) at which a pull still works,
#: measured with the scripted scene "block beyond the line" (``python -m eval.scripted``) and
#: the pulls of the evaluation runs that ended without contact (docs/experiments/layouts.md).
#: An object further out can be neither grasped nor pulled: the pile cannot be cleared.
MAX_REACH_M = 0.95

#: What an object's settled position is checked against after the drops.
SETTLE_RULES: tuple[str, ...] = ("table", "reach", "zone")
#: How a layout puts its objects down (:attr:`PileLayout.placement`).
PLACEMENTS: tuple[str, ...] = ("drop", "packed")


@dataclass(frozen=True)
class PileLayout:
    """Where the pile of one episode is dropped, and which settled positions are re-dropped.

    Distances are horizontal, from the robot base; "the line" is the outer radius of the
    graspable zone (``grasp_r_max_m`` of the env, the paper's white line).

    Attributes
    ----------
    name : str
        Key in :data:`PILE_LAYOUTS`.
    center_from_line_m : float
        Distance of the pile centre from the base minus the line's radius (negative: inside
        the line). The centre lies on the +x axis, across the table from the robot.
    drop_radius_m : float
        Objects of the pile are dropped over a uniform point of this disc around the centre.
    beyond_line_share : float
        Share of the objects (``round(share * n)``, chosen per pile from the episode rng)
        dropped instead in a band just beyond the line: radius from the line plus
        ``band_gap_m`` to ``max_reach_m`` minus ``band_margin_m``, within
        ``band_half_angle_rad`` of the pile's heading. They must be pulled in.
    max_reach_m : float
        The farthest distance at which a pull still works (:data:`MAX_REACH_M`).
    settle_rule : str
        Which settled objects are dropped again: ``"table"`` only those off the table (the
        original rule); ``"reach"`` also those beyond ``max_reach_m`` or inside the zone's
        inner radius; ``"zone"`` as ``"reach"``, and pile objects (not band ones) also
        beyond the line. Band objects must settle between the line and ``max_reach_m``
        under ``"reach"`` and ``"zone"``.
    reach_rim : bool
        Build the reach rim (:class:`CellLayout` ``reach_rim_*``): the paper's orange boundary
        of reachable space (Figure 1) made a low wall on the table, so that an object knocked
        away during an episode comes to rest within a pull's reach instead of beyond every
        primitive's, where no pull or grasp succeeds (the evaluation runs without it:
        docs/experiments/rim-height.md).
    redrop_rounds : int
        Rounds of settle-and-re-drop. Under ``"reach"`` / ``"zone"`` an object still
        misplaced after them is laid down at a seeded point well inside the zone, so the
        pile is always clearable; under ``"table"`` it stays where it is (the original
        behaviour).
    """

    name: str
    center_from_line_m: float
    drop_radius_m: float
    beyond_line_share: float = 0.0
    max_reach_m: float = MAX_REACH_M
    settle_rule: str = "zone"
    reach_rim: bool = True
    redrop_rounds: int = 6
    band_gap_m: float = 0.02
    band_margin_m: float = 0.05
    band_half_angle_rad: float = 0.3
    #: how the objects are put down: ``"drop"`` (one by one from above, the pile settles) or
    #: ``"packed"`` (standing upright side by side and touching, rows across the pile's
    #: centre, then settled: GIGA's packed scenes)
    placement: str = "drop"
    #: ``"packed"``: the gap between neighbours, m
    packed_gap_m: float = 0.002
    doc: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not 0.0 <= self.beyond_line_share <= 1.0:
            raise ValueError(f"expected beyond_line_share in [0, 1], got {self.beyond_line_share}")
        if self.drop_radius_m < 0.0:
            raise ValueError(f"expected drop_radius_m >= 0, got {self.drop_radius_m}")
        if self.settle_rule not in SETTLE_RULES:
            raise ValueError(f"expected settle_rule in {SETTLE_RULES}, got {self.settle_rule!r}")
        if self.redrop_rounds < 1:
            raise ValueError(f"expected redrop_rounds >= 1, got {self.redrop_rounds}")
        if self.placement not in PLACEMENTS:
            raise ValueError(f"expected placement in {PLACEMENTS}, got {self.placement!r}")

    def n_beyond_line(self, n_objects: int) -> int:
        """How many of ``n_objects`` are dropped in the band beyond the line."""
        return int(round(self.beyond_line_share * n_objects))

    def band_radii_m(self, grasp_r_max_m: float) -> tuple[float, float]:
        """(inner, outer) radius of the beyond-the-line band."""
        r0 = grasp_r_max_m + self.band_gap_m
        r1 = self.max_reach_m - self.band_margin_m
        if r1 <= r0:
            raise ValueError(f"expected the band beyond the line to be non-empty, got "
                             f"radii {r0:.3f} .. {r1:.3f} m")
        return r0, r1


#: The named pile layouts (``PileClear-v1(layout=...)``); "paper" is the default.
PILE_LAYOUTS: dict[str, PileLayout] = {
    p.name: p for p in (
        PileLayout(
            "paper", center_from_line_m=-0.13, drop_radius_m=0.10, settle_rule="zone",
            doc="Like the paper's Figure 1 the pile reaches the white line (its centre 0.13 m "
                "inside, objects dropped within 0.10 m of it, so their bodies reach the line), "
                "but every object's centre starts inside the graspable zone: whatever settles "
                "beyond the line, inside the inner radius or off the table is dropped again. "
                "The paper's random-grasp agent cleared every pile, which is only possible "
                "when every object starts where a grasp can reach it. The reach rim keeps "
                "what is knocked away within a pull's reach."),
        PileLayout(
            "straddle", center_from_line_m=-0.10, drop_radius_m=0.10, beyond_line_share=0.2,
            settle_rule="reach",
            doc="A fifth of the objects start in a band just beyond the line and must be "
                "pulled in first; every object still starts within reach of a pull "
                "(max_reach_m), or it is dropped again."),
        PileLayout(
            "dense", center_from_line_m=-0.10, drop_radius_m=0.16, beyond_line_share=0.2,
            settle_rule="reach",
            doc="A dense pile of 20 or 30 objects straddling the white line, as in the paper's "
                "Figure 1: dropped over a wider disc (0.16 m) around a centre 0.10 m inside the "
                "line, a fifth of them in the band beyond it, every one within a pull's reach."),
        PileLayout(
            "packed", center_from_line_m=-0.16, drop_radius_m=0.10, settle_rule="reach",
            placement="packed",
            doc="Objects standing upright side by side and touching, in rows across a centre "
                "0.16 m inside the line (GIGA's packed scenes): a grasp across one needs room "
                "that its neighbours take, so many grasps need a push or a pull first."),
        PileLayout(
            "far", center_from_line_m=-0.07, drop_radius_m=0.10, settle_rule="table", reach_rim=False,
            doc="The original placement (centre 0.07 m inside the line, 0.10 m drop radius, "
                "only objects off the table dropped again), kept to reproduce earlier "
                "results. A harder pile: about a fifth of the objects settle beyond the line "
                "and some beyond any primitive's reach (past max_reach_m), and no rim stops "
                "what is knocked away, so a pile may be impossible to clear."),
    )
}


def pile_layout(name: str) -> PileLayout:
    """The :class:`PileLayout` called ``name``."""
    try:
        return PILE_LAYOUTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"expected a pile layout in {sorted(PILE_LAYOUTS)}, got {name!r}") from None
