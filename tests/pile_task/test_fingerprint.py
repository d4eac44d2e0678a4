"""Fingerprints of settled piles and depth frames: what tells two machines' results apart."""

import numpy as np
import pytest

from pile_task.types import depth_fingerprint, pose_fingerprint


def test_pose_fingerprint_rounds_to_a_tenth_of_a_millimetre_and_ignores_the_quaternion_sign():
    P = np.array([[0.5, 0.1, 0.02, 1.0, 0.0, 0.0, 0.0], [0.6, -0.1, 0.03, 0.0, 0.0, 0.0, 1.0]])
    a = pose_fingerprint(P)
    Q = P.copy()
    Q[0, 0] += 2e-6                      # far below 0.1 mm
    Q[1, 3:] *= -1                       # the same rotation
    assert pose_fingerprint(Q) == a and len(a) == 16
    Q[0, 0] += 3e-4                      # 0.3 mm: another pile
    assert pose_fingerprint(Q) != a


def test_depth_fingerprint_is_per_millimetre():
    d = np.full((4, 5), 1.0)
    a = depth_fingerprint(d)
    assert depth_fingerprint(d + 1e-5) == a
    d2 = d.copy()
    d2[0, 0] += 0.002
    assert depth_fingerprint(d2) != a
    assert depth_fingerprint(d.reshape(5, 4)) != a  # the shape is part of it


@pytest.mark.slow
def test_the_simulator_session_gives_repeatable_fingerprints():
    from pile_task.interaction import SessionConfig, SimSession

    s = SimSession(SessionConfig(num_objects=3))
    try:
        s.reset(5)
        p5 = s.pile_fingerprint()
        assert s.frame_fingerprint() is None
        s.observe()
        f5 = s.frame_fingerprint()
        s.reset(6)
        assert s.pile_fingerprint() != p5
        s.reset(5)
        assert s.pile_fingerprint() == p5
        s.observe()
        assert s.frame_fingerprint() == f5
    finally:
        s.close()
