"""Unit tests of pile_task.primitives: hand geometry, launch poses, kinematics helpers.

No simulator: they run in the fast tier.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pile_task.primitives import (
    MAX_PALM_TO_FACET_RAD,
    MOVE_TILTS_RAD,
    PrimitiveConfig,
    fingertip_offset,
    first_contact,
    grasp_palm_normal,
    hand_contact_points,
    is_wall_grasp,
    launch_pose,
    launch_pose_candidates,
    preshape_for_aperture,
    push_direction,
    rotation_error,
    stroke_end_pose,
    tcp_pose_and_jacobian,
)
from pile_task.robot import description as desc
from pile_task.types import ACTIONS, Facet

BASE = np.array([0.0, 0.0, 0.0])


def make_facet(cog=(0.6, 0.05, 0.05), normal=(0.0, 0.0, 1.0), principal=(1.0, 0.0, 0.0),
               lengths=(0.08, 0.05)) -> Facet:
    n = np.asarray(normal, float)
    n /= np.linalg.norm(n)
    a0 = np.asarray(principal, float)
    a0 = a0 - np.dot(a0, n) * n
    a0 /= np.linalg.norm(a0)
    a1 = np.cross(n, a0)
    return Facet(mask=np.zeros((4, 4), bool), points_world=np.zeros((0, 3)), cog=np.asarray(cog, float),
                 axes=np.stack([a0, a1]), lengths=np.asarray(lengths, float), normal=n, frame_id=0)


def rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


# ---- hand geometry --------------------------------------------------------------------
def test_fingertip_offset_monotone_over_preshape_range():
    cfg = PrimitiveConfig()
    ths = np.linspace(cfg.preshape_min_rad, cfg.preshape_max_rad, 50)
    r = np.array([fingertip_offset(t)[0] for t in ths])
    h = np.array([fingertip_offset(t)[1] for t in ths])
    assert np.all(np.diff(r) < 0), "closing the fingers must bring the tips inward"
    assert np.all(h > 0), "pre-shaped fingertips lie in front of the palm"
    # the tips move away from the palm while the fingers close up to about 55 degrees (then
    # the distal links curl back toward it)
    early = ths < math.radians(50)
    assert np.all(np.diff(h[early]) > 0)
    # open hand: tips beyond the knuckles, the reach of the links at most
    r0, _ = fingertip_offset(0.0)
    assert desc.KNUCKLE_M < r0 <= desc.KNUCKLE_M + desc.PROXIMAL_M + desc.DISTAL_M + 1e-9


def test_preshape_for_aperture_inverts_fingertip_offset():
    cfg = PrimitiveConfig()
    ths = np.linspace(cfg.preshape_min_rad + 0.01, cfg.preshape_max_rad - 0.01, 15)
    for th in ths:
        r, _ = fingertip_offset(th)
        assert preshape_for_aperture(r, cfg) == pytest.approx(th, abs=2e-3)
    # wider aperture -> less flexion; clamped to the pre-shape limits outside the range
    half = np.linspace(0.0, 0.3, 40)
    flex = np.array([preshape_for_aperture(a, cfg) for a in half])
    assert np.all(np.diff(flex) <= 1e-12)
    assert flex[0] == pytest.approx(cfg.preshape_max_rad)
    assert flex[-1] == pytest.approx(cfg.preshape_min_rad)


# ---- launch poses ---------------------------------------------------------------------
def test_hand_contact_points():
    cfg = PrimitiveConfig()
    fist = hand_contact_points(cfg.fist_flex_rad)
    assert fist.shape == (6, 3)
    # a fist touches with its middle joints; a cup-like pre-shape with its fingertips
    assert fist[:3, 2].min() > fist[3:, 2].max()
    cup = hand_contact_points(math.radians(30))
    assert cup[3:, 2].min() > cup[:3, 2].max()
    # the tips agree with fingertip_offset: F3 toward +x, F1/F2 toward -x either side
    r, h = fingertip_offset(math.radians(30))
    assert np.allclose(cup[3], [r, 0.0, h])
    assert np.allclose(cup[4], [-r, desc.SPREAD_OFFSET_M, h]) and np.allclose(cup[5], [-r, -desc.SPREAD_OFFSET_M, h])


def test_push_direction():
    cfg = PrimitiveConfig()
    # a facet facing up (within push_flat_facet_rad): along the normal, as in the paper
    for n in [(0, 0, 1), (0.2, 0.0, 0.98)]:
        n = np.asarray(n, float) / np.linalg.norm(n)
        assert np.allclose(push_direction(n, cfg), -n)
    # a steep side face: already shallower than the limit, along the normal
    n = np.array([-0.95, 0.0, 0.31])
    n /= np.linalg.norm(n)
    assert np.allclose(push_direction(n, cfg), -n)
    # a leaning face: raised to push_max_descent_rad below the horizontal, same heading
    a = math.radians(40)
    n = np.array([-math.sin(a) * 0.6, -math.sin(a) * 0.8, math.cos(a)])
    p = push_direction(n, cfg)
    assert np.linalg.norm(p) == pytest.approx(1.0)
    assert math.asin(-p[2]) == pytest.approx(cfg.push_max_descent_rad)
    assert np.allclose(p[:2] / np.linalg.norm(p[:2]), [0.6, 0.8])
    assert float(np.dot(p, -n)) > 0  # still into the facet


@pytest.mark.parametrize("action", ACTIONS)
@pytest.mark.parametrize("normal", [(0, 0, 1), (0.3, -0.2, 0.93), (-0.5, 0.1, 0.86)])
def test_launch_pose_geometry(action, normal):
    cfg = PrimitiveConfig()
    f = make_facet(normal=normal, principal=(0.6, 0.8, 0.0))
    lp = launch_pose(f, action, BASE, cfg)
    T = lp.tcp_world
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) == pytest.approx(1.0)
    # palm z = -normal (palm parallel to the facet, facing it), a push's along push_direction;
    # the approach goes along it
    # (a grasp on a facet facing up within grasp_level_max_rad: the palm level)
    grasp = action in ("grasp_p", "grasp_s")
    want_z = (push_direction(f.normal, cfg) if action == "push"
              else grasp_palm_normal(f.normal, cfg) if grasp else -f.normal)
    if grasp:
        assert np.allclose(want_z, [0.0, 0.0, -1.0])  # every normal here is within 45 deg of up
    assert np.allclose(R[:, 2], want_z, atol=1e-9)
    assert np.allclose(lp.approach_dir, R[:, 2])
    assert lp.deviation_rad == pytest.approx(0.0, abs=1e-9)
    # x along the chosen axis (either sign), projected across the palm normal
    k = 1 if action == "grasp_s" else 0
    ax = f.axes[k] - np.dot(f.axes[k], R[:, 2]) * R[:, 2]
    ax /= np.linalg.norm(ax)
    assert abs(float(np.dot(R[:, 0], ax))) == pytest.approx(1.0, abs=1e-6 if action == "push" else 1e-9) \
        or action == "push"
    # the hand's first contact is the standoff away along the approach
    contact, travel = first_contact(T, lp.flex_rad, f.cog, f.normal)
    assert travel == pytest.approx(cfg.standoff_m, abs=1e-9)
    assert float(np.dot(contact - f.cog, f.normal)) == pytest.approx(0.0, abs=1e-9)
    off = T[:3, 3] - f.cog
    if action != "pull":
        # the palm's axis goes through the COG
        assert np.linalg.norm(np.cross(off, R[:, 2])) < 1e-9
    if action in ("grasp_p", "grasp_s"):
        # the aperture from the facet's length along that axis, as seen across the palm
        proj = float(np.linalg.norm(f.axes[k] - np.dot(f.axes[k], R[:, 2]) * R[:, 2]))
        want = preshape_for_aperture(0.5 * f.lengths[k] * proj + cfg.aperture_margin_m, cfg)
        assert lp.flex_rad == pytest.approx(want)
        # a cup-like pre-shape touches with its fingertips
        _, tip = fingertip_offset(lp.flex_rad)
        if np.allclose(f.normal, [0.0, 0.0, 1.0]):
            assert float(np.dot(off, f.normal)) == pytest.approx(tip + cfg.standoff_m, abs=1e-9)
    else:
        assert lp.flex_rad == pytest.approx(cfg.fist_flex_rad)
    if action == "pull":
        # toward the robot, along the facet; pressing into it
        assert abs(float(np.dot(lp.pull_dir, f.normal))) < 1e-9
        assert float(np.dot(lp.pull_dir, BASE - f.cog)) > 0
        assert np.allclose(lp.press_dir, -f.normal)
        # the first contact on the far half: beyond the COG, away from the robot
        beyond = float(np.dot(contact - f.cog, -lp.pull_dir))
        half = 0.5 * float(np.sum(f.lengths * np.abs(f.axes @ lp.pull_dir)))
        assert beyond == pytest.approx(cfg.pull_contact_far_frac * half, abs=1e-9)
    else:
        assert lp.pull_dir is None and lp.press_dir is None


def test_tilted_pull_contact_stays_on_the_far_half():
    cfg = PrimitiveConfig()
    f = make_facet(cog=(0.95, 0.0, 0.05))
    for t in MOVE_TILTS_RAD:
        lp = launch_pose(f, "pull", BASE, cfg, tilt_rad=t)
        contact, travel = first_contact(lp.tcp_world, lp.flex_rad, f.cog, f.normal)
        assert travel == pytest.approx(cfg.standoff_m, abs=1e-9)
        assert contact[0] > f.cog[0] + 0.005  # the far half, the robot being at x = 0


def test_palm_facing_away_is_refused():
    f = make_facet(normal=(-0.6, 0.0, 0.8))
    with pytest.raises(ValueError, match="facing"):
        launch_pose(f, "push", BASE, tilt_rad=math.radians(80))
    lp = launch_pose(make_facet(), "grasp_p", BASE)
    with pytest.raises(ValueError, match="into the plane"):
        first_contact(lp.tcp_world, lp.flex_rad, np.zeros(3), np.array([0.0, 0.0, -1.0]))


def test_stroke_end_pose():
    cfg = PrimitiveConfig()
    f = make_facet()
    push = launch_pose(f, "push", BASE, cfg)
    end = stroke_end_pose(push, "push", cfg)
    assert np.allclose(end[:3, :3], push.tcp_world[:3, :3])
    assert np.allclose(end[:3, 3] - push.tcp_world[:3, 3], push.approach_dir * (cfg.standoff_m + cfg.push_distance_m))
    pull = launch_pose(f, "pull", BASE, cfg)
    end = stroke_end_pose(pull, "pull", cfg)
    step = end[:3, 3] - pull.tcp_world[:3, 3]
    assert float(np.dot(step, pull.pull_dir)) == pytest.approx(cfg.pull_distance_m)
    g = launch_pose(f, "grasp_p", BASE, cfg)
    assert np.allclose(stroke_end_pose(g, "grasp_p", cfg), g.tcp_world)


def test_wider_facet_opens_the_hand():
    narrow = launch_pose(make_facet(lengths=(0.06, 0.03)), "grasp_s", BASE)
    wide = launch_pose(make_facet(lengths=(0.06, 0.09)), "grasp_s", BASE)
    assert wide.flex_rad < narrow.flex_rad


def test_flip_and_tilt():
    f = make_facet()
    a = launch_pose(f, "grasp_p", BASE)
    b = launch_pose(f, "grasp_p", BASE, flip=True)
    assert np.allclose(a.tcp_world[:3, 0], -b.tcp_world[:3, 0])
    assert np.allclose(a.tcp_world[:3, 2], b.tcp_world[:3, 2])
    t = math.radians(25)
    c = launch_pose(f, "pull", BASE, tilt_rad=t)
    # the palm normal turns toward... the far side: it leans over from the robot's side
    assert float(np.dot(c.approach_dir, -f.normal)) == pytest.approx(math.cos(t))
    to_robot = (BASE - f.cog)[:2]
    assert float(np.dot(c.approach_dir[:2], to_robot)) < 0
    # grasps: the nominal pose and the cone (0, 15, 30 deg toward the robot), both wrist turns
    assert len(launch_pose_candidates(f, "grasp_s", BASE)) == 6
    assert len(launch_pose_candidates(f, "push", BASE)) == 2 * len(MOVE_TILTS_RAD)
    # tilts that would leave the palm facing the facet edge-on are left out
    steep = make_facet(normal=(-0.6, 0.0, 0.8))
    cands = launch_pose_candidates(steep, "push", BASE)
    assert 2 <= len(cands) < 2 * len(MOVE_TILTS_RAD)
    for lp in cands:
        assert float(np.dot(lp.approach_dir, -steep.normal)) >= math.cos(MAX_PALM_TO_FACET_RAD) - 1e-9


@pytest.mark.parametrize("field,value", [
    ("cog", np.array([np.nan, 0.0, 0.0])), ("normal", np.array([0.0, np.inf, 1.0])),
    ("normal", np.zeros(3)), ("lengths", np.array([np.nan, 0.02])),
])
def test_bad_facets_raise(field, value):
    f = make_facet()
    setattr(f, field, value)
    with pytest.raises(ValueError):
        launch_pose(f, "grasp_p", BASE)
    with pytest.raises(ValueError):
        launch_pose_candidates(f, "push", BASE)


def test_unknown_action_raises():
    with pytest.raises(ValueError, match="action"):
        launch_pose(make_facet(), "poke", BASE)


# ---- kinematics helpers ---------------------------------------------------------------
def test_rotation_error():
    rng = np.random.default_rng(0)
    for _ in range(20):
        axis = rng.normal(size=3)
        ang = rng.uniform(0.01, 3.0)
        R = rot(rng.normal(size=3), rng.uniform(0, 3))
        R_des = rot(axis, ang) @ R
        e = rotation_error(R_des, R)
        assert np.linalg.norm(e) == pytest.approx(ang, abs=1e-7)
        assert np.allclose(rot(e, np.linalg.norm(e)) @ R, R_des, atol=1e-7)
    assert np.allclose(rotation_error(np.eye(3), np.eye(3)), 0)
    # a half turn read as no error at all (the antisymmetric part vanishes there)
    for axis in ((0, 0, 1), (1, 0, 0), (1, 1, 0), (0.3, -0.2, 0.9)):
        R_des = rot(np.array(axis, float), np.pi)
        e = rotation_error(R_des, np.eye(3))
        assert np.linalg.norm(e) == pytest.approx(np.pi)
        assert np.allclose(rot(e, np.linalg.norm(e)), R_des, atol=1e-7)
    with pytest.raises(ValueError, match="finite rotations"):
        rotation_error(np.full((3, 3), np.nan), np.eye(3))


@pytest.mark.parametrize("field, value", [
    ("push_max_descent_rad", 20.0), ("grasp_cone_rad", 35.0), ("fist_flex_rad", 110.0),
    ("closed_flex_rad", 3 * np.pi), ("preshape_max_rad", 70.0), ("release_spread_rad", 90.0),
    ("grasp_wall_min_rad", 55.0),
])
def test_angles_in_degrees_are_refused(field, value):
    """A value in degrees passed every check: a 20 "rad" push descent let pushes go 45
    degrees down."""
    with pytest.raises(ValueError, match=f"{field} in radians"):
        PrimitiveConfig(**{field: value})


def test_tcp_jacobian_matches_finite_differences():
    rng = np.random.default_rng(1)
    base = np.eye(4)
    base[:3, 3] = [0.1, -0.2, 0.0]
    lo = np.array([a for a, _ in desc.WAM_LIMITS])
    hi = np.array([b for _, b in desc.WAM_LIMITS])
    eps = 1e-6
    for _ in range(5):
        q = rng.uniform(lo * 0.8, hi * 0.8)
        T, J = tcp_pose_and_jacobian(q, base)
        assert J.shape == (6, 7)
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = eps
            Tp, _ = tcp_pose_and_jacobian(q + dq, base)
            Tm, _ = tcp_pose_and_jacobian(q - dq, base)
            v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * eps)
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * eps) @ T[:3, :3].T  # dR/dq R^T = [w]x
            w = np.array([W[2, 1], W[0, 2], W[1, 0]])
            assert np.allclose(W, -W.T, atol=1e-5)
            assert np.allclose(J[:3, i], v, atol=1e-5)
            assert np.allclose(J[3:, i], w, atol=1e-5)


# ---- grasp palm normal and the launch cone --------------------------------------------------
def test_grasp_palm_level_up_to_the_threshold_then_parallel():
    cfg = PrimitiveConfig()
    for deg in (0.0, 20.0, 44.0):
        n = np.array([math.sin(math.radians(deg)), 0.0, math.cos(math.radians(deg))])
        assert np.allclose(grasp_palm_normal(n, cfg), [0.0, 0.0, -1.0])
    n = np.array([math.sin(math.radians(52.0)), 0.0, math.cos(math.radians(52.0))])
    assert np.allclose(grasp_palm_normal(n, cfg), -n)


def test_grasp_candidates_nominal_first_then_a_bounded_cone():
    cfg = PrimitiveConfig()
    side = make_facet(cog=(0.75, 0.1, 0.04), normal=(-0.766, 0.0, 0.643))  # 50 deg, toward the robot
    cands = launch_pose_candidates(side, "grasp_s", BASE, cfg)
    devs = [c.deviation_rad for c in cands]
    assert devs[0] == pytest.approx(0.0) and devs[1] == pytest.approx(0.0)  # both wrist turns
    assert np.allclose(cands[0].approach_dir, -side.normal)
    assert devs == sorted(devs) and max(devs) <= cfg.grasp_cone_rad + 1e-9
    assert len(cands) > 4
    for c in cands:
        assert float(np.dot(c.approach_dir, -side.normal)) >= math.cos(MAX_PALM_TO_FACET_RAD) - 1e-9
        contact, travel = first_contact(c.tcp_world, c.flex_rad, side.cog, side.normal)
        assert travel == pytest.approx(cfg.standoff_m, abs=1e-9)
    # some candidate leans toward straight down
    assert min(float(c.approach_dir[2]) for c in cands) < float(-side.normal[2]) - 0.1
    # a level grasp can only lean toward the robot
    top = make_facet()
    cands = launch_pose_candidates(top, "grasp_p", BASE, cfg)
    assert all(c.approach_dir[0] >= -1e-9 for c in cands)  # the palm tips over from the robot side
    assert len({round(c.deviation_rad, 6) for c in cands}) == 3  # 0, 15 and 30 deg


def test_the_steep_side_of_a_low_object_is_grasped_from_above():
    cfg = PrimitiveConfig()
    # a standing plate seen from the side: its facet vertical, facing the robot, top at 6 cm
    n = np.array([-1.0, 0.0, 0.0])
    f = make_facet(cog=(0.6, 0.0, 0.03), normal=n, principal=(0.0, 1.0, 0.0), lengths=(0.12, 0.06))
    assert is_wall_grasp(n, 0.06, cfg) and not is_wall_grasp(n, 0.3, cfg)
    assert not is_wall_grasp(np.array([0.0, 0.0, 1.0]), 0.06, cfg)
    s = launch_pose(f, "grasp_s", BASE, cfg)
    assert np.allclose(s.approach_dir, [0.0, 0.0, -1.0])
    # grasp_s: its axis runs up the wall, so the hand closes across the wall (along x)
    assert abs(float(s.tcp_world[0, 0])) == pytest.approx(1.0)
    # centred behind the wall, the fingertips a standoff above its top
    assert s.tcp_world[0, 3] == pytest.approx(0.6 + cfg.grasp_wall_half_thickness_m)
    _, tip = fingertip_offset(s.flex_rad)
    assert s.tcp_world[2, 3] - tip == pytest.approx(0.06 + cfg.standoff_m, abs=1e-9)
    p = launch_pose(f, "grasp_p", BASE, cfg)
    assert abs(float(p.tcp_world[1, 0])) == pytest.approx(1.0)  # along the wall
    # the candidates exist although a level palm does not face a vertical facet
    assert launch_pose_candidates(f, "grasp_s", BASE, cfg)
    # a tall object's side keeps the paper's side grasp
    tall = make_facet(cog=(0.6, 0.0, 0.15), normal=n, principal=(0.0, 1.0, 0.0), lengths=(0.12, 0.25))
    assert np.allclose(launch_pose(tall, "grasp_s", BASE, cfg).approach_dir, -n)


@pytest.mark.parametrize("cog_z", [0.03, 0.3])
@pytest.mark.parametrize("normal", [(0.0, 0.0, -1.0), (1e-9, 0.0, -1.0), (0.0, -1.0, 0.0)])
def test_odd_facet_normals_give_candidates_not_exceptions(cog_z, normal):
    """Facets facing down or sideways at any height: launch poses (an IK failure later, at
    worst), never an exception out of the geometry (straight-up palms, wall test)."""
    f = make_facet(cog=(0.6, 0.0, cog_z), normal=normal, principal=(0.0, 0.0, 1.0) if normal[2] == 0 else (1, 0, 0))
    assert not is_wall_grasp(np.array([0.0, 0.0, -1.0]), 0.03)
    for action in ACTIONS:
        for lp in launch_pose_candidates(f, action, BASE):
            assert np.all(np.isfinite(lp.tcp_world))
            assert np.linalg.det(lp.tcp_world[:3, :3]) == pytest.approx(1.0)


def test_fingertips_come_closer_to_the_table_for_thin_objects():
    from pile_task.primitives import grasp_tip_floor_m

    cfg = PrimitiveConfig()
    assert grasp_tip_floor_m(0.015, cfg) == pytest.approx(cfg.tip_clearance_min_m)  # a 1.5 cm branch
    assert grasp_tip_floor_m(0.018, cfg) == pytest.approx(0.003)
    assert grasp_tip_floor_m(0.05, cfg) == pytest.approx(cfg.tip_clearance_m)
    thin = launch_pose(make_facet(cog=(0.6, 0.0, 0.012), lengths=(0.18, 0.015)), "grasp_s", BASE, cfg)
    block = launch_pose(make_facet(cog=(0.6, 0.0, 0.05), lengths=(0.08, 0.05)), "grasp_s", BASE, cfg)
    assert thin.tip_floor_m == pytest.approx(cfg.tip_clearance_min_m)
    assert block.tip_floor_m == pytest.approx(cfg.tip_clearance_m)


def test_a_neighbour_that_stops_the_approach_sends_the_tips_to_the_floor():
    from pile_task.primitives.motions import closing_tip_reference

    cfg = PrimitiveConfig()
    lp = launch_pose(make_facet(cog=(0.6, 0.0, 0.024), lengths=(0.09, 0.022)), "grasp_s", BASE, cfg)
    assert lp.facet_top_m == pytest.approx(0.024 + 0.0, abs=0.01)
    # a fingertip on the table beside the target: hold there
    z, neighbour = closing_tip_reference(0.006, lp, cfg)
    assert (z, neighbour) == (pytest.approx(max(0.006, lp.tip_floor_m)), False)
    # every tip 3 cm up, above the 2.4 cm branch's top: a neighbour was touched
    z, neighbour = closing_tip_reference(0.030, lp, cfg)
    assert neighbour and z == pytest.approx(lp.tip_floor_m)
    # pushes and pulls carry no facet top
    assert launch_pose(make_facet(), "push", BASE, cfg).facet_top_m is None


@pytest.mark.parametrize("kw, match", [
    (dict(approach_speed_m_s=0.0), "approach_speed_m_s > 0"),  # the approach never ended
    (dict(pull_speed_m_s=-0.05), "pull_speed_m_s > 0"),
    (dict(push_force_limit_n=float("nan")), "push_force_limit_n a finite number"),  # never fired
    (dict(contact_force_n=-1.0), "contact_force_n > 0"),  # contact in free air
    (dict(close_time_s=float("inf")), "close_time_s a finite number"),
    (dict(hold_time_s=-0.1), "hold_time_s >= 0"),
    (dict(preshape_min_rad=2.0), "preshape_min_rad <= preshape_max_rad"),
    (dict(tip_clearance_min_m=0.01), "tip_clearance_min_m <= tip_clearance_m"),
    (dict(pull_contact_far_frac=1.5), r"in \[0, 1\]"),
    (dict(tip_hold="no"), "tip_hold a bool"),
])
def test_bad_primitive_settings_are_refused(kw, match) -> None:
    with pytest.raises(ValueError, match=match):
        PrimitiveConfig(**kw)


def test_execute_refuses_a_facet_of_another_frame_before_touching_the_env():
    from pile_task.interaction.execution import execute
    from pile_task.types import Frame

    frame = Frame(rgb=np.zeros((4, 4, 3), np.uint8), depth_m=np.ones((4, 4), np.float32), K=np.eye(3),
                  cam2world=np.eye(4), frame_id=3)
    with pytest.raises(ValueError, match="expected a facet of frame 3 .* got one of frame 0"):
        execute(None, make_facet(), "push", frame)  # no env: the check comes first
    with pytest.raises(ValueError, match="expected a Frame, got dict"):
        execute(None, make_facet(), "push", {})


def _ring_facet(gap_rad: float = 0.0, cog=(0.6, 0.0, 0.02)) -> Facet:
    """A flat annulus (radii 4.2-6 cm) of points facing up, without the sector of ``gap_rad``
    about +x (a C), its COG and axes as the perception computes them."""
    from pile_task.perception.facet_shape import axis_lengths

    rng = np.random.default_rng(0)
    r = rng.uniform(0.042, 0.060, 4000)
    a = rng.uniform(gap_rad / 2, 2 * math.pi - gap_rad / 2, 4000)
    pts = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(r)], axis=1)
    c = pts.mean(axis=0)
    # the axes of the C: principal along y (its long way), secondary along x (through the gap)
    axes = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    pts = pts - c + np.asarray(cog)
    lengths = axis_lengths(pts, np.asarray(cog), axes, 0.005)
    return Facet(mask=np.zeros((4, 4), bool), points_world=pts, cog=np.asarray(cog, float), axes=axes,
                 lengths=lengths, normal=np.array([0.0, 0.0, 1.0]), frame_id=0)


def test_a_grasp_across_a_c_is_centred_on_its_rim_not_over_the_hole():
    from pile_task.primitives.launch import grasp_centre

    f = _ring_facet(gap_rad=math.radians(90))
    # across the gap the chord is one rim's width, on the far side from the gap
    assert f.lengths[1] < 0.025
    centre = grasp_centre(f, 1)
    assert abs(centre[1] - f.cog[1]) < 1e-9
    rim = f.points_world[np.abs(f.points_world[:, 1] - f.cog[1]) < 0.005]
    assert rim[:, 0].min() - 1e-9 <= centre[0] <= rim[:, 0].max() + 1e-9
    lp = launch_pose(f, "grasp_s", BASE)
    assert np.linalg.norm(lp.tcp_world[:2, 3] - centre[:2]) < 0.02
    # along the C's long way the chord spans the COG: the grasp stays over it
    assert np.allclose(grasp_centre(f, 0), f.cog)


def test_a_grasp_of_a_convex_or_pointless_facet_stays_over_its_cog():
    from pile_task.primitives.launch import grasp_centre

    full = _ring_facet(gap_rad=0.0)  # a closed ring: the chords through its centre span it
    assert np.allclose(grasp_centre(full, 0), full.cog) and np.allclose(grasp_centre(full, 1), full.cog)
    f = make_facet()
    assert np.allclose(grasp_centre(f, 1), f.cog)
