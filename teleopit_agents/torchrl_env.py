"""A TorchRL ``EnvBase`` over the project's batched vector env (autoreset disabled, partial resets by ``_reset``)."""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

OBS_KEYS = ("policy", "critic", "policy_history", "critic_history")


class BatchedTrackingEnv(EnvBase):
    """``batch_size = [N]``; keys: the vector env's observation keys, ``action``, ``reward``, done flags,
    and ``episode_step`` / ``termination_cause`` for logging."""

    def __init__(self, vector_env, device: str | torch.device = "cpu"):
        n = vector_env.num_envs
        super().__init__(device=device, batch_size=torch.Size([n]))
        self.vec = vector_env
        space = vector_env.single_observation_space
        self.obs_keys = tuple(k for k in OBS_KEYS if k in space.spaces)
        specs = {k: Unbounded(shape=(n, *space[k].shape), dtype=torch.float32, device=device) for k in self.obs_keys}
        specs["episode_step"] = Unbounded(shape=(n, 1), dtype=torch.int64, device=device)
        self.observation_spec = Composite(specs, shape=(n,), device=device)
        act = vector_env.single_action_space
        self.action_spec = Bounded(
            low=float(act.low.min()), high=float(act.high.max()), shape=(n, act.shape[0]), dtype=torch.float32, device=device
        )
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32, device=device)
        flag = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool, device=device)
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(n,), device=device)
        self._seed: int | None = None
        self._started = False

    def _obs_td(self, obs: dict, info: dict) -> dict:
        out = {k: torch.as_tensor(obs[k], dtype=torch.float32, device=self.device) for k in self.obs_keys}
        out["episode_step"] = torch.as_tensor(np.asarray(info["episode_step"]), device=self.device).reshape(-1, 1)
        return out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.batch_size[0]
        mask = None
        if tensordict is not None and "_reset" in tensordict:
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy().astype(bool)
        if not self._started or mask is None:
            obs, info = self.vec.reset(seed=self._seed)
            self._started = True
        else:
            obs, info = self.vec.reset(options={"reset_mask": mask})
        td = self._obs_td(obs, info)
        false = torch.zeros((n, 1), dtype=torch.bool, device=self.device)
        td.update(done=false, terminated=false.clone(), truncated=false.clone())
        return TensorDict(td, batch_size=self.batch_size, device=self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy()
        obs, reward, terminated, truncated, info = self.vec.step(action)
        td = self._obs_td(obs, info)
        te = torch.as_tensor(terminated, device=self.device).reshape(-1, 1)
        tr = torch.as_tensor(truncated, device=self.device).reshape(-1, 1)
        td.update(
            reward=torch.as_tensor(reward, dtype=torch.float32, device=self.device).reshape(-1, 1),
            terminated=te,
            truncated=tr,
            done=te | tr,
        )
        return TensorDict(td, batch_size=self.batch_size, device=self.device)

    def _set_seed(self, seed: int | None) -> None:
        self._seed = seed
        self._started = False
