"""Left-right mirror augmentation of a PPO batch (``ppo.mirror=True``).

The G1 and the tracking MDP are symmetric about the pelvis's sagittal plane (``teleopit_envs.tracking.mirror``:
signed permutations of every observation, history and action slot, tested against the env itself). Each
collected sample ``(o, h, a, A, R)`` gets a mirrored twin ``(M o, M h, M a, A, R)``: the advantage and the
value target carry over because the mirrored trajectory has the same rewards. What the PPO loss compares
against must come from the **collecting** policy and critic (weights and running normalisers as they were
when the batch was collected, i.e. before the first optimiser step of this update), evaluated at the mirrored
inputs, because the policy itself is not mirror-equivariant (its std is per joint, its weights are free):

* ``sample_log_prob`` = log pi_old(M a | M o, M h), and ``loc`` / ``scale`` for the adaptive-lr KL;
* ``state_value`` = V_old(M c, M hc), for the clipped value loss.

At the first mini-batch of an update, the ratio is then exactly 1 and the KL exactly 0 on mirrored samples as
on collected ones (tested).
"""

from __future__ import annotations

import torch
from torch.distributions import Independent, Normal

from teleopit_envs.tracking.mirror import (
    mirror_action,
    mirror_critic_history,
    mirror_critic_obs,
    mirror_policy_history,
    mirror_policy_obs,
)

_MIRRORS = {
    "policy": mirror_policy_obs,
    "policy_history": mirror_policy_history,
    "critic": mirror_critic_obs,
    "critic_history": mirror_critic_history,
}


@torch.no_grad()
def mirrored_twin(flat, actor, critic, actor_keys: list[str], critic_keys: list[str], tk, chunk: int = 8192):
    """The mirrored copy of a flat mini-batch source ``flat`` (a TensorDict of shape (B,)), old quantities recomputed."""
    twin = flat.clone()
    for key in {*actor_keys, *critic_keys}:
        twin.set(key, _MIRRORS[key](flat.get(key)))
    twin.set(tk.action, mirror_action(flat.get(tk.action)))
    locs, scales, values = [], [], []
    for i in range(0, twin.shape[0], chunk):
        part = twin[i : i + chunk]
        loc, scale = actor(*[part.get(k) for k in actor_keys])
        locs.append(loc)
        scales.append(scale)
        values.append(critic(*[part.get(k) for k in critic_keys]))
    loc, scale = torch.cat(locs), torch.cat(scales)
    twin.set("loc", loc)
    twin.set("scale", scale)
    log_prob = Independent(Normal(loc, scale), 1).log_prob(twin.get(tk.action))
    twin.set(tk.sample_log_prob, log_prob.reshape(flat.get(tk.sample_log_prob).shape))
    twin.set(tk.value, torch.cat(values).reshape(flat.get(tk.value).shape))
    return twin
