"""Pile layouts: the registry, the ``layout`` option of PileClear-v1, where seeded piles start."""

from __future__ import annotations

import dataclasses
import json
import math
import time

import numpy as np
import pytest

from pile_task.layouts import MAX_REACH_M, PILE_LAYOUTS, CellLayout, PileLayout, pile_layout


# ---- the registry ---------------------------------------------------------------------------
def test_registry_names_and_default() -> None:
    assert {"paper", "straddle", "far"} <= set(PILE_LAYOUTS)
    for name, pl in PILE_LAYOUTS.items():
        assert pl.name == name and pl.doc
        assert pl.max_reach_m == MAX_REACH_M == 0.95
    paper, straddle, far = (PILE_LAYOUTS[n] for n in ("paper", "straddle", "far"))
    assert paper.beyond_line_share == 0.0 and paper.settle_rule == "zone"
    assert -0.15 <= paper.center_from_line_m <= -0.12
    assert straddle.beyond_line_share == pytest.approx(0.2) and straddle.settle_rule == "reach"
    assert (far.center_from_line_m, far.drop_radius_m, far.settle_rule) == (-0.07, 0.10, "table")
    assert far.beyond_line_share == 0.0 and far.redrop_rounds == 6
    dense, packed = PILE_LAYOUTS["dense"], PILE_LAYOUTS["packed"]
    assert dense.beyond_line_share == pytest.approx(0.2) and dense.drop_radius_m > paper.drop_radius_m
    assert packed.placement == "packed" and paper.placement == "drop"
    with pytest.raises(ValueError, match="expected placement in"):
        PileLayout("x", center_from_line_m=0.0, drop_radius_m=0.1, placement="thrown")


def test_layout_is_frozen_and_counts_the_band() -> None:
    pl = pile_layout("straddle")
    with pytest.raises(dataclasses.FrozenInstanceError):
        pl.drop_radius_m = 0.5  # type: ignore[misc]
    assert [pl.n_beyond_line(n) for n in (1, 4, 10, 13)] == [0, 1, 2, 3]
    r0, r1 = pl.band_radii_m(0.839)
    assert 0.839 < r0 < r1 < MAX_REACH_M


@pytest.mark.parametrize("name", ["nope", "", "Paper", None, ["paper"]])
def test_unknown_layout_names_the_known_ones(name) -> None:
    known = r"\['dense', 'far', 'packed', 'paper', 'straddle'\]"
    with pytest.raises(ValueError, match=rf"expected a pile layout in {known}"):
        pile_layout(name)


@pytest.mark.parametrize("kw, match", [
    (dict(beyond_line_share=1.5), "beyond_line_share"),
    (dict(drop_radius_m=-0.1), "drop_radius_m"),
    (dict(settle_rule="floor"), "settle_rule"),
    (dict(redrop_rounds=0), "redrop_rounds"),
])
def test_bad_layout_fields_are_refused(kw, match) -> None:
    with pytest.raises(ValueError, match=match):
        PileLayout("bad", **{"center_from_line_m": -0.1, "drop_radius_m": 0.1, **kw})


def test_empty_band_is_refused() -> None:
    pl = PileLayout("tight", center_from_line_m=-0.1, drop_radius_m=0.1, max_reach_m=0.86)
    with pytest.raises(ValueError, match="band beyond the line"):
        pl.band_radii_m(0.839)


# ---- the env option -------------------------------------------------------------------------
def test_env_layout_option(make_pile_env, pile_env) -> None:
    u = pile_env.unwrapped
    assert u.pile_layout is PILE_LAYOUTS["paper"]  # the default
    json.dumps(pile_env.spec.kwargs)  # registration kwargs stay JSON-serialisable
    env = make_pile_env(num_objects=4, layout="far")
    assert env.unwrapped.pile_layout.name == "far"
    assert env.spec.kwargs["layout"] == "far"
    np.testing.assert_allclose(env.unwrapped.pile_center_xy, [u.grasp_r_max_m - 0.07, 0.0])


# ---- the reach rim ----------------------------------------------------------------------------
def test_reach_rim_is_part_of_the_clearable_layouts() -> None:
    assert PILE_LAYOUTS["paper"].reach_rim and PILE_LAYOUTS["straddle"].reach_rim
    assert not PILE_LAYOUTS["far"].reach_rim  # reproduces the original cell
    cell = CellLayout()
    # beyond the white line (0.84 m) and the band of "straddle", within a pull's reach
    r0, r1 = PILE_LAYOUTS["straddle"].band_radii_m(0.839)
    assert r1 < cell.reach_rim_radius_m < MAX_REACH_M
    assert 0.0 < cell.reach_rim_height_m <= 0.05


@pytest.mark.sim  # pile_task.envs imports ManiSkill (it registers the env)
def test_rim_segments_follow_the_cell() -> None:
    """Pure geometry: a narrower table gets a shorter rim; a table that ends before the arc gets
    none; the points lie on the inner face and top."""
    from pile_task.envs.rim import inner_rim_segments, rim_points, rim_segments

    wide = rim_segments(CellLayout())
    narrow = rim_segments(CellLayout(table_xy_m=(0.15, 1.15, -0.2, 0.2)))
    assert 0 < len(narrow) < len(wide)
    assert all(abs(c[1]) <= 0.2 + 0.03 for c, _, _ in narrow)
    short = CellLayout(table_xy_m=(0.15, 0.60, -0.45, 0.55))  # the table ends before the arc
    assert rim_segments(short) == []
    assert np.hypot(*rim_points(short)[:, :2].T).max() < 0.3  # only the inner rim's points
    cell = CellLayout(reach_rim_radius_m=0.85, reach_rim_height_m=0.03, reach_rim_inner_height_m=0.05)
    pts = rim_points(cell, spacing_m=0.005)
    r = np.hypot(pts[:, 0], pts[:, 1])
    outer, inner = pts[r > 0.5], pts[r < 0.5]
    assert r[r > 0.5].min() >= 0.85 - 0.005 and r[r < 0.5].max() <= cell.reach_rim_inner_radius_m + 0.005
    # each rim its own height: points up to its top, and on its top
    assert np.isclose(outer[:, 2].max(), 0.03) and np.isclose(inner[:, 2].max(), 0.05)
    assert all(np.isclose(c[2], 0.015) for c, _, _ in rim_segments(cell))
    assert all(np.isclose(c[2], 0.025) for c, _, _ in inner_rim_segments(cell))
    for bad in (0.0, -0.01, float("nan")):  # -0.01 gave no points, 0 a ZeroDivisionError
        with pytest.raises(ValueError, match="spacing_m"):
            rim_points(cell, spacing_m=bad)


@pytest.mark.sim  # pile_task.envs imports ManiSkill (it registers the env)
def test_inner_rim_closes_the_near_side() -> None:
    """The inner rim's outer faces touch the arc of ``reach_rim_inner_radius_m``; it runs from
    the table's near edge on one side to the other; no inner rim when the arc is off the table."""
    from pile_task.envs.rim import inner_rim_segments

    cell = CellLayout()
    R, t = cell.reach_rim_inner_radius_m, cell.reach_rim_thickness_m
    segs = inner_rim_segments(cell)
    assert len(segs) >= 8
    x0 = cell.table_xy_m[0]
    for c, _a, _half_len in segs:
        assert np.hypot(c[0], c[1]) == pytest.approx(R - t / 2, abs=1e-9)
        assert c[0] >= x0 - 0.01
    ends = [c[:2] + s * half_len * np.array([-math.sin(a), math.cos(a)]) for c, a, half_len in (segs[0], segs[-1])
            for s in (-1.0, 1.0)]
    assert min(e[0] for e in ends) <= x0 + 0.005  # both ends reach the near edge
    for (c0, _a0, l0), (c1, _a1, l1) in zip(segs, segs[1:], strict=False):
        assert np.hypot(*(c1 - c0)[:2]) < l0 + l1
    assert inner_rim_segments(CellLayout(reach_rim_inner_radius_m=0.12)) == []


def test_reach_rim_geometry(pile_env, make_pile_env) -> None:
    """The rim's wall segments stand on the arc from one side edge of the table to the other;
    the points it gives the planner lie on its inner face and top."""
    u = pile_env.unwrapped
    L = u.layout
    R, t, h = L.reach_rim_radius_m, L.reach_rim_thickness_m, L.reach_rim_height_m
    segs = u.reach_rim_segments()
    assert len(segs) >= 10 and u.reach_rim is not None
    ys = []
    for c, a, half_len in segs:
        assert np.hypot(c[0], c[1]) == pytest.approx(R + t / 2, abs=1e-9)
        assert c[2] == pytest.approx(h / 2)
        assert math.atan2(c[1], c[0]) == pytest.approx(a)
        ys += [c[1] - half_len * math.cos(a), c[1] + half_len * math.cos(a)]
    x0, x1, y0, y1 = L.table_xy_m
    assert min(ys) <= y0 + 0.03 and max(ys) >= y1 - 0.03  # edge to edge
    # neighbours overlap: no gap an object could slip through
    for (c0, _a0, l0), (c1, _a1, l1) in zip(segs, segs[1:], strict=False):
        assert np.hypot(*(c1 - c0)[:2]) < l0 + l1
    pts = u.cell_obstacle_points()
    assert pts.ndim == 2 and pts.shape[1] == 3 and len(pts) > 100
    r = np.hypot(pts[:, 0], pts[:, 1])
    outer, inner = r[r > 0.5], r[r < 0.5]
    assert outer.min() >= R - 0.01 and outer.max() <= R + t + 0.005
    R_in = L.reach_rim_inner_radius_m
    assert len(inner) > 50 and inner.min() >= R_in - t - 0.005 and inner.max() <= R_in + 0.01
    assert len(u.inner_rim_segments()) >= 8
    assert pts[:, 2].min() >= -1e-9 and pts[:, 2].max() <= h + 1e-9
    far = make_pile_env(num_objects=2, layout="far").unwrapped
    assert far.reach_rim is None and far.reach_rim_segments() == [] and far.cell_obstacle_points().shape == (0, 3)


def test_scene_cloud_gives_the_planner_the_rim(pile_env) -> None:
    """The planning / freeSpace cloud is the back-projected depth plus the rim's points (the
    rim's pixels are self-filtered from the frame like the robot's)."""
    from pile_task.interaction import scene_cloud
    from pile_task.layouts import KINECT_K
    from pile_task.perception import scene_points_from_depth
    from pile_task.types import Frame

    u = pile_env.unwrapped
    depth = np.zeros((480, 640), np.float32)
    depth[200:260, 300:340] = 1.0
    cam2world = np.eye(4)
    cam2world[:3, 3] = [0.6, 0.0, 1.0]
    cam2world[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down
    frame = Frame(rgb=np.zeros((480, 640, 3), np.uint8), depth_m=depth, K=KINECT_K, cam2world=cam2world)
    pts = scene_cloud(u, depth, frame, stride=2)
    own = scene_points_from_depth(depth, KINECT_K, cam2world, stride=2)
    rim = u.cell_obstacle_points()
    assert len(own) > 0 and pts.shape == (len(own) + len(rim), 3)
    np.testing.assert_allclose(pts[len(own):], rim)


@pytest.mark.parametrize("layout", ["paper", "far"])
def test_reach_rim_stops_a_rolling_ball(make_pile_env, layout) -> None:
    """A ball knocked outward at 1 m/s comes to rest inside the rim (within a pull's reach)
    under "paper"; without the rim ("far") it rolls past where the rim would stand."""
    import sapien
    import torch

    env = make_pile_env(layout=layout)
    u = env.unwrapped
    ball = next(i for i, s in enumerate(u.object_specs) if s.kind == "ball")
    env.reset(seed=0, options=dict(reconfigure=True, objects_in_play=[ball]))
    r_ball = 0.5 * float(max(u.object_specs[ball].extents_m))
    o = u.objs[ball]
    o.set_pose(sapien.Pose(p=[0.80, 0.05, r_ball + 0.002]))
    o.set_linear_velocity(torch.tensor([[1.0, 0.0625, 0.0]]))
    o.set_angular_velocity(torch.zeros(1, 3))
    u._settle(max_s=6.0)
    d = float(u.object_distances_m()[ball])
    if layout == "paper":
        assert u.object_status()[ball] == "table" and d <= u.layout.reach_rim_radius_m - r_ball + 0.005, d
    else:
        assert d > u.layout.reach_rim_radius_m or u.object_status()[ball] != "table", d


def test_inner_rim_stops_a_ball_rolling_toward_the_robot(make_pile_env) -> None:
    """A ball knocked toward the robot at 1 m/s comes to rest at the inner rim, inside the
    graspable zone (without the rim it would reach the robot's pedestal)."""
    import sapien
    import torch

    env = make_pile_env()
    u = env.unwrapped
    ball = next(i for i, s in enumerate(u.object_specs) if s.kind == "ball")
    env.reset(seed=0, options=dict(reconfigure=True, objects_in_play=[ball]))
    r_ball = 0.5 * float(max(u.object_specs[ball].extents_m))
    o = u.objs[ball]
    o.set_pose(sapien.Pose(p=[0.45, 0.03, r_ball + 0.002]))
    o.set_linear_velocity(torch.tensor([[-1.0, -0.0667, 0.0]]))
    o.set_angular_velocity(torch.zeros(1, 3))
    u._settle(max_s=6.0)
    d = float(u.object_distances_m()[ball])
    assert u.object_status()[ball] == "table", d
    assert d >= u.layout.reach_rim_inner_radius_m + r_ball - 0.005, d
    assert bool(u.in_graspable_zone(u.object_positions()[ball])), d


def test_env_unknown_layout_is_refused(make_pile_env) -> None:
    with pytest.raises(ValueError, match="expected a pile layout in .*'paper'.*got 'nowhere'"):
        make_pile_env(layout="nowhere")


def test_objects_beyond_line_counts_in_play_objects_on_the_table(pile_env) -> None:
    pile_env.reset(seed=1)
    u = pile_env.unwrapped
    d = u.object_distances_m()
    assert d.shape == (4,)
    np.testing.assert_allclose(d, np.linalg.norm(u.object_positions()[:, :2], axis=1))
    assert u.objects_beyond_line() == u.start_beyond_line == int(np.sum(d > u.grasp_r_max_m)) == 0


def test_objects_in_play_with_a_layout(make_pile_env) -> None:
    """Only the objects in play are dropped (inside the zone under "paper"); the others stay
    parked and do not count as beyond the line."""
    env = make_pile_env(num_objects=4)
    u = env.unwrapped
    env.reset(seed=2, options=dict(reconfigure=True, objects_in_play=[1, 3]))
    status = u.object_status()
    assert [status[i] for i in (1, 3)] == ["table", "table"]
    assert status[0] == status[2] == "parked"  # (they counted as fallen to the floor)
    assert all(u.in_graspable_zone(u.object_positions()[[1, 3]]))
    assert u.start_beyond_line == u.objects_beyond_line() == 0
    with pytest.raises(ValueError, match="objects_in_play"):
        env.reset(seed=2, options=dict(objects_in_play=[7]))


def test_fallback_lays_objects_down_inside_the_zone(make_pile_env, monkeypatch) -> None:
    """A layout whose every drop lands beyond the line, with one round: the re-drops give up
    and the objects are laid down inside the zone (bounded; the pile stays clearable)."""
    bad = PileLayout("test_outside", center_from_line_m=0.2, drop_radius_m=0.02,
                     settle_rule="zone", redrop_rounds=1)
    monkeypatch.setitem(PILE_LAYOUTS, bad.name, bad)
    env = make_pile_env(num_objects=3, layout=bad.name)
    u = env.unwrapped
    env.reset(seed=0)
    assert u.pile_fallbacks >= 3 and u.pile_redrops == 3
    assert u.counts()["on_table"] == 3
    assert all(u.in_graspable_zone(u.object_positions()))
    assert u.start_beyond_line == 0
    p0 = u.object_positions()
    env.reset(seed=0, options=dict(reconfigure=True))
    np.testing.assert_allclose(u.object_positions(), p0, atol=1e-6)  # still seeded


def test_an_object_still_moving_after_the_stop_is_laid_down(make_pile_env, monkeypatch) -> None:
    """A contact-solver steady state that survives stopping every object (fault injected:
    object 1 reads 2 cm/s until it is laid down): the reset lays it down on a spot of its
    own, inside the zone, and ends with the pile at rest."""
    env = make_pile_env(num_objects=3)
    u = env.unwrapped
    laid: list[int] = []
    real_speeds, real_lay = type(u).object_speeds, type(u)._lay_down_safely

    def speeds(self):
        v = real_speeds(self)
        if 1 not in laid:
            v[1] = max(v[1], 0.02)
        return v

    def lay(self, i, rng):
        laid.append(i)
        real_lay(self, i, rng)

    monkeypatch.setattr(type(u), "object_speeds", speeds)
    monkeypatch.setattr(type(u), "_lay_down_safely", lay)
    env.reset(seed=0)
    assert 1 in laid and u.pile_fallbacks >= 1
    assert u._moving() == [] and u._at_rest()
    assert bool(u.in_graspable_zone(u.object_positions()[1]))
    assert u.counts()["on_table"] == 3


# ---- "far" is the original placement --------------------------------------------------------
def _reference_env_class():
    """PileClear-v1 with the placement code as it was before pile layouts, verbatim but for
    the pile centre and radius, which were attributes of the env. Built with ``layout="far"``
    for the cell of that time: no reach rim."""
    import sapien
    import torch

    from pile_task.envs.pile_clear import PileClearEnv

    class ReferencePile(PileClearEnv):
        def _initialize_episode(self, env_idx, options):
            self._old_center_xy = np.array([self.grasp_r_max_m - 0.07, 0.0])
            rng = np.random.default_rng(self.episode_seed)
            self._frame_counter = 0
            qpos = self.agent.keyframes["perceive"].qpos
            self.agent.reset(torch.as_tensor(qpos, dtype=torch.float32)[None])
            self.agent.robot.set_joint_drive_targets(torch.as_tensor(qpos, dtype=torch.float32)[None],
                                                     joints=self.agent.robot.get_active_joints())
            for i, obj in enumerate(self.objs):
                obj.set_pose(self._park_pose(i))
                obj.set_linear_velocity(torch.zeros(1, 3))
                obj.set_angular_velocity(torch.zeros(1, 3))
            order = list(rng.permutation(len(self.objs)))
            self._in_play = sorted(int(i) for i in order)
            self.settle_steps = 0
            for i in order:
                self._old_drop(i, rng)
            for _ in range(6):
                n = self._settle(max_s=3.0)
                self.settle_steps += n
                status = self.object_status()
                off = [i for i in self._in_play if status[i] != "table"]
                if not off and n < int(3.0 * self.sim_freq):
                    break
                for i in off:
                    self._old_drop(i, rng)

        def _old_drop(self, i, rng):
            r = 0.10 * math.sqrt(rng.uniform())
            a = rng.uniform(0, 2 * math.pi)
            xy = self._old_center_xy + r * np.array([math.cos(a), math.sin(a)])
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            half_h = 0.5 * float(np.linalg.norm(self.object_specs[i].extents_m))
            zs = list(self.object_positions()[:, 2])
            on = [z for z in zs if z > -0.2]
            top = max(on) if on else 0.0
            z = max(top, 0.0) + half_h + 0.03 + rng.uniform(0, 0.22 - 0.1)
            self.objs[i].set_pose(sapien.Pose(p=[xy[0], xy[1], z], q=q))
            self.objs[i].set_linear_velocity(torch.zeros(1, 3))
            self.objs[i].set_angular_velocity(torch.zeros(1, 3))
            self.settle_steps += self._settle()

    return ReferencePile


def test_far_reproduces_the_original_placement(make_pile_env) -> None:
    """Seed 3 of paper10: "far" puts every object where the original code did (same machine,
    so exact), and "paper" does not (the comparison can tell placements apart)."""
    ref = _reference_env_class()(obs_mode="state", depth_noise=False, control_mode="pd_joint_pos",
                                 render_backend="none", layout="far")
    try:
        ref.reset(seed=3)
        p_ref = ref.object_positions()
    finally:
        ref.close()
    far = make_pile_env(layout="far")
    far.reset(seed=3, options=dict(reconfigure=True))
    np.testing.assert_allclose(far.unwrapped.object_positions(), p_ref, atol=1e-5)
    paper = make_pile_env(layout="paper")
    paper.reset(seed=3, options=dict(reconfigure=True))
    assert np.abs(paper.unwrapped.object_positions() - p_ref).max() > 0.01


# ---- where seeded piles start ---------------------------------------------------------------
@pytest.mark.slow
def test_paper_piles_start_inside_the_zone(make_pile_env, report) -> None:
    """50 seeded piles of paper10 under "paper": every object on the table with its centre
    inside the graspable zone (so a grasp can reach each), none beyond the line."""
    env = make_pile_env(layout="paper")
    u = env.unwrapped
    times, redrops, fallbacks = [], [], []
    for seed in range(50):
        t = time.perf_counter()
        env.reset(seed=seed, options=dict(reconfigure=True))
        times.append(time.perf_counter() - t)
        d = u.object_distances_m()
        c = u.counts()
        assert c["on_table"] == c["total"] == 10, (seed, u.object_status())
        assert np.all((d >= u.grasp_r_min_m) & (d <= u.grasp_r_max_m)), (seed, d.round(3).tolist())
        assert u.start_beyond_line == 0
        redrops.append(u.pile_redrops)
        fallbacks.append(u.pile_fallbacks)
    report(f"50 'paper' piles: reset mean {np.mean(times):.2f} s (max {max(times):.2f} s), "
           f"re-drops {np.mean(redrops):.2f} / pile, fallbacks {np.mean(fallbacks):.2f} / pile")


@pytest.mark.slow
def test_straddle_piles_start_within_reach(make_pile_env, report) -> None:
    """20 seeded piles under "straddle": every object on the table within a pull's reach;
    the band's share (2 of 10) starts beyond the line."""
    env = make_pile_env(layout="straddle")
    u = env.unwrapped
    beyond = []
    for seed in range(20):
        env.reset(seed=seed, options=dict(reconfigure=True))
        d = u.object_distances_m()
        c = u.counts()
        assert c["on_table"] == c["total"] == 10, (seed, u.object_status())
        assert np.all((d >= u.grasp_r_min_m) & (d <= MAX_REACH_M)), (seed, d.round(3).tolist())
        assert u.start_beyond_line == int(np.sum(d > u.grasp_r_max_m))
        if u.pile_fallbacks == 0:
            assert u.start_beyond_line >= 2, seed
        beyond.append(u.start_beyond_line)
    report(f"20 'straddle' piles: {np.mean(beyond):.2f} objects beyond the line per pile")


def test_the_dense_cells_workspace_ends_at_the_outer_rims_outer_face() -> None:
    from pile_task.layouts import CELLS

    standard, large = CELLS["standard"], CELLS["large-bin"]
    assert standard.workspace_radius_m is None
    assert large.workspace_radius_m == pytest.approx(large.reach_rim_radius_m + large.reach_rim_thickness_m)
    p = np.array([[0.93, 0.0, 0.02], [0.0, 0.95, 0.02], [0.70, -0.70, 0.0], [0.5, 0.2, 0.0]])
    np.testing.assert_array_equal(large.out_of_workspace(p), [False, True, True, False])
    np.testing.assert_array_equal(standard.out_of_workspace(p), [False] * 4)
    assert large.out_of_workspace(p[None]).shape == (1, 4)  # any leading shape
    np.testing.assert_array_equal(large.out_of_workspace(p, margin_m=0.02), [False, False, True, False])
