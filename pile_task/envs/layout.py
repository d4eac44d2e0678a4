"""Geometry of the work cell (world frame, metres; the table top is z = 0)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
    #: pile region: objects are dropped within this radius of the centre
    pile_radius_m: float = 0.10
    drop_height_m: float = 0.22
    #: camera: eye and look-at target
    camera_eye_m: tuple[float, float, float] = (1.05, 0.0, 0.92)
    camera_target_m: tuple[float, float, float] = (0.62, 0.0, 0.0)
    robot_base_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def in_bin(self, p: np.ndarray) -> np.ndarray:
        """Whether points (..., 3) lie inside the bin's volume."""
        cx, cy = self.bin_center_xy_m
        hx, hy = self.bin_inner_m[0] / 2, self.bin_inner_m[1] / 2
        top = self.bin_floor_z_m + self.bin_wall_height_m
        return ((np.abs(p[..., 0] - cx) <= hx + 0.01) & (np.abs(p[..., 1] - cy) <= hy + 0.01)
                & (p[..., 2] >= self.bin_floor_z_m - 0.02) & (p[..., 2] <= top + 0.05))

    def on_table(self, p: np.ndarray) -> np.ndarray:
        x0, x1, y0, y1 = self.table_xy_m
        return ((p[..., 0] >= x0) & (p[..., 0] <= x1) & (p[..., 1] >= y0) & (p[..., 1] <= y1)
                & (p[..., 2] > -0.05) & (p[..., 2] < 0.5))

    def on_floor(self, p: np.ndarray) -> np.ndarray:
        return p[..., 2] < -self.table_height_m + 0.3


#: The Kinect v1 default intrinsics at 640x480 (facts sheet: fx = fy = 525).
KINECT_K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])
KINECT_SIZE = (640, 480)
