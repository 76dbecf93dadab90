"""A seeded 1-D target-reaching vector env with the tracking env's observation layout, to test the PPO recipe.

Each env holds a point x and a target t in [-1, 1]; action[0] moves x by 0.1 * clip(a, -1, 1) per step;
the reward is exp(-(x - t)^2 / 0.05); episodes are truncated after 24 steps. ``policy[0] = t - x`` and
``critic[0] = t - x`` (other channels are zero), histories repeat the current frame. The other 28 action
channels do nothing. A learning agent raises the mean return well above a random one's.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from teleopit_envs.tracking.observations import CRITIC_DIM, POLICY_DIM

TOY_ID = "Teleopit/ToyReach-v0"


class ToyReachVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.DISABLED}

    def __init__(self, num_envs: int = 8, episode_steps: int = 24, **_ignored):
        self.num_envs = num_envs
        self.episode_steps = episode_steps
        self.single_observation_space = gym.spaces.Dict(
            {
                "policy": gym.spaces.Box(-np.inf, np.inf, (POLICY_DIM,), np.float32),
                "critic": gym.spaces.Box(-np.inf, np.inf, (CRITIC_DIM,), np.float32),
                "policy_history": gym.spaces.Box(-np.inf, np.inf, (10, POLICY_DIM), np.float32),
                "critic_history": gym.spaces.Box(-np.inf, np.inf, (10, CRITIC_DIM), np.float32),
            }
        )
        self.single_action_space = gym.spaces.Box(-10.0, 10.0, (29,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.rng = np.random.default_rng(0)
        self.x = np.zeros(num_envs)
        self.t = np.zeros(num_envs)
        self.step_count = np.zeros(num_envs, dtype=np.int64)

    def _obs(self):
        n = self.num_envs
        p = np.zeros((n, POLICY_DIM), np.float32)
        c = np.zeros((n, CRITIC_DIM), np.float32)
        p[:, 0] = c[:, 0] = self.t - self.x
        return {
            "policy": p,
            "critic": c,
            "policy_history": np.repeat(p[:, None], 10, 1),
            "critic_history": np.repeat(c[:, None], 10, 1),
        }

    def _info(self):
        return {"episode_step": self.step_count.copy()}

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        mask = np.asarray((options or {}).get("reset_mask", np.ones(self.num_envs, bool)), bool)
        k = int(mask.sum())
        self.x[mask] = 0.0
        self.t[mask] = self.rng.uniform(-1.0, 1.0, k)
        self.step_count[mask] = 0
        return self._obs(), self._info()

    def step(self, actions):
        a = np.clip(np.asarray(actions)[:, 0], -1.0, 1.0)
        self.x += 0.1 * a
        self.step_count += 1
        reward = np.exp(-((self.x - self.t) ** 2) / 0.05)
        truncated = self.step_count >= self.episode_steps
        return self._obs(), reward, np.zeros(self.num_envs, bool), truncated, self._info()


def register_toy() -> None:
    if TOY_ID not in gym.registry:
        gym.register(TOY_ID, entry_point=None, vector_entry_point="teleopit_agents.toy_env:ToyReachVectorEnv")
