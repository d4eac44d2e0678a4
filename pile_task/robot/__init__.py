"""The Barrett WAM + BarrettHand robot: generated description and the ManiSkill agent."""

from pile_task.robot.wam_bhand import WamBHand

__all__ = ["WamBHand"]
