"""A seeded dm rollout gives the Gymnasium env's observations, rewards and episode ends, step for step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("dm_control", reason="dm-control is not installed (the [dmc] extra)")

import dm_env

from teleopit_envs.dm import load, task
from teleopit_envs.hands.synthetic import synthetic_recording
from teleopit_envs.paths import data_root


def _assert_same_obs(dm_obs: dict, gym_obs: dict, where: str) -> None:
    assert set(dm_obs) == set(gym_obs), where
    for k, v in gym_obs.items():
        assert dm_obs[k].dtype == v.dtype and np.array_equal(dm_obs[k], v), f"{where}: observation {k!r} differs"


def _lockstep(name: str, kwargs: dict, actions, seed: int) -> list[str]:
    """Step both envs with ``actions``; assert equality at every step; return how each episode ended."""
    ref = gym.make(task(name).gym_id, **kwargs)
    env = load(name, seed=seed, **kwargs)
    obs, info = ref.reset(seed=seed)
    ts = env.reset()
    assert ts.step_type is dm_env.StepType.FIRST and ts.reward is None and ts.discount is None
    _assert_same_obs(ts.observation, obs, "reset")
    ends, done = [], False
    for k, a in enumerate(actions):
        ts = env.step(a)
        if done:  # dm_env: the step after LAST is the next episode's FIRST (the action is ignored)
            obs, info = ref.reset()
            assert ts.first(), f"step {k}: expected FIRST after LAST"
            _assert_same_obs(ts.observation, obs, f"step {k} (reset)")
            done = False
            continue
        obs, reward, terminated, truncated, info = ref.step(a)
        _assert_same_obs(ts.observation, obs, f"step {k}")
        assert ts.reward == reward, f"step {k}: reward {ts.reward} != {reward}"
        assert env.info == info
        if terminated:
            assert ts.last() and ts.discount == 0.0, f"step {k}: termination must be LAST with discount 0"
            ends.append("terminated")
        elif truncated:
            assert ts.last() and ts.discount == 1.0, f"step {k}: truncation must be LAST with discount 1"
            ends.append("truncated")
        else:
            assert ts.mid() and ts.discount == 1.0, f"step {k}"
        done = terminated or truncated
    env.close()
    return ends


def _tracking_actions(n: int = 60) -> list[np.ndarray]:
    """Small random actions, with a burst at the action clip (+10 everywhere) that makes the G1 fall."""
    rng = np.random.default_rng(0)
    out = [rng.normal(0.0, 0.3, 29).astype(np.float32) for _ in range(n)]
    for k in range(25, 31):
        out[k] = np.full(29, 10.0, np.float32)
    return out


@pytest.mark.parametrize("name", ["g1track", "g1track-nohistory", "g1track-norewind"])
def test_tracking_rollout_matches_gymnasium_step_for_step(name):
    # Training mode: observation noise, randomised friction/masses, pushes and the rewind all draw from the
    # seeded streams, so any difference in seeding or reset order shows up. 10-step episodes.
    ends = _lockstep(name, {"motions": "builtin", "episode_length_s": 0.2}, _tracking_actions(), seed=3)
    assert "terminated" in ends and "truncated" in ends, ends  # both kinds of LAST were checked


@pytest.mark.skipif(data_root() is None, reason="shared data not available (set TELEOPIT_DATA): the hand models")
def test_hand_rollout_matches_gymnasium_step_for_step():
    rng = np.random.default_rng(1)
    actions = [rng.uniform(-1.0, 1.0, 22).astype(np.float32) for _ in range(30)]
    ends = _lockstep("handretarget", {"recording": synthetic_recording()[:8]}, actions, seed=0)
    assert ends.count("truncated") >= 3 and "terminated" not in ends  # the recording's end truncates; nothing fails


def test_seed_sets_the_first_episode_and_later_resets_continue_the_streams():
    kw = {"motions": "builtin", "episode_length_s": 0.1}
    a, b, c = load("g1track", seed=5, **kw), load("g1track", seed=5, **kw), load("g1track", seed=6, **kw)
    first = [e.reset().observation["policy"] for e in (a, b, c)]
    assert np.array_equal(first[0], first[1]) and not np.array_equal(first[0], first[2])  # training noise differs
    second = a.reset().observation["policy"]
    assert not np.array_equal(second, first[0])  # the second reset is not re-seeded: a new draw
    for e in (a, b, c):
        e.close()
