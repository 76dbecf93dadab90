"""Train the learned retargeter (:mod:`teleopit_envs.hands.learned`) by supervised regression.

Data: synthetic human hand motion (:func:`~teleopit_envs.hands.pose_sampler.random_motion`, episodes
of ``--episode`` frames) replayed through ``Teleopit/HandRetarget-v0``; at every step the optimiser
(``SlsqpRetargeter``, the benchmark's ``ours`` settings, warm-started along the episode) solves the
env's ``keypoints`` observation, its solution becomes the env's action (``q_to_action``) and the
env is stepped with it. The pair (observation, expert action) is one sample. Training: MSE on the
action, Adam with a cosine learning rate, minibatches; 5 % of the episodes are held out for
validation. No frame of the shared real recording (the benchmark's evaluation recording) is used.

Why not PPO on the env's reward: the reward is a smooth function of ``q`` whose minimiser the optimiser
already finds per frame in about a millisecond, so regressing onto it gives the network the answer
directly; PPO would have to discover it from scalar rewards (orders of magnitude more env steps than
the minutes of CPU this is meant to take).

Example (a few minutes on one core)::

    python -m teleopit_envs.hands.learned_train --hand linkerhand_l6_right --frames 60000 --steps 20000
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

from teleopit_envs.hands.env import HandRetargetEnv
from teleopit_envs.hands.learned import HandPolicyMLP, save_policy
from teleopit_envs.hands.model import load_hand
from teleopit_envs.hands.pose_sampler import random_motion
from teleopit_envs.hands.retargeter import SlsqpRetargeter


def expert_dataset(hand: str, frames: int, episode: int, seed: int, log=print) -> dict[str, np.ndarray]:
    """``obs (N, 63)``, ``act (N, n)``, ``episode (N,)``, ``reward (N,)`` of the optimiser through the env."""
    rng = np.random.default_rng(seed)
    motion = random_motion(frames, rng)
    env = HandRetargetEnv(hand, recording=motion)
    expert = SlsqpRetargeter(env.hand)
    obs_l, act_l, ep_l, rew_l = [], [], [], []
    t0 = time.perf_counter()
    for start in range(0, frames, episode):
        obs, _ = env.reset(options={"start": start})
        expert.reset()
        for _ in range(min(episode, frames - start)):
            act = env.q_to_action(expert.retarget(obs["keypoints"]).q)
            obs_l.append(obs["keypoints"].reshape(-1))
            act_l.append(act)
            ep_l.append(start // episode)
            obs, reward, _, _, _ = env.step(act)
            rew_l.append(reward)
        if (start // episode) % 20 == 0:
            log(f"  expert: {start + episode}/{frames} frames, {time.perf_counter() - t0:.0f} s")
    return {"obs": np.array(obs_l, np.float32), "act": np.array(act_l, np.float32),
            "episode": np.array(ep_l), "reward": np.array(rew_l)}  # fmt: skip


def train(data: dict[str, np.ndarray], steps: int, hidden: tuple[int, ...], lr: float, batch: int, seed: int, log=print):
    """Fit :class:`~teleopit_envs.hands.learned.HandPolicyMLP`; returns the net and its train / val MSE."""
    torch.manual_seed(seed)
    val = data["episode"] % 20 == 19
    x, y = torch.from_numpy(data["obs"]), torch.from_numpy(data["act"])
    xt, yt, xv, yv = x[~val], y[~val], x[val], y[val]
    net = HandPolicyMLP(y.shape[1], hidden)
    net.mean.copy_(xt.mean(0))
    net.std.copy_(xt.std(0).clamp_min(1e-4))
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    gen = torch.Generator().manual_seed(seed)
    for step in range(steps):
        idx = torch.randint(len(xt), (batch,), generator=gen)
        loss = torch.mean((net(xt[idx]) - yt[idx]) ** 2)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 2000 == 0 or step == steps - 1:
            with torch.no_grad():
                v = float(torch.mean((net(xv) - yv) ** 2)) if len(xv) else float("nan")
            log(f"  step {step}: train mse {float(loss.detach()):.5f} val mse {v:.5f}")
    with torch.no_grad():
        tr = float(torch.mean((net(xt) - yt) ** 2))
        v = float(torch.mean((net(xv) - yv) ** 2)) if len(xv) else float("nan")
    return net.eval(), tr, v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m teleopit_envs.hands.learned_train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--hand", default="linkerhand_l6_right")
    p.add_argument("--frames", type=int, default=60000, help="synthetic frames solved by the optimiser")
    p.add_argument("--episode", type=int, default=300, help="frames per episode (expert warm start along it)")
    p.add_argument("--steps", type=int, default=20000, help="Adam steps")
    p.add_argument("--hidden", default="128,128", help="hidden layer sizes")
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--data", type=Path, default=None, help="cache of the expert dataset (.npz): read if present, else written")
    p.add_argument("--out", type=Path, default=None, help="policy folder (default assets/policies)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    if args.data is not None and args.data.is_file():
        data = dict(np.load(args.data))
        print(f"expert dataset from {args.data}: {len(data['obs'])} frames")
    else:
        data = expert_dataset(args.hand, args.frames, args.episode, args.seed)
        if args.data is not None:
            args.data.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(args.data, **data)
    t_data = time.perf_counter() - t0
    hidden = tuple(int(h) for h in args.hidden.split(","))
    net, mse_tr, mse_val = train(data, args.steps, hidden, args.lr, args.batch, args.seed)
    cpl = load_hand(args.hand).coupling
    meta = {
        "joints": list(cpl.names), "lower": cpl.lower.tolist(), "upper": cpl.upper.tolist(),
        "observation": "Teleopit/HandRetarget-v0 'keypoints' (wrist frame, clipped to [-1, 1]), flattened (63)",
        "action": "Teleopit/HandRetarget-v0 action: independent joints normalised to [-1, 1] over the limits",
        "data": (f"{len(data['obs'])} synthetic frames (teleopit_envs.hands.pose_sampler.random_motion, seed "
                 f"{args.seed}, episodes of {args.episode}) labelled by SlsqpRetargeter (max_iter 60, ftol 1e-6, "
                 "warm start) through the env; no real recording"),
        "expert_mean_reward": float(np.mean(data["reward"])),
        "steps": args.steps, "batch": args.batch, "lr": args.lr, "optimiser": "Adam, cosine schedule",
        "mse_train": mse_tr, "mse_val": mse_val, "val_split": "every 20th episode",
        "data_s": round(t_data, 1), "train_s": round(time.perf_counter() - t0 - t_data, 1),
        "command": "python -m teleopit_envs.hands.learned_train " + " ".join(argv if argv is not None else sys.argv[1:]),
    }  # fmt: skip
    pt, js = save_policy(net, meta, args.hand, args.out)
    print(f"wrote {pt} ({pt.stat().st_size / 1024:.0f} KB) and {js}; val mse {mse_val:.5f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
