"""Exact snapshots of a pile: the episode seed and the full simulator state, restored by
rebuilding the scene (an in-place restore drifts in contact-rich scenes)."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field


@dataclass
class Snapshot:
    """Everything needed to put a pile back exactly: episode seed + full sim state."""

    seed: int
    state: dict
    frame_counter: int
    session: dict = field(default_factory=dict)
    #: per object of the env: whether PhysX had put its body to sleep
    sleeping: tuple[bool, ...] = ()


def _object_bodies(u) -> list:
    return [o._bodies[0] for o in getattr(u, "objs", [])]


def snapshot(env) -> Snapshot:
    u = env.unwrapped
    state = {k: (v.clone() if hasattr(v, "clone") else copy.deepcopy(v))
             for k, v in _flatten(u.get_state_dict()).items()}
    return Snapshot(seed=u.episode_seed, state=_unflatten(state), frame_counter=u._frame_counter,
                    sleeping=tuple(bool(b.is_sleeping) for b in _object_bodies(u)))


def restore(env, snap: Snapshot) -> None:
    """Rebuild the scene and load the state: exact (an in-place restore drifts in contact-rich
    scenes because PhysX caches are not part of the state; see maniskill-notes).

    The objects PhysX had put to sleep are put to sleep again: a rebuilt scene wakes every
    body, and an awake can resting on its side (a neutral equilibrium: PhysX has no rolling
    resistance) rolls away from the solver's residual contact impulses (grasp bench, can:
    5.7 cm in the first second after a restore, 0 without one)."""
    u = env.unwrapped
    u.reset(seed=snap.seed, options=dict(reconfigure=True, reset_to_env_states=dict(env_states=snap.state)))
    u._frame_counter = snap.frame_counter
    bodies = _object_bodies(u)
    if len(snap.sleeping) == len(bodies):
        for b, asleep in zip(bodies, snap.sleeping):
            if asleep:
                b.put_to_sleep()


def _flatten(d, prefix=()):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, prefix + (k,)))
        else:
            out[prefix + (k,)] = v
    return out


def _unflatten(flat):
    out: dict = {}
    for keys, v in flat.items():
        d = out
        for k in keys[:-1]:
            d = d.setdefault(k, {})
        d[keys[-1]] = v
    return out
