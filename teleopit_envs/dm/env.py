"""``GymnasiumDmEnv``: a Teleopit Gymnasium env, wrappers and all, as a ``dm_env.Environment``.

The MDP is the Gymnasium env's (nothing here computes an observation, reward or termination); this class only
translates its API:

* ``reset()`` -> ``TimeStep(FIRST, reward=None, discount=None, obs)``; the first reset passes ``seed`` to the
  Gymnasium ``reset(seed=...)``, later ones continue its random streams (Gymnasium's seeding contract).
* ``step(a)`` -> ``MID`` (discount 1), or ``LAST`` with discount 0 when the env *terminated* (a failure: no
  value beyond it) and discount 1 when it was *truncated* (a time limit or the end of the recording: the
  state still has value). A ``step`` after ``LAST`` or on a fresh env resets instead (dm_env's contract).
* ``observation_spec()`` / ``action_spec()`` come from the Gymnasium spaces (:mod:`teleopit_envs.dm.specs`);
  observations are cast to the spec's dtype (the Gymnasium env already returns that dtype).
* ``physics``: a ``dm_control.mujoco.Physics`` over the env's simulation (:mod:`teleopit_envs.dm.physics`),
  for ``dm_control.viewer`` and ``physics.render()``.
* ``info``: the Gymnasium ``info`` of the last reset or step (termination cause, reward terms, ...).
"""

from __future__ import annotations

from typing import Any

import dm_env
import gymnasium as gym
import numpy as np
from dm_env import specs

from teleopit_envs.dm.physics import PhysicsBinding
from teleopit_envs.dm.specs import box_spec, space_spec


class GymnasiumDmEnv(dm_env.Environment):
    """A ``dm_env.Environment`` that runs ``env`` (see the module docstring).

    Args:
        env: the Gymnasium env (its observation space a Dict of Boxes, its action space a Box).
        binding: its Physics and the hooks that keep it current.
        control_timestep: seconds of simulated time per ``step``.
        seed: passed to the first ``reset``.
    """

    def __init__(self, env: gym.Env, binding: PhysicsBinding, control_timestep: float, seed: int | None = None):
        if not isinstance(env.action_space, gym.spaces.Box):
            raise TypeError(f"GymnasiumDmEnv needs a Box action space, got {env.action_space}")
        self.gym_env = env
        self._binding = binding
        self._control_timestep = float(control_timestep)
        self._seed = seed
        self._observation_spec = space_spec(env.observation_space)
        self._action_spec = box_spec(env.action_space, "action")
        self._reset_next_step = True
        self.info: dict[str, Any] = {}

    @property
    def physics(self):
        """The ``dm_control.mujoco.Physics`` over the env's simulation (the same object for the env's life)."""
        return self._binding.physics

    def control_timestep(self) -> float:
        return self._control_timestep

    def observation_spec(self) -> dict[str, specs.Array]:
        return self._observation_spec

    def action_spec(self) -> specs.BoundedArray:
        return self._action_spec

    def reset(self) -> dm_env.TimeStep:
        seed, self._seed = self._seed, None
        obs, self.info = self.gym_env.reset(seed=seed)
        self._binding.after(True, obs, self.info)
        self._reset_next_step = False
        return dm_env.restart(self._observation(obs))

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next_step:
            return self.reset()
        action = np.asarray(action, dtype=self._action_spec.dtype).reshape(self._action_spec.shape)
        self._binding.before_step()
        obs, reward, terminated, truncated, self.info = self.gym_env.step(action)
        self._binding.after(False, obs, self.info)
        observation, reward = self._observation(obs), float(reward)
        if terminated:
            self._reset_next_step = True
            return dm_env.termination(reward, observation)
        if truncated:
            self._reset_next_step = True
            return dm_env.truncation(reward, observation, discount=1.0)
        return dm_env.transition(reward, observation, discount=1.0)

    def close(self) -> None:
        self.physics.free()
        self.gym_env.close()

    def _observation(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {k: np.asarray(obs[k], dtype=spec.dtype) for k, spec in self._observation_spec.items()}
