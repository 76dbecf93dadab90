"""``teleopit``: one console entry point; each subcommand's module is imported only when it runs."""

from __future__ import annotations

import importlib
import sys

#: subcommand -> (module, function, one-line help). Nested commands use "a b".
COMMANDS: dict[str, tuple[str, str, str]] = {
    "demo": ("teleopit.demo", "main", "the main job: PD replay of a clip on the simulated G1 -> MP4"),
    "data inspect": ("teleopit_envs.motion.inspect", "main", "print a motion file's facts; exit 2 if it is refused"),
    "bench env": ("benchmarks.bench_env", "main", "tracking-env throughput vs the physics ceiling"),
    "bench hands": ("teleopit_envs.hands.cli", "bench_hands_main", "hand retargeting comparison on a recording"),
    "hands from-video": ("teleopit_envs.hands.cli", "from_video_main", "MediaPipe Hands on a video -> keypoint recording (.npz)"),
    "train": ("teleopit_agents.train", "main", "train a tracker (TorchRL PPO, or --algo sb3-ppo)"),
    "burst pack": ("teleopit_agents.burst", "main", "pack a checkpoint, the train split and wheels for a GPU burst (.burst/)"),
    "export": ("teleopit_agents.export", "main", "export a checkpoint to TorchScript / torch.export / ONNX"),
    "play": ("teleopit_agents.play", "main", "a policy tracking a clip, to an MP4"),
    "view": ("teleopit.view", "main", "a task (and a policy) in dm_control's interactive viewer; needs a display"),
    "bench tracking": ("benchmarks.bench_tracking", "main", "SR / MPJPE tables over 10 s windows"),
    "retarget-body": ("teleopit_envs.body.cli", "retarget_main", "human BVH -> G1 clip with mink"),
    "retarget-session": (
        "teleopit_teleop.session_clip",
        "main",
        "teleop session (or 'builtin') -> G1 clip, the live retargeting path",
    ),
    "bench body-retarget": ("teleopit_envs.body.cli", "bench_main", "body retargeting frames/s and quality"),
    "bench ppo": ("benchmarks.bench_ppo", "main", "end-to-end PPO env-steps/s, TorchRL vs SB3"),
    "bench ablation": ("benchmarks.bench_ablation", "main", "the paper's ablation table (full / w/o history / w/o rewind)"),
    "bench learn": ("benchmarks.bench_learn", "main", "train M minutes from scratch, then survival / SR on the val windows"),
    "xr-send": ("teleopit_teleop.cli", "xr_send_main", "play a recording to the bridge as a headset would"),
    "bvh-send": ("teleopit_teleop.inputs.bvh", "bvh_send_main", "play a BVH file over UDP to 127.0.0.1 (the bvh-udp input)"),
    "recording repair": ("teleopit_teleop.cli", "recording_repair_main", "recover an unfinished MCAP file"),
    "recording inspect": (
        "teleopit_teleop.recording.inspect",
        "main",
        "read a session (and its LeRobot export) back: shapes, modes, tracking",
    ),
    "teleop": ("teleopit_teleop.cli", "teleop_main", "the live teleop runtime"),
    "export-lerobot": ("teleopit_teleop.cli", "export_lerobot_main", "recorded sessions -> a LeRobot v3.0 dataset"),
    "bench teleop": ("teleopit_teleop.bench_teleop", "main", "teleop latency per path and loop rates"),
}


def _available(module: str, func: str | None = None) -> bool:
    try:
        if importlib.util.find_spec(module) is None:
            return False
    except (ImportError, ValueError):
        return False
    if func is None:
        return True
    try:
        return hasattr(importlib.import_module(module), func)
    except ImportError:
        return False


def _usage() -> str:
    lines = ["usage: teleopit COMMAND [ARGS...]", "", "commands:"]
    for name, (module, _, help_text) in COMMANDS.items():
        mark = "" if _available(module) else "  (not built yet)"  # cheap check: module present
        lines.append(f"  {name:<18} {help_text}{mark}")
    lines += ["", "`teleopit COMMAND --help` shows a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    from teleopit_envs.render import ensure_headless_gl

    ensure_headless_gl()  # before any subcommand imports mujoco
    for words in (2, 1):
        name = " ".join(argv[:words])
        if len(argv) >= words and name in COMMANDS:
            module, func, _ = COMMANDS[name]
            if not _available(module, func):
                print(f"teleopit: '{name}' is not built yet (module {module} missing)", file=sys.stderr)
                return 2
            return int(getattr(importlib.import_module(module), func)(argv[words:]) or 0)
    print(f"teleopit: unknown command {' '.join(argv[:2])!r}\n\n{_usage()}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
