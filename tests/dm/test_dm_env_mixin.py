"""Every dm task under dm_env's own ``EnvironmentTestMixin``, plus its specs against the Gymnasium spaces."""

from __future__ import annotations

import unittest

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("dm_control", reason="dm-control is not installed (the [dmc] extra)")

from dm_env import specs, test_utils

from teleopit_envs.dm import TASKS, load, task
from teleopit_envs.dm.specs import box_spec
from teleopit_envs.hands.synthetic import synthetic_recording
from teleopit_envs.paths import data_root

NO_HAND_DATA = data_root() is None  # the hand models live in the shared data folder

#: Short episodes, so that the mixin's 20-step sequences reach LAST (truncation) as its docstring asks.
KWARGS = {
    "g1track": {"motions": "builtin", "episode_length_s": 0.1},
    "g1track-nohistory": {"motions": "builtin", "episode_length_s": 0.1},
    "g1track-norewind": {"motions": "builtin", "episode_length_s": 0.1},
    "handretarget": {"recording": synthetic_recording()[:6]},
}


def _mixin_case(name: str) -> type[unittest.TestCase]:
    class Case(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            return load(name, seed=0, **KWARGS[name])

        def make_action_sequence(self):
            rng = np.random.default_rng(0)
            spec = self.environment.action_spec()
            for _ in range(20):  # spread over the bounds (the default repeats the lower bound)
                yield rng.uniform(spec.minimum, spec.maximum, spec.shape).astype(spec.dtype)

        def test_sequence_reaches_last(self):
            self.reset_environment()
            steps = [self.step_environment(a) for a in self.make_action_sequence()]
            assert any(ts.last() for ts in steps)

    Case.__name__ = Case.__qualname__ = f"Test{name.title().replace('-', '')}DmEnv"
    if name == "handretarget" and NO_HAND_DATA:
        Case = unittest.skip("shared data not available (set TELEOPIT_DATA): the hand models")(Case)
    return Case


for _name in TASKS:
    _case = _mixin_case(_name)
    globals()[_case.__name__] = _case
del _name, _case


@pytest.mark.parametrize("name", sorted(TASKS))
def test_specs_are_the_gymnasium_spaces(name):
    if name == "handretarget" and NO_HAND_DATA:
        pytest.skip("shared data not available (set TELEOPIT_DATA): the hand models")
    env = load(name, **KWARGS[name])
    space = gym.make(task(name).gym_id, **KWARGS[name]).observation_space
    obs_spec = env.observation_spec()
    assert isinstance(obs_spec, dict) and set(obs_spec) == set(space.spaces)
    for key, spec in obs_spec.items():
        assert isinstance(spec, specs.Array) and spec.shape == space[key].shape and spec.dtype == space[key].dtype, key
        if isinstance(spec, specs.BoundedArray):
            np.testing.assert_array_equal(np.broadcast_to(spec.minimum, spec.shape), space[key].low)
            np.testing.assert_array_equal(np.broadcast_to(spec.maximum, spec.shape), space[key].high)
        else:
            assert np.all(np.isinf(space[key].low)) and np.all(np.isinf(space[key].high))
    act = env.action_spec()
    gym_act = env.gym_env.action_space
    assert isinstance(act, specs.BoundedArray) and act.shape == gym_act.shape and act.dtype == gym_act.dtype
    np.testing.assert_array_equal(np.broadcast_to(act.minimum, act.shape), gym_act.low)
    np.testing.assert_array_equal(np.broadcast_to(act.maximum, act.shape), gym_act.high)
    if name.startswith("g1track"):
        assert act.shape == (29,) and float(act.minimum) == -10.0 and float(act.maximum) == 10.0  # G1TrackCfg.action_clip
        assert obs_spec["policy"].shape == (167,) and obs_spec["critic"].shape == (299,)
        assert ("policy_history" in obs_spec) == (name != "g1track-nohistory")
        assert env.control_timestep() == 0.02
    env.close()


def test_partly_bounded_box_and_unknown_task_are_refused():
    with pytest.raises(ValueError, match="partly finite"):
        box_spec(gym.spaces.Box(np.array([0.0, -np.inf]), np.array([1.0, 1.0]), dtype=np.float64), "x")
    with pytest.raises(ValueError, match="tasks: g1track, g1track-nohistory"):
        task("g1walk")
    assert task("Teleopit/G1Track-NoRewind-v0").name == "g1track-norewind" and task("G1Track").name == "g1track"
