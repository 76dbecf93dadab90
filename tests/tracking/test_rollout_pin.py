"""A seeded 50-step rollout of the batched env, pinned to the values the env gave before the throughput work.

The MDP must not change under optimisation (a PPO run resumes from checkpoints of this env): this rollout
exercises resets by mask (terminations, truncations, rewind), clip ends mid-episode, pushes, observation
noise, the history wrapper and the model draws. The expected numbers were computed with the code before
the batched-env speed-ups (commit 8ac3dd5); physics is chaotic, so any change of an observation, reward,
termination or random stream moves them far beyond the tolerance (float re-association alone stays < 1e-9).
"""

from __future__ import annotations

import numpy as np
import pytest

from teleopit_envs.tracking import observations as obs_terms
from teleopit_envs.tracking import rewards as rw
from teleopit_envs.tracking.factory import make_g1track_vector


def _rollout(n: int, eval_: bool, options: dict | None, **overrides) -> dict[str, np.ndarray]:
    env = make_g1track_vector(n, history=True, rewind=True, motions="builtin", eval=eval_, **overrides)
    obs, _ = env.reset(seed=3, options=options)
    rng = np.random.default_rng(7)
    keys = ("policy", "critic", "policy_history", "critic_history")
    rec: dict[str, list] = {k: [] for k in (*keys, "reward", "done", "terminated", "clip", "episode_step", "qpos")}
    for _ in range(50):
        obs, reward, terminated, truncated, info = env.step(rng.normal(0.0, 0.6, (n, 29)).astype(np.float32))
        done = terminated | truncated
        if done.any():
            obs, _ = env.reset(options={"reset_mask": done})
        for k in keys:
            rec[k].append(obs[k])
        rec["reward"].append(reward)
        rec["done"].append(done)
        rec["terminated"].append(terminated)
        rec["clip"].append(info["clip_index"])
        rec["episode_step"].append(info["episode_step"])
        rec["qpos"].append(env.unwrapped.core.qpos.copy())
    return {k: np.asarray(v) for k, v in rec.items()}


def _summary(r: dict[str, np.ndarray]) -> dict[str, float]:
    w = np.arange(1, r["reward"].shape[0] + 1, dtype=np.float64)  # weights make the sums order-sensitive
    return {
        "reward": float(np.sum(r["reward"].sum(axis=1) * w)),
        "reward_abs": float(np.abs(r["reward"]).sum()),
        "policy": float(np.sum(r["policy"].astype(np.float64).sum(axis=(1, 2)) * w)),
        "critic": float(np.sum(r["critic"].astype(np.float64).sum(axis=(1, 2)) * w)),
        "policy_history": float(np.abs(r["policy_history"].astype(np.float64)).sum()),
        "critic_history": float(np.abs(r["critic_history"].astype(np.float64)).sum()),
        "qpos": float(np.sum(r["qpos"].sum(axis=(1, 2)) * w)),
        "done": int(r["done"].sum()),
        "terminated": int(r["terminated"].sum()),
        "clip": int(np.sum(r["clip"] * w[:, None])),
        "episode_step": int(np.sum(r["episode_step"] * w[:, None])),
    }


# Train mode with frequent pushes, short episodes, and three envs started just before their clip's end.
TRAIN = {
    "n": 8,
    "eval_": False,
    "options": {"clip": [0, 1, -1, -1, 4, -1, 3, -1], "time": [10.9, 10.44, -1, -1, 12.14, -1, -1, -1]},
    "randomization__push_interval_s": (0.1, 0.3),
    "episode_length_s": 0.6,
}
EVAL = {"n": 4, "eval_": True, "options": None, "episode_length_s": 0.6}

EXPECTED = {
    "train": {
        "reward": -582.4890240352144,
        "reward_abs": 29.06443439300356,
        "policy": 46625.05410234753,
        "critic": 237879.24283073127,
        "policy_history": 299297.44286831934,
        "critic_history": 461362.2275590491,
        "qpos": 37107.615047072126,
        "done": 14,
        "terminated": 6,
        "clip": 17862,
        "episode_step": 143254,
    },
    "eval": {
        "reward": -161.66863557452479,
        "reward_abs": 12.182284954389974,
        "policy": 10417.774675216937,
        "critic": 113398.88895424265,
        "policy_history": 147278.34268234554,
        "critic_history": 229992.58658310893,
        "qpos": 17916.02889942678,
        "done": 4,
        "terminated": 0,
        "clip": 13560,
        "episode_step": 74500,
    },
}


@pytest.mark.parametrize("name", ["train", "eval"])
def test_seeded_rollout_is_pinned(name):
    kw = dict(TRAIN if name == "train" else EVAL)
    got = _summary(_rollout(kw.pop("n"), kw.pop("eval_"), kw.pop("options"), **kw))
    want = EXPECTED[name]
    for k, v in want.items():
        if isinstance(v, int):
            assert got[k] == v, (k, got[k], v)
        else:
            assert got[k] == pytest.approx(v, rel=1e-9, abs=1e-9), (k, got[k], v)


def test_fused_terms_equal_the_term_functions():
    """The env computes its observations with shared rotations (``all_terms``): bit-equal to every term function."""
    env = make_g1track_vector(8, history=False, motions="builtin")
    env.reset(seed=1)
    rng = np.random.default_rng(2)
    for _ in range(5):
        env.step(rng.normal(0.0, 0.5, (8, 29)).astype(np.float32))
    robot, ref = env.unwrapped.core._current()
    vals = obs_terms.all_terms(robot, ref)
    for name, fn, size, _ in obs_terms.CRITIC_TERMS:
        assert np.array_equal(fn(robot, ref).reshape(8, -1), vals[name]), name
    policy, critic = obs_terms.clean_observations(robot, ref)
    assert np.array_equal(policy, obs_terms.compute(obs_terms.POLICY_TERMS, robot, ref))
    assert np.array_equal(critic, obs_terms.compute(obs_terms.CRITIC_TERMS, robot, ref))
    assert policy.dtype == critic.dtype == np.float32
    # The rewards' fused errors, against each error function.
    errors = rw.tracking_errors(robot, ref)
    assert tuple(errors) == rw.TRACKING_ERRORS
    re = rw.reanchor_reference(robot, ref)
    for name in rw.TRACKING_ERRORS:
        fn = getattr(rw, f"{name}_error")
        want = fn(robot, ref, re) if name in ("body_pos", "body_ori", "wrist_palm") else fn(robot, ref)
        assert np.array_equal(errors[name], want), name


def test_short_axis_sums_are_sequential():
    """The fused terms write np.sum / np.linalg.norm over 3- and 4-long axes as explicit left-to-right sums: the same
    order numpy's reduction uses there (checked on values where the order shows), so the values are identical."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(20000, 4)) * 10.0 ** rng.integers(-8, 8, (20000, 4))
    assert np.array_equal(np.sum(x, axis=-1), x[:, 0] + x[:, 1] + x[:, 2] + x[:, 3])
    assert np.array_equal(np.sum(x[:, :3], axis=-1), x[:, 0] + x[:, 1] + x[:, 2])
    s = x[:, 1:] * x[:, 1:]
    assert np.array_equal(np.linalg.norm(x[:, 1:], axis=-1), np.sqrt(s[:, 0] + s[:, 1] + s[:, 2]))


if __name__ == "__main__":  # print the summaries (to re-pin deliberately after an intended MDP change)
    for name, kw in (("train", TRAIN), ("eval", EVAL)):
        kw = dict(kw)
        print(name, _summary(_rollout(kw.pop("n"), kw.pop("eval_"), kw.pop("options"), **kw)))
