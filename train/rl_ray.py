"""A stable-baselines3 ``VecEnv`` whose environments live in Ray actors: ``pile train-rl
--backend ray`` steps its decision envs on the workers of a local or remote Ray cluster, as
``SubprocVecEnv`` steps them in spawned processes (the same calls, the same auto-reset, so
the same training on the CPU). Observations are stacked arrays (Box spaces, as the decision
env's); a step's reset info is the reset's when the episode ended there, else empty."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

__all__ = ["EnvActor", "RayVecEnv"]


class EnvActor:
    """One environment in a Ray actor: SubprocVecEnv's worker loop as methods."""

    def __init__(self, env_fn: Callable[[], Any]) -> None:
        self.env = env_fn()  # a gymnasium env (this package's envs are)

    def spaces(self) -> tuple[Any, Any]:
        """The env's observation and action spaces."""
        return self.env.observation_space, self.env.action_space

    def step(self, action) -> tuple:
        """One step in SB3's VecEnv convention: reset at the end of an episode, the last
        observation kept in ``info["terminal_observation"]``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        done = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        reset_info: dict = {}
        if done:
            info["terminal_observation"] = obs
            obs, reset_info = self.env.reset()
        return obs, reward, done, info, reset_info

    def reset(self, seed=None, options=None) -> tuple:
        """``env.reset`` with a seed and options when given."""
        return self.env.reset(seed=seed, **({"options": options} if options else {}))

    def call(self, name: str, args: tuple, kwargs: dict) -> Any:
        """``env.<name>(*args, **kwargs)`` through the wrappers."""
        return self.env.get_wrapper_attr(name)(*args, **kwargs)

    def get(self, name: str) -> Any:
        """An attribute through the wrappers (AttributeError when none has it)."""
        return self.env.get_wrapper_attr(name)

    def has(self, name: str) -> bool:
        """Whether an attribute exists through the wrappers."""
        try:
            self.env.get_wrapper_attr(name)
        except AttributeError:
            return False
        return True

    def set(self, name: str, value) -> None:
        """Set an attribute on the outermost wrapper (as SubprocVecEnv does)."""
        setattr(self.env, name, value)

    def is_wrapped(self, wrapper_class) -> bool:
        """Whether the env is wrapped in ``wrapper_class``."""
        from stable_baselines3.common.env_util import is_wrapped

        return is_wrapped(self.env, wrapper_class)

    def close(self) -> None:
        """Close the env."""
        self.env.close()


class RayVecEnv(VecEnv):
    """``len(env_fns)`` envs, each in a Ray actor of one CPU.

    Parameters
    ----------
    env_fns : sequence of callables
        Picklable env constructors, as for ``SubprocVecEnv``.
    address : str, optional
        A running Ray cluster's address; None starts a local cluster of ``len(env_fns)``
        CPUs (shut down again by :meth:`close`).
    """

    def __init__(self, env_fns: Sequence[Callable[[], Any]], address: str | None = None) -> None:
        import ray

        from eval.backends import ray_init_kwargs

        self._started_here = not ray.is_initialized()
        if self._started_here:
            ray.init(**ray_init_kwargs(len(env_fns), address))
        self.actors: list = []
        self._pending: list | None = None
        self.closed = False
        try:
            cpus = float(ray.cluster_resources().get("CPU", 0.0))
            if cpus < len(env_fns):  # one-CPU actors beyond the cluster's CPUs would wait forever
                raise ValueError(f"expected a Ray cluster with at least {len(env_fns)} CPUs for {len(env_fns)} "
                                 f"envs, got {cpus:g}")
            actor = ray.remote(num_cpus=1)(EnvActor)
            self.actors = [actor.remote(fn) for fn in env_fns]
            obs_space, act_space = ray.get(self.actors[0].spaces.remote())
        except BaseException:
            self._release()
            raise
        super().__init__(len(env_fns), obs_space, act_space)

    def _on(self, indices) -> list:
        return [self.actors[i] for i in self._get_indices(indices)]

    def step_async(self, actions: np.ndarray) -> None:
        """Send one action to every env."""
        self._pending = [a.step.remote(act) for a, act in zip(self.actors, actions, strict=True)]

    def step_wait(self):
        """The envs' steps, stacked."""
        import ray

        results, self._pending = ray.get(self._pending), None
        obs, rews, dones, infos, self.reset_infos = zip(*results, strict=True)
        return np.stack(obs), np.stack(rews), np.stack(dones), infos

    def reset(self):
        """Reset every env (with the seeds and options set for this reset)."""
        import ray

        results = ray.get([a.reset.remote(self._seeds[i], self._options[i]) for i, a in enumerate(self.actors)])
        obs, self.reset_infos = zip(*results, strict=True)
        self._reset_seeds()
        self._reset_options()
        return np.stack(obs)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        """Call a method of the envs (``indices``: all by default)."""
        import ray

        return ray.get([a.call.remote(method_name, method_args, method_kwargs) for a in self._on(indices)])

    def get_attr(self, attr_name: str, indices=None) -> list:
        """An attribute of each env."""
        import ray

        return ray.get([a.get.remote(attr_name) for a in self._on(indices)])

    def has_attr(self, attr_name: str) -> bool:
        """Whether every env has the attribute."""
        import ray

        return all(ray.get([a.has.remote(attr_name) for a in self.actors]))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set an attribute of the envs."""
        import ray

        ray.get([a.set.remote(attr_name, value) for a in self._on(indices)])

    def env_is_wrapped(self, wrapper_class, indices=None) -> list:
        """Whether each env is wrapped in ``wrapper_class``."""
        import ray

        return ray.get([a.is_wrapped.remote(wrapper_class) for a in self._on(indices)])

    def close(self) -> None:
        """Close the envs, end the actors and the local cluster this started (also after a
        failed step: what cannot be closed is killed)."""
        import ray

        if self.closed:
            return
        try:
            if self._pending is not None:
                ray.wait(self._pending, num_returns=len(self._pending))
            ray.get([a.close.remote() for a in self.actors])
        except ray.exceptions.RayError:
            pass  # a dead actor or a failed step: the actors are killed below all the same
        finally:
            self._release()

    def _release(self) -> None:
        import ray

        for a in self.actors:
            ray.kill(a)
        self._pending = None
        if self._started_here:
            ray.shutdown()
        self.closed = True
