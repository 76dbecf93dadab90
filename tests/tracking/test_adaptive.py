"""Adaptive start sampling: probabilities by hand, sampling frequencies, and the wrapper in the vector env."""

import numpy as np
import pytest

from teleopit_envs.tracking.adaptive import AdaptiveCfg, AdaptiveStartSampler, VectorAdaptiveStart
from teleopit_envs.tracking.factory import make_g1track_vector

DURATIONS = np.array([2.0, 1.5])  # bins: clip 0 [0,1) [1,2); clip 1 [0,1) [1,1.5)


def test_without_data_starts_follow_length():
    s = AdaptiveStartSampler(DURATIONS, AdaptiveCfg(enabled=True))
    np.testing.assert_allclose(s.probabilities(), np.array([2, 2, 2, 1]) / 7)


def _seen(cfg):
    s = AdaptiveStartSampler(DURATIONS, cfg)
    s.visits[:] = 10.0
    s.failures[3] = 10.0  # clip 1 fails in its last bin every time
    return s


def test_failure_rate_by_hand():
    # No prior, no mix, no kernel: all starts go to the failing bin.
    s = _seen(AdaptiveCfg(enabled=True, uniform_mix=0.0, kernel_bins=1, prior=0.0))
    np.testing.assert_allclose(s.probabilities(), [0, 0, 0, 1])
    # Kernel over 2 bins, lam 0.5: bin 2 (same clip, just before the failure) gets (0 + 0.5 * 1) / (1 + 0.5) = 1/3;
    # bin 3 has no later bin in its clip (rate 1); clip 0 inherits nothing. p ∝ rate * length = [0, 0, 1/3, 1/2].
    s = _seen(AdaptiveCfg(enabled=True, uniform_mix=0.0, kernel_bins=2, lam=0.5, prior=0.0))
    p = np.array([0, 0, 1 / 3, 1 / 2])
    np.testing.assert_allclose(s.probabilities(), p / p.sum())
    # A uniform mix of 0.2 adds 0.2 * length share.
    s = _seen(AdaptiveCfg(enabled=True, uniform_mix=0.2, kernel_bins=2, lam=0.5, prior=0.0))
    np.testing.assert_allclose(s.probabilities(), 0.8 * p / p.sum() + 0.2 * np.array([2, 2, 2, 1]) / 7)


def test_record_bins_and_decay():
    s = AdaptiveStartSampler(DURATIONS, AdaptiveCfg(enabled=True, decay=0.5))
    s.record(np.array([1, 0]), np.array([1.49, 0.2]), np.array([0]), np.array([1.7]))
    np.testing.assert_allclose(s.failures, [1, 0, 0, 1])
    np.testing.assert_allclose(s.visits, [0, 1, 0, 0])
    s.record(np.array([], int), np.array([]), np.array([], int), np.array([]))
    np.testing.assert_allclose(s.failures, [0.5, 0, 0, 0.5])


def test_samples_follow_the_probabilities():
    s = _seen(AdaptiveCfg(enabled=True, uniform_mix=0.3, kernel_bins=2, lam=0.5, prior=0.0))
    clip, t = s.sample(np.random.default_rng(0), 40_000)
    assert (t >= 0).all() and (t < DURATIONS[clip]).all()
    freq = np.bincount(s.bin_index(clip, t), minlength=4) / len(clip)
    np.testing.assert_allclose(freq, s.probabilities(), atol=0.01)


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="AdaptiveCfg"):
        AdaptiveCfg(bin_s=0.0)


def test_wrapper_fills_open_starts_and_keeps_given_ones():
    env = make_g1track_vector(4, motions="builtin", adaptive__enabled=True)
    wrapper = env
    while not isinstance(wrapper, VectorAdaptiveStart):
        wrapper = wrapper.env
    env.reset(seed=0)
    assert wrapper.sampler.visits.sum() == pytest.approx(4.0)  # four starts counted
    # rewind's explicit start for env 1 passes through; env 3's open start (-1) is sampled
    mask = np.array([False, True, False, True])
    _, info = wrapper.reset(options={"reset_mask": mask, "clip": np.array([-1, 2, -1, -1]), "time": np.array([-1, 0.5, -1, -1])})
    assert info["clip_index"][1] == 2 and info["clip_time"][1] == pytest.approx(0.5, abs=0.02)
    assert info["clip_index"][3] >= 0
    rng = np.random.default_rng(0)
    failed = 0
    for _ in range(60):
        _, _, te, tr, _ = env.step(rng.normal(0, 2.0, (4, 29)).astype(np.float32))
        failed += int((te & ~tr).sum())
        if (te | tr).any():
            env.reset(options={"reset_mask": te | tr})
    assert failed > 0 and wrapper.sampler.failures.sum() > 0


def test_disabled_by_default():
    env = make_g1track_vector(2, motions="builtin")
    w = env
    while hasattr(w, "env"):
        assert not isinstance(w, VectorAdaptiveStart)
        w = w.env
