"""The paper's temporal-CNN actor-critic networks (torch).

Each of actor and critic is: a running (empirical) normaliser of the current observation; the 10-frame
history normalised per feature, then three Conv1d layers (kernel 3, ELU) and global average pooling; the
latent concatenated with the normalised current observation, then an MLP with ELU. The actor's Gaussian
has a state-independent standard deviation (a learned log-std vector).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


class RunningNorm(nn.Module):
    """Empirical mean / variance normaliser over the last dimension, updated from batches (Chan et al.).

    ``forward`` returns (x - mean) / sqrt(var + eps); ``update`` folds in a batch (any leading shape).
    """

    def __init__(self, dim: int, eps: float = 1e-8, clip: float = 10.0):
        super().__init__()
        self.eps, self.clip = eps, clip
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        x = x.reshape(-1, x.shape[-1]).to(self.mean.dtype)
        n = x.shape[0]
        if n == 0:
            return
        batch_mean = x.mean(0)
        batch_var = x.var(0, unbiased=False)
        total = self.count + n
        delta = batch_mean - self.mean
        new_mean = self.mean + delta * (n / total).to(self.mean.dtype)
        m_a = self.var * self.count.to(self.var.dtype)
        m_b = batch_var * n
        m2 = m_a + m_b + delta.pow(2) * (self.count * n / total).to(self.var.dtype)
        self.mean.copy_(new_mean)
        self.var.copy_(m2 / total.to(self.var.dtype))
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # (x - mean) / sqrt(var + eps) as one fused multiply-add over x (the histories are the learner's largest
        # tensors: a subtract and a divide over them cost more than the first Conv1d layer's bias and activation).
        scale = torch.rsqrt(self.var + self.eps)
        y = torch.addcmul(-self.mean * scale, x, scale)
        return y.clamp(-self.clip, self.clip) if self.clip else y


class HistoryEncoder(nn.Module):
    """(B, L, D) history -> three Conv1d(kernel 3, ELU) over time -> global average pool -> (B, C_last)."""

    def __init__(self, in_dim: int, channels: Sequence[int] = (64, 32, 16), kernel: int = 3):
        super().__init__()
        layers: list[nn.Module] = []
        c = in_dim
        for out in channels:
            layers += [nn.Conv1d(c, out, kernel), nn.ELU()]
            c = out
        self.net = nn.Sequential(*layers)
        self.out_dim = c

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        lead = history.shape[:-2]
        # (B, D, L), made contiguous once here (else the convolution copies it in the forward and again in the backward).
        h = history.reshape(-1, history.shape[-2], history.shape[-1]).transpose(1, 2).contiguous()
        z = self.net(h).mean(dim=-1)
        return z.reshape(*lead, self.out_dim)


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), nn.ELU()]
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


class TemporalMLP(nn.Module):
    """normalise(obs) ++ encoder(normalise(history)) -> MLP. ``use_history=False`` drops the encoder."""

    def __init__(self, obs_dim: int, out_dim: int, hidden: Sequence[int], channels: Sequence[int], use_history: bool = True):
        super().__init__()
        self.use_history = use_history
        self.obs_norm = RunningNorm(obs_dim)
        if use_history:
            self.hist_norm = RunningNorm(obs_dim)
            self.encoder = HistoryEncoder(obs_dim, channels)
            latent = self.encoder.out_dim
        else:
            latent = 0
        self.head = mlp(obs_dim + latent, hidden, out_dim)

    def update_normalizers(self, obs: torch.Tensor, history: torch.Tensor | None) -> None:
        self.obs_norm.update(obs)
        if self.use_history and history is not None:
            self.hist_norm.update(history)

    def forward(self, obs: torch.Tensor, history: torch.Tensor | None = None) -> torch.Tensor:
        x = self.obs_norm(obs)
        if self.use_history:
            x = torch.cat([x, self.encoder(self.hist_norm(history))], dim=-1)
        return self.head(x)


class GaussianActor(nn.Module):
    """Mean from a :class:`TemporalMLP`; state-independent std = exp(log_std), initialised to ``init_std``."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int],
        channels: Sequence[int],
        use_history: bool = True,
        init_std: float = 1.0,
    ):
        super().__init__()
        self.body = TemporalMLP(obs_dim, act_dim, hidden, channels, use_history)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(torch.log(torch.tensor(init_std)))))

    def forward(self, obs: torch.Tensor, history: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        loc = self.body(obs, history)
        scale = self.log_std.exp().expand_as(loc)
        return loc, scale


class Critic(nn.Module):
    """State value from the privileged critic observation and its history."""

    def __init__(self, obs_dim: int, hidden: Sequence[int], channels: Sequence[int], use_history: bool = True):
        super().__init__()
        self.body = TemporalMLP(obs_dim, 1, hidden, channels, use_history)

    def forward(self, obs: torch.Tensor, history: torch.Tensor | None = None) -> torch.Tensor:
        return self.body(obs, history)
