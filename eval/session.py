"""The interface between the evaluation harness and whatever runs the robot.

:class:`PileSession` is what the episode runner (:func:`eval.episode.run_episode`) needs from
a simulator or a real robot: reset a pile, perceive it, execute one (facet, action), count
where the objects are. The ManiSkill implementation lives in ``pile_task.interaction``.

The sim-free stand-in the harness's tests drive, ``FakeSession``, lives with the tests
(``tests/support/fake_session.py``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from pile_task.types import (
    CandidateSet,
    Outcome,
)

__all__ = ["PileSession", "COUNT_KEYS"]

#: Keys of :meth:`PileSession.counts`.
COUNT_KEYS: tuple[str, ...] = ("in_bin", "on_table", "on_floor", "total")


@runtime_checkable
class PileSession(Protocol):
    """One pile-clearing world (simulated or real) as the episode runner drives it.

    Call order: ``reset(seed)``, then repeatedly ``observe()`` followed by one or more
    ``execute(i, a)`` on that observation, ``counts()`` at any time, and ``close()`` at the
    end. After an executed attempt (success or execution failure) the runner observes again
    before the next ``execute``; after a planning failure it may execute another pair of the
    same observation, since a planning failure leaves the scene unchanged.
    """

    def reset(self, seed: int) -> None:
        """Build a fresh pile from ``seed``; the same seed gives the same pile."""
        ...

    def observe(self) -> CandidateSet:
        """Perceive the current pile: its facets, their 41 features, graspable-zone flags.

        An empty CandidateSet means no facet was found (e.g. the table is clear).
        """
        ...

    def execute(self, facet_index: int, action: str) -> Outcome:
        """Plan, run and judge ``action`` on facet ``facet_index`` of the last observation.

        A planning failure returns ``status == "planning_failure"`` and leaves the scene
        unchanged; otherwise the primitive runs and the outcome is ``"success"`` or
        ``"execution_failure"``.
        """
        ...

    def counts(self) -> dict:
        """Object counts now: ``{"in_bin", "on_table", "on_floor", "total"}`` (ints), and
        optionally ``"out_of_workspace"`` (on the table beyond the workspace, not on it)."""
        ...

    def close(self) -> None:
        """Release the simulator or robot; the session is unusable afterwards."""
        ...


#: Optional, privileged (simulation only): a session may also offer
#: ``try_candidate(facet_index, action) -> bool``, which saves the exact state, executes the
#: pair on the last observation, judges it, restores the state and returns True on success.
#: :func:`eval.episode.run_episode` binds it to agents that have ``bind`` (the oracle).
#:
#: Optional: ``start_beyond_line() -> int``, how many objects started the episode beyond the
#: graspable zone's outer radius (the white line); without it the runner reads
#: ``session.u.start_beyond_line`` (a PileClear-v1 env), else records ``None``.
