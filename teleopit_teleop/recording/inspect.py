"""``teleopit recording inspect SESSION.mcap [--lerobot DIR]``: read a session (and its export) back.

Prints, per topic, the message count and the vector widths; the modes the session went through with
their durations; how closely the robot followed the reference while in MOCAP (mean absolute joint
error over the 29 body joints, from the 30 Hz ticks that carry both ``/robot/state`` and
``/reference/action``); and, with ``--lerobot``, the export's frame count and column shapes. Exit 1 when
a width disagrees with the layout (action = 7 + state: root position 3 and quaternion 4 before the
same joints) or with the export, so the main job fails loudly rather than writing a wrong dataset.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from mcap.reader import make_reader

from teleopit_teleop.lerobot_export import read_session
from teleopit_teleop.recording.foxglove import LOG, SCENE, TF
from teleopit_teleop.recording.topics import CAMERA_NECK, EVENTS, REFERENCE_ACTION, ROBOT_STATE, XR_RAW

NUM_BODY = 29
ROOT_WIDTH = 7  # root position 3 + quaternion (w, x, y, z) 4, ahead of the joints in /reference/action


@dataclass
class SessionSummary:
    """What a recorded session holds (see the module docstring)."""

    path: str
    counts: dict[str, int] = field(default_factory=dict)
    state_width: int = 0
    action_width: int = 0
    synced_ticks: int = 0
    duration_s: float = 0.0
    mode_s: dict[str, float] = field(default_factory=dict)
    final_mode: str = ""
    first_damping_s: float | None = None
    mocap_joint_error_rad: float | None = None
    problems: list[str] = field(default_factory=list)


def inspect_session(path: str | Path) -> SessionSummary:
    """Read ``path`` (a finished MCAP; an unfinished one needs ``teleopit recording repair``).

    The synchronised ticks are the ones the LeRobot export reads (:func:`~teleopit_teleop.lerobot_export.read_session`);
    the per-topic counts come from the file's summary statistics.

    Raises:
        ValueError: unreadable file, no tick with both a state and a reference, or widths varying within it.
    """

    out = SessionSummary(str(path))
    try:
        with open(path, "rb") as fh:
            summary = make_reader(fh).get_summary()
    except Exception as exc:  # any reader failure is reported with the file name
        raise ValueError(f"{path}: cannot read MCAP ({exc}); an unfinished file needs `teleopit recording repair`") from exc
    if summary is not None and summary.statistics is not None:
        for cid, n in summary.statistics.channel_message_counts.items():
            topic = summary.channels[cid].topic
            out.counts[topic] = out.counts.get(topic, 0) + n
    ep = read_session(path)
    out.synced_ticks = len(ep.timestamps_s)
    out.state_width, out.action_width = ep.state.shape[1], ep.action.shape[1]
    if out.action_width != out.state_width + ROOT_WIDTH:
        out.problems.append(f"/reference/action width {out.action_width} != {ROOT_WIDTH} + /robot/state width {out.state_width}")
    out.duration_s = float(ep.timestamps_s[-1])
    dt = np.append(np.diff(ep.timestamps_s), 0.0)  # each tick's mode lasts until the next tick
    for mode, d in zip(ep.modes, dt):
        out.mode_s[mode] = out.mode_s.get(mode, 0.0) + float(d)
    damping = [k for k, m in enumerate(ep.modes) if m == "DAMPING"]
    out.first_damping_s = float(ep.timestamps_s[damping[0]]) if damping else None
    out.final_mode = ep.modes[-1] if ep.modes else ""
    mocap = np.array([m == "MOCAP" for m in ep.modes], dtype=bool)
    if mocap.any() and out.state_width >= NUM_BODY and out.action_width >= ROOT_WIDTH + NUM_BODY:
        q, q_ref = ep.state[mocap, :NUM_BODY], ep.action[mocap, ROOT_WIDTH : ROOT_WIDTH + NUM_BODY]
        out.mocap_joint_error_rad = float(np.abs(q - q_ref).mean())
    return out


@dataclass
class LeRobotSummary:
    """A LeRobot v3.0 export's frame count and column shapes."""

    path: str
    frames: int = 0
    episodes: int = 0
    shapes: dict[str, list[int]] = field(default_factory=dict)
    video: bool = False
    problems: list[str] = field(default_factory=list)


def inspect_lerobot(root: str | Path) -> LeRobotSummary:
    """Read ``root/meta/info.json`` and the data parquet; check the columns against the declared features."""

    root = Path(root)
    out = LeRobotSummary(str(root))
    try:
        info = json.loads((root / "meta" / "info.json").read_text())
        table = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet")
    except (OSError, ValueError) as exc:
        out.problems.append(f"cannot read the export: {exc}")
        return out
    out.frames = table.num_rows
    out.episodes = len(set(table.column("episode_index").to_pylist())) if "episode_index" in table.column_names else 0
    for name, feat in info.get("features", {}).items():
        if feat.get("dtype") == "video":
            out.video = any((root / "videos" / name).rglob("*.mp4"))
            out.shapes[name] = list(feat["shape"])
            continue
        if name not in table.column_names:
            out.problems.append(f"feature {name!r} declared in meta/info.json but absent from the data")
            continue
        first = table.column(name)[0].as_py()
        shape = list(np.asarray(first).shape)
        out.shapes[name] = shape
        declared = list(feat.get("shape", []))
        if declared and declared != shape and not (declared == [1] and shape == []):
            out.problems.append(f"{name}: data shape {shape} != declared {declared}")
    if info.get("total_frames") not in (None, out.frames):
        out.problems.append(f"meta/info.json total_frames {info.get('total_frames')} != {out.frames} rows")
    return out


def _report(s: SessionSummary, lr: LeRobotSummary | None) -> str:
    lines = [f"{s.path}: {s.duration_s:.1f} s, {s.synced_ticks} synchronised ticks"]
    for topic in (ROBOT_STATE, REFERENCE_ACTION, XR_RAW, CAMERA_NECK, EVENTS, LOG, TF, SCENE):
        lines.append(f"  {topic:<26} {s.counts.get(topic, 0):6d} messages")
    lines.append(f"  widths: state {s.state_width}, action {s.action_width}")
    modes = ", ".join(f"{m or '?'} {d:.1f} s" for m, d in s.mode_s.items())
    lines.append(f"  modes: {modes}; final {s.final_mode or '?'}"
                 + (f"; DAMPING from {s.first_damping_s:.1f} s" if s.first_damping_s is not None else ""))  # fmt: skip
    if s.mocap_joint_error_rad is not None:
        lines.append(f"  MOCAP: mean |q - q_ref| over the 29 body joints {s.mocap_joint_error_rad:.3f} rad")
    if lr is not None:
        shapes = ", ".join(f"{k} {v}" for k, v in lr.shapes.items() if not k.endswith("index") and k != "timestamp")
        lines.append(f"{lr.path}: {lr.episodes} episode(s), {lr.frames} frames; {shapes}; video {'yes' if lr.video else 'no'}")
    for p in s.problems + (lr.problems if lr else []):
        lines.append(f"  PROBLEM: {p}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="teleopit recording inspect", description=__doc__.splitlines()[0])
    p.add_argument("file", help="recorded session (.mcap)")
    p.add_argument("--lerobot", default=None, help="its LeRobot export (checked against the session)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = p.parse_args(argv)
    try:
        s = inspect_session(args.file)
    except (OSError, ValueError) as exc:  # an unreadable file: one line, exit 2 (a readable one with problems: 1)
        msg = str(exc) if args.file in str(exc) else f"{args.file}: {exc}"
        print(f"recording inspect: {msg}", file=sys.stderr)
        return 2
    lr = inspect_lerobot(args.lerobot) if args.lerobot else None
    if lr is not None and not lr.problems:
        if lr.shapes.get("observation.state") != [s.state_width]:
            lr.problems.append(f"observation.state {lr.shapes.get('observation.state')} != session state width {s.state_width}")
        if lr.shapes.get("action") != [s.action_width]:
            lr.problems.append(f"action {lr.shapes.get('action')} != session action width {s.action_width}")
        if lr.frames != s.synced_ticks:
            lr.problems.append(f"{lr.frames} exported frames != {s.synced_ticks} synchronised ticks")
    if args.json:
        print(json.dumps({"session": asdict(s), "lerobot": asdict(lr) if lr else None}))
    else:
        print(_report(s, lr))
    return 1 if s.problems or (lr is not None and lr.problems) else 0
