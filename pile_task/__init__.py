"""pile_task: a ManiSkill 3 task in which a Barrett WAM + BarrettHand clears a pile of unknown objects.

``import pile_task`` registers the robot ``wam_bhand`` and the env ``PileClear-v1``.
"""

__version__ = "0.1.0"

from pile_task import robot  # noqa: E402,F401  (registers wam_bhand)
from pile_task import envs  # noqa: E402,F401  (registers PileClear-v1)
