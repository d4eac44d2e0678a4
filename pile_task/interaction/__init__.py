"""Execute one (facet, action) on PileClear-v1 and judge its outcome; snapshots; sessions.

- :mod:`.execution`: ``execute(env, facet, action, frame)`` plans to the launch pose, runs the
  compliant primitive, carries grasped objects to the bin, returns, and judges the outcome
  from the simulator (privileged state is read only there, for judging);
- :mod:`.state`: exact snapshots of a pile (``snapshot`` / ``restore``);
- :mod:`.frames`: the self-filtered facets of a frame, the scene cloud for planning, and the
  ground-truth object under a facet;
- :mod:`.session`: :class:`SimSession`, the :class:`eval.session.PileSession` on the
  simulator, with the privileged ``try_candidate`` lookahead used by the oracle and the
  labeller.
"""

from .execution import PULL_MIN_TOWARD_M, PUSH_MIN_MOVE_M, ExecutionContext, execute, make_context
from .frames import facet_purity, facet_target, frame_facets, scene_cloud
from .session import SessionConfig, SimSession, in_workspace, make_session
from .state import Snapshot, restore, snapshot

__all__ = [
    "PULL_MIN_TOWARD_M", "PUSH_MIN_MOVE_M", "ExecutionContext", "SessionConfig", "SimSession",
    "Snapshot", "execute", "facet_purity", "facet_target", "frame_facets", "in_workspace", "make_context",
    "make_session", "restore", "scene_cloud", "snapshot",
]
