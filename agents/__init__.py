"""Action-selection agents: given a frame's candidates, the (facet, action) pairs to try.

See :mod:`agents.base` for the interface and how the runner uses a ranking, and
:func:`make` to build an agent by name (``all_random``, ``random_grasp``, ``heuristic``,
``svm``, ``svm_online``, ``oracle``, ``rl``). New agents are added with :func:`register`.
"""

import pile_task as _pile_task  # noqa: F401  (one BLAS thread before numpy loads: see pile_task/__init__.py)

from .base import Agent, Pair
from .baselines import AllRandomAgent, HeuristicAgent, RandomGraspAgent
from .oracle import OracleAgent
from .registry import DEFAULT_MODEL_PATH, available, known_agents, make, register

__all__ = [
    "DEFAULT_MODEL_PATH",
    "Agent",
    "AllRandomAgent",
    "HeuristicAgent",
    "OracleAgent",
    "Pair",
    "RandomGraspAgent",
    "available",
    "known_agents",
    "make",
    "register",
]
