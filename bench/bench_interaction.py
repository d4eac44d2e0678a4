"""Wall time of one interaction (render + perceive + plan + execute) on one core, per action.

    .venv/bin/python bench/bench_interaction.py --seeds 4
    .venv/bin/python bench/bench_interaction.py --seeds 4 --suite dense-30   # the tier's train piles

For each seed a paper10 pile is built; for each action the pile is restored exactly, a frame is
rendered and perceived (SimSession.observe), and candidate facets suited to the action are
tried in order until one is executed (planning failures on the way count toward the same
interaction, as in an episode). Execute time is split into planning (mplib IK + RRT), physics
(PhysX steps), ManiSkill's env.step around them (controller, bookkeeping) and our control loop
(Jacobians, F/T sensor, blow-up watch, judging). The targets and the timings measured are in
docs/experiments/speed.md.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_v] = "1"

import time  # noqa: E402
from collections import defaultdict  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import numpy as np  # noqa: E402


@dataclass
class BenchArgs:
    """Interaction timing benchmark."""

    #: piles (episode seeds 0 .. seeds-1)
    seeds: int = 4
    #: object set
    objects: str = "paper10"
    #: a tier of the suite: its shipped bank's piles (of ``split``, the first ``seeds``) instead
    #: of seeded ``objects`` piles, restored exactly, with the tier's objects, layout and cell
    suite: str | None = None
    #: the bank's split with ``suite``; train, so that timing never touches the test piles
    split: str = "train"
    #: candidates tried per interaction before giving up
    max_candidates: int = 4
    #: pin the process to one CPU core
    pin_cpu: bool = True
    #: print the top functions of a cProfile run over all interactions
    profile: bool = False
    #: PhysX position iterations per substep (the env's default 20; docs/experiments/speed.md)
    solver_iterations: int = 20
    #: PhysX contact offset of every shape, m (the env's default 0.02)
    contact_offset_m: float = 0.02
    #: print where the PhysX time goes: per action kind and primitive phase, the substeps,
    #: their time and how many objects PhysX kept awake
    phases: bool = False
    #: an upper bound, not a simulation mode: the planned free moves (to the launch pose, and
    #: back to the perceive pose after a push or pull) cost nothing -- the arm is set to the
    #: path's last configuration when every object is at rest -- to show how much of an
    #: interaction free motion can save at most
    teleport_free_motion: bool = False


class _Timers:
    """Accumulating wall-clock timers around methods of live objects."""

    def __init__(self):
        self.t = defaultdict(float)
        self.n = defaultdict(int)

    def wrap(self, obj, name: str, key: str) -> None:
        """Time ``obj.name`` under ``key``; nested calls under the same key count once."""
        fn = getattr(obj, name)
        depth = self.n  # calls in progress per key live under ("open", key)

        def timed(*a, **k):
            outer = depth[("open", key)] == 0
            depth[("open", key)] += 1
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                depth[("open", key)] -= 1
                if outer:
                    self.t[key] += time.perf_counter() - t0

        setattr(obj, name, timed)

    def take(self) -> dict:
        out = dict(self.t)
        self.t.clear()
        return out


def _order(cands, action: str) -> list[int]:
    """Facet indices to try for ``action``: grasps on the highest facets in the graspable
    zone, pulls beyond it first, pushes on the highest facets."""
    h = np.array([f.cog[2] for f in cands.facets])
    zone = np.asarray(cands.in_graspable_zone, bool)
    idx = np.argsort(-h)
    if action in ("grasp_p", "grasp_s"):
        return [int(i) for i in idx if zone[i]] + [int(i) for i in idx if not zone[i]]
    if action == "pull":
        return [int(i) for i in idx if not zone[i]] + [int(i) for i in idx if zone[i]]
    return [int(i) for i in idx]


def _teleport_free_moves(driver_cls) -> None:
    """Patch ``driver_cls.follow``: a planned move before the primitive's first phase mark
    (to the launch pose) or after "return" ends at once, the arm at the path's last
    configuration and at rest, when every object is slower than the rest speed. Never the
    carry to the bin, which holds the object."""
    follow = driver_cls.follow

    def teleported(self, positions):
        phase = self.log.phases[-1][1] if self.log.phases else "launch"
        positions = np.asarray(positions)
        if (phase in ("launch", "return") and len(positions)
                and float(self.u.object_speeds().max(initial=0.0)) < self.config.rest_speed_m_s):
            art = self._articulation
            q = art.get_qpos().copy()
            q[:7] = positions[-1]
            art.set_qpos(q)
            art.set_qvel(np.zeros_like(q))
            self.q_cmd = positions[-1].astype(float).copy()
            self.agent.set_joint_targets(self.action())
            return None
        return follow(self, positions)

    driver_cls.follow = teleported


def _one_core(pin_cpu: bool) -> None:
    """OpenCV and torch on one thread; with ``pin_cpu`` the process on its first allowed core."""
    import cv2

    cv2.setNumThreads(1)
    import torch

    torch.set_num_threads(1)
    if pin_cpu and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def _session(args: BenchArgs):
    """The session of the piles, with the asked PhysX settings, its long-lived objects frozen
    as the package's runs do."""
    from pile_task.interaction import SessionConfig, SimSession

    # (older code has no such option; its default is 20)
    kw = {} if args.solver_iterations == 20 else dict(solver_position_iterations=args.solver_iterations)
    if args.contact_offset_m != 0.02:  # (older code has no such option; its offset is 0.02)
        kw["contact_offset_m"] = args.contact_offset_m
    if args.suite is not None:  # (older code has no banks)
        from pile_task.banks import load_bank
        from pile_task.banks.tiers import shipped_bank_path

        path = shipped_bank_path(args.suite, args.split)
        env = load_bank(path).env
        kw.update(objects=env["objects"], num_objects=env["num_objects"], layout=env["layout"], bank=str(path))
    else:
        kw["objects"] = args.objects
    s = SimSession(SessionConfig(depth_noise=True, **kw))
    try:  # as the package's runs do; a checkout from before pile_task.runtime froze in the env
        from pile_task.runtime import freeze_long_lived_objects
    except ImportError:
        pass
    else:
        freeze_long_lived_objects()
    return s


def _seeds(args: BenchArgs) -> list[int]:
    """The pile seeds timed: ``0 .. seeds-1``, or the first ``seeds`` of the tier's bank."""
    if args.suite is None:
        return list(range(args.seeds))
    from pile_task.banks import load_bank
    from pile_task.banks.tiers import shipped_bank_path

    bank_seeds = load_bank(shipped_bank_path(args.suite, args.split)).seeds()
    if not 1 <= args.seeds <= len(bank_seeds):
        raise ValueError(f"expected --seeds in [1, {len(bank_seeds)}] (the bank's piles), got {args.seeds}")
    return bank_seeds[: args.seeds]


def _wrap_timers(s) -> _Timers:
    """Timers around the planner's calls (``plan``) and the env's stepping (``env_step``)."""
    from pile_task.primitives.driver import ArmDriver

    u = s.u
    tm = _Timers()
    for name in ("plan_to_pose", "plan_to_qpos", "ik", "set_obstacles"):
        tm.wrap(s.ctx.planner, name, "plan")
    tm.wrap(u, "step", "env_step")
    # The arm driver steps the bare env's physics itself (BaseEnv._step_action) unless a
    # wrapper must see every env.step; nested calls under one key count once.
    tm.wrap(u, "_step_action", "env_step")
    if hasattr(ArmDriver, "_physics_step"):  # (older code stepped through env.step)
        tm.wrap(ArmDriver, "_physics_step", "env_step")  # the driver's own stepping (bare env)
    return tm


class _PhaseTimes:
    """PhysX time per (action, primitive phase): the substeps, their time and the objects
    PhysX kept awake, from :meth:`ArmDriver.mark` and every ``scene.step``."""

    def __init__(self, u) -> None:
        self.u = u
        self.phase = "launch"  # before a primitive's first mark: the planned move there
        self.rows = defaultdict(lambda: [0, 0.0, 0])  # (action, phase) -> substeps, s, awake objects

    def follow_marks(self) -> None:
        """Patch :meth:`ArmDriver.mark` to keep the phase in progress."""
        from pile_task.primitives.driver import ArmDriver

        mark = ArmDriver.mark

        def marked(driver, phase):
            self.phase = phase
            return mark(driver, phase)

        ArmDriver.mark = marked

    def timed(self, step, action: str):
        """``step`` (a ``scene.step``) counted under ``action`` and the phase in progress."""
        def timed_step():
            t0 = time.perf_counter()
            step()
            dt = time.perf_counter() - t0
            bodies = self.u.scene.sub_scenes[0].physx_system.rigid_dynamic_components
            row = self.rows[(action, self.phase)]
            row[0] += 1
            row[1] += dt
            row[2] += sum(not b.is_sleeping for b in bodies)
        return timed_step

    def markdown(self) -> list[str]:
        """The table of the phases, the costliest first."""
        total = sum(r[1] for r in self.rows.values())
        lines = ["", "| action | phase | substeps | PhysX (s) | ms a substep | objects awake | share |",
                 "|---|---|---:|---:|---:|---:|---:|"]
        for (action, phase), (n, t, awake) in sorted(self.rows.items(), key=lambda kv: -kv[1][1]):
            lines.append(f"| {action} | {phase} | {n} | {t:.2f} | {1e3 * t / n:.3f} | {awake / n:.1f} | "
                         f"{100 * t / total:.0f} % |")
        return lines


def _interaction(s, action: str, args: BenchArgs, tm: _Timers, phases: _PhaseTimes | None, prof) -> dict:
    """Time one interaction from the restored pile: perceive, then try the action's
    candidates until one is executed. Returns its row of timings."""
    u = s.u
    # PhysX: scene.step() once per physics substep (restore rebuilds the scene object)
    if phases is not None:
        u.scene.step = phases.timed(u.scene.step, action)
        phases.phase = "launch"
    tm.wrap(u.scene, "step", "physics")
    tm.take()
    if prof:
        prof.enable()
    t0 = time.perf_counter()
    cands = s.observe()
    t1 = time.perf_counter()
    status, tried = "no_candidate", 0
    for i in _order(cands, action)[: args.max_candidates]:
        tried += 1
        out = s.execute(i, action)
        status = out.status
        if status != "planning_failure":
            break
    t2 = time.perf_counter()
    if prof:
        prof.disable()
    t = tm.take()
    plan = t.get("plan", 0.0)
    env_step = t.get("env_step", 0.0)
    physics = t.get("physics", 0.0)
    return dict(status=status, tried=tried, total=t2 - t0,
                render=s.timings["render"][-1], perceive=s.timings["perceive"][-1],
                execute=t2 - t1, plan=plan, physics=physics,
                env_overhead=env_step - physics,
                control=(t2 - t1) - plan - env_step)


def _summary(rows: list[dict]) -> tuple[dict, list[str]]:
    """Per action and over all, the median of each timing; and the table of them, with
    each part's share of the total time."""
    from pile_task.types import ACTIONS

    keys = ("total", "render", "perceive", "plan", "physics", "env_overhead", "control")
    lines = ["| action | n | executed | median total (s) | " + " | ".join(f"{k} (s)" for k in keys[1:]) + " |",
             "|---|---|---|---|" + "---|" * (len(keys) - 1)]
    summary = {}
    for action in ACTIONS + ("all",):
        rs = [r for r in rows if action == "all" or r["action"] == action]
        med = {k: float(np.median([r[k] for r in rs])) for k in keys}
        executed = sum(r["status"] in ("success", "execution_failure") for r in rs)
        summary[action] = dict(n=len(rs), executed=executed, **med)
        lines.append(f"| {action} | {len(rs)} | {executed} | {med['total']:.2f} | "
                     + " | ".join(f"{med[k]:.2f}" for k in keys[1:]) + " |")
    shares = {k: float(np.sum([r[k] for r in rows])) for k in keys}
    lines.append("")
    lines.append("share of the total time: " + ", ".join(
        f"{k} {100 * shares[k] / shares['total']:.0f} %" for k in keys[1:]))
    return summary, lines


def _profile_text(prof) -> str:
    """The 25 functions of the profile with the most time of their own."""
    import io
    import pstats

    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(25)
    return buf.getvalue()


def main(args: BenchArgs) -> dict:
    """Time every action's interaction on each seed's pile.

    Returns
    -------
    dict
        ``rows`` (one per seed and action: status, candidates tried and the timings, s),
        ``summary`` (medians per action and over all), ``markdown`` and, with
        ``args.profile``, ``profile`` (the top functions).
    """
    _one_core(args.pin_cpu)
    from pile_task.interaction import restore, snapshot
    from pile_task.types import ACTIONS

    s = _session(args)
    tm = _wrap_timers(s)
    if args.teleport_free_motion:
        from pile_task.primitives.driver import ArmDriver

        _teleport_free_moves(ArmDriver)
    phases = _PhaseTimes(s.u) if args.phases else None
    if phases is not None:
        phases.follow_marks()
    prof = None
    if args.profile:
        import cProfile

        prof = cProfile.Profile()
    rows = []
    seeds = _seeds(args)
    # Warm-up (shader compilation, first planner use): not timed.
    s.reset(seeds[0])
    s.observe()
    for seed in seeds:
        s.reset(seed)
        snap = snapshot(s.env)
        for action in ACTIONS:
            restore(s.env, snap)
            rows.append(dict(seed=seed, action=action, **_interaction(s, action, args, tm, phases, prof)))
    s.close()
    summary, lines = _summary(rows)
    if phases is not None:
        lines += phases.markdown()
    result = dict(rows=rows, summary=summary, markdown="\n".join(lines))
    if prof:
        result["profile"] = _profile_text(prof)
    return result


if __name__ == "__main__":
    import tyro

    res = main(tyro.cli(BenchArgs))
    for r in res["rows"]:
        print(f"seed {r['seed']} {r['action']:8s} {r['status']:18s} tried {r['tried']} total {r['total']:.2f} s "
              f"(render {r['render']:.2f}, perceive {r['perceive']:.2f}, plan {r['plan']:.2f}, "
              f"physics {r['physics']:.2f}, env {r['env_overhead']:.2f}, control {r['control']:.2f})")
    print(res["markdown"])
    if "profile" in res:
        print(res["profile"])
