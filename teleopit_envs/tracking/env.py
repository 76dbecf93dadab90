"""``G1TrackEnv``: one G1 tracking simulation as a ``gymnasium.Env`` (no history, no rewind: see wrappers)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.motion.dataset import load_motions
from teleopit_envs.render import SceneRenderer
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_model import build_kinematic_model
from teleopit_envs.tracking.config import G1TrackCfg
from teleopit_envs.tracking.core import TrackingCore
from teleopit_envs.tracking.observations import CRITIC_DIM, POLICY_DIM
from teleopit_envs.tracking.terminations import CAUSES


def observation_space(history_length: int | None = None) -> gym.spaces.Dict:
    spaces = {
        "policy": gym.spaces.Box(-np.inf, np.inf, (POLICY_DIM,), np.float32),
        "critic": gym.spaces.Box(-np.inf, np.inf, (CRITIC_DIM,), np.float32),
    }
    if history_length:
        spaces["policy_history"] = gym.spaces.Box(-np.inf, np.inf, (history_length, POLICY_DIM), np.float32)
        spaces["critic_history"] = gym.spaces.Box(-np.inf, np.inf, (history_length, CRITIC_DIM), np.float32)
    return gym.spaces.Dict(spaces)


def action_space(cfg: G1TrackCfg) -> gym.spaces.Box:
    return gym.spaces.Box(-cfg.action_clip, cfg.action_clip, (g1.NUM_JOINTS,), np.float32)


def resolve_cfg(cfg: G1TrackCfg | None, overrides: dict[str, Any]) -> G1TrackCfg:
    cfg = cfg or G1TrackCfg()
    return cfg.replace(**overrides) if overrides else cfg


class G1TrackEnv(gym.Env):
    """Whole-body motion tracking on the G1 (the paper's MDP).

    Args:
        motions: clips, a motion file or folder, a dataset-spec TOML, ``"builtin"``, or ``None`` (the dataset
            spec's ``split``; the built-in synthetic clips when no data is available).
        split: the dataset-spec split used when ``motions`` is ``None`` or a spec.
        cfg: the task config; keyword ``overrides`` replace its fields (``eval=True``, ``rewards__survival=2.0``).
        render_mode: ``"rgb_array"`` or ``None``.

    ``reset(options={"clip": c, "time": t})`` starts at clip index ``c`` (``env.unwrapped.clip_names``) and
    time ``t`` seconds; without them a clip is sampled in proportion to its duration and a uniform time.
    ``info`` holds ``termination_cause`` (codes: ``CAUSES``), ``clip_index``, ``clip_time``,
    ``episode_step`` and ``reward_<term>`` (the weighted per-step terms).

    Example:
        >>> import gymnasium as gym, teleopit_envs
        >>> env = gym.make("Teleopit/G1Track-NoHistory-v0", motions="builtin", eval=True)
        >>> obs, info = env.reset(seed=0)
        >>> obs["policy"].shape
        (167,)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    termination_causes = CAUSES

    def __init__(
        self,
        motions: str | list[MotionClip] | None = None,
        split: str = "train",
        cfg: G1TrackCfg | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        self.cfg = resolve_cfg(cfg, overrides)
        self._clips = load_motions(motions, split)
        self.core = TrackingCore(1, self.cfg, self._clips)
        self.clip_names = self.core.library.names
        self.observation_space = observation_space()
        self.action_space = action_space(self.cfg)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}; supported: {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._renderer = None
        self._init_args = (motions if not isinstance(motions, list) else self._clips, split, self.cfg, render_mode)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.seed(0, seed)
        options = options or {}
        clip = options.get("clip")
        time = options.get("time")
        self.core.reset(
            np.array([0]), None if clip is None else np.array([int(clip)]), None if time is None else np.array([float(time)])
        )
        return self._obs(), self._info(None)

    def step(self, action):
        result = self.core.step(np.asarray(action, dtype=np.float64)[None])
        obs = self._obs()
        return obs, float(result.reward[0]), bool(result.terminated[0]), bool(result.truncated[0]), self._info(result)

    def _obs(self) -> dict[str, np.ndarray]:
        return {k: v[0] for k, v in self.core.observations().items()}

    def _info(self, result) -> dict[str, Any]:
        info = self.core.infos(result)
        return {k: v[0].item() for k, v in info.items()}

    def noisy_policy_observation(self) -> np.ndarray:
        """A fresh, independently noised actor observation of the current state (used by the history wrapper)."""
        return self.core.noisy_policy_observation()[0]

    def render(self):
        if self.render_mode != "rgb_array":
            return None

        if self._renderer is None:
            self._renderer = SceneRenderer(self.core.model, 480, 360, ghost_model=build_kinematic_model())
        core = self.core
        data = core.batch.get_data(0)
        ghost = np.zeros(self._renderer.ghost_model.nq)
        g = core.library.global_index(core.clip[:1], core.frame[:1])[0]
        ghost[:3], ghost[3:7] = core.library.root_pos[g], core.library.root_quat[g]
        ghost[7:] = core.library.joint_pos[g]  # the kinematic model's hinge order is the model order
        return self._renderer.render(data, ghost)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        core = self.core
        return {
            "args": self._init_args,
            "qpos": core.qpos.copy(),
            "qvel": core.qvel.copy(),
            "ctrl": core.ctrl.copy(),
            "warmstart": core._warmstart.copy(),
            "rngs": [r.bit_generator.state for r in core.rngs],
            "mdp": {
                k: getattr(core, k).copy()
                for k in (
                    "clip",
                    "frame",
                    "episode_step",
                    "action",
                    "last_action",
                    "default_q",
                    "push_countdown",
                    "_noise_buf",
                    "_noise_used",
                )
            },
            "draws": core.model_draws,
        }

    def __setstate__(self, state):
        motions, split, cfg, render_mode = state["args"]
        self.__init__(motions, split, cfg, render_mode)
        core = self.core
        for i, d in enumerate(state["draws"]):
            core._apply_model_draw(i, d)
        core.batch.set_const()
        core.qpos[:], core.qvel[:], core.ctrl[:] = state["qpos"], state["qvel"], state["ctrl"]
        core._warmstart[:] = state["warmstart"]
        for r, s in zip(core.rngs, state["rngs"]):
            r.bit_generator.state = s
        for k, v in state["mdp"].items():
            setattr(core, k, v)
        core.batch.forward()
