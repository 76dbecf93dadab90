"""The TorchRL PPO recipe for ``Teleopit/G1Track-v0``, to be read top to bottom.

make env -> make models -> collector -> loss and advantage -> loop (normalisers, GAE, epochs of
mini-batches with the rsl_rl adaptive learning rate, :mod:`.ppo_update`). Around it, in their own modules:
the env (:mod:`.env_factory`), checkpoints (:mod:`.checkpoint`), the logs and learning curve (:mod:`.train_log`),
episode statistics (:mod:`.episode_stats`) and stopping on a signal (:mod:`.signals`).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives.value import GAE

from teleopit_agents.checkpoint import cfg_from_dict, g1_xml_sha256, load_checkpoint, restore_checkpoint, save_checkpoint
from teleopit_agents.config import TrainCfg
from teleopit_agents.critic_swap import CRITIC_FIELDS, CriticSwap, restore_actor_only
from teleopit_agents.env_factory import make_env, make_vector_env
from teleopit_agents.episode_stats import EpisodeStats
from teleopit_agents.mirror_batch import mirrored_twin
from teleopit_agents.models import Critic, GaussianActor
from teleopit_agents.ppo_update import LastOutput, make_loss, run_epochs
from teleopit_agents.ray_collect import make_ray_collector
from teleopit_agents.resume import check_resume, log_changes
from teleopit_agents.signals import StopRequest
from teleopit_agents.train_log import TrainingLog, plot_learning_curve
from teleopit_envs.tracking.observations import CRITIC_DIM, POLICY_DIM

# Re-exported: tests, benchmarks and the burst script import these from here.
__all__ = ["cfg_from_dict", "load_checkpoint", "make_env", "make_vector_env", "save_checkpoint", "train"]


# ----------------------------------------------------------------------------- models
def make_models(cfg: TrainCfg, act_dim: int = 29) -> tuple[GaussianActor, Critic]:
    net = cfg.network
    actor = GaussianActor(POLICY_DIM, act_dim, net.actor_hidden, net.conv_channels, cfg.use_history, net.init_std)
    critic = Critic(CRITIC_DIM, net.critic_hidden, net.conv_channels, cfg.use_history and net.critic_history)
    return actor, critic


def policy_keys(cfg: TrainCfg) -> tuple[list[str], list[str]]:
    """The observation keys the actor and the critic read."""
    if not cfg.use_history:
        return ["policy"], ["critic"]
    return ["policy", "policy_history"], ["critic", "critic_history"] if cfg.network.critic_history else ["critic"]


def wrap_models(cfg: TrainCfg, actor: GaussianActor, critic: Critic):
    actor_keys, critic_keys = policy_keys(cfg)
    td_actor = TensorDictModule(actor, in_keys=actor_keys, out_keys=["loc", "scale"])
    policy = ProbabilisticActor(td_actor, in_keys=["loc", "scale"], distribution_class=IndependentNormal, return_log_prob=True)
    value = ValueOperator(critic, in_keys=critic_keys)
    return policy, value


# ----------------------------------------------------------------------------- normalisers and values
def update_normalizers(cfg: TrainCfg, actor: GaussianActor, critic: Critic, batch) -> None:
    hist = (lambda k: batch.get(k)) if cfg.use_history else (lambda k: None)
    actor.body.update_normalizers(batch.get("policy"), hist("policy_history"))
    critic.body.update_normalizers(batch.get("critic"), hist("critic_history") if cfg.network.critic_history else None)


@torch.no_grad()
def compute_values(cfg: TrainCfg, critic: Critic, batch, chunk: int = 8192) -> None:
    """Write ``state_value`` and ``("next", "state_value")`` on a (N, T) batch.

    The critic runs once over the batch's observations. ``next`` observations equal the following step's
    observations except after the last step and after a ``done`` step (where the env was reset in between), so
    the critic runs on ``next`` only there; elsewhere the next value is the following step's value.
    """
    keys = policy_keys(cfg)[1]

    def values(td) -> torch.Tensor:
        flat = td.reshape(-1)
        return torch.cat([critic(*[flat[i : i + chunk].get(k) for k in keys]) for i in range(0, flat.shape[0], chunk)])

    n, t = batch.shape
    value = values(batch).reshape(n, t, 1)
    batch.set("state_value", value)
    next_value = torch.empty_like(value)
    next_value[:, :-1] = value[:, 1:]
    need = batch.get(("next", "done")).reshape(n, t).clone()
    need[:, -1] = True
    idx = need.nonzero(as_tuple=True)
    next_value[idx] = values(batch.get("next").select(*keys)[idx])
    batch.set(("next", "state_value"), next_value)


def warm_up_normalizers(cfg: TrainCfg, env, actor: GaussianActor, critic: Critic, steps: int = 24) -> None:
    """Fit the observation normalisers on a short rollout of the initial policy before the first update
    (rsl_rl normalises from the first step; an identity normaliser would make the first update huge)."""
    td = env.reset()
    keys = policy_keys(cfg)[0]
    with torch.no_grad():
        for _ in range(steps):
            update_normalizers(cfg, actor, critic, td)
            loc, scale = actor(*[td.get(k) for k in keys])
            td.set("action", (loc + scale * torch.randn_like(loc)).clamp(-cfg.ppo.clip * 50, cfg.ppo.clip * 50))
            td = env.step(td).get("next")
            done = td.get("done").reshape(-1)
            if done.any():
                td.set("_reset", td.get("done"))
                td = env.reset(td)


# ----------------------------------------------------------------------------- the loop
def train(
    cfg: TrainCfg,
    resume: Path | None = None,
    max_iterations: int | None = None,
    progress: bool = True,
    max_wall_s: float | None = None,
    new_critic: CriticSwap | None = None,
) -> dict:
    """Train; returns the last iteration's log row. Checkpoints go to ``cfg.log_dir/checkpoint.pt``.

    ``max_wall_s``: stop at the last iteration boundary that the mean iteration time so far says ends before
    this many seconds of this call (a GPU burst on a lent machine must end with its checkpoint in hand).
    A resume refuses a change of network, observation layout or robot model (:mod:`teleopit_agents.resume`)
    and logs every other change to ``resume_log.csv``. ``new_critic`` (with ``resume``): keep the actor, replace
    the critic (whose network fields may then change) and warm it up first (:mod:`teleopit_agents.critic_swap`).
    """
    t_call = time.perf_counter()
    ck = load_checkpoint(Path(resume)) if resume is not None and Path(resume).exists() else None
    if new_critic is not None and ck is None:
        raise ValueError(f"new_critic needs a checkpoint to resume from; {resume} does not exist")
    swap_fields = CRITIC_FIELDS if new_critic is not None else ()
    changes = check_resume(ck, cfg, g1_xml_sha256(), str(resume), swap_fields) if ck is not None else []
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)
    log_dir = Path(cfg.log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    env = make_env(cfg)
    env.set_seed(cfg.seed)
    actor, critic = make_models(cfg)
    actor, critic = actor.to(cfg.device), critic.to(cfg.device)
    policy, value = wrap_models(cfg, actor, critic)
    loss_module = make_loss(cfg, policy, value)
    # Values are computed by ``compute_values`` (one batched pass); GAE then only does the recursion.
    gae = GAE(gamma=cfg.ppo.gamma, lmbda=cfg.ppo.gae_lambda, value_network=None, average_gae=False)
    params = list(actor.parameters()) + list(critic.parameters())
    optim = torch.optim.Adam(params, lr=cfg.ppo.lr)
    lr, step, iteration, wall0 = cfg.ppo.lr, 0, 0, 0.0
    if ck is not None:
        restore = restore_checkpoint if new_critic is None else restore_actor_only
        lr, step, iteration, wall0 = restore(ck, actor, critic, optim, env)
        if new_critic is not None:
            swap = f"warm-up {new_critic.warmup_iterations} iterations at lr {new_critic.warmup_lr:g}"
            changes = [*changes, ("(new critic)", "", swap)]
        log_changes(log_dir, changes, step, iteration, str(resume))
    else:
        warm_up_normalizers(cfg, env, actor, critic)
    (log_dir / "config.json").write_text(json.dumps(dataclasses.asdict(cfg), indent=2, default=str))

    n = cfg.num_envs
    frames_per_batch = n * cfg.ppo.steps_per_env
    remaining = max(cfg.total_env_steps - step, frames_per_batch)
    if cfg.collector == "ray":
        collector = make_ray_collector(cfg, policy, frames_per_batch=frames_per_batch, total_frames=remaining)
    else:
        collector = Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=remaining)
    stats = EpisodeStats(n)
    actor_out = LastOutput(actor)
    tk = loss_module.tensor_keys
    # Mini-batches carry only what the loss and the KL read (not the ``next`` observations).
    mb_keys = [*policy_keys(cfg)[0], *policy_keys(cfg)[1], tk.action, tk.sample_log_prob, tk.advantage]
    mb_keys += [tk.value_target, tk.value, "loc", "scale"]
    log = TrainingLog(log_dir, cfg.total_env_steps, step, progress)
    row: dict = {}
    ckpt = log_dir / "checkpoint.pt"
    stop = StopRequest().install()
    t_start = time.perf_counter()
    it0 = iteration
    wall = lambda: wall0 + time.perf_counter() - t_start
    t_collect0 = time.perf_counter()
    try:
        for batch in collector:
            t_collect = time.perf_counter() - t_collect0
            t0 = time.perf_counter()
            batch = batch.reshape(n, cfg.ppo.steps_per_env) if batch.ndim == 1 else batch
            stats.add(batch)
            with torch.no_grad():
                compute_values(cfg, critic, batch)
                gae(batch)
            flat = batch.select(*mb_keys).reshape(-1)
            if cfg.ppo.mirror:
                flat = torch.cat([flat, mirrored_twin(flat, actor, critic, *policy_keys(cfg), tk)])
            warming = new_critic is not None and new_critic.warming_up(iteration - it0)
            if warming:
                _, kls, losses = run_epochs(cfg, flat, loss_module, actor_out, optim, params, new_critic.warmup_lr, True)
            else:
                lr, kls, losses = run_epochs(cfg, flat, loss_module, actor_out, optim, params, lr)
            # Normalisers learn from this batch only after the update, so that the policy being updated is the one
            # that collected the batch (updating them first shifts every action distribution and the KL-adaptive
            # learning rate collapses to its floor at once).
            update_normalizers(cfg, actor, critic, batch)
            collector.update_policy_weights_()
            t_update = time.perf_counter() - t0
            step += frames_per_batch
            iteration += 1
            lo = np.mean(losses, axis=0)
            row = {
                "iteration": iteration,
                "env_steps": step,
                "steps_per_s": frames_per_batch / (t_collect + t_update),
                "collect_share": t_collect / (t_collect + t_update),
                "reward_per_step": float(batch.get(("next", "reward")).mean()),
                "lr": new_critic.warmup_lr if warming else lr,
                "kl": float(np.mean(kls)),
                "loss_policy": float(lo[0]),
                "loss_value": float(lo[1]),
                "loss_entropy": float(lo[2]),
                "action_std": float(actor.log_std.detach().exp().mean()),
                "wall_s": wall(),
            }
            row.update(stats.pop())
            log.write(row, step, frames_per_batch)
            if iteration % cfg.checkpoint_every == 0:
                save_checkpoint(ckpt, cfg, actor, critic, optim, step, iteration, lr, env, wall())
            elapsed = time.perf_counter() - t_call
            per_iteration = (time.perf_counter() - t_start) / max(iteration - it0, 1)
            out_of_time = max_wall_s is not None and elapsed + per_iteration > max_wall_s
            finished = (max_iterations is not None and iteration >= max_iterations) or step >= cfg.total_env_steps
            if finished or stop.requested or out_of_time:
                break
            t_collect0 = time.perf_counter()
    except KeyboardInterrupt:
        print("\ninterrupted: saving checkpoint")
    finally:
        stop.uninstall()
        save_checkpoint(ckpt, cfg, actor, critic, optim, step, iteration, lr, env, wall())
        log.close()
        collector.shutdown()
        plot_learning_curve(log.csv_path, log_dir / "learning_curve.png")
    return row
