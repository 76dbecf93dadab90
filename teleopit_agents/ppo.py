"""The TorchRL PPO recipe for ``Teleopit/G1Track-v0``, to be read top to bottom.

make env -> make models -> collector -> loss and advantage -> loop (normalisers, GAE, epochs of
mini-batches with the rsl_rl adaptive learning rate) -> checkpoints, logs, learning curve.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from teleopit_agents.config import TrainCfg
from teleopit_agents.mirror_batch import mirrored_twin
from teleopit_agents.models import Critic, GaussianActor
from teleopit_agents.resume import check_resume, log_changes, observation_layout
from teleopit_agents.torchrl_env import BatchedTrackingEnv
from teleopit_envs.tracking.observations import CRITIC_DIM, POLICY_DIM


# ----------------------------------------------------------------------------- env
def make_vector_env(cfg: TrainCfg, num_envs: int | None = None):
    import gymnasium as gym

    import teleopit_envs  # noqa: F401

    overrides = dict(cfg.env_overrides)
    if cfg.reward_clip_min is not None:
        overrides.setdefault("rewards__clip_min", cfg.reward_clip_min)
    return gym.make_vec(
        cfg.env_id,
        num_envs=num_envs or cfg.num_envs,
        vectorization_mode="vector_entry_point",
        motions=cfg.motions,
        split=cfg.split,
        nthread=cfg.env_threads,
        **overrides,
    )


def make_env(cfg: TrainCfg) -> BatchedTrackingEnv:
    return BatchedTrackingEnv(make_vector_env(cfg), device=cfg.device)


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


# ----------------------------------------------------------------------------- PPO pieces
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


class LastOutput:
    """Keeps a module's most recent output (a forward hook)."""

    def __init__(self, module: torch.nn.Module):
        self.last = None
        module.register_forward_hook(self._keep)

    def _keep(self, module, inputs, output) -> None:
        self.last = output


# ----------------------------------------------------------------------------- episode statistics
class EpisodeStats:
    """Running per-env returns; finished episodes' return, length and whether they reached the time limit."""

    def __init__(self, n: int):
        self.ret = np.zeros(n)
        self.finished: list[tuple[float, int, bool]] = []

    def add(self, batch) -> None:
        rew = batch.get(("next", "reward")).squeeze(-1).cpu().numpy()  # (N, T)
        done = batch.get(("next", "done")).squeeze(-1).cpu().numpy()
        trunc = batch.get(("next", "truncated")).squeeze(-1).cpu().numpy()
        steps = batch.get(("next", "episode_step")).squeeze(-1).cpu().numpy()
        for t in range(rew.shape[1]):
            self.ret += rew[:, t]
            for i in np.nonzero(done[:, t])[0]:
                self.finished.append((float(self.ret[i]), int(steps[i, t]), bool(trunc[i, t])))
                self.ret[i] = 0.0

    def pop(self) -> dict[str, float]:
        if not self.finished:
            return {}
        r, length, timeout = zip(*self.finished)
        self.finished = []
        return {
            "episode_return": float(np.mean(r)),
            "episode_length": float(np.mean(length)),
            "timeout_share": float(np.mean(timeout)),
            "episodes": len(r),
        }


# ----------------------------------------------------------------------------- checkpoints
def save_checkpoint(
    path: Path, cfg: TrainCfg, actor, critic, optim, step: int, iteration: int, lr: float, env=None, wall_s: float = 0.0
) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {
        "cfg": dataclasses.asdict(cfg),
        "actor": actor.state_dict(),
        "critic": critic.state_dict(),
        "optim": optim.state_dict(),
        "env_steps": step,
        "iteration": iteration,
        "lr": lr,
        "wall_s": wall_s,
        "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state()},
        "g1_xml_sha256": _xml_sha256(),
        "obs_layout": observation_layout(cfg.env_id),
    }
    core = getattr(env.vec.unwrapped, "core", None) if env is not None else None
    if core is not None:
        state["rng"]["env"] = [r.bit_generator.state for r in core.rngs]
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def _xml_sha256() -> str | None:
    from teleopit_envs.robots.g1_model import xml_sha256

    try:
        return xml_sha256()
    except Exception:  # noqa: BLE001 - any failure to reach the model file (missing, download refused): nothing to record
        return None


def load_checkpoint(path: Path) -> dict:
    """A training checkpoint, weights-only: a file that holds any other pickled object is refused, naming it."""
    from teleopit_agents.safe_load import load_checkpoint as safe

    return safe(path)


def cfg_from_dict(d: dict) -> TrainCfg:
    from teleopit_agents.config import NetworkCfg, PPOCfg

    d = dict(d)
    d["network"] = NetworkCfg(**{k: tuple(v) if isinstance(v, list) else v for k, v in d["network"].items()})
    d["ppo"] = PPOCfg(**d["ppo"])
    d["env_overrides"] = tuple(tuple(x) for x in d.get("env_overrides", ()))
    return TrainCfg(**d)


# ----------------------------------------------------------------------------- the loop
def train(
    cfg: TrainCfg,
    resume: Path | None = None,
    max_iterations: int | None = None,
    progress: bool = True,
    max_wall_s: float | None = None,
) -> dict:
    """Train; returns the last iteration's log row. Checkpoints go to ``cfg.log_dir/checkpoint.pt``.

    ``max_wall_s``: stop at the last iteration boundary that the mean iteration time so far says ends before
    this many seconds of this call (a GPU burst on a lent machine must end with its checkpoint in hand).
    A resume refuses a change of network, observation layout or robot model (:mod:`teleopit_agents.resume`)
    and logs every other change to ``resume_log.csv``.
    """
    t_call = time.perf_counter()
    ck = load_checkpoint(Path(resume)) if resume is not None and Path(resume).exists() else None
    changes = check_resume(ck, cfg, _xml_sha256(), str(resume)) if ck is not None else []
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
        actor.load_state_dict(ck["actor"])
        critic.load_state_dict(ck["critic"])
        if ck.get("optim") is not None:  # a slim checkpoint (shipped in assets/) has no optimiser state
            optim.load_state_dict(ck["optim"])
        lr, step, iteration, wall0 = ck["lr"], ck["env_steps"], ck["iteration"], ck.get("wall_s", 0.0)
        torch.set_rng_state(ck["rng"]["torch"])
        np.random.set_state(ck["rng"]["numpy"])
        core = getattr(env.vec.unwrapped, "core", None)
        for r, s in zip(core.rngs if core is not None else [], ck["rng"].get("env", [])):
            r.bit_generator.state = s
        log_changes(log_dir, changes, step, iteration, str(resume))
    else:
        warm_up_normalizers(cfg, env, actor, critic)
    (log_dir / "config.json").write_text(json.dumps(dataclasses.asdict(cfg), indent=2, default=str))

    n = cfg.num_envs
    frames_per_batch = n * cfg.ppo.steps_per_env
    remaining = max(cfg.total_env_steps - step, frames_per_batch)
    if cfg.collector == "ray":
        from teleopit_agents.ray_collect import make_ray_collector

        collector = make_ray_collector(cfg, policy, frames_per_batch=frames_per_batch, total_frames=remaining)
    else:
        collector = Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=remaining)
    stats = EpisodeStats(n)
    actor_out = LastOutput(actor)
    tk = loss_module.tensor_keys
    mb_keys = [
        *policy_keys(cfg)[0],
        *policy_keys(cfg)[1],
        tk.action,
        tk.sample_log_prob,
        tk.advantage,
        tk.value_target,
        tk.value,
        "loc",
        "scale",
    ]
    writer = _tensorboard(log_dir)
    csv_path = log_dir / "progress.csv"
    csv_file = open(csv_path, "a", newline="")  # noqa: SIM115 - open for the whole run, closed in the finally below
    csv_writer = None
    bar = _progress(cfg.total_env_steps, step, progress)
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
            # Mini-batches carry only what the loss and the KL read (not the ``next`` observations).
            flat = batch.select(*mb_keys).reshape(-1)
            if cfg.ppo.mirror:
                flat = torch.cat([flat, mirrored_twin(flat, actor, critic, *policy_keys(cfg), tk)])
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
                    lr = adapt_lr(lr, kl, cfg.ppo.desired_kl, cfg.ppo.lr_min, cfg.ppo.lr_max)
                    for g in optim.param_groups:
                        g["lr"] = lr
                    loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                    optim.zero_grad()
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(params, cfg.ppo.max_grad_norm)
                    optim.step()
                    kls.append(kl)
                    losses.append([out[k].detach().item() for k in ("loss_objective", "loss_critic", "loss_entropy")])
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
                "lr": lr,
                "kl": float(np.mean(kls)),
                "loss_policy": float(lo[0]),
                "loss_value": float(lo[1]),
                "loss_entropy": float(lo[2]),
                "action_std": float(actor.log_std.detach().exp().mean()),
                "wall_s": wall(),
            }
            row.update(stats.pop())
            if csv_writer is None:
                fields = [
                    "iteration",
                    "env_steps",
                    "steps_per_s",
                    "collect_share",
                    "reward_per_step",
                    "episode_return",
                    "episode_length",
                    "timeout_share",
                    "episodes",
                    "lr",
                    "kl",
                    "loss_policy",
                    "loss_value",
                    "loss_entropy",
                    "action_std",
                    "wall_s",
                ]
                csv_writer = csv.DictWriter(csv_file, fieldnames=fields, extrasaction="ignore")
                if csv_path.stat().st_size == 0:
                    csv_writer.writeheader()
            csv_writer.writerow(row)
            csv_file.flush()
            if writer is not None:
                for k, v in row.items():
                    if isinstance(v, (int, float)) and k != "iteration":
                        writer.add_scalar(k, v, step)
            if bar is not None:
                bar.update(frames_per_batch)
                bar.set_postfix(
                    {
                        "sps": f"{row['steps_per_s']:.0f}",
                        "ret": f"{row.get('episode_return', math.nan):.2f}",
                        "len": f"{row.get('episode_length', math.nan):.0f}",
                        "timeout": f"{row.get('timeout_share', math.nan):.2f}",
                    }
                )
            if iteration % cfg.checkpoint_every == 0:
                save_checkpoint(ckpt, cfg, actor, critic, optim, step, iteration, lr, env, wall())
            elapsed = time.perf_counter() - t_call
            out_of_time = (
                max_wall_s is not None and elapsed + (time.perf_counter() - t_start) / max(iteration - it0, 1) > max_wall_s
            )
            if (
                (max_iterations is not None and iteration >= max_iterations)
                or step >= cfg.total_env_steps
                or stop.requested
                or out_of_time
            ):
                break
            t_collect0 = time.perf_counter()
    except KeyboardInterrupt:
        print("\ninterrupted: saving checkpoint")
    finally:
        stop.uninstall()
        save_checkpoint(ckpt, cfg, actor, critic, optim, step, iteration, lr, env, wall())
        csv_file.close()
        if writer is not None:
            writer.close()
        if bar is not None:
            bar.close()
        collector.shutdown()
        plot_learning_curve(csv_path, log_dir / "learning_curve.png")
    return row


class StopRequest:
    """SIGTERM / SIGINT (Ctrl-C) end training at the next iteration boundary: checkpoint, then exit.

    The first signal only sets ``requested``, so the checkpoint holds a whole iteration (raising inside the
    update left the parameters half-stepped, and TorchRL's loss turned the interrupt into an unrelated
    ``RuntimeError`` on its way out); a second signal stops at once (``KeyboardInterrupt``).
    """

    def __init__(self) -> None:
        self.requested = False
        self._previous: dict = {}

    def handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt(f"signal {signum} (second)")
        self.requested = True
        print(f"\nsignal {signum}: stopping after this iteration (again to stop now)", flush=True)

    def install(self) -> StopRequest:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._previous[sig] = signal.signal(sig, self.handle)
        return self

    def uninstall(self) -> None:
        """Put back the handlers that were there before (training inside a larger program)."""
        import signal

        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


def _tensorboard(log_dir: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard missing: CSV only
        return None
    return SummaryWriter(str(log_dir / "tb"))


def _progress(total: int, initial: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="step", unit_scale=True, dynamic_ncols=True)


def plot_learning_curve(csv_path: Path, out: Path) -> Path | None:
    """Episode return, length and timeout share against env-steps."""
    if not csv_path.exists():
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path) as f:
        rows = [r for r in csv.DictReader(f) if r.get("env_steps")]
    if not rows:
        return None
    x = np.array([float(r["env_steps"]) for r in rows])
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.5))
    for ax, key in zip(axes, ("episode_return", "episode_length", "timeout_share")):
        y = np.array([float(r[key]) if r.get(key) not in (None, "") else np.nan for r in rows])
        ax.plot(x, y)
        ax.set_xlabel("env-steps")
        ax.set_title(key)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
