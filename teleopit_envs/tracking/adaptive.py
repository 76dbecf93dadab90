"""Adaptive start sampling: episodes start more often where the policy fails (after BeyondMimic's sampler).

Every clip is cut into bins of ``bin_s`` seconds. Each terminated episode (not a time limit) counts one failure in
the bin where it failed; each episode start counts one visit in the bin where it started. A bin's failure rate is
``(failures + prior * base_rate) / (visits + prior)``, smoothed backwards over ``kernel_bins`` bins as a weighted
mean (a failure at t is reached from starts a little before t: weight ``lam**k`` for the bin k after, same clip). New starts draw a bin with
probability ``(1 - uniform_mix) * rate / sum(rate) + uniform_mix * length / total length`` and a uniform time inside
it. Counts decay by ``decay`` per update so that the distribution follows the policy as it improves.

:class:`AdaptiveStartSampler` holds the state and the pure maths; :class:`VectorAdaptiveStart` is the vector wrapper
that feeds it from ``step`` infos and fills the starts the caller (the rewind wrapper above it) left open
(entries ``< 0`` in ``options["clip"]``), speaking to the env only through ``reset(options=...)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium.vector import VectorEnv, VectorWrapper


@dataclass(frozen=True)
class AdaptiveCfg:
    """Settings of :class:`AdaptiveStartSampler` (``G1TrackCfg.adaptive``; ``enabled=False``: the env's own sampling)."""

    enabled: bool = False
    bin_s: float = 1.0
    uniform_mix: float = 0.2  # share of starts drawn by length alone, so no bin starves
    kernel_bins: int = 3  # how many bins before a failure it also raises
    lam: float = 0.6  # kernel weight per bin back
    decay: float = 0.999  # per update (one vector step), on failures and visits
    prior: float = 1.0  # pseudo-counts at the base rate

    def __post_init__(self) -> None:
        if self.bin_s <= 0 or not 0.0 <= self.uniform_mix <= 1.0 or self.kernel_bins < 1 or not 0.0 < self.decay <= 1.0:
            raise ValueError(f"AdaptiveCfg: bin_s > 0, uniform_mix in [0, 1], kernel_bins >= 1, decay in (0, 1]; got {self}")


class AdaptiveStartSampler:
    """Failure-weighted (clip, time) starts over clips of the given durations (seconds)."""

    def __init__(self, durations_s: np.ndarray, cfg: AdaptiveCfg = AdaptiveCfg()):
        self.cfg = cfg
        self.durations = np.asarray(durations_s, dtype=float)
        self.nbins = np.maximum(1, np.ceil(self.durations / cfg.bin_s - 1e-9).astype(int))  # (C,)
        self.offsets = np.concatenate([[0], np.cumsum(self.nbins)[:-1]])
        total = int(self.nbins.sum())
        self.clip_of_bin = np.repeat(np.arange(len(self.durations)), self.nbins)
        self.start_of_bin = (np.arange(total) - self.offsets[self.clip_of_bin]) * cfg.bin_s
        self.len_of_bin = np.minimum(cfg.bin_s, self.durations[self.clip_of_bin] - self.start_of_bin)
        self.len_of_bin = np.maximum(self.len_of_bin, 1e-6)
        self.failures = np.zeros(total)
        self.visits = np.zeros(total)

    def bin_index(self, clip: np.ndarray, time_s: np.ndarray) -> np.ndarray:
        clip = np.asarray(clip, dtype=int)
        k = np.clip(np.floor(np.asarray(time_s, dtype=float) / self.cfg.bin_s).astype(int), 0, self.nbins[clip] - 1)
        return self.offsets[clip] + k

    def record(
        self, failed_clip: np.ndarray, failed_time: np.ndarray, started_clip: np.ndarray, started_time: np.ndarray
    ) -> None:
        """One update: decay, then count failures and starts (empty arrays allowed)."""
        self.failures *= self.cfg.decay
        self.visits *= self.cfg.decay
        if len(failed_clip):
            np.add.at(self.failures, self.bin_index(failed_clip, failed_time), 1.0)
        if len(started_clip):
            np.add.at(self.visits, self.bin_index(started_clip, started_time), 1.0)

    def probabilities(self) -> np.ndarray:
        """Start probability of every bin (sums to 1)."""
        c = self.cfg
        base = self.failures.sum() / max(self.visits.sum(), 1e-9) if self.visits.sum() > 0 else 1.0
        base = max(base, 1e-3)
        rate = (self.failures + c.prior * base) / (self.visits + c.prior)
        total, weight = rate.copy(), np.ones_like(rate)
        for k in range(1, c.kernel_bins):  # a bin also inherits the failure rate of the bins k after it, same clip
            same_clip = np.roll(self.clip_of_bin, -k) == self.clip_of_bin
            total += np.where(same_clip, c.lam**k * np.roll(rate, -k), 0.0)
            weight += np.where(same_clip, c.lam**k, 0.0)
        smooth = total / weight  # a weighted mean: a uniform rate stays uniform
        p_fail = smooth * self.len_of_bin
        p_len = self.len_of_bin
        return (1 - c.uniform_mix) * p_fail / p_fail.sum() + c.uniform_mix * p_len / p_len.sum()

    def sample(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``n`` starts: clip indices and times (s)."""
        b = rng.choice(len(self.failures), size=n, p=self.probabilities())
        return self.clip_of_bin[b], self.start_of_bin[b] + rng.uniform(0.0, 1.0, n) * self.len_of_bin[b]


class VectorAdaptiveStart(VectorWrapper):
    """Fills the starts left open (``options["clip"] < 0`` or no options) from an :class:`AdaptiveStartSampler`."""

    def __init__(self, env: VectorEnv, durations_s: np.ndarray, cfg: AdaptiveCfg):
        super().__init__(env)
        self.sampler = AdaptiveStartSampler(durations_s, cfg)
        self.rng = np.random.default_rng()

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.env.step(actions)
        failed = np.asarray(terminated, bool) & ~np.asarray(truncated, bool)
        clips, times = np.asarray(info["clip_index"]), np.asarray(info["clip_time"], dtype=float)
        self.sampler.record(clips[failed], times[failed], clips[:0], times[:0])
        return obs, reward, terminated, truncated, info

    def reset(self, *, seed=None, options=None):
        n = self.num_envs
        options = dict(options or {})
        if seed is not None:
            self.rng = np.random.default_rng([int(np.atleast_1d(seed)[0]), 2])
        mask = np.asarray(options.get("reset_mask", np.ones(n, bool)), dtype=bool)
        clip = (
            np.array(options["clip"], dtype=np.int64).reshape(-1) if options.get("clip") is not None else np.full(n, -1, np.int64)
        )
        time = np.array(options["time"], dtype=float).reshape(-1) if options.get("time") is not None else np.full(n, -1.0)
        clip, time = np.broadcast_to(clip, (n,)).copy(), np.broadcast_to(time, (n,)).copy()
        open_ = mask & (clip < 0)
        if open_.any():
            clip[open_], time[open_] = self.sampler.sample(self.rng, int(open_.sum()))
        started = mask & (clip >= 0)
        self.sampler.record(clip[:0], time[:0], clip[started], np.maximum(time[started], 0.0))
        options.update(clip=clip, time=time)
        return self.env.reset(seed=seed, options=options)
