"""One PPO update: the clipped loss, and epochs of mini-batches with rsl_rl's KL-adaptive learning rate."""

from __future__ import annotations

import torch
from torchrl.objectives import ClipPPOLoss

from teleopit_agents.config import TrainCfg


def make_loss(cfg: TrainCfg, policy, value) -> ClipPPOLoss:
    p = cfg.ppo
    # TorchRL's defaults differ from the paper (critic coefficient, smooth-L1): set everything explicitly.
    return ClipPPOLoss(
        policy,
        value,
        clip_epsilon=p.clip,
        entropy_bonus=True,
        entropy_coeff=p.entropy_coef,
        critic_coeff=p.value_coef,
        loss_critic_type="l2",
        normalize_advantage=True,
        clip_value=p.clip,
    )


def gaussian_kl(loc_old: torch.Tensor, scale_old: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of KL(old || new) for diagonal Gaussians."""
    kl = torch.log(scale / scale_old) + (scale_old.pow(2) + (loc_old - loc).pow(2)) / (2.0 * scale.pow(2)) - 0.5
    return kl.sum(-1).mean()


def adapt_lr(lr: float, kl: float, desired: float, lo: float, hi: float) -> float:
    """rsl_rl's rule: / 1.5 when KL > 2 x target, x 1.5 when KL < target / 2, clamped to [lo, hi]."""
    if kl > 2.0 * desired:
        lr = lr / 1.5
    elif 0.0 < kl < 0.5 * desired:
        lr = lr * 1.5
    return float(min(max(lr, lo), hi))


class LastOutput:
    """Keeps a module's most recent output (a forward hook)."""

    def __init__(self, module: torch.nn.Module):
        self.last = None
        module.register_forward_hook(self._keep)

    def _keep(self, module, inputs, output) -> None:
        self.last = output


def run_epochs(cfg: TrainCfg, flat, loss_module, actor_out: LastOutput, optim, params, lr: float, critic_only: bool = False):
    """``cfg.ppo.epochs`` epochs of mini-batches over ``flat``; returns ``(lr, kls, losses)``.

    ``critic_only``: train the value loss alone at the fixed ``lr`` (a new critic's warm-up,
    :mod:`teleopit_agents.critic_swap`): the actor's parameters get no gradient, so Adam leaves them as they are.
    """
    mb_size = flat.shape[0] // cfg.ppo.minibatches
    kls, losses = [], []
    for _ in range(cfg.ppo.epochs):
        perm = torch.randperm(flat.shape[0], device=flat.device)
        for k in range(cfg.ppo.minibatches):
            mb = flat[perm[k * mb_size : (k + 1) * mb_size]]
            out = loss_module(mb)
            # rsl_rl's order: the KL of this forward pass (the parameters before this step) against the
            # collecting policy sets the learning rate of this step. The loss's own forward gives it.
            loc, scale = actor_out.last
            kl = float(gaussian_kl(mb.get("loc"), mb.get("scale"), loc.detach(), scale.detach()))
            if not critic_only:
                lr = adapt_lr(lr, kl, cfg.ppo.desired_kl, cfg.ppo.lr_min, cfg.ppo.lr_max)
            for g in optim.param_groups:
                g["lr"] = lr
            loss = out["loss_critic"] if critic_only else out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
            optim.zero_grad(set_to_none=True)  # None, not zero: Adam skips a parameter without a gradient
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, cfg.ppo.max_grad_norm)
            optim.step()
            kls.append(kl)
            losses.append([out[k].detach().item() for k in ("loss_objective", "loss_critic", "loss_entropy")])
    return lr, kls, losses
