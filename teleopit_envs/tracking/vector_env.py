"""``G1TrackVectorEnv``: N tracking simulations in one process, with history and rewind built in by wrappers.

Autoreset is ``DISABLED`` (TorchRL's preferred mode): the caller resets finished envs with
``reset(options={"reset_mask": m, "clip": c, "time": t})`` (``c``/``t`` per env, ``-1`` = sample).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space

from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.motion.dataset import load_motions
from teleopit_envs.tracking.config import G1TrackCfg
from teleopit_envs.tracking.core import TrackingCore
from teleopit_envs.tracking.env import action_space, observation_space, resolve_cfg
from teleopit_envs.tracking.rewind import rewind_decision
from teleopit_envs.tracking.terminations import CAUSES
from teleopit_envs.tracking.wrappers import _with_history_space


class G1TrackVectorEnv(VectorEnv):
    """The batched tracking env (see :class:`teleopit_envs.tracking.env.G1TrackEnv` for the MDP)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.DISABLED}
    termination_causes = CAUSES

    def __init__(
        self,
        num_envs: int,
        motions: str | list[MotionClip] | None = None,
        split: str = "train",
        cfg: G1TrackCfg | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        self.cfg = resolve_cfg(cfg, overrides)
        self.num_envs = int(num_envs)
        self._clips = load_motions(motions, split)
        self.core = TrackingCore(self.num_envs, self.cfg, self._clips)
        self.clip_names = self.core.library.names
        self.single_observation_space = observation_space()
        self.single_action_space = action_space(self.cfg)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self._first_reset = True
        self._last_obs: dict[str, np.ndarray] | None = None

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        options = options or {}
        n = self.num_envs
        mask = np.asarray(options.get("reset_mask", np.ones(n, bool)), dtype=bool)
        if seed is not None:
            seeds = list(seed) if isinstance(seed, (list, tuple, np.ndarray)) else [int(seed) + i for i in range(n)]
            for i in range(n):
                if mask[i] and seeds[i] is not None:
                    self.core.seed(i, seeds[i])
        ids = np.nonzero(mask)[0]
        clip = options.get("clip")
        time = options.get("time")
        clip = None if clip is None else np.broadcast_to(np.asarray(clip), (n,))[ids]
        time = None if time is None else np.broadcast_to(np.asarray(time, dtype=float), (n,))[ids]
        self.core.reset(ids, clip, time, initial=self._first_reset)
        self._first_reset = False
        if self._last_obs is None:
            obs = self.core.observations(ids)
            self._last_obs = {k: v.copy() for k, v in obs.items()}
        else:  # envs that were not reset keep their last observation; the reset ones' rows are computed alone
            for k, v in self.core.observation_rows(ids).items():
                self._last_obs[k][ids] = v
            obs = {k: v.copy() for k, v in self._last_obs.items()}
        return obs, self.core.infos(None)

    def step(self, actions):
        result = self.core.step(np.asarray(actions, dtype=np.float64))
        obs = self.core.observations()
        self._last_obs = {k: v.copy() for k, v in obs.items()}
        return obs, result.reward, result.terminated, result.truncated, self.core.infos(result)

    def noisy_policy_observation(self, ids: np.ndarray | None = None) -> np.ndarray:
        return self.core.noisy_policy_observation(ids)

    def noisy_policy_rows(self, ids: np.ndarray) -> np.ndarray:
        return self.core.noisy_policy_rows(ids)

    def render(self):
        return None

    def close_extras(self, **kwargs):
        pass


class VectorHistoryObservation(VectorWrapper):
    """The vector version of :class:`~teleopit_envs.tracking.wrappers.HistoryObservation` (the rows :func:`push_history` gives)."""

    def __init__(self, env: VectorEnv, length: int = 10):
        super().__init__(env)
        self.length = length
        self.single_observation_space = _with_history_space(env.single_observation_space, length)
        self.observation_space = batch_space(self.single_observation_space, env.num_envs)
        # Ring buffers (N, L, D): slot (head + j) % L holds the j-th oldest row, so a step writes one row and the
        # returned history (oldest first, as push_history orders it) is the one copy that rolls the ring.
        self._policy = None
        self._critic = None
        self._head = 0

    def _histories(self) -> dict[str, np.ndarray]:
        h = self._head
        return {
            "policy_history": np.concatenate((self._policy[:, h:], self._policy[:, :h]), axis=1),
            "critic_history": np.concatenate((self._critic[:, h:], self._critic[:, :h]), axis=1),
        }

    def _update(self, obs: dict[str, np.ndarray], mask: np.ndarray | None) -> dict[str, np.ndarray]:
        """Push the current frame into the histories; ``mask`` = envs just reset (None = a step: all envs)."""
        n = self.num_envs
        if self._policy is None:
            mask = np.ones(n, bool)
        ids = np.arange(n) if mask is None else np.nonzero(mask)[0]
        base = self.env.unwrapped
        if self._policy is not None and mask is not None and hasattr(base, "noisy_policy_rows"):
            # a partial reset: only the reset envs' rows are needed (the same draws as the full observation's)
            row = base.noisy_policy_rows(ids)
            critic = obs["critic"][ids]
        else:
            row = base.noisy_policy_observation(ids)
            critic = obs["critic"]
            if self._policy is None:
                self._policy = np.zeros((n, self.length, row.shape[-1]), np.float32)
                self._critic = np.zeros((n, self.length, obs["critic"].shape[-1]), np.float32)
                self._head = 0
            if mask is not None:
                row, critic = row[mask], critic[mask]
        if mask is None:  # push_history: the oldest row goes, the new one is newest
            self._policy[:, self._head] = row
            self._critic[:, self._head] = critic
            self._head = (self._head + 1) % self.length
        else:  # only the reset envs restart their history (every row = this frame); the others keep theirs
            self._policy[ids] = row[:, None]
            self._critic[ids] = critic[:, None]
        return {**obs, **self._histories()}

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        mask = np.asarray((options or {}).get("reset_mask", np.ones(self.num_envs, bool)), dtype=bool)
        return self._update(obs, mask), info

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.env.step(actions)
        return self._update(obs, None), reward, terminated, truncated, info


class VectorRewindReset(VectorWrapper):
    """The vector version of :class:`~teleopit_envs.tracking.wrappers.RewindReset` (same :func:`rewind_decision`)."""

    def __init__(self, env: VectorEnv, keep_prob: float = 0.8, rewind_s: tuple[float, float] = (0.5, 1.5)):
        super().__init__(env)
        self.keep_prob, self.rewind_s = keep_prob, tuple(rewind_s)
        self.rngs = [np.random.default_rng() for _ in range(env.num_envs)]
        self._last: list[tuple[bool, bool, int, float] | None] = [None] * env.num_envs

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.env.step(actions)
        for i in np.nonzero(np.asarray(terminated) | np.asarray(truncated))[0]:
            self._last[i] = (bool(terminated[i]), bool(truncated[i]), int(info["clip_index"][i]), float(info["clip_time"][i]))
        return obs, reward, terminated, truncated, info

    def reset(self, *, seed=None, options=None):
        n = self.num_envs
        options = dict(options or {})
        mask = np.asarray(options.get("reset_mask", np.ones(n, bool)), dtype=bool)
        if seed is not None:
            seeds = list(seed) if isinstance(seed, (list, tuple, np.ndarray)) else [int(seed) + i for i in range(n)]
            for i in range(n):
                if mask[i]:
                    self.rngs[i] = np.random.default_rng([seeds[i], 1])
        if "clip" not in options:
            clip = np.full(n, -1, dtype=np.int64)
            time = np.full(n, -1.0)
            for i in np.nonzero(mask)[0]:
                if self._last[i] is not None:
                    c, t = rewind_decision(self.rngs[i], *self._last[i], self.keep_prob, self.rewind_s)
                    if c is not None:
                        clip[i], time[i] = c, t
                self._last[i] = None
            options.update(clip=clip, time=time)
        return self.env.reset(seed=seed, options=options)
