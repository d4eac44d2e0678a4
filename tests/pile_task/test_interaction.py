"""End-to-end tests of pile_task.interaction on PileClear-v1 (slow: simulator + renderer).

One env with the scripted scenes' 8 x 5 x 5 cm block (eval.scripted) serves most tests; each
puts the block where it needs it first.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def block_runner(tmp_path_factory):
    from eval.scripted import SCENE_ACTIONS, SceneRunner, ScriptedArgs

    r = SceneRunner("block", list(SCENE_ACTIONS).index("block"),
                    ScriptedArgs(cache_dir=str(tmp_path_factory.mktemp("scripted_meshes"))))
    yield r
    r.close()


def _scene(runner, scene: str, seed: int = 0):
    """Reset, place ``scene``'s block, capture a frame; return (frame, facet of the block, points)."""
    from eval.scripted import choose_facet, place_scene
    from pile_task.perception import detect_facets, scene_points_from_depth

    u = runner.u
    u.reset(seed=seed, options=dict(reconfigure=True))
    target = place_scene(u, scene, np.random.default_rng(seed))
    frame = u.capture_frame(noise=False)
    facets = detect_facets(frame.depth_m, frame.K, frame.cam2world, support_plane=frame.support_plane,
                           frame_id=frame.frame_id)
    facet = choose_facet(facets, frame, target, "grasp_s")
    assert facet is not None, "the perception found no facet on the block"
    points = scene_points_from_depth(frame.depth_m, frame.K, frame.cam2world, stride=2)
    return frame, facet, points


def test_grasp_of_an_isolated_block_succeeds(block_runner, report):
    from pile_task.interaction import execute

    frame, facet, points = _scene(block_runner, "block")
    out = execute(block_runner.u, facet, "grasp_s", frame, block_runner.ctx, scene_points_world=points)
    assert out.status == "success", out
    assert out.target == 0 and out.objects_in_bin == 1
    assert out.sim_steps > 0 and out.peak_force_n > block_runner.ctx.primitive_config.contact_force_n
    log = block_runner.ctx.last_motion_log
    assert log is not None and log.contact_t_s is not None and len(log.t_s) == out.sim_steps
    report(f"grasp_s of the block: {out.sim_steps} steps, peak {out.peak_force_n:.0f} N, {out.wall_s:.2f} s")


def test_facet_from_another_frame_is_refused(block_runner):
    from pile_task.interaction import execute

    frame, facet, _ = _scene(block_runner, "block")
    other = block_runner.u.capture_frame(noise=False)
    assert other.frame_id != frame.frame_id
    with pytest.raises(ValueError, match="frame"):
        execute(block_runner.u, facet, "grasp_p", other, block_runner.ctx)
    with pytest.raises(ValueError, match="action"):
        execute(block_runner.u, facet, "lift", frame, block_runner.ctx)
    with pytest.raises(ValueError, match="expected a Frame, got NoneType"):
        execute(block_runner.u, facet, "grasp_p", None, block_runner.ctx)


def test_planning_failure_leaves_the_scene_untouched(block_runner):
    import dataclasses

    from pile_task.interaction import ExecutionContext, execute

    # Beyond the line (0.95 m) with the grasp cone off: only the palm-parallel pose, out of
    # reach (the cone's palms leaned toward the robot do reach it).
    frame, facet, points = _scene(block_runner, "block_far")
    u = block_runner.u
    ctx = ExecutionContext(planner=block_runner.ctx.planner, primitive_config=dataclasses.replace(
        block_runner.ctx.primitive_config, grasp_cone_rad=0.0))
    before = u.object_positions().copy()
    q_before = u.agent.robot.get_qpos()[0].numpy().copy()
    out = execute(u, facet, "grasp_s", frame, ctx, scene_points_world=points)
    assert out.status == "planning_failure", out
    assert out.failure == "planning"
    assert out.sim_steps == 0
    assert np.array_equal(u.object_positions(), before)
    assert np.array_equal(u.agent.robot.get_qpos()[0].numpy(), q_before)


def test_snapshot_restore_is_exact(block_runner):
    """Restore, then the same action (the same joint commands: the planner's random search
    is not part of the sim state) gives the same object positions, every time."""
    import gymnasium as gym

    from pile_task.interaction import execute, restore, snapshot

    class Recorder(gym.Wrapper):
        def __init__(self, env):
            super().__init__(env)
            self.actions = []

        def step(self, action):
            self.actions.append(np.array(action, copy=True))
            return self.env.step(action)

    frame, facet, points = _scene(block_runner, "block", seed=3)
    u = block_runner.u
    snap = snapshot(u)
    start = u.object_positions().copy()
    rec = Recorder(u)
    a = execute(rec, facet, "grasp_p", frame, block_runner.ctx, scene_points_world=points)
    assert a.status != "planning_failure", a
    after_a = u.object_positions().copy()
    assert np.linalg.norm(after_a - start) > 0.05  # something happened
    # From a restored state the same commands give the same end state (from the original,
    # never-restored state they need not: its PhysX contact caches are not part of a state).
    ends = []
    for _ in range(2):
        restore(u, snap)
        assert np.allclose(u.object_positions(), start, atol=1e-9)
        for action in rec.actions:
            u.step(action)
        ends.append((u.object_positions().copy(), u.agent.robot.get_qpos()[0].numpy().copy()))
    assert np.allclose(ends[0][0], ends[1][0], atol=1e-6)
    assert np.allclose(ends[0][1], ends[1][1], atol=1e-6)
    assert np.linalg.norm(ends[0][0] - after_a) < 0.02  # and close to the original run


def test_restore_keeps_a_resting_can_at_rest(make_pile_env):
    """A can lying on its side, settled until PhysX put it to sleep: after a restore it is
    asleep again and stays where it lay (a rebuilt scene wakes every body, and an awake can
    on its side rolls off from the solver's residual impulses)."""
    import sapien

    from pile_task.interaction import restore, snapshot

    env = make_pile_env(num_objects=2)
    u = env.unwrapped
    can = next(i for i, sp in enumerate(u.object_specs) if sp.kind == "can")
    env.reset(seed=0, options=dict(reconfigure=True, objects_in_play=[can]))
    radius = 0.5 * float(sorted(u.object_specs[can].extents_m)[0])
    c, s_ = np.cos(np.pi / 4), np.sin(np.pi / 4)
    u.objs[can].set_pose(sapien.Pose(p=[0.60, 0.05, radius + 0.003], q=[c, s_, 0.0, 0.0]))  # on its side
    # it rolls first (to the inner rim and back out), then sleeps
    for _ in range(1500):
        u.scene.step()
        if u.objs[can]._bodies[0].is_sleeping:
            break
    assert u.objs[can]._bodies[0].is_sleeping
    start = u.object_positions()[can].copy()
    snap = snapshot(u)
    assert snap.sleeping[can]
    restore(u, snap)
    assert u.objs[can]._bodies[0].is_sleeping
    for _ in range(100):
        u.scene.step()
    assert np.linalg.norm(u.object_positions()[can] - start) < 1e-4


def test_session_observe_gives_41_features_that_go_stale_once_executed():
    """observe() gives the Table I features; an executed attempt changes the scene, so the
    session refuses another execute() on the same observation (as FakeSession does) until the
    next observe(); a planning failure leaves the scene and the observation as they were."""
    from pile_task.interaction import SessionConfig, SimSession
    from pile_task.types import FEATURE_NAMES, PLANNING_FAILURE, CandidateSet

    s = SimSession(SessionConfig(num_objects=3, depth_noise=False))
    try:
        s.reset(0)
        c = s.observe()
        assert isinstance(c, CandidateSet)
        assert len(c) > 0
        assert c.features.shape == (len(c), 41) == (len(c), len(FEATURE_NAMES))
        assert np.all(np.isfinite(c.features))
        assert c.in_graspable_zone.shape == (len(c),)
        assert all(f.frame_id == c.frame_id for f in c.facets)
        for i in range(len(c)):
            if s.execute(i, "push").status != PLANNING_FAILURE:
                break
        else:
            pytest.fail("no facet of the pile could be pushed")
        with pytest.raises(RuntimeError, match="again after every executed attempt"):
            s.execute(0, "push")
        assert len(s.observe()) > 0
    finally:
        s.close()


@pytest.mark.slow
def test_lookahead_stopping_early_gives_the_full_runs_verdict():
    """A lookahead stops a grasp once it has surely failed; its verdict must be the one the
    full execution (carry, release, return) gives from the same state."""
    from pile_task.interaction import SessionConfig, SimSession, execute, restore, snapshot

    s = SimSession(SessionConfig())
    try:
        s.reset(900)
        c = s.observe()
        s.lookahead(0, "grasp_p")  # from here on every run starts from a restored scene
        for i in range(min(4, len(c))):
            quick = s.lookahead(i, "grasp_p")
            snap = snapshot(s.env)
            full = execute(s.u, c.facets[i], "grasp_p", s._frame, s.ctx, scene_points_world=s._points)
            if full.status != "planning_failure":
                restore(s.env, snap)
            assert quick.success == full.success, (i, quick.reason, full.reason)
    finally:
        s.close()


def test_a_snapshot_is_refused_by_another_kind_of_env(make_pile_env):
    """A 4-object snapshot restored into a 2-object env failed with a KeyError after the
    reset had rebuilt that env; a `paper` one went silently into a `far` cell."""
    from pile_task.interaction import restore, snapshot

    a = make_pile_env(num_objects=4)
    a.reset(seed=1)
    snap = snapshot(a)
    for other in (make_pile_env(num_objects=2), make_pile_env(num_objects=4, layout="far")):
        other.reset(seed=2)
        before = other.unwrapped.pile_fingerprint()
        with pytest.raises(ValueError, match="expected a snapshot of an env like this one"):
            restore(other, snap)
        assert other.unwrapped.pile_fingerprint() == before and other.unwrapped.episode_seed == 2
    twin = make_pile_env(num_objects=4)
    twin.reset(seed=2)
    restore(twin, snap)
    assert twin.unwrapped.pile_fingerprint() == a.unwrapped.pile_fingerprint()


def test_a_lookahead_predicts_the_execute_after_it():
    """The first lookahead after a reset ran in the live scene, the execute after it in a
    rebuilt one (other PhysX caches): a push predicted to succeed ended on the force limit
    (pile 0 of two manmade objects, found by a review). Now both start from a rebuilt scene."""
    from pile_task.interaction import SessionConfig, SimSession

    s = SimSession(SessionConfig(objects="manmade", num_objects=3, depth_noise=False))
    try:
        for seed in (0, 9):
            s.reset(seed)
            s.observe()
            fp = s.pile_fingerprint()
            seen = s.lookahead(0, "push")
            assert s.pile_fingerprint() == fp
            done = s.execute(0, "push")
            assert (seen.status, seen.failure) == (done.status, done.failure), seed
            assert seen.displacement_m == pytest.approx(done.displacement_m, abs=1e-9), seed
    finally:
        s.close()


def test_restore_puts_back_what_a_state_load_does_not(make_pile_env):
    """A restore zeroed the arm's drive targets (raw physics then swung the arm to zero),
    kept the objects in play of the env's last reset (a parked object counted as fallen),
    reseeded ManiSkill's main generator (later unseeded resets drew other piles), and took a
    snapshot of another object seed (other shapes behind the same actor names)."""
    from pile_task.interaction import restore, snapshot

    env = make_pile_env(objects="manmade", num_objects=2)
    u = env.unwrapped
    u.reset(seed=5, options=dict(objects_in_play=[1]))
    joints = u.agent.robot._objs[0].get_active_joints()
    for j, t in zip(joints, np.linspace(0.1, 0.5, len(joints)), strict=True):
        j.set_drive_target(float(t))
    targets = [float(np.asarray(j.drive_target).reshape(-1)[0]) for j in joints]
    partial = snapshot(env)
    counts = u.counts()
    u.reset(seed=6)  # both objects in play
    restore(env, partial)
    assert u.counts() == counts and u._in_play == [1]
    assert [float(np.asarray(j.drive_target).reshape(-1)[0])
            for j in u.agent.robot._objs[0].get_active_joints()] == pytest.approx(targets, abs=1e-6)

    def unseeded_draws(with_restore: bool) -> list[int]:
        u.reset(seed=5)
        if with_restore:
            restore(env, snapshot(env))
        draws = []
        for _ in range(2):
            u.reset()
            draws.append(u.episode_seed)
        return draws

    assert unseeded_draws(False) == unseeded_draws(True)
    other = make_pile_env(objects="manmade", num_objects=2, object_seed=1)
    other.reset(seed=5)
    with pytest.raises(ValueError, match="object seed 0"):
        restore(other, snapshot(env))


def test_bad_facet_indices_and_actions_are_refused():
    from pile_task.interaction import SessionConfig, SimSession

    s = SimSession(SessionConfig(objects="manmade", num_objects=2, depth_noise=False))
    try:
        s.reset(0)
        s.observe()
        with pytest.raises(ValueError, match="facet index"):
            s.execute(True, "push")  # was facet 1
        with pytest.raises(ValueError, match="expected an action"):
            s.execute(0, np.array(["push", "pull"]))  # was "truth value ... ambiguous"
    finally:
        s.close()


@pytest.mark.parametrize("kw, match", [
    (dict(workspace_margin_m=float("nan")), "workspace_margin_m"),
    (dict(workspace_margin_m=-1.0), "workspace_margin_m"),
    (dict(cloud_stride=0), "cloud_stride"),
    (dict(video_every=2.5), "video_every"),
    (dict(depth_noise="false"), "depth_noise"),
    (dict(primitive_config={}), "primitive_config"),
    (dict(facet_config={"scale": 2}), "facet_config a FacetConfig or None"),
])
def test_bad_session_settings_are_refused(kw, match):
    """A NaN or negative margin gave no candidates at all, without an error."""
    from pile_task.interaction import SessionConfig

    with pytest.raises(ValueError, match=match):
        SessionConfig(**kw)


@pytest.mark.parametrize("seed", [1.5, -1, 2**32 + 5, True, "3"])
def test_a_bad_pile_seed_is_refused_before_the_env_resets(seed):
    """1.5 and 2**32 + 5 failed inside numpy's Mersenne Twister, from ManiSkill's reset."""
    from pile_task.interaction import SimSession

    s = SimSession.__new__(SimSession)  # the check comes before anything the session holds
    with pytest.raises(ValueError, match="expected a pile seed"):
        s.reset(seed)


def test_in_workspace_crops_to_the_table_and_to_the_dense_cells_outer_rim():
    from pile_task.interaction import in_workspace
    from pile_task.layouts import CELLS

    standard, large = CELLS["standard"], CELLS["large-bin"]
    on_table_beyond_rim, inside, off_table = np.array([1.0, 0.0, 0.02]), np.array([0.6, 0.1, 0.03]), \
        np.array([0.4, -0.7, -0.05])  # the last over the bin
    assert in_workspace(inside, standard) and in_workspace(inside, large)
    assert in_workspace(on_table_beyond_rim, standard)  # the paper's cell: the table's edge
    assert not in_workspace(on_table_beyond_rim, large)
    assert in_workspace(on_table_beyond_rim, large, margin_m=0.07)  # the margin grows both
    assert not in_workspace(off_table, standard) and not in_workspace(off_table, large)
