"""Parameters of the compliant primitives, and the blow-up error."""

from __future__ import annotations

import math
from dataclasses import dataclass

from pile_task.config_checks import check_bool, check_non_negative, check_order, check_positive
from pile_task.robot import description as desc


@dataclass(frozen=True)
class PrimitiveConfig:
    """Parameters of the compliant primitives (SI units)."""

    #: free distance between the pre-shaped fingertips and the facet at the launch pose, m
    standoff_m: float = 0.06
    #: servo speed toward the facet, m/s
    approach_speed_m_s: float = 0.10
    #: the last part of the standoff is covered at this slower speed, m/s, over this, m
    approach_slow_m_s: float = 0.03
    approach_slow_zone_m: float = 0.015
    #: wrist force magnitude that counts as contact, N
    contact_force_n: float = 3.0
    #: contact force on any finger link that counts as contact, N
    finger_contact_n: float = 2.0
    #: how far past the facet the approach may go before giving up, m
    approach_overshoot_m: float = 0.06
    #: any wrist force above this stops the motion at once, N
    hard_force_limit_n: float = 90.0
    #: push: distance along the normal after contact, m; force that ends the push, N
    push_distance_m: float = 0.05
    push_force_limit_n: float = 45.0
    push_speed_m_s: float = 0.05
    #: pull: distance toward the robot, m; pressing force kept along the normal, N
    pull_distance_m: float = 0.10
    pull_press_force_n: float = 8.0
    pull_force_limit_n: float = 45.0
    pull_speed_m_s: float = 0.05
    #: pull: where the hand's first contact lands, as a fraction of the facet's half extent
    #: beyond its COG (away from the robot): pulling at the near half tips a block over its
    #: near edge instead of dragging it
    pull_contact_far_frac: float = 0.5
    #: push: the push goes at most this far below the horizontal (a push along the normal of
    #: a tilted facet presses the object into its supports and jams) ...
    push_max_descent_rad: float = math.radians(20.0)
    #: ... unless the facet faces up within this angle, where it has no horizontal direction
    push_flat_facet_rad: float = math.radians(15.0)
    #: grasp: a facet facing up within this angle is grasped with the palm level (see
    #: :func:`pile_task.primitives.launch.grasp_palm_normal`)
    grasp_level_max_rad: float = math.radians(45.0)
    #: grasp: a facet tilted this far or more whose top is at most this high is the side of
    #: a low object, grasped from above (see ``launch.is_wall_grasp``); the nominal half
    #: thickness of the object behind it, m
    grasp_wall_min_rad: float = math.radians(55.0)
    grasp_wall_max_top_m: float = 0.10
    grasp_wall_half_thickness_m: float = 0.015
    #: grasp: the palm normal may deviate this far from the nominal one when that pose is out
    #: of reach or collides (leaning toward straight down and/or toward the robot)
    grasp_cone_rad: float = math.radians(35.0)
    #: admittance gain: TCP speed per newton of force error, (m/s)/N
    comply_gain_m_s_per_n: float = 0.004
    comply_speed_limit_m_s: float = 0.06
    #: grasp: finger closing time, s; pressing force kept against the support, N
    close_time_s: float = 1.0
    grasp_press_force_n: float = 4.0
    hold_time_s: float = 0.3
    #: grasp: follow the rising fingertips down while closing (see run_grasp), the fastest
    #: the palm follows them, m/s, the press above which it stops following, N, and how
    #: close the fingertip ends (on the link axes; the 8 mm pads reach 2-8 mm lower) come
    #: to the table top, m: at most / at least (low objects; ``launch.grasp_tip_floor_m``)
    tip_hold: bool = True
    tip_hold_speed_m_s: float = 0.08
    grasp_tip_hold_max_force_n: float = 10.0
    tip_clearance_m: float = 0.006
    tip_clearance_min_m: float = 0.002
    #: grasp: a first contact with every fingertip end above this fraction of the facet's
    #: top height touched a neighbour, not the target's support (see run_grasp)
    grasp_tip_max_frac: float = 0.5
    #: ... then the fingers pause while the lowest tip is more than this above the floor, m,
    #: for at most this long in all, s
    neighbour_lag_m: float = 0.008
    neighbour_wait_s: float = 1.0
    lift_height_m: float = 0.22
    lift_speed_m_s: float = 0.15
    #: grasp: the band about the closing axis whose facet points make its chord, m (as the
    #: perception's ``axis_tolerance_m``; see ``launch.grasp_centre``)
    grasp_chord_tolerance_m: float = 0.005
    #: extra half-aperture beyond the facet's half length, m
    aperture_margin_m: float = 0.035
    #: pre-shape flexion limits for grasps, rad
    preshape_min_rad: float = math.radians(5.0)
    preshape_max_rad: float = math.radians(70.0)
    #: flexion of the fist used for pushes and pulls, rad
    fist_flex_rad: float = math.radians(110.0)
    #: closed finger target, rad
    closed_flex_rad: float = desc.PROXIMAL_LIMIT_RAD
    #: release height of the TCP above the bin rim, m
    bin_release_height_m: float = 0.15
    release_time_s: float = 0.8
    #: after the release, a wrist or finger load above this means something still hangs in
    #: the hand (N); F1/F2 then spread this far apart to let it go (rad)
    release_load_n: float = 0.5
    release_spread_rad: float = math.radians(90.0)
    #: retreat along the normal after a push or pull, m
    retreat_m: float = 0.10
    #: after a grasp the arm waits over the bin for the next frame instead of going back to
    #: the perceive pose: there it hides no object from the camera (checked: the same object
    #: pixels in both poses), and the next launch is planned from there. The pile is first
    #: left to come to rest: objects slower than ``rest_speed_m_s``, waiting at most
    #: ``park_settle_max_s``.
    park_over_bin: bool = True
    rest_speed_m_s: float = 0.02
    park_settle_max_s: float = 2.0
    #: never command the TCP lower than this above the table top, m
    min_tcp_height_m: float = 0.005
    #: an object faster than this means the simulation blew up, m/s
    blowup_speed_m_s: float = 6.0

    def __post_init__(self):
        check_positive(self, _POSITIVE)
        check_non_negative(self, (f for f in self.__dataclass_fields__
                                  if f not in _POSITIVE and f not in _FLAGS))
        check_bool(self, _FLAGS)
        check_order(self, "preshape_min_rad", "preshape_max_rad")
        check_order(self, "tip_clearance_min_m", "tip_clearance_m")
        # Angles in radians: a value in degrees (20 for 20 degrees) would pass every other check.
        for names, hi, what in ((_DIRECTION_ANGLES, math.pi / 2, "pi/2"), (("grasp_wall_min_rad",), math.pi, "pi"),
                                (_FLEXIONS, desc.PROXIMAL_LIMIT_RAD, "the finger joints' limit"),
                                (("release_spread_rad",), desc.SPREAD_LIMIT_RAD, "the spread limit")):
            for name in names:
                if getattr(self, name) > hi + 1e-12:
                    raise ValueError(f"expected PrimitiveConfig.{name} in radians, at most {what} "
                                     f"({hi:.3f}), got {getattr(self, name)!r}")
        if self.pull_contact_far_frac > 1 or self.grasp_tip_max_frac > 1:
            raise ValueError("expected pull_contact_far_frac and grasp_tip_max_frac in [0, 1], got "
                             f"{self.pull_contact_far_frac!r}, {self.grasp_tip_max_frac!r}")

    @property
    def max_approach_m(self) -> float:
        """Longest guarded approach, m: the standoff, the allowed overshoot past the facet,
        and 5 cm for the error of a facet's COG."""
        return self.standoff_m + self.approach_overshoot_m + 0.05


#: Speeds, distances moved, durations of closing and releasing, and force thresholds: a
#: motion that moves by speed * dt never ends at a speed of 0, and a limit of 0 fires at once.
_POSITIVE = (
    "standoff_m", "approach_speed_m_s", "approach_slow_m_s", "contact_force_n", "finger_contact_n",
    "hard_force_limit_n", "push_distance_m", "push_force_limit_n", "push_speed_m_s",
    "pull_distance_m", "pull_force_limit_n", "pull_speed_m_s", "comply_gain_m_s_per_n",
    "comply_speed_limit_m_s", "close_time_s", "tip_hold_speed_m_s", "grasp_tip_hold_max_force_n",
    "lift_height_m", "lift_speed_m_s", "release_time_s", "rest_speed_m_s", "blowup_speed_m_s",
    "grasp_chord_tolerance_m",
)
_FLAGS = ("tip_hold", "park_over_bin")
#: Angles between directions (a tilt from the vertical, a descent below the horizontal, a cone).
_DIRECTION_ANGLES = ("push_max_descent_rad", "push_flat_facet_rad", "grasp_level_max_rad", "grasp_cone_rad")
#: Finger flexions, bounded by the proximal joints' limit.
_FLEXIONS = ("preshape_min_rad", "preshape_max_rad", "fist_flex_rad", "closed_flex_rad")


class PhysicsBlowUp(RuntimeError):
    """Non-finite or absurd object states during a primitive."""


#: The default settings (one shared instance: a PrimitiveConfig is frozen).
DEFAULT_PRIMITIVE_CONFIG = PrimitiveConfig()
