"""``teleopit bench tracking``: the paper's SR / MPJPE table over 10 s windows, with baselines.

Each clip of a subset is cut into windows of ``horizon`` seconds starting every ``stride`` seconds (shorter
ones dropped, :func:`teleopit_envs.motion.dataset.windows`). Every policy gets one deterministic rollout per
window, all windows of a subset batched in one vector env in eval mode (no noise, randomisation or pushes),
each reset exactly to the reference state at its start, the policy's mean action.

Terminations: the rollout runs with the orientation termination switched off and every step is judged by
:func:`teleopit_envs.tracking.terminations.termination_cause` under each of the three readings (tilt, the
default; geodesic; gravity_z). A window's trajectory before its first termination does not depend on the
rule, so this gives each reading's result exactly from one rollout. After its first termination (default
reading) a window stops counting.

Policies: our exports (``.pt`` / ``.pt2``) and TWIST2's released tracker (``--policy twist2``, or any path to a
TWIST2 ONNX; ``twist2-xml`` runs it on TWIST2's own MuJoCo model as a check). Each runs in an env built from
its policy contract (:mod:`teleopit_envs.tracking.contract`: TWIST2 gets torque PD at 1 kHz, its gains and
default pose, its 1432-float observation), on the same windows, judged by the same termination readings and
metrics at the same 50 Hz; the baselines run under the paper's contract.

Outputs in ``--out``: ``results.json``, ``windows.csv``, ``table.md`` (the published rows of
``paper_tables.json`` quoted beside ours), ``sr_survival.png``.

``--model with-hands`` runs every window twice, on the training G1 and on the teleop simulation's G1 (two
dexterous hands on the wrists, the neck camera mount: :mod:`teleopit_envs.robots.g1_teleop`), and reports
the gap (with-hands minus default) per subset and policy: ``results.json`` gains ``with_hands`` (the same
entries) and ``gap``, ``table.md`` a sim-to-sim section, ``windows.csv`` a ``model`` column.

Example:
    teleopit bench tracking --policy assets/policies/g1track.pt \\
        --motions assets/datasets/default.toml --subset mocap \\
        --motions assets/datasets/default.toml --subset pico --out runs/bench_tracking
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
from matplotlib.figure import Figure
from tqdm import tqdm

from benchmarks.machine import machine_record, snapshot
from teleopit_agents.policy import is_twist2_name, load_policy
from teleopit_envs import paths
from teleopit_envs.motion.dataset import load_motions, windows
from teleopit_envs.paths import data_root
from teleopit_envs.render import SceneRenderer
from teleopit_envs.robots.g1_model import build_kinematic_model
from teleopit_envs.tracking import metrics as mt
from teleopit_envs.tracking.config import TerminationCfg
from teleopit_envs.tracking.contract import cfg_from_contract, check_setup, paper_contract
from teleopit_envs.tracking.factory import make_g1track_vector
from teleopit_envs.tracking.terminations import CAUSES, termination_cause
from teleopit_envs.tracking.twist2 import Twist2Observation

BASELINES = ("pd_replay", "zero_action")
ORIENTATION_MODES = ("tilt", "geodesic", "gravity_z")
DEFAULT_SPEC = "assets/datasets/default.toml"
MIN_WINDOWS_TO_COMPARE = 20
#: The paper's published rows (on the authors' data), quoted from ``paper_tables.json`` under the data root.
PUBLISHED = ("TWIST2", "SONIC", "HoloMotion", "Teleopit")
PUBLISHED_COLUMNS = ("sr_pct", "mpjpe_m", "root_pos_m", "root_ori_rad", "root_vel_mps")
PAPER_TABLES = "paper_tables.json"
NOT_AVAILABLE = "not available offline"
BENCH_CONTROL_DT = 0.02  # windows are judged every 20 ms

Controller = Callable[[dict, object], np.ndarray]


@dataclass(frozen=True)
class BenchCfg:
    """How windows are cut and rolled out."""

    horizon_s: float = 10.0
    stride_s: float = 10.0
    max_windows: int | None = None  # first N windows per subset (smoke runs)
    nthread: int = field(default_factory=lambda: os.cpu_count() or 1)
    progress: bool = True
    video_dir: str | None = None
    video_windows: int = 2
    model: str = "default"  # the robot the windows run on (teleopit_envs.tracking.config.MODELS)

    def __post_init__(self) -> None:
        if self.horizon_s <= 0 or self.stride_s <= 0:
            raise ValueError(f"BenchCfg: horizon_s ({self.horizon_s}) and stride_s ({self.stride_s}) must be > 0")
        if self.max_windows is not None and self.max_windows < 1:
            raise ValueError(f"BenchCfg.max_windows must be >= 1, got {self.max_windows}")

    @property
    def horizon_steps(self) -> int:
        return round(self.horizon_s * 50.0)


@dataclass(frozen=True)
class Subset:
    """A named set of clips: ``motions`` is a folder, a motion file, a dataset-spec TOML (split = name) or "builtin"."""

    name: str
    motions: str


@dataclass
class WindowResult:
    """One rollout: where it ran, how long it survived under each reading, its metrics (means over survived steps)."""

    policy: str
    subset: str
    clip: str
    start_s: float
    survived: dict[str, int]  # orientation reading -> steps survived
    cause: str  # first termination cause, default reading ("time_limit" = success)
    metrics: dict[str, float | None]
    model: str = "default"

    def success(self, horizon_steps: int, mode: str = "tilt") -> bool:
        return self.survived[mode] >= horizon_steps


# ----------------------------------------------------------------------------- controllers
class Twist2Controller:
    """TWIST2's action from the core's state: its own observation (history kept here), raw output returned.

    At decision step k the robot is read now, the reference at frame f + 1 (tau = (k+1) dt, slots 0-34)
    and at frame f (tau = k dt, slots 1397-1431), the previous raw action from the core.
    """

    def __init__(self, policy):
        self.policy = policy
        self.contract = policy.contract
        self._make = lambda n: Twist2Observation(n, self.contract.actuation.default_joint_pos, self.contract.history_length)
        self.obs = None

    def reset(self, core) -> None:
        self.obs = self._make(core.num_envs)

    def __call__(self, obs: dict, core) -> np.ndarray:
        if self.obs is None or self.obs.num_envs != core.num_envs:
            self.reset(core)
        lib = core.library
        o = self.obs(core.robot_state(), lib.frame(core.clip, core.frame + 1), lib.frame(core.clip, core.frame), core.action)
        return self.policy(o)


def policy_controller(path: str | Path) -> Controller:
    """The policy's action from the env observation (ours: the mean from obs + history; TWIST2: :class:`Twist2Controller`)."""
    return load_controller(path)[0]


def load_controller(spec: str | Path):
    """(controller, contract) of a policy file or built-in name (``twist2``, ``twist2-xml``)."""

    policy = load_policy(spec)
    contract = policy.contract
    if contract.observation == "twist2":
        return Twist2Controller(policy), contract
    return (lambda obs, core: policy(obs["policy"], obs.get("policy_history"))), contract


def pd_replay_action(core) -> np.ndarray:
    """PD targets = the reference joints of the frame the step lands on: a = (q_ref - q_default) / scale."""
    lib = core.library
    q_ref = lib.joint_pos[lib.global_index(core.clip, core.frame + 1)]
    return (q_ref - core.default_q) / core.scale


def baseline_controller(name: str) -> Controller:
    """``pd_replay`` (free base, targets follow the reference) or ``zero_action`` (hold the default pose)."""
    if name == "pd_replay":
        return lambda obs, core: pd_replay_action(core)
    if name == "zero_action":
        return lambda obs, core: np.zeros((core.num_envs, 29))
    raise ValueError(f"unknown baseline {name!r}; baselines: {', '.join(BASELINES)}")


# ----------------------------------------------------------------------------- data
def load_subset_clips(subset: Subset) -> list:
    """The clips of ``subset`` (a spec TOML picks its split by the subset name).

    Raises:
        ValueError: a spec subset without the shared data (the motion library would silently fall back to the
            built-in synthetic clips, which must never be reported under a spec subset's name).
    """

    if str(subset.motions).endswith(".toml"):
        if not Path(subset.motions).exists():
            raise FileNotFoundError(f"--motions {subset.motions}: no such dataset spec")
        if paths.data_root() is None:
            raise ValueError(
                f"--motions {subset.motions} --subset {subset.name}: the spec's clips need the shared data "
                "(set TELEOPIT_DATA); for the built-in synthetic clips pass --motions builtin"
            )
    return load_motions(subset.motions, split=subset.name)


def subset_windows(clips: list, cfg: BenchCfg) -> list:
    wins = windows(clips, cfg.horizon_s, cfg.stride_s)
    return wins[: cfg.max_windows] if cfg.max_windows else wins


def env_cfg(cfg: BenchCfg, contract=None):
    """The env config for a policy contract (default: the paper's): eval mode, orientation termination off.

    Raises:
        ContractMismatchError: the contract's control rate is not the benchmark's 50 Hz, or its robot model's
            XML hash is not the one here.
    """

    contract = contract or paper_contract()
    check_setup(contract, "teleopit bench tracking (windows judged at 50 Hz)", control_dt=BENCH_CONTROL_DT)
    return cfg_from_contract(
        contract,
        eval=True,
        episode_length_s=cfg.horizon_s,
        nthread=cfg.nthread,
        model=cfg.model,
        **{"terminations.anchor_ori": 1e9},
    )


def make_env(clips: list, num_envs: int, cfg: BenchCfg, contract=None):
    """Vector env in eval mode with history, no rewind, orientation termination off (judged per reading),
    built from ``contract`` (default: the paper's)."""

    return make_g1track_vector(num_envs, history=True, rewind=False, motions=clips, cfg=env_cfg(cfg, contract))


# ----------------------------------------------------------------------------- rollout
def _judges(core) -> dict[str, object]:
    base = TerminationCfg()
    return {m: dataclasses.replace(base, orientation_mode=m) for m in ORIENTATION_MODES}


def rollout(
    env, wins: list, controller: Controller, cfg: BenchCfg, label: str = "", video: list | None = None
) -> tuple[dict[str, np.ndarray], np.ndarray, dict[str, np.ndarray]]:
    """Run all windows in one batch for ``cfg.horizon_steps`` steps (fewer once all have terminated).

    Returns:
        survived per reading (N,), the default reading's first cause code (N,), per-window metric means (N,)
        over the steps survived under the default reading (NaN where none).
    """

    core = env.unwrapped.core
    n, steps = len(wins), cfg.horizon_steps
    clip = np.array([w.clip_index for w in wins])
    time = np.array([w.start_s for w in wins], dtype=float)
    obs, _ = env.reset(options={"reset_mask": np.ones(n, bool), "clip": clip, "time": time})
    if hasattr(controller, "reset"):
        controller.reset(core)
    judges = _judges(core)
    terminated = {m: np.zeros((steps, n), bool) for m in ORIENTATION_MODES}
    cause = np.zeros(n, np.int64)
    sums = {k: np.zeros(n) for k in mt.METRICS}
    alive = np.ones(n, bool)
    bar = _progress(n, steps, label, cfg.progress)
    for t in range(steps):
        obs, *_ = env.step(np.asarray(controller(obs, core), dtype=np.float64))
        robot, ref = core.robot_state(), core.reference()
        for m, judge in judges.items():
            terminated[m][t] = termination_cause(robot, ref, judge) > 0
        now = termination_cause(robot, ref, judges["tilt"])
        newly = alive & (now > 0)
        cause[newly] = now[newly]
        alive &= ~newly
        for k, v in mt.step_metrics(robot, ref).items():
            sums[k] += np.where(alive, v, 0.0)
        if video is not None:
            video.append(_render_frames(env, cfg))
        if bar is not None:
            bar.update(n)
        ended = np.ones(n, bool)
        for m in ORIENTATION_MODES:
            ended &= terminated[m][: t + 1].any(axis=0)
        if ended.all():  # every window has terminated under every reading: later steps change nothing
            break
    if bar is not None:
        bar.close()
    survived = {m: mt.survived_steps(terminated[m]) for m in ORIENTATION_MODES}
    counts = survived["tilt"].astype(float)
    means = {k: np.where(counts > 0, s / np.maximum(counts, 1), np.nan) for k, s in sums.items()}
    return survived, cause, means


def _progress(n: int, steps: int, label: str, enabled: bool):
    if not enabled:
        return None

    return tqdm(
        total=n * steps,
        unit="window",
        unit_scale=1.0 / steps,
        desc=label,
        file=sys.stderr,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} windows [{elapsed}<{remaining}]",
    )


def evaluate(
    name: str, controller: Controller, env, wins: list, subset: str, clip_names: list[str], cfg: BenchCfg
) -> list[WindowResult]:
    """One policy on one subset's windows: a :class:`WindowResult` per window."""

    frames: list | None = [] if cfg.video_dir else None
    survived, cause, means = rollout(env, wins, controller, cfg, f"{subset}/{name}", frames)
    if frames:
        _write_videos(frames, cfg, name, subset, wins, clip_names)
    out = []
    for i, w in enumerate(wins):
        code = int(cause[i]) if cause[i] else 4  # never terminated: reached the time limit
        out.append(
            WindowResult(
                name,
                subset,
                clip_names[w.clip_index],
                float(w.start_s),
                {m: int(survived[m][i]) for m in ORIENTATION_MODES},
                CAUSES[code],
                {k: (None if np.isnan(v[i]) else float(v[i])) for k, v in means.items()},
                cfg.model,
            )
        )
    return out


# ----------------------------------------------------------------------------- video
def _render_frames(env, cfg: BenchCfg) -> list[np.ndarray]:
    """Images of the first ``cfg.video_windows`` windows (robot beside a translucent reference)."""

    core = env.unwrapped.core
    if getattr(env, "_bench_renderer", None) is None:
        env._bench_renderer = SceneRenderer(core.model, 512, 384, ghost_model=build_kinematic_model())
    renderer = env._bench_renderer
    frames = []
    lib = core.library
    for i in range(min(cfg.video_windows, core.num_envs)):
        g = lib.global_index(core.clip[i : i + 1], core.frame[i : i + 1])[0]
        ghost = np.zeros(renderer.ghost_model.nq)
        ghost[:3], ghost[3:7], ghost[7:] = lib.root_pos[g], lib.root_quat[g], lib.joint_pos[g]
        frames.append(renderer.render(core.batch.get_data(i), ghost))
    return frames


def _write_videos(frames: list, cfg: BenchCfg, name: str, subset: str, wins: list, clip_names: list[str]) -> None:
    out = Path(cfg.video_dir)
    out.mkdir(parents=True, exist_ok=True)
    for i in range(len(frames[0])):
        w = wins[i]
        path = out / f"{subset}_{name}_{_safe(clip_names[w.clip_index])}_{w.start_s:g}s.mp4"
        imageio.mimwrite(path, [f[i] for f in frames], fps=50)
        print(f"video: {path}", file=sys.stderr)


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


# ----------------------------------------------------------------------------- aggregation
def summarize(results: list[WindowResult], horizon_steps: int) -> dict:
    """The ``results.json`` entry of one policy on one subset."""
    n = len(results)
    ok = [r for r in results if r.success(horizon_steps)]
    by_mode = {}
    for m in ORIENTATION_MODES:
        k = sum(r.success(horizon_steps, m) for r in results)
        by_mode[m] = {"sr": k / n if n else None, "sr_ci95": _ci(k, n)}
    causes: dict[str, int] = {}
    for r in results:
        causes[r.cause] = causes.get(r.cause, 0) + 1
    return {
        "windows": n,
        "successes": len(ok),
        "sr": by_mode["tilt"]["sr"],
        "sr_ci95": by_mode["tilt"]["sr_ci95"],
        "survival": mt.survival(np.array([r.survived["tilt"] for r in results]), horizon_steps),
        **{k: mt.mean_or_none(np.array([np.nan if r.metrics[k] is None else r.metrics[k] for r in ok])) for k in mt.METRICS},
        "sr_by_orientation_reading": by_mode,
        "termination_causes": causes,
    }


def _ci(k: int, n: int) -> list[float] | None:
    ci = mt.wilson_interval(k, n)
    return None if ci is None else [ci[0], ci[1]]


# ----------------------------------------------------------------------------- outputs
def write_csv(path: Path, results: list[WindowResult], horizon_steps: int) -> None:
    cols = [
        "policy",
        "model",
        "subset",
        "clip",
        "start_s",
        "survived_steps",
        "success",
        "termination_cause",
        *mt.METRICS,
        "survived_steps_geodesic",
        "survived_steps_gravity_z",
    ]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in results:
            w.writerow(
                [
                    r.policy,
                    r.model,
                    r.subset,
                    r.clip,
                    f"{r.start_s:g}",
                    r.survived["tilt"],
                    int(r.success(horizon_steps)),
                    r.cause,
                    *("" if r.metrics[k] is None else f"{r.metrics[k]:.6f}" for k in mt.METRICS),
                    r.survived["geodesic"],
                    r.survived["gravity_z"],
                ]
            )


def _fmt(x: float | None, digits: int = 3) -> str:
    return "null" if x is None else f"{x:.{digits}f}"


def _sr_cell(e: dict) -> str:
    if e["sr"] is None:
        return "null"
    lo, hi = e["sr_ci95"]
    return f"{e['sr']:.3f} [{lo:.2f}, {hi:.2f}]"


def load_published() -> dict | None:
    """The paper's tracker comparison (``tracker_comparison`` of ``paper_tables.json`` under the data root), or None."""

    root = data_root()
    path = None if root is None else root / PAPER_TABLES
    if path is None or not path.exists():
        return None
    doc = json.loads(path.read_text())
    table = doc.get("tracker_comparison")
    if table is None or tuple(table.get("columns", ())) != PUBLISHED_COLUMNS:
        raise ValueError(f"{path}: 'tracker_comparison' missing or its columns are not {list(PUBLISHED_COLUMNS)}")
    return table


def published_subset(name: str) -> str | None:
    """Which published subset a subset of ours is compared with: names starting ``mocap`` / ``pico``."""
    for key in ("mocap", "pico"):
        if name.lower().startswith(key):
            return key
    return None


def table_markdown(
    subsets: dict[str, dict[str, dict]],
    data_note: str = "our LAFAN1 / PICO clips unless stated",
    published: dict | None = None,
    data_names: dict[str, str] | None = None,
) -> str:
    """The paper's layout: subsets side by side (SR, MPJPE, root pos / ori / vel, survival), published rows
    (``paper_tables.json``, on the authors' data) quoted first, ours labelled "measured here" with the data named."""
    names = list(subsets)
    data_names = data_names or {}
    head = ["method"]
    for s in names:
        n = next(iter(subsets[s].values()))["windows"] if subsets[s] else 0
        small = " (too small to compare)" if n < MIN_WINDOWS_TO_COMPARE else ""
        head += [
            f"{s} SR [95% CI] (n={n}){small}",
            f"{s} MPJPE (m)",
            f"{s} root pos (m)",
            f"{s} root ori (rad)",
            f"{s} root vel (m/s)",
            f"{s} survival",
        ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in PUBLISHED:
        row = [f"{p} (published, on the authors' data)"]
        for s in names:
            key = published_subset(s)
            values = None if published is None or key is None else published.get(key, {}).get(p)
            if values is None:
                row += [NOT_AVAILABLE if published is None else "-"] * 5 + ["-"]
            else:
                n_pub = published.get("windows", {}).get(key, "?")
                row += [f"{values[0] / 100:.3f} (n={n_pub})"] + [f"{v:.3f}" for v in values[1:]] + ["-"]
        lines.append("| " + " | ".join(row) + " |")
    for pol in _policies(subsets):
        row = [f"{pol} (measured here)"]
        for s in names:
            e = subsets[s].get(pol)
            row += (
                ["-"] * 6
                if e is None
                else [
                    _sr_cell(e),
                    _fmt(e["mpjpe_m"], 4),
                    _fmt(e["root_pos_m"], 4),
                    _fmt(e["root_ori_rad"], 4),
                    _fmt(e["root_vel_mps"], 4),
                    _fmt(e["survival"]),
                ]
            )
        lines.append("| " + " | ".join(row) + " |")
    if published is None:
        note = (
            f"Published rows: the authors' numbers on their data (their mocap subset is BONES-SEED; {data_note}); "
            f"{NOT_AVAILABLE} here ({PAPER_TABLES} not under the data root), so those cells are left empty of numbers."
        )
    else:
        note = (
            f"Published rows: quoted from {PAPER_TABLES} (published, on the authors' data: {published['windows'].get('mocap')} "
            f"BONES-SEED mocap windows, {published['windows'].get('pico')} PICO windows; their simulator, Teleopit's "
            f"termination rules); a subset of ours is set beside the published subset its name starts with. "
            f"Measured here: {data_note}. Errors over successful windows only, as in the paper."
        )
    data_lines = [
        f"- {s}: {data_names[s]}" + (f" (split {s})" if str(data_names[s]).endswith(".toml") else "")
        for s in names
        if s in data_names
    ]
    out = [
        "# Tracking benchmark",
        "",
        note,
        f"Subsets with fewer than {MIN_WINDOWS_TO_COMPARE} windows are marked as too small to compare.",
        "",
    ]
    if data_lines:
        out += ["Data measured here:", "", *data_lines, ""]
    out += lines
    out += ["", "## Root errors (successful windows only)", ""] + _root_table(subsets)
    out += ["", "## SR under the three readings of the orientation termination", ""] + _mode_table(subsets)
    return "\n".join(out) + "\n"


def _policies(subsets: dict[str, dict[str, dict]]) -> list[str]:
    seen: list[str] = []
    for entries in subsets.values():
        seen += [p for p in entries if p not in seen]
    return seen


def _root_table(subsets: dict[str, dict[str, dict]]) -> list[str]:
    head = ["method"] + [f"{s} {k}" for s in subsets for k in ("root pos (m)", "root ori (rad)", "root vel (m/s)")]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for pol in _policies(subsets):
        row = [pol]
        for entries in subsets.values():
            e = entries.get(pol)
            row += ["-"] * 3 if e is None else [_fmt(e["root_pos_m"], 4), _fmt(e["root_ori_rad"], 4), _fmt(e["root_vel_mps"], 4)]
        lines.append("| " + " | ".join(row) + " |")
    return lines


def _mode_table(subsets: dict[str, dict[str, dict]]) -> list[str]:
    head = ["method"] + [f"{s} SR {m}" for s in subsets for m in ORIENTATION_MODES]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for pol in _policies(subsets):
        row = [pol]
        for entries in subsets.values():
            e = entries.get(pol)
            row += ["-"] * 3 if e is None else [_fmt(e["sr_by_orientation_reading"][m]["sr"]) for m in ORIENTATION_MODES]
        lines.append("| " + " | ".join(row) + " |")
    return lines


def plot(path: Path, subsets: dict[str, dict[str, dict]]) -> None:
    """Bars of SR (with the Wilson interval) and survival per subset and policy."""
    pols = _policies(subsets)
    fig = Figure(figsize=(11, 4))  # no pyplot: no global backend to choose, nothing to close
    axes = fig.subplots(1, 2)
    width = 0.8 / max(1, len(pols))
    x = np.arange(len(subsets))
    for j, pol in enumerate(pols):
        sr = [subsets[s].get(pol, {}).get("sr") or 0.0 for s in subsets]
        ci = [subsets[s].get(pol, {}).get("sr_ci95") or [0.0, 0.0] for s in subsets]
        err = np.array([[v - c[0] for v, c in zip(sr, ci)], [c[1] - v for v, c in zip(sr, ci)]]).clip(0)
        surv = [subsets[s].get(pol, {}).get("survival") or 0.0 for s in subsets]
        axes[0].bar(x + j * width, sr, width, yerr=err, capsize=3, label=pol)
        axes[1].bar(x + j * width, surv, width, label=pol)
    labels = [f"{s}\n(n={next(iter(subsets[s].values()))['windows'] if subsets[s] else 0})" for s in subsets]
    for ax, title in zip(axes, ("success rate (Wilson 95 % CI)", "survival (fraction of the horizon)")):
        ax.set_xticks(x + 0.4 - width / 2, labels)
        ax.set_ylim(0, 1.05)
        ax.set_title(title)
    if pols:
        axes[1].legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


# ----------------------------------------------------------------------------- the benchmark
def policy_name(path: str) -> str:
    return Path(path).stem


def run_benchmark(
    policies: list[str], subsets: list[Subset], cfg: BenchCfg, baselines: tuple[str, ...] = BASELINES
) -> tuple[dict, list[WindowResult]]:
    """Every policy and baseline on every subset. Returns ({subset: {policy: summary}}, per-window results)."""
    names = [policy_name(p) for p in policies]
    _check_names(names)
    controllers = [(n, *load_controller(p)) for n, p in zip(names, policies)] + [
        (b, baseline_controller(b), None) for b in baselines
    ]
    for _, _, contract in controllers:
        env_cfg(cfg, contract)  # refuse a contract mismatch before any rollout
    table: dict[str, dict[str, dict]] = {}
    rows: list[WindowResult] = []
    for subset in subsets:
        clips = load_subset_clips(subset)
        wins = subset_windows(clips, cfg)
        table[subset.name] = {}
        if not wins:
            print(f"{subset.name}: no window of {cfg.horizon_s:g} s in {len(clips)} clips: skipped", file=sys.stderr)
            continue
        envs: dict = {}  # one env per distinct config (the paper's, TWIST2's torque PD at 1 kHz, ...)
        for name, controller, contract in controllers:
            key = env_cfg(cfg, contract)
            if key not in envs:
                envs[key] = make_env(clips, len(wins), cfg, contract)
            env = envs[key]
            clip_names = list(env.unwrapped.clip_names)
            res = evaluate(name, controller, env, wins, subset.name, clip_names, cfg)
            rows += res
            table[subset.name][name] = summarize(res, cfg.horizon_steps)
            _print_line(subset.name, name, table[subset.name][name])
        for env in envs.values():
            env.close()
    return table, rows


def _check_names(names: list[str]) -> None:
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"two --policy files share the stem {sorted(dup)}: a policy's key is its file stem; rename one")
    clash = set(names) & set(BASELINES)
    if clash:
        raise ValueError(f"--policy stem {sorted(clash)} clashes with a baseline name ({', '.join(BASELINES)}); rename the file")


def _print_line(subset: str, name: str, e: dict) -> None:
    print(
        f"{subset:>10} {name:>16}: SR {_sr_cell(e)} (n={e['windows']})  survival {_fmt(e['survival'])}  "
        f"MPJPE {_fmt(e['mpjpe_m'], 4)} m  root {_fmt(e['root_pos_m'], 3)} m / {_fmt(e['root_ori_rad'], 3)} rad / "
        f"{_fmt(e['root_vel_mps'], 3)} m/s",
        flush=True,
    )


def write_outputs(
    out: Path,
    table: dict,
    rows: list[WindowResult],
    cfg: BenchCfg,
    machine: dict,
    extra: dict | None = None,
    sim2sim: dict | None = None,
) -> None:
    """``sim2sim``: ``{"with_hands": table, "gap": model_gap(...)}`` from ``--model with-hands`` (else empty)."""
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "subsets": table,
        **(sim2sim or {}),
        "machine": machine,
        "config": {
            "horizon_s": cfg.horizon_s,
            "stride_s": cfg.stride_s,
            "control_hz": 50,
            "max_windows": cfg.max_windows,
            "default_orientation_reading": "tilt",
            "models": ["default", "with-hands"] if sim2sim else ["default"],
            **(extra or {}),
        },
    }
    (out / "results.json").write_text(json.dumps(doc, indent=2))
    write_csv(out / "windows.csv", rows, cfg.horizon_steps)
    md = table_markdown(table, published=load_published(), data_names=(extra or {}).get("subsets"))
    if sim2sim:
        md += "\n" + "\n".join(gap_markdown(table, sim2sim["with_hands"], sim2sim["gap"])) + "\n"
    (out / "table.md").write_text(md)
    plot(out / "sr_survival.png", table)


GAP_KEYS = ("sr", "survival", "mpjpe_m")


def model_gap(default: dict, with_hands: dict) -> dict:
    """Per subset and policy: with-hands minus default for SR, survival and MPJPE (None where either is None)."""
    gap: dict[str, dict[str, dict]] = {}
    for subset, entries in default.items():
        gap[subset] = {}
        for pol, e in entries.items():
            h = with_hands.get(subset, {}).get(pol)
            if h is None:
                continue
            gap[subset][pol] = {k: None if e[k] is None or h[k] is None else h[k] - e[k] for k in GAP_KEYS}
    return gap


def gap_markdown(default: dict, with_hands: dict, gap: dict) -> list[str]:
    """The sim-to-sim section: each metric on the training G1, on the teleop G1, and the gap."""
    lines = [
        "## Sim-to-sim: the training G1 vs the teleop G1 (hands + neck mount)",
        "",
        "Same windows, same policies; gap = with-hands minus default.",
        "",
        (
            "| subset | method | SR default | SR with-hands | SR gap | survival default | survival with-hands | survival gap "
            "| MPJPE gap (m) |"
        ),
        "|" + "---|" * 9,
    ]
    for subset, entries in gap.items():
        for pol, g in entries.items():
            d, h = default[subset][pol], with_hands[subset][pol]
            lines.append(
                f"| {subset} | {pol} | {_fmt(d['sr'])} | {_fmt(h['sr'])} | {_fmt(g['sr'])} | {_fmt(d['survival'])} | "
                f"{_fmt(h['survival'])} | {_fmt(g['survival'])} | {_fmt(g['mpjpe_m'], 4)} |"
            )
    return lines


def combine(folder: Path) -> Path:
    """One ``table.md`` in ``folder`` from the ``results.json`` of each of its sub-folders (one benchmark run per
    subset, e.g. ``assets/results/tracking_anchors/{mocap,pico,pico_walks}``), subsets in folder-name order."""
    table: dict = {}
    names: dict = {}
    for path in sorted(Path(folder).glob("*/results.json")):
        doc = json.loads(path.read_text())
        for subset, entries in doc["subsets"].items():
            if subset in table:
                raise ValueError(f"{path}: subset {subset!r} also in another run under {folder}")
            table[subset] = entries
            names[subset] = doc.get("config", {}).get("subsets", {}).get(subset, path.parent.name)
    if not table:
        raise FileNotFoundError(f"--combine {folder}: no */results.json under it")
    out = Path(folder) / "table.md"
    out.write_text(table_markdown(table, published=load_published(), data_names=names))
    return out


def parse_subsets(motions: list[str] | None, names: list[str] | None) -> list[Subset]:
    """Pair ``--motions`` with ``--subset`` by order; none of either = the default spec's mocap and pico."""
    motions, names = motions or [], names or []
    if not motions and not names:
        return [Subset("mocap", DEFAULT_SPEC), Subset("pico", DEFAULT_SPEC)]
    if len(motions) != len(names):
        raise ValueError(f"--motions and --subset pair by order: got {len(motions)} --motions and {len(names)} --subset")
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"--subset names must be unique, repeated: {sorted(dup)}")
    return [Subset(n, m) for m, n in zip(motions, names)]


def build_parser(prog: str = "teleopit bench tracking") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        help="exported policy (.pt / .pt2), a TWIST2 ONNX, or 'twist2' / 'twist2-xml'; repeat for several",
    )
    p.add_argument("--motions", action="append", help="clip folder, motion file, dataset-spec TOML or 'builtin'; repeat")
    p.add_argument("--subset", action="append", help="subset name (a spec's split), paired with --motions by order")
    p.add_argument("--out", type=Path, default=Path("runs/bench_tracking"))
    p.add_argument("--stride", type=float, default=10.0, help="seconds between window starts (default 10: no overlap)")
    p.add_argument("--horizon", type=float, default=10.0, help="window length in seconds (default 10, the paper)")
    p.add_argument("--max-windows", type=int, default=None, help="first N windows per subset (smoke runs)")
    p.add_argument(
        "--model",
        choices=["default", "with-hands"],
        default="default",
        help="with-hands: also run every window on the teleop G1 (hands + neck mount) and report the gap",
    )
    p.add_argument("--video", type=str, default=None, metavar="DIR", help="render the first windows to MP4s in DIR")
    p.add_argument("--video-windows", type=int, default=2)
    p.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument(
        "--combine",
        type=Path,
        default=None,
        metavar="DIR",
        help="write DIR/table.md from DIR/*/results.json (runs of one subset each) and exit",
    )
    return p


def cfg_from_args(args: argparse.Namespace) -> BenchCfg:
    return BenchCfg(
        horizon_s=args.horizon,
        stride_s=args.stride,
        max_windows=args.max_windows,
        nthread=args.threads,
        progress=not args.no_progress,
        video_dir=args.video,
        video_windows=args.video_windows,
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.combine is not None:
        try:
            print(f"wrote {combine(args.combine)}")
            return 0
        except (ValueError, FileNotFoundError) as e:
            print(f"teleopit bench tracking: {e}", file=sys.stderr)
            return 2
    try:
        subsets = parse_subsets(args.motions, args.subset)
        cfg = cfg_from_args(args)

        for p in args.policy:
            if not is_twist2_name(p) and not Path(p).exists():
                raise FileNotFoundError(f"--policy {p}: no such file")
        start = snapshot()
        if start["others_cpu_cores"] and start["others_cpu_cores"] > 0.3:
            print(
                f"warning: other processes use {start['others_cpu_cores']:.1f} cores: the machine is contended "
                "(numbers are deterministic, timings are not)",
                file=sys.stderr,
            )
        table, rows = run_benchmark(args.policy, subsets, cfg)
        sim2sim = {}
        if args.model == "with-hands":
            print("the same windows on the teleop G1 (hands + neck mount):", file=sys.stderr)
            table_hands, rows_hands = run_benchmark(args.policy, subsets, dataclasses.replace(cfg, model="with-hands"))
            rows += rows_hands
            sim2sim = {"with_hands": table_hands, "gap": model_gap(table, table_hands)}
    except (ValueError, FileNotFoundError, KeyError) as e:
        print(f"teleopit bench tracking: {e}", file=sys.stderr)
        return 2
    machine = machine_record(start, snapshot())
    extra = {"policies": {policy_name(p): str(p) for p in args.policy}, "subsets": {s.name: s.motions for s in subsets}}
    write_outputs(args.out, table, rows, cfg, machine, extra, sim2sim)
    print(f"wrote {args.out}/results.json, windows.csv, table.md, sr_survival.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
