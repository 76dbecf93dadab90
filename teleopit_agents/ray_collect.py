"""Scale-out collection on a Ray cluster (``teleopit train --collector ray --num-workers K``).

TorchRL's Ray-backed collector (``Collector(..., backend="ray")``, i.e. ``torchrl.collectors.distributed.RayCollector``)
runs K remote collectors; each owns **one** batched tracking env of ``num_envs / K`` envs whose MuJoCo threads
(and torch threads for the policy) equal the CPUs Ray gave that worker, so a worker per node uses the node's cores.
Batches are gathered synchronously (every worker contributes ``num_envs / K`` envs x ``steps_per_env`` steps)
and returned as one ``(num_envs, steps_per_env)`` batch, so the PPO loop does not change. After each update
``update_policy_weights_()`` pushes the policy's parameters *and buffers* (the running normalisers) to the workers.

The cluster: an already initialised Ray (``ray.init(address=...)`` in the driver) is used as is; otherwise
``ray.init(**ray_init_config)`` runs, which honours ``RAY_ADDRESS`` and starts a local Ray without it.
See docs/agents_ray.md.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator
from typing import Any

import torch
from torchrl.collectors import Collector

from teleopit_agents.config import TrainCfg
from teleopit_agents.env_factory import make_env
from teleopit_envs.extras import require

RAY_MISSING = "pip install 'ray>=2.9' (the core package is enough; no dashboard or [default] extra is needed)"
"""How to install Ray for ``--collector ray`` (the ``ray`` extra pins the same)."""


def _require_ray():
    return require("ray", "ray", "--collector ray", hint=RAY_MISSING)


def worker_env(cfg: TrainCfg, num_envs: int, worker_index: int, threads: int | None = None):
    """The env of one Ray worker (runs on the worker): one batched env sized to the worker's CPUs."""
    if threads is None:
        threads = _assigned_cpus() or os.cpu_count() or 1
    torch.set_num_threads(threads)
    env = make_env(dataclasses.replace(cfg, num_envs=num_envs, env_threads=threads, torch_threads=threads, device="cpu"))
    env.set_seed(cfg.seed + 100_003 * (worker_index + 1))  # distinct, reproducible streams per worker
    return env


def _assigned_cpus() -> int | None:
    try:
        cpus = require("ray", "ray", "a Ray worker's CPU count").get_runtime_context().get_assigned_resources().get("CPU")
    except (ImportError, RuntimeError, AttributeError):  # not inside a Ray worker
        return None
    return max(1, int(cpus)) if cpus else None


class RayBatchCollector:
    """The Ray collector seen as a local one: yields ``(num_envs, steps_per_env)`` batches.

    Proxies ``update_policy_weights_`` and ``shutdown`` (which leaves the Ray runtime running unless this
    object started it).
    """

    def __init__(self, inner, num_envs: int, steps_per_env: int, owns_ray: bool):
        self.inner, self.num_envs, self.steps_per_env, self.owns_ray = inner, num_envs, steps_per_env, owns_ray

    def __iter__(self) -> Iterator:
        for batch in self.inner:
            # (K, envs_per_worker, T) stacked by the sync iterator -> (num_envs, T)
            yield batch.reshape(self.num_envs, self.steps_per_env)

    def update_policy_weights_(self, *args: Any, **kwargs: Any) -> None:
        self.inner.update_policy_weights_(*args, **kwargs)

    def shutdown(self) -> None:
        self.inner.shutdown(shutdown_ray=self.owns_ray)


def make_ray_collector(
    cfg: TrainCfg,
    policy,
    frames_per_batch: int,
    total_frames: int,
    *,
    cpus_per_worker: int | None = None,
    ray_init_config: dict[str, Any] | None = None,
) -> RayBatchCollector:
    """TorchRL's Ray collector over ``cfg.num_workers`` workers, each one batched env of ``num_envs / num_workers``.

    Args:
        cfg: the training config (``num_envs``, ``num_workers``, ``ppo.steps_per_env``, the env settings).
        policy: the TorchRL policy module (pickled to every worker; its weights and buffers are synced by
            ``update_policy_weights_()``).
        frames_per_batch: ``num_envs * steps_per_env``.
        total_frames: the collector's frame budget.
        cpus_per_worker: Ray CPUs reserved per worker (= its env threads). Default: the cluster's CPUs / K
            (one worker per node: set it to the node's core count).
        ray_init_config: kwargs for ``ray.init`` when Ray is not initialised yet (default: ``{}``, i.e.
            ``RAY_ADDRESS`` or a local Ray).
    """
    ray = _require_ray()
    k, n, t = cfg.num_workers, cfg.num_envs, cfg.ppo.steps_per_env
    if k < 1:
        raise ValueError(f"num_workers must be >= 1 for the ray collector, got {k}")
    if n % k:
        raise ValueError(f"num_envs={n} must be divisible by num_workers={k} (each worker runs num_envs / num_workers envs)")
    if frames_per_batch != n * t:
        raise ValueError(f"frames_per_batch={frames_per_batch} must equal num_envs * ppo.steps_per_env = {n * t}")
    owns_ray = not ray.is_initialized()
    if owns_ray:
        ray.init(**(ray_init_config or {}))
    if cpus_per_worker is None:
        cpus_per_worker = max(1, int(ray.cluster_resources().get("CPU", 1)) // k)
    env_fns = [_EnvFn(cfg, n // k, i, cpus_per_worker) for i in range(k)]
    inner = Collector(
        env_fns,
        policy,
        backend="ray",
        sync=True,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        backend_options={
            "remote_configs": {"num_cpus": cpus_per_worker, "num_gpus": 0},
            "collector_kwargs": {"device": "cpu", "storing_device": "cpu"},
        },
    )
    inner.update_policy_weights_(policy)  # the workers start from the driver's current weights and normalisers
    return RayBatchCollector(inner, n, t, owns_ray)


@dataclasses.dataclass(frozen=True)
class _EnvFn:
    """A picklable env constructor for one worker."""

    cfg: TrainCfg
    num_envs: int
    worker_index: int
    threads: int

    def __call__(self):
        return worker_env(self.cfg, self.num_envs, self.worker_index, self.threads)
