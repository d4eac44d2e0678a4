"""pile_task: a ManiSkill 3 task in which a Barrett WAM + BarrettHand clears a pile of unknown objects.

``import pile_task`` registers the gymnasium id ``PileClear-v1`` cheaply (see
:mod:`pile_task.registration`; ``import agents`` adds ``PileClearDecision-v0``, whose default
ranker is an agent): ManiSkill, SAPIEN and torch are imported on the
first ``gym.make``, or by ``import pile_task.envs``, which also registers the robot
``wam_bhand`` with ManiSkill (as ``import mani_skill.envs`` registers ManiSkill's tasks).
The submodules ``pile_task.robot``, ``pile_task.envs`` etc. load on first attribute access.
"""

import importlib as _importlib
import os as _os

__version__ = "0.1.0"

# One BLAS/OpenMP thread unless the user asks otherwise. numpy's OpenBLAS gives other float
# results when it starts with more threads (its thread count is read once, at its start:
# limiting it later changes nothing), and a pile's episode is chaotic enough that one bit
# becomes another outcome: the first SVM grasp of pile 6 took 238 control steps with two
# threads and 240 with one. Set before numpy loads (``pile`` imports this package first),
# inherited by worker processes and Ray tasks, so a run gives the same results in the
# command, in its workers and on Ray. Users who import numpy first keep their own setting.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

from pile_task.registration import register_lazily as _register_lazily

_register_lazily()

_SUBMODULES = ("robot", "envs", "objects", "perception", "primitives", "planning", "interaction",
               "sensor", "types", "decision_env", "cli", "registration")


def __getattr__(name: str):
    # PEP 562: ``pile_task.envs`` etc. without importing ManiSkill at ``import pile_task``
    if name in _SUBMODULES:
        return _importlib.import_module(f"pile_task.{name}")
    raise AttributeError(f"module 'pile_task' has no attribute {name!r}")
