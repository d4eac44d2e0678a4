"""Replay a bank pile with an agent and say which actions moved one watched object, and where
every object not in the bin ended: how an object got where no action reaches.

    .venv/bin/python bench/trace_object.py --bank assets/banks/dense-20-train.bank.json.gz \\
        --seed 11500003 --watch 18

The episode is the one ``pile eval --bank FILE --agents AGENT`` plays on that pile (the same
session, agent and limits; on the CPU backend the same actions). Each action after which the
watched object moved more than ``--min-move-m`` is printed with its target and outcome.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class TraceArgs:
    """Replay one bank pile and trace one object."""

    bank: Path = Path("assets/banks/dense-20-train.bank.json.gz")
    #: the pile's seed (one of the bank's)
    seed: int = 11500003
    #: index of the object to watch (as in the attempt logs' ``target``)
    watch: int = 0
    agent: str = "svm"
    #: a move smaller than this (m) is not reported
    min_move_m: float = 0.01


def watch_moves(session, watch: int, min_move_m: float) -> list[dict]:
    """Wrap ``session.execute`` so that every action after which object ``watch`` moved more
    than ``min_move_m`` is appended to the returned list (action, target, status, failure,
    position before and after, distance from the robot base after)."""
    moves: list[dict] = []
    execute = session.execute

    def traced(facet_index: int, action: str):
        u = session.env.unwrapped
        before = np.asarray(u.object_positions()[watch], float).copy()
        out = execute(facet_index, action)
        after = np.asarray(u.object_positions()[watch], float).copy()
        if float(np.linalg.norm(after - before)) > min_move_m:
            base = np.asarray(u.layout.robot_base_m[:2], float)
            moves.append(dict(action=action, target=out.target, status=out.status, failure=out.failure,
                              before=before.round(3).tolist(), after=after.round(3).tolist(),
                              r_after_m=round(float(np.linalg.norm(after[:2] - base)), 3)))
        return out

    session.execute = traced
    return moves


def main(args: TraceArgs) -> dict:
    """Play the pile, and return the watched object's moves and the objects left out of the bin."""
    import agents
    from eval.episode import EpisodeConfig, run_episode
    from pile_task.banks.format import load_bank
    from pile_task.interaction.session import SessionConfig, SimSession

    bank = load_bank(args.bank)
    bank.pile_of_seed(args.seed)  # a seed the bank does not hold is refused before the simulator starts
    if not 0 <= args.watch < len(bank.objects):
        raise ValueError(f"expected --watch in [0, {len(bank.objects)}), got {args.watch}")
    env = bank.env
    session = SimSession(SessionConfig(objects=str(env["objects"]), num_objects=env["num_objects"],
                                       layout=str(env["layout"]), bank=str(args.bank)))
    try:
        moves = watch_moves(session, args.watch, args.min_move_m)
        result = run_episode(session, agents.make(args.agent), args.seed, EpisodeConfig(action_cap=bank.action_cap))
        u = session.env.unwrapped
        base = np.asarray(u.layout.robot_base_m[:2], float)
        where, pos = u.object_status(), u.object_positions()
        left = [dict(index=i, name=spec.name, where=where[i], r_m=round(float(np.linalg.norm(pos[i][:2] - base)), 3))
                for i, spec in enumerate(u.object_specs) if where[i] != "bin"]
    finally:
        session.close()
    return dict(actions=result.actions, moves=moves, left=left)


if __name__ == "__main__":
    import tyro

    out = main(tyro.cli(TraceArgs))
    print(f"{out['actions']} actions")
    for m in out["moves"]:
        print(f"{m['action']} of object {m['target']} ({m['status']} {m['failure']}): watched object "
              f"{m['before']} -> {m['after']}, {m['r_after_m']} m from the base")
    for o in out["left"]:
        print(f"left: {o['name']} ({o['index']}) on the {o['where']}, {o['r_m']} m from the base")
