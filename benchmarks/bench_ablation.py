"""``teleopit bench ablation``: the paper's ablation table (full / w/o history / w/o rewind), mean and spread over seeds.

Policies are found under ``--dir`` (default ``assets/policies/ablations/``) by file name
``{variant}_seed{N}.pt`` (or ``.pt2``), variant one of ``full``, ``no_history``, ``no_rewind`` (``nohistory``,
``no-history``... accepted). Every policy runs on the same windows as ``teleopit bench tracking`` (same runner,
same termination rules); per variant the table gives mean +- sample standard deviation over its seeds.
Outputs in ``--out``: ``ablation.json``, ``ablation.md``, ``windows.csv``.

Example:
    teleopit bench ablation --motions assets/datasets/default.toml --subset mocap --out runs/bench_ablation
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks import bench_tracking as bt
from benchmarks.machine import machine_record, snapshot
from teleopit_agents.policy import TrackingPolicy

DEFAULT_DIR = Path("assets/policies/ablations")
VARIANTS = {"full": "full", "no_history": "w/o history", "no_rewind": "w/o rewind"}
NAME_PATTERN = re.compile(r"^(?P<variant>full|no[_-]?history|no[_-]?rewind)[_-]seed(?P<seed>\d+)$", re.IGNORECASE)
#: The env id each variant is trained on (checked against the policy's metadata when it has one).
VARIANT_ENV = {
    "full": "Teleopit/G1Track-v0",
    "no_history": "Teleopit/G1Track-NoHistory-v0",
    "no_rewind": "Teleopit/G1Track-NoRewind-v0",
}
PAPER_BUDGET = "4 GPUs x 4096 envs x 20k iterations = 7.9e9 env-steps"
PAPER_ENV_STEPS = 7.9e9
TABLE_KEYS = ("sr", "survival", "mpjpe_m", "root_pos_m", "root_ori_rad", "root_vel_mps")


@dataclass(frozen=True)
class AblationPolicy:
    """One ablation policy file: its variant (a key of :data:`VARIANTS`) and seed."""

    path: Path
    variant: str
    seed: int

    @property
    def name(self) -> str:
        return self.path.stem


def parse_name(stem: str) -> tuple[str, int] | None:
    """(variant, seed) of a file stem such as ``no_history_seed2``, or None when it does not match."""
    m = NAME_PATTERN.match(stem)
    if m is None:
        return None
    variant = m["variant"].lower().replace("-", "_")
    variant = {"nohistory": "no_history", "norewind": "no_rewind"}.get(variant, variant)
    return variant, int(m["seed"])


def find_policies(directory: Path) -> list[AblationPolicy]:
    """Ablation policies under ``directory`` (``.pt`` preferred over ``.pt2`` of the same stem), sorted."""
    if not directory.is_dir():
        return []
    found: dict[str, AblationPolicy] = {}
    for path in sorted(directory.iterdir()):
        parsed = parse_name(path.stem) if path.suffix in (".pt", ".pt2") else None
        if parsed is None or (path.stem in found and found[path.stem].path.suffix == ".pt"):
            continue
        found[path.stem] = AblationPolicy(path, *parsed)
    return sorted(found.values(), key=lambda p: (list(VARIANTS).index(p.variant), p.seed))


def policy_meta(path: Path) -> dict:
    """The policy's metadata (sidecar ``.json`` or embedded), empty when it has none."""
    side = path.with_suffix(".json")
    if side.exists():
        return json.loads(side.read_text())
    try:
        return dict(TrackingPolicy.load(path).meta)
    except Exception:  # noqa: BLE001  (metadata is optional)
        return {}


def check_variant(policy: AblationPolicy, meta: dict) -> str | None:
    """A warning when the metadata's env id contradicts the file name's variant."""
    env_id = meta.get("env_id")
    if env_id and env_id != VARIANT_ENV[policy.variant]:
        return f"{policy.path}: named {policy.variant!r} but trained on {env_id} (expected {VARIANT_ENV[policy.variant]})"
    return None


def spread(values: list[float | None]) -> dict:
    """Mean and sample standard deviation over seeds (std null with one seed; all null when no value)."""
    vals = np.array([v for v in values if v is not None], dtype=float)
    if vals.size == 0:
        return {"mean": None, "std": None, "seeds": 0}
    return {"mean": float(vals.mean()), "std": float(vals.std(ddof=1)) if vals.size > 1 else None, "seeds": int(vals.size)}


def aggregate(policies: list[AblationPolicy], table: dict[str, dict[str, dict]]) -> dict[str, dict[str, dict]]:
    """{subset: {variant: {key: {mean, std, seeds}}}} over the seeds of each variant."""
    out: dict[str, dict[str, dict]] = {}
    for subset, entries in table.items():
        out[subset] = {}
        for variant in VARIANTS:
            members = [entries[p.name] for p in policies if p.variant == variant and p.name in entries]
            if members:
                out[subset][variant] = {
                    "windows": members[0]["windows"],
                    "policies": len(members),
                    **{k: spread([m[k] for m in members]) for k in TABLE_KEYS},
                }
    return out


def _cell(s: dict, digits: int = 3) -> str:
    if s["mean"] is None:
        return "null"
    std = "" if s["std"] is None else f" +- {s['std']:.{digits}f}"
    return f"{s['mean']:.{digits}f}{std} ({s['seeds']} seed{'s' if s['seeds'] != 1 else ''})"


def _span(lo: float, hi: float, fmt: str) -> str:
    return format(lo, fmt) if format(lo, fmt) == format(hi, fmt) else f"{lo:{fmt}}-{hi:{fmt}}"


def budget_line(metas: list[dict]) -> str:
    """Our training budget (from the policies' export metadata) next to the paper's."""
    steps = [m.get("env_steps") for m in metas if m.get("env_steps")]
    walls = [m.get("train_wall_s") for m in metas if m.get("train_wall_s")]
    ours = f"{_span(min(steps), max(steps), '.3g')} env-steps per policy" if steps else "env-steps unknown (no metadata)"
    if steps:
        ours += f" ({max(steps) / PAPER_ENV_STEPS:.2%} of the paper's at most)"
    if walls:
        ours += f", {_span(min(walls), max(walls), '.0f')} s wall time (training only, shared machine)"
    cores = sorted({str(m["train_cores"]) for m in metas if m.get("train_cores")})
    ours += f", {'/'.join(cores)} cores" if cores else ", wall time and cores: see the training logs"
    presets = sorted({str(m["preset"]) for m in metas if m.get("preset")})
    if presets:
        ours += f", preset {'/'.join(presets)}"
    return f"Budget: ours {ours}; the paper's {PAPER_BUDGET}."


def table_markdown(agg: dict[str, dict[str, dict]], budget: str) -> str:
    head = ["variant"]
    for s, entries in agg.items():
        n = next(iter(entries.values()))["windows"] if entries else 0
        small = " (too small to compare)" if n < bt.MIN_WINDOWS_TO_COMPARE else ""
        head += [f"{s} SR (n={n}){small}", f"{s} survival", f"{s} MPJPE (m)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label in VARIANTS.values():
        lines.append(
            "| "
            + " | ".join([f"Teleopit {label} (published, on the authors' data)"] + [bt.NOT_AVAILABLE] * (len(head) - 1))
            + " |"
        )
    for variant, label in VARIANTS.items():
        row = [f"ours: {label}"]
        for entries in agg.values():
            e = entries.get(variant)
            row += ["-"] * 3 if e is None else [_cell(e["sr"]), _cell(e["survival"]), _cell(e["mpjpe_m"], 4)]
        lines.append("| " + " | ".join(row) + " |")
    intro = [
        "# Ablation",
        "",
        budget,
        "Ours: mean +- sample standard deviation over seeds; MPJPE over successful windows only.",
        f"The published rows are {bt.NOT_AVAILABLE}.",
        "",
    ]
    return "\n".join(intro + lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="teleopit bench ablation", description=__doc__.splitlines()[0])
    p.add_argument("--dir", type=Path, default=DEFAULT_DIR, help="folder of {variant}_seed{N}.pt policies")
    p.add_argument("--motions", action="append", help="clip folder, motion file, dataset-spec TOML or 'builtin'; repeat")
    p.add_argument("--subset", action="append", help="subset name (a spec's split), paired with --motions by order")
    p.add_argument("--out", type=Path, default=Path("runs/bench_ablation"))
    p.add_argument("--stride", type=float, default=10.0)
    p.add_argument("--horizon", type=float, default=10.0)
    p.add_argument("--max-windows", type=int, default=None)
    p.add_argument("--threads", type=int, default=bt.BenchCfg().nthread)
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    policies = find_policies(args.dir)
    if not policies:
        print(
            f"teleopit bench ablation: no ablation policies under {args.dir} (expected files named "
            f"full_seed0.pt, no_history_seed0.pt, no_rewind_seed0.pt, ...: export one policy per variant and seed, "
            f"trained on {', '.join(VARIANT_ENV.values())})",
            file=sys.stderr,
        )
        return 1
    try:
        subsets = bt.parse_subsets(args.motions, args.subset)
        cfg = bt.BenchCfg(
            horizon_s=args.horizon,
            stride_s=args.stride,
            max_windows=args.max_windows,
            nthread=args.threads,
            progress=not args.no_progress,
        )
    except ValueError as e:
        print(f"teleopit bench ablation: {e}", file=sys.stderr)
        return 2
    metas = [policy_meta(p.path) for p in policies]
    for p, m in zip(policies, metas):
        warning = check_variant(p, m)
        if warning:
            print(f"warning: {warning}", file=sys.stderr)
    missing = [VARIANTS[v] for v in VARIANTS if not any(p.variant == v for p in policies)]
    if missing:
        print(f"warning: no policy for {', '.join(missing)}: those rows stay empty", file=sys.stderr)
    start = snapshot()
    table, rows = bt.run_benchmark([str(p.path) for p in policies], subsets, cfg, baselines=())
    agg = aggregate(policies, table)
    args.out.mkdir(parents=True, exist_ok=True)
    budget = budget_line(metas)
    doc = {
        "subsets": agg,
        "per_policy": table,
        "budget": {"ours": budget, "paper": PAPER_BUDGET},
        "policies": {
            p.name: {"path": str(p.path), "variant": p.variant, "seed": p.seed, "meta": m} for p, m in zip(policies, metas)
        },
        "config": {"horizon_s": cfg.horizon_s, "stride_s": cfg.stride_s, "max_windows": cfg.max_windows},
        "machine": machine_record(start, snapshot()),
    }
    (args.out / "ablation.json").write_text(json.dumps(doc, indent=2, default=str))
    (args.out / "ablation.md").write_text(table_markdown(agg, budget))
    bt.write_csv(args.out / "windows.csv", rows, cfg.horizon_steps)
    print(f"wrote {args.out}/ablation.json, ablation.md, windows.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
