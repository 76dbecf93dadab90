"""Command-line entry points (wired into the ``teleopit`` command elsewhere).

* ``teleopit xr-send FILE|builtin [--host 127.0.0.1] [--port 63901] [--loop] [--duration S]``
  plays a recording to a bridge as a headset would.
* ``teleopit recording repair FILE [--out OUT] [--no-backup]`` rebuilds a finished MCAP.
* ``teleopit teleop [--input replay:builtin] [--robot sim] [--record OUT.mcap] [--viewer none] [--duration S]``
  runs the live teleop runtime (:mod:`teleopit_teleop.runtime`).
* ``teleopit export-lerobot SESSIONS... --out DIR`` writes a LeRobot v3.0 dataset (:mod:`teleopit_teleop.lerobot_export`).
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import threading

from teleopit_teleop.bridge.client import ClientConfig, HeadsetClient
from teleopit_teleop.bridge.protocol import DATA_PORT
from teleopit_teleop.session import SessionError


def _xr_send_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="teleopit xr-send", description="Play an XR recording to a bridge like a headset.")
    p.add_argument("file", help="session file (.jsonl, .jsonl.gz, .mcap) or 'builtin'")
    p.add_argument("--host", default="127.0.0.1", help="bridge host (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=DATA_PORT, help=f"bridge TCP port (default {DATA_PORT})")
    p.add_argument("--loop", action="store_true", help="repeat the recording")
    p.add_argument("--duration", type=float, default=None, help="stop after S seconds of playback")
    p.add_argument("--serial", default="TELEOPIT-XR-SEND", help="serial number sent in CONNECT")
    p.add_argument("--token", default=os.environ.get("TELEOPIT_BRIDGE_TOKEN"), help="shared token for a bridge started "
                   "with --bridge-token (default $TELEOPIT_BRIDGE_TOKEN)")  # fmt: skip
    return p


def xr_send_main(argv: list[str] | None = None) -> int:
    """``teleopit xr-send``: returns a process exit code."""
    args = _xr_send_parser().parse_args(argv)
    from teleopit_teleop.sources import load_replay

    try:
        session = load_replay(args.file.removeprefix("replay:"))
    except SessionError as exc:
        print(f"xr-send: {exc}", file=sys.stderr)
        return 2
    frames = session.timed(loop=args.loop)
    if args.duration is not None:
        frames = itertools.takewhile(lambda item: item[0] <= args.duration, frames)
    try:
        client = HeadsetClient(ClientConfig(host=args.host, port=args.port, serial=args.serial, token=args.token or None))
        client.connect()
    except (OSError, ValueError) as exc:
        print(f"xr-send: cannot connect to {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    try:
        sent = client.play(frames, stop=stop)
    except KeyboardInterrupt:
        stop.set()
        sent = client.stats.tracking_sent
    except OSError as exc:
        print(f"xr-send: connection lost: {exc}", file=sys.stderr)
        client.close()
        return 1
    client.close()
    print(
        f"xr-send: sent {sent} tracking frames, {client.stats.heartbeats_sent} heartbeats, "
        f"{client.stats.received.get('CLIENT_HEARTBEAT', 0)} heartbeat echoes"
    )
    return 0


def recording_repair_main(argv: list[str] | None = None) -> int:
    """``teleopit recording repair``: returns a process exit code."""
    p = argparse.ArgumentParser(prog="teleopit recording repair", description="Rebuild a finished MCAP from an unfinished one.")
    p.add_argument("file", help="unfinished .mcap file")
    p.add_argument("--out", default=None, help="write here instead of repairing in place")
    p.add_argument("--no-backup", action="store_true", help="in place: do not keep FILE.unfinished")
    args = p.parse_args(argv)
    from teleopit_teleop.recording.repair import RepairError, repair_in_place, repair_mcap

    try:
        if args.out:
            report = repair_mcap(args.file, args.out)
        else:
            report = repair_in_place(args.file, None if args.no_backup else ".unfinished")
    except (OSError, RepairError) as exc:
        print(f"recording repair: {exc}", file=sys.stderr)
        return 2
    print(
        f"recording repair: {report.messages_recovered} messages in {report.chunks_recovered} chunks recovered "
        f"({report.messages_orphaned} orphaned, {report.bytes_discarded} bytes discarded; stopped at: {report.stop_reason})"
    )
    return 0


def _teleop_parser() -> argparse.ArgumentParser:
    from teleopit_teleop.runtime.runtime import DEFAULT_POLICY

    p = argparse.ArgumentParser(prog="teleopit teleop", description="The live teleop runtime (modes: STANDING, MOCAP, "
                                "ARMS, PAUSE, DAMPING; keys m a p s d, q quits).")  # fmt: skip
    p.add_argument("--input", default="replay:builtin", help="pico | replay:builtin | replay:FILE (.jsonl[.gz], .mcap, "
                   ".bvh[?mapping=NAME]) | bvh-udp[:PORT][?header=FILE&mapping=NAME] (default port 7002, on --listen) | "
                   "xrobotoolkit (default replay:builtin; docs/teleop.md)")  # fmt: skip
    p.add_argument("--robot", default="sim", choices=("sim", "g1", "fake"), help="robot backend (default sim; g1: the real "
                   "Unitree G1 over unitree_sdk2py/DDS, starts damped, docs/teleop.md 'Real G1')")  # fmt: skip
    p.add_argument("--net-iface", default=None, help="--robot g1: network interface wired to the robot (e.g. enp3s0)")
    p.add_argument("--dds-domain", type=int, default=0, help="--robot g1: DDS domain id (default 0)")
    p.add_argument(
        "--policy",
        default="default",
        help="tracking policy: twist2 (TWIST2's released tracker, its own torque PD at 1 kHz), an export .pt/.pt2 "
        f"(ours: {DEFAULT_POLICY.relative_to(DEFAULT_POLICY.parents[2])}), or default (twist2 when the shared "
        "data has it, else ours)",
    )
    p.add_argument("--hand", default="linkerhand_l6_right", help="hand config on both wrists")
    p.add_argument("--record", default=None, help="record a 30 Hz MCAP session here")
    p.add_argument(
        "--viewer",
        default="none",
        choices=("none", "meshcat", "mujoco"),
        help="live viewer: meshcat (browser, URL printed at start; 127.0.0.1 only), mujoco (window; needs a display)",
    )
    p.add_argument("--duration", type=float, default=None, help="stop after S seconds (from the first recorded state)")
    p.add_argument("--auto-mocap", default="1.0", help="enter MOCAP S seconds after the Kp ramp ('off': buttons/keys only; "
                   "default 1.0 for replays, off for pico)")  # fmt: skip
    p.add_argument("--kp-ramp", type=float, default=1.0, help="Kp ramp on entering control (s)")
    p.add_argument("--listen", default="127.0.0.1", help="bridge listen address for --input pico")
    p.add_argument("--port", type=int, default=DATA_PORT, help="bridge TCP port for --input pico")
    p.add_argument("--discovery", action="store_true", help="broadcast discovery (pico on a LAN address only)")
    p.add_argument("--takeover", action="store_true", help="pico: a second headset replaces the operator (default: refused "
                   "until the operator disconnects or is silent 15 s)")  # fmt: skip
    p.add_argument("--bridge-token", default=os.environ.get("TELEOPIT_BRIDGE_TOKEN"), help="pico: shared token the "
                   "headset's CONNECT must carry as 'SN|...|token=TOKEN' (default $TELEOPIT_BRIDGE_TOKEN or off; the PICO "
                   "app cannot send one)")  # fmt: skip
    p.add_argument("--transport", default="tcp", choices=("tcp", "inproc"), help="replay transport (default tcp loopback)")
    p.add_argument("--camera", default="on", choices=("on", "off"), help="neck camera render process (sim; default on)")
    p.add_argument("--video", default="none", choices=("none", "webrtc"), help="neck camera to the headset over WebRTC (needs "
                   "--camera on and the [teleop] extra; pico: the PC sends WebRtcOffer over the bridge after the app's "
                   "StartReceivePcCamera; browsers POST offers to http://LISTEN:VIDEO_PORT/offer; replays stream at once; "
                   "default none)")  # fmt: skip
    p.add_argument("--video-port", type=int, default=63902, help="WebRTC offer/answer HTTP port (default 63902; 0: any free)")
    p.add_argument("--no-keyboard", action="store_true", help="do not read mode keys from stdin")
    p.add_argument("--summary-json", default=None, help="write the run summary (rates, latencies, events) here")
    return p


def teleop_main(argv: list[str] | None = None) -> int:
    """``teleopit teleop``: returns 0 when the run finished, 1 after a critical failure, 2 when it cannot start."""
    import json

    args = _teleop_parser().parse_args(argv)
    if args.viewer == "mujoco":
        from teleopit_teleop.viewer.mujoco_viewer import display_error

        if (why := display_error()) is not None:
            print(f"teleop: {why}", file=sys.stderr)
            return 2
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopError, TeleopRuntime, resolve_policy
    from teleopit_teleop.runtime.safety import SafetyConfig

    auto = None if args.auto_mocap == "off" or (args.input == "pico" and args.auto_mocap == "1.0") else float(args.auto_mocap)
    try:
        config = TeleopConfig(
            input=args.input, robot=args.robot, policy=args.policy, hand=args.hand, record=args.record,
            duration_s=args.duration, auto_mocap_s=auto, listen=args.listen, port=args.port, discovery=args.discovery,
            takeover=args.takeover, bridge_token=args.bridge_token or None,
            transport=args.transport, keyboard=not args.no_keyboard, camera=args.camera == "on", video=args.video, video_port=args.video_port, safety=SafetyConfig(kp_ramp_s=args.kp_ramp),
            viewer=args.viewer, net_iface=args.net_iface, dds_domain=args.dds_domain,
        )  # fmt: skip
        runtime = TeleopRuntime(config)
    except (TeleopError, ValueError, NotImplementedError, SessionError) as exc:
        print(f"teleop: {exc}", file=sys.stderr)
        return 2
    print(
        f"teleop: input {args.input}, robot {args.robot}, policy {resolve_policy(args.policy, args.robot)}"
        + (f", recording {args.record}" if args.record else "")
    )
    if runtime.video is not None:
        when = "after the headset sends StartReceivePcCamera" if args.input == "pico" else "at once"
        print(f"teleop: video: WebRTC offers to http://{args.listen}:{args.video_port}/offer once control runs, accepted {when}")
    try:
        code = runtime.run()
    except TeleopError as exc:  # e.g. an input that cannot start (UDP port in use, SDK init failure)
        print(f"teleop: {exc}", file=sys.stderr)
        return 2
    summary = runtime.summary()
    loops = summary["loops"]
    for name, st in loops.items():
        extra = f", latency p50 {st['latency_ms_p50']:.1f} / p99 {st['latency_ms_p99']:.1f} ms" if "latency_ms_p50" in st else ""
        # over the whole run: ticks, and what was delivered (commands, frames, records)
        print(f"teleop: {name:<11} {st.get('rate_hz', 0.0):6.1f} Hz ticks, {st.get('output_hz', 0.0):6.1f} Hz delivered, "
              f"{int(st['late'])} late, {st['restarts']} restarts{extra}")  # fmt: skip
    print(f"teleop: final mode {summary['mode']}, {summary['policy_steps']} policy steps, events: {', '.join(summary['events'])}")
    if summary["failure"]:
        print(f"teleop: critical failure: {summary['failure']} (robot damped)", file=sys.stderr)
    if "camera" in summary:
        cam = summary["camera"]
        print(f"teleop: neck camera {cam['size'][0]}x{cam['size'][1]}: {cam['frames']} frames, {cam['achieved_hz']:.1f} Hz "
              f"achieved (target {cam['target_hz']:.0f})")  # fmt: skip
    if "video" in summary:
        v = summary["video"]
        print(f"teleop: video {v['answers']} peers answered, {v['frames_new']} frames sent ({v['frames_repeated']} repeats), "
              f"closed {v['peers_closed'] or '{}'}, {v['sender_errors']} sender errors, rejected {v['rejected'] or '{}'}")  # fmt: skip
    if "viewer" in summary:
        v = summary["viewer"]
        print(f"teleop: viewer ({v['kind']}) {v['updates']} updates, {v['skipped']} skipped, {v['starts']} start(s)")
    if args.record:
        err = summary.get("recorder_error")
        print(f"teleop: recording {'failed: ' + err if err else 'written to ' + args.record}")
    if args.summary_json:
        with open(args.summary_json, "w") as fh:
            json.dump(summary, fh, indent=1, default=str)
    return code


def export_lerobot_main(argv: list[str] | None = None) -> int:
    """``teleopit export-lerobot SESSIONS... --out DIR [--chunk K] [--task TEXT] [--fps 30]``."""
    from teleopit_teleop.lerobot_export import main

    return main(argv)
