"""What a training run writes as it goes: ``progress.csv``, tensorboard scalars, the progress bar, and the
learning-curve figure drawn from the CSV at the end.

``progress.csv`` has one row per PPO iteration, columns :data:`PROGRESS_COLUMNS` (the episode columns are
empty in an iteration where no episode finished); a resumed run appends to the same file.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from tqdm import tqdm

PROGRESS_COLUMNS = (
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
)
"""The columns of ``progress.csv``, in order (resumed runs and the benchmarks read them by name)."""


def _tensorboard(log_dir: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter  # optional: without tensorboard, CSV only
    except ImportError:
        return None
    return SummaryWriter(str(log_dir / "tb"))


class TrainingLog:
    """The per-iteration outputs of one :func:`~teleopit_agents.ppo.train` call in ``log_dir``.

    Args:
        log_dir: the run's folder (``progress.csv``, ``tb/``).
        total_env_steps: the progress bar's end.
        env_steps: where the bar starts (a resumed run's env-steps).
        progress: show the progress bar.
    """

    def __init__(self, log_dir: Path, total_env_steps: int, env_steps: int, progress: bool):
        self.writer = _tensorboard(log_dir)
        self.csv_path = log_dir / "progress.csv"
        self._csv_file = open(self.csv_path, "a", newline="")  # noqa: SIM115 - open for the whole run, closed in close()
        self._csv: csv.DictWriter | None = None
        self.bar = None
        if progress:
            self.bar = tqdm(total=total_env_steps, initial=env_steps, unit="step", unit_scale=True, dynamic_ncols=True)

    def write(self, row: dict, env_steps: int, frames: int) -> None:
        """Log one iteration's ``row`` (keys beyond :data:`PROGRESS_COLUMNS` go to tensorboard only)."""
        if self._csv is None:
            self._csv = csv.DictWriter(self._csv_file, fieldnames=list(PROGRESS_COLUMNS), extrasaction="ignore")
            if self.csv_path.stat().st_size == 0:
                self._csv.writeheader()
        self._csv.writerow(row)
        self._csv_file.flush()
        if self.writer is not None:
            for k, v in row.items():
                if isinstance(v, (int, float)) and k != "iteration":
                    self.writer.add_scalar(k, v, env_steps)
        if self.bar is not None:
            self.bar.update(frames)
            self.bar.set_postfix(
                {
                    "sps": f"{row['steps_per_s']:.0f}",
                    "ret": f"{row.get('episode_return', math.nan):.2f}",
                    "len": f"{row.get('episode_length', math.nan):.0f}",
                    "timeout": f"{row.get('timeout_share', math.nan):.2f}",
                }
            )

    def close(self) -> None:
        self._csv_file.close()
        if self.writer is not None:
            self.writer.close()
        if self.bar is not None:
            self.bar.close()


def plot_learning_curve(csv_path: Path, out: Path) -> Path | None:
    """Episode return, length and timeout share against env-steps, from ``progress.csv``, as a PNG."""
    if not csv_path.exists():
        return None
    with open(csv_path) as f:
        rows = [r for r in csv.DictReader(f) if r.get("env_steps")]
    if not rows:
        return None
    x = np.array([float(r["env_steps"]) for r in rows])
    fig = Figure(figsize=(13, 3.5))  # no pyplot: no global backend to choose, nothing to close
    axes = fig.subplots(1, 3)
    for ax, key in zip(axes, ("episode_return", "episode_length", "timeout_share")):
        y = np.array([float(r[key]) if r.get(key) not in (None, "") else np.nan for r in rows])
        ax.plot(x, y)
        ax.set_xlabel("env-steps")
        ax.set_title(key)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    return out
