"""Video latency and sender CPU on loopback: ``python -m teleopit_teleop.video.bench [--seconds 30] [--json F]``.

The sender runs in a child process (so its CPU time is its own) and is offered JPEG frames of
:func:`~teleopit_teleop.video.pattern.pattern` at ``--rate`` Hz (320 x 240 by default, encoded before the
clock starts, as the camera process would hand them over); it records ``time.monotonic_ns()`` when it
hands frame ``k`` to the sender. This process receives with aiortc, reads ``k`` back from each decoded
frame and takes ``decoded - handed`` (one machine, one monotonic clock) as the end-to-end latency:
JPEG decode, VP8 encode, RTP/SRTP over loopback UDP, jitter buffer, VP8 decode.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing as mp
import resource
import time

import numpy as np

from teleopit_teleop.video.client import VideoReceiver
from teleopit_teleop.video.ice import restrict_host_addresses
from teleopit_teleop.video.pattern import mean_abs_error, pattern, read_id
from teleopit_teleop.video.sender import VideoConfig, WebRTCVideoSender


def _sender_main(conn, rate_hz: float, seconds: float, width: int, height: int) -> None:
    import io

    from PIL import Image

    n = int(seconds * rate_hz) + int(5 * rate_hz)
    jpegs = []
    for k in range(n):
        buf = io.BytesIO()
        Image.fromarray(pattern(k, width, height)).save(buf, format="JPEG", quality=80)
        jpegs.append(buf.getvalue())
    sender = WebRTCVideoSender(VideoConfig(port=0))
    sender.start()
    sender.arm("bench")
    conn.send(sender.url)
    conn.recv()  # the receiver is connected
    handed = {}
    ru0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
    for k in range(n):
        if conn.poll():
            break
        handed[k] = time.monotonic_ns()
        sender.offer_frame(jpegs[k])
        delay = t0 + (k + 1) / rate_hz - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    ru1, t1 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
    stats = sender.stats()
    sender.stop()
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    conn.send({"handed": handed, "cpu_s": cpu, "wall_s": t1 - t0, "stats": stats})


def run(seconds: float = 30.0, rate_hz: float = 10.0, width: int = 320, height: int = 240) -> dict:
    restrict_host_addresses("127.0.0.1")
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_sender_main, args=(child, rate_hz, seconds, width, height), daemon=True)
    proc.start()
    url = parent.recv()
    decoded: dict[int, int] = {}
    errors: list[float] = []

    def on_frame(rgb: np.ndarray, t_ns: int) -> None:
        k = read_id(rgb)
        if k not in decoded:
            decoded[k] = t_ns
            if len(errors) < 50:
                errors.append(mean_abs_error(rgb, pattern(k, width, height)))

    async def receive() -> tuple[float, float]:
        rx = VideoReceiver(url, on_frame)
        await rx.connect()
        parent.send("go")
        ru0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
        await asyncio.sleep(seconds)
        parent.send("stop")
        ru1, t1 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
        await asyncio.sleep(0.5)
        await rx.close()
        return (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime), t1 - t0

    rx_cpu, rx_wall = asyncio.run(receive())
    result = parent.recv()
    proc.join(10.0)
    handed = result["handed"]
    lat = np.array([(decoded[k] - handed[k]) * 1e-6 for k in decoded if k in handed and k > 0])
    sent = len(handed)
    return {
        "size": [width, height],
        "rate_hz": rate_hz,
        "seconds": result["wall_s"],
        "frames_handed": sent,
        "frames_decoded": len(decoded),
        "latency_ms_p50": float(np.percentile(lat, 50)) if lat.size else None,
        "latency_ms_p99": float(np.percentile(lat, 99)) if lat.size else None,
        "latency_ms_max": float(lat.max()) if lat.size else None,
        "mean_abs_error": float(np.mean(errors)) if errors else None,
        "sender_cpu_cores": result["cpu_s"] / result["wall_s"],
        "sender_cpu_ms_per_frame": 1e3 * result["cpu_s"] / max(sent, 1),
        "receiver_cpu_cores": rx_cpu / rx_wall,
        "sender_stats": result["stats"],
        "load_average": list(__import__("os").getloadavg()),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m teleopit_teleop.video.bench", description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--rate", type=float, default=10.0)
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=240)
    p.add_argument("--json", default=None, help="write the result here")
    args = p.parse_args(argv)
    out = run(args.seconds, args.rate, args.width, args.height)
    print(json.dumps(out, indent=1))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
