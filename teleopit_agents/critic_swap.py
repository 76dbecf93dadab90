"""Resuming with a new critic: keep the actor (weights, its Adam moments), replace the critic, warm the new one up.

The critic is used only in training (the deployed policy is the actor), so a campaign may change the critic's
network without starting over: ``teleopit train --resume CK --new-critic network.critic_history=False``. Only
the fields in :data:`CRITIC_FIELDS` may change; the actor's network, the observation layout and the robot stay
locked (:mod:`teleopit_agents.resume`). The new critic starts from a fresh initialisation with the saved
critic's observation normaliser (same critic observation, so its statistics carry over exactly); for its first
``warmup_iterations`` iterations only the value loss is trained, at ``warmup_lr``, and the actor is not
stepped (its parameters get no gradient, so Adam skips them), so the policy does not follow the advantages of
an untrained value function. Then training goes on at the checkpoint's KL-adapted learning rate.

A checkpoint written during the warm-up holds the new critic; resuming from it does not repeat the warm-up.
"""

from __future__ import annotations

from dataclasses import dataclass

from teleopit_agents.checkpoint import restore_rng

#: The network fields a ``--new-critic`` resume may change (``conv_channels`` is shared with the actor).
CRITIC_FIELDS = ("network.critic_history", "network.critic_hidden")
#: The critic state kept across the swap: the running normaliser of its current observation.
KEPT_CRITIC_PREFIX = "body.obs_norm."


@dataclass(frozen=True)
class CriticSwap:
    """How a resume replaces the critic (``teleopit train --new-critic``)."""

    warmup_iterations: int = 50
    warmup_lr: float = 1e-3

    def __post_init__(self) -> None:
        if self.warmup_iterations < 0 or not self.warmup_lr > 0:
            raise ValueError(f"CriticSwap: warmup_iterations >= 0 and warmup_lr > 0; got {self}")

    def warming_up(self, iterations_done: int) -> bool:
        """Whether the iteration after ``iterations_done`` iterations of this run is a warm-up one."""
        return iterations_done < self.warmup_iterations


def restore_actor_only(ck: dict, actor, critic, optim, env) -> tuple[float, int, int, float]:
    """Like :func:`~teleopit_agents.checkpoint.restore_checkpoint`, but the critic stays new.

    ``optim`` must be built over ``list(actor.parameters()) + list(critic.parameters())`` (the training loop's
    order; the saved optimiser was built the same way): the actor's Adam moments are restored, the critic's start
    empty. The critic keeps the saved critic's observation normaliser.

    Returns:
        ``(lr, env_steps, iteration, wall_s)`` to continue from.
    """
    actor.load_state_dict(ck["actor"])
    kept = {k: v for k, v in ck["critic"].items() if k.startswith(KEPT_CRITIC_PREFIX)}
    state = critic.state_dict()
    for k, v in kept.items():
        if k in state and state[k].shape == v.shape:
            state[k] = v
    critic.load_state_dict(state)
    n_actor = len(list(actor.parameters()))
    saved = ck.get("optim")
    if saved is not None:
        own = optim.state_dict()
        own["state"] = {i: s for i, s in saved["state"].items() if int(i) < n_actor}
        optim.load_state_dict(own)
    restore_rng(ck, env)
    return ck["lr"], ck["env_steps"], ck["iteration"], ck.get("wall_s", 0.0)
