"""Unit tests of pile_task.primitives: hand geometry, launch poses, kinematics helpers.

No simulator: these run in well under a second.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pile_task.primitives import (
    MOVE_TILTS_RAD,
    PrimitiveConfig,
    fingertip_offset,
    launch_pose,
    launch_pose_candidates,
    preshape_for_aperture,
    rotation_error,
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
@pytest.mark.parametrize("action", ACTIONS)
@pytest.mark.parametrize("normal", [(0, 0, 1), (0.3, -0.2, 0.93), (-0.5, 0.1, 0.86)])
def test_launch_pose_geometry(action, normal):
    cfg = PrimitiveConfig()
    f = make_facet(normal=normal, principal=(0.6, 0.8, 0.0))
    lp = launch_pose(f, action, BASE, cfg)
    T = lp.tcp_world
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) == pytest.approx(1.0)
    # palm z = -normal (palm parallel to the facet, facing it); approach along it
    assert np.allclose(R[:, 2], -f.normal, atol=1e-9)
    assert np.allclose(lp.approach_dir, R[:, 2])
    # x along the chosen axis (either sign)
    k = 1 if action == "grasp_s" else 0
    assert abs(float(np.dot(R[:, 0], f.axes[k]))) == pytest.approx(1.0, abs=1e-9)
    # above the COG along the normal, by the standoff plus the fingertip depth
    off = T[:3, 3] - f.cog
    assert np.linalg.norm(np.cross(off, f.normal)) < 1e-9
    _, tip = fingertip_offset(lp.flex_rad)
    assert float(np.dot(off, f.normal)) == pytest.approx(max(tip, 0.0) + cfg.standoff_m, abs=1e-9)
    if action in ("grasp_p", "grasp_s"):
        want = preshape_for_aperture(0.5 * f.lengths[k] + cfg.aperture_margin_m, cfg)
        assert lp.flex_rad == pytest.approx(want)
    else:
        assert lp.flex_rad == pytest.approx(cfg.fist_flex_rad)
    if action == "pull":
        # toward the robot, along the facet
        assert abs(float(np.dot(lp.pull_dir, f.normal))) < 1e-9
        assert float(np.dot(lp.pull_dir, BASE - f.cog)) > 0
    else:
        assert lp.pull_dir is None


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
    assert len(launch_pose_candidates(f, "grasp_s", BASE)) == 2
    assert len(launch_pose_candidates(f, "push", BASE)) == 2 * len(MOVE_TILTS_RAD)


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
