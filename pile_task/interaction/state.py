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
    #: the env it was taken of (:func:`env_identity`); empty: not checked
    identity: tuple = ()


def env_identity(u) -> tuple:
    """What an env must share with another for a snapshot of one to be restored into the
    other: the object set and its actors, the pile layout and the cell's rims, the camera."""
    return (str(getattr(u, "objects_option", "")),
            tuple(o.name for o in getattr(u, "objs", [])),
            getattr(getattr(u, "pile_layout", None), "name", None),
            tuple(getattr(getattr(u, "layout", None), "camera_eye_m", ())),
            tuple(getattr(getattr(u, "layout", None), "camera_target_m", ())))


def _object_bodies(u) -> list:
    return [o._bodies[0] for o in getattr(u, "objs", [])]


def _describe(identity: tuple) -> str:
    objects, names, layout, eye, target = identity
    return f"objects {objects!r} ({len(names)} actors), layout {layout!r}, camera {eye} -> {target}"


def snapshot(env) -> Snapshot:
    u = env.unwrapped
    state = {k: (v.clone() if hasattr(v, "clone") else copy.deepcopy(v))
             for k, v in _flatten(u.get_state_dict()).items()}
    return Snapshot(seed=u.episode_seed, state=_unflatten(state), frame_counter=u._frame_counter,
                    sleeping=tuple(bool(b.is_sleeping) for b in _object_bodies(u)),
                    identity=env_identity(u))


def restore(env, snap: Snapshot) -> None:
    """Rebuild the scene and load the state: exact (an in-place restore drifts in contact-rich
    scenes because PhysX caches are not part of the state; see maniskill-notes).

    The objects PhysX had put to sleep are put to sleep again: a rebuilt scene wakes every
    body, and an awake can resting on its side (a neutral equilibrium: PhysX has no rolling
    resistance) rolls away from the solver's residual contact impulses (grasp bench, can:
    5.7 cm in the first second after a restore, 0 without one)."""
    u = env.unwrapped
    if snap.identity and snap.identity != env_identity(u):
        # checked before the reset: a failed restore half-way would leave this env's own pile
        # rebuilt with some of the snapshot's poses
        raise ValueError(f"expected a snapshot of an env like this one ({_describe(env_identity(u))}), "
                         f"got one of {_describe(snap.identity)}")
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
