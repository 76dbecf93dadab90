"""``TrackingSB3VecEnv``: a thin Stable-Baselines3 ``VecEnv`` over the project's batched gymnasium VectorEnv.

The batched env runs with autoreset DISABLED (finished envs are reset by ``reset(options={"reset_mask": m})``);
SB3 expects the opposite: ``step_wait`` returns the *next episode's first* observation for a finished env and
puts the last observation of the finished episode in ``infos[i]["terminal_observation"]``, with
``infos[i]["TimeLimit.truncated"]`` set when the episode ended by the time limit and not by a failure.
This adapter does exactly that, once per step, with one masked reset of the finished envs.

Only ``obs_keys`` are exposed (default ``policy`` and ``policy_history``), so SB3's ``MultiInputPolicy`` never sees
the privileged ``critic`` observation: SB3's critic is therefore *not* privileged (see docs/agents_sb3.md).

Example:
    >>> from teleopit_agents.config import TrainCfg
    >>> from teleopit_agents.env_factory import make_vector_env
    >>> venv = TrackingSB3VecEnv(make_vector_env(TrainCfg(num_envs=8, motions="builtin")))
    >>> obs = venv.reset()                    # {"policy": (8, 167), "policy_history": (8, 10, 167)}
    >>> obs, rew, done, infos = venv.step(venv.action_space.sample()[None].repeat(8, 0))
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

DEFAULT_OBS_KEYS = ("policy", "policy_history")


class TrackingSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a batched gymnasium ``VectorEnv`` with autoreset disabled.

    Args:
        vector_env: the batched env (``make_vector_env(cfg)``); it is owned and closed by this adapter.
        obs_keys: the observation keys SB3 sees; keys the env does not provide (``policy_history`` of a
            ``NoHistory`` env) are dropped.
    """

    def __init__(self, vector_env, obs_keys: Sequence[str] = DEFAULT_OBS_KEYS):
        self.vec = vector_env
        space = vector_env.single_observation_space
        self.obs_keys = tuple(k for k in obs_keys if k in space.spaces)
        if not self.obs_keys:
            raise ValueError(f"none of obs_keys={tuple(obs_keys)} is in the env's observation keys {tuple(space.spaces)}")
        observation_space = spaces.Dict({k: space[k] for k in self.obs_keys})
        super().__init__(vector_env.num_envs, observation_space, vector_env.single_action_space)
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ VecEnv contract
    def _select(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {k: np.asarray(obs[k], dtype=np.float32) for k in self.obs_keys}

    def reset(self) -> dict[str, np.ndarray]:
        seed = self._seeds[0]  # VecEnv.seed(s) sets env i's seed to s + i; the batched env does the same from s
        obs, _ = self.vec.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._select(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, reward, terminated, truncated, info = self.vec.step(self._actions)
        self._actions = None
        obs = self._select(obs)
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            ids = np.nonzero(done)[0]
            for i in ids:
                infos[i]["terminal_observation"] = {k: v[i].copy() for k, v in obs.items()}
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                if "termination_cause" in info:
                    infos[i]["termination_cause"] = int(info["termination_cause"][i])
            new_obs, _ = self.vec.reset(options={"reset_mask": done})
            new_obs = self._select(new_obs)
            for k in obs:
                obs[k][done] = new_obs[k][done]
        return obs, np.asarray(reward, dtype=np.float32), done, infos

    def close(self) -> None:
        self.vec.close()

    # ------------------------------------------------------------------ attribute access (one batched env)
    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.vec, attr_name) if attr_name != "render_mode" else getattr(self.vec, "render_mode", None)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.vec, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        result = getattr(self.vec, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        env, wrapped = self.vec, False
        while env is not None and not wrapped:
            wrapped = isinstance(env, wrapper_class)
            env = getattr(env, "env", None)
        return [wrapped for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs
