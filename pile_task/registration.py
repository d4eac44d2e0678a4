"""Registration of the package's gymnasium ids without importing ManiSkill.

``import pile_task`` must stay cheap (``pile --help`` is a user's first command, and importing
ManiSkill, SAPIEN and torch takes seconds), yet ``gym.make("PileClear-v1")`` must work right
after it. So the package registers light gymnasium specs here; the first ``gym.make`` of
``PileClear-v1`` imports :mod:`pile_task.envs` (ManiSkill's ``@register_env`` then registers
the real spec, with the same wrappers) and builds the env through ManiSkill's own ``make``.
``import pile_task.envs`` registers everything at once, as ``import mani_skill.envs`` does.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "CONTACT_OFFSET_M", "LEGACY_CONTACT_OFFSET_M", "RIM_HEIGHT_M",
           "LEGACY_RIM_HEIGHT_M", "ROBOT_MODEL", "LEGACY_ROBOT_MODEL", "register_lazily", "make_pile_clear",
           "drop_lazy_spec"]

ENV_ID = "PileClear-v1"
#: ManiSkill's time limit of PileClear-v1 (control steps); an episode is ended by the harness
MAX_EPISODE_STEPS = 100_000

#: PhysX contact offset of every collision shape, m (ManiSkill's default): shapes closer than
#: the sum of their offsets get contact points before they touch. A smaller offset builds
#: fewer contacts and splits the pile into more sleeping islands (at 10 mm an interaction is
#: 1.3x faster), but the figures move: the heuristic needs 5.6 fewer actions a pile, the svm
#: the same, and at 5 mm pushes end on the force limit (README, "Interactions"). Here, not in
#: the env's module, so that commands and run records use it without importing ManiSkill.
CONTACT_OFFSET_M = 0.02

#: The contact offset of runs recorded before it was a setting (ManiSkill's 0.02 m), fixed
#: apart from :data:`CONTACT_OFFSET_M` so that a new default never relabels old runs.
LEGACY_CONTACT_OFFSET_M = 0.02

#: Height of the reach rims (outer and inner) of the ``paper`` and ``straddle`` cells, m
#: (``CellLayout.reach_rim_height_m``, ``reach_rim_inner_height_m``; ``PileClear-v1``'s
#: ``rim_height_m``). Runs record it (``rim_height_m`` in ``config.json``).
RIM_HEIGHT_M = 0.02

#: The rim height of runs recorded before it was a setting, fixed apart from
#: :data:`RIM_HEIGHT_M` so that a new default never relabels old runs.
LEGACY_RIM_HEIGHT_M = 0.04

#: The robot model the simulator steps (``robot_model`` in run records): since 2026-12-21 the
#: arm's DH frames are folded into the moving bodies they are fixed to (20 articulation
#: links; ``pile_task.robot.description.build_urdf``). The same rigid bodies as before, but
#: the same seed no longer gives the same trajectory bit for bit, so runs of two models are
#: neither resumed into one another nor paired.
ROBOT_MODEL = "wam_bhand, DH frames folded (20 links)"

#: The model of runs recorded before it was a setting: a light link per DH frame (28 links).
LEGACY_ROBOT_MODEL = "wam_bhand, DH frame links (28 links)"


def make_pile_clear(**kwargs: Any):
    """Entry point of the light ``PileClear-v1`` spec: import the task (registering it with
    ManiSkill, which replaces this spec) and build it as ManiSkill's ``make`` does."""
    import pile_task.envs  # noqa: F401  (registers PileClear-v1 and wam_bhand)
    from mani_skill.utils.registration import make

    return make(ENV_ID, **kwargs)


def register_lazily() -> None:
    """Register the light spec of ``PileClear-v1`` unless present. (``PileClearDecision-v0``
    needs a ranker, built by the agents above this package: ``import agents`` registers it.)"""
    import gymnasium as gym
    from gymnasium.envs.registration import WrapperSpec

    if ENV_ID not in gym.registry:
        # The same wrappers and flags as ManiSkill's register_env gives the real spec.
        gym.register(
            ENV_ID, entry_point="pile_task.registration:make_pile_clear",
            max_episode_steps=MAX_EPISODE_STEPS, disable_env_checker=True,
            additional_wrappers=(WrapperSpec(
                "MSTimeLimit", entry_point="mani_skill.utils.registration:TimeLimitWrapper",
                kwargs=dict(max_episode_steps=MAX_EPISODE_STEPS)),))


def drop_lazy_spec(env_id: str) -> None:
    """Remove the light spec of ``env_id`` (if it is still there) before the real one is
    registered, so that gymnasium does not warn about overriding it."""
    import gymnasium as gym

    spec = gym.registry.get(env_id)
    if spec is not None and str(spec.entry_point).startswith("pile_task.registration:"):
        del gym.registry[env_id]
