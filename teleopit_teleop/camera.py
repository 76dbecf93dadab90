"""The simulated neck camera, rendered in its own process (CPU rendering would stall the control loops).

The runtime's camera worker copies the simulation's ``qpos`` into a shared-memory channel; the
child process (spawned, so no forked threads) builds the same teleop model, runs ``mj_kinematics`` +
``mj_camlight`` on it, renders ``neck_camera`` at 320 x 240 and 10 Hz by default with shadows,
reflections, skybox and multisampling off, JPEG-encodes it (Pillow) and publishes the bytes through a
second shared-memory channel (``[length, bytes...]`` packed in float64 words). The child beats a
heartbeat on every pass (:mod:`teleopit_teleop.runtime.heartbeat`: the runtime kills and restarts a
stalled one) and stops when its parent's stop flag is set or the parent dies.
"""

from __future__ import annotations

import io
import multiprocessing as mp
import os
import time
from dataclasses import dataclass

import numpy as np

from teleopit_teleop.runtime.heartbeat import HEARTBEAT_PERIOD_S, Heartbeat, HeartbeatWriter
from teleopit_teleop.shm_channel import ShmLatestArray, stop_child


@dataclass(frozen=True)
class CameraConfig:
    """Neck camera settings."""

    width: int = 320
    height: int = 240
    rate_hz: float = 10.0
    jpeg_quality: int = 80
    max_bytes: int = 200_000

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise ValueError(f"CameraConfig: image {self.width}x{self.height} too small")
        if not self.rate_hz > 0:
            raise ValueError(f"CameraConfig.rate_hz must be > 0, got {self.rate_hz}")


def pack_bytes(data: bytes, words: int) -> np.ndarray:
    """``[len, payload...]`` as float64 words (payload zero-padded)."""
    n = len(data)
    if 8 * (words - 1) < n:
        raise ValueError(f"pack_bytes: {n} bytes do not fit in {words - 1} words")
    out = np.zeros(words, dtype=np.float64)
    out[0] = n
    out[1:].view(np.uint8)[:n] = np.frombuffer(data, dtype=np.uint8)
    return out


def unpack_bytes(words: np.ndarray) -> bytes:
    """Inverse of :func:`pack_bytes`."""
    n = int(words[0])
    return words[1:].view(np.uint8)[:n].tobytes()


def image_words(config: CameraConfig) -> int:
    return 1 + (config.max_bytes + 7) // 8


def camera_process_main(qpos_name: str, nq: int, image_name: str, hand: str | None, config: CameraConfig,
                        stop_name: str, parent_pid: int, beat_name: str) -> None:  # fmt: skip
    """Child process entry point (see the module docstring)."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco (and the G1 spec, which imports it) loads: here, not at the top
    import mujoco
    from PIL import Image

    from teleopit_envs.robots.g1_teleop import NECK_CAMERA, build_teleop_spec

    spec, _ = build_teleop_spec(hand, neck=True)
    model = spec.compile()
    model.vis.quality.offsamples = 0
    model.vis.quality.shadowsize = 0
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, config.height, config.width)
    for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX):
        renderer.scene.flags[flag] = 0
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, NECK_CAMERA)
    qpos_ch = ShmLatestArray((nq,), name=qpos_name)
    words = image_words(config)
    image_ch = ShmLatestArray((words,), name=image_name)
    stop_ch = ShmLatestArray((1,), name=stop_name)
    heartbeat = HeartbeatWriter(beat_name)
    period = 1.0 / config.rate_hz
    t0 = time.monotonic()
    k = 0
    while True:
        heartbeat.beat()
        stop = stop_ch.read()
        if (stop is not None and stop.value[0] > 0) or os.getppid() != parent_pid:
            break
        delay = t0 + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            k = int((time.monotonic() - t0) / period)
        k += 1
        msg = qpos_ch.read()
        if msg is None:
            continue
        data.qpos[:] = msg.value
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        renderer.update_scene(data, camera=cam)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX):
            renderer.scene.flags[flag] = 0
        pixels = renderer.render()
        buf = io.BytesIO()
        Image.fromarray(pixels).save(buf, format="JPEG", quality=config.jpeg_quality)
        image_ch.publish(pack_bytes(buf.getvalue(), words), msg.stamp_ns)
    renderer.close()


class CameraProcess:
    """Parent side: owns the shared-memory channels and the child process."""

    def __init__(self, nq: int, hand: str | None, config: CameraConfig | None = None) -> None:
        self.config = config or CameraConfig()
        self.nq = nq
        self.hand = hand
        self.qpos = ShmLatestArray((nq,))
        self.image = ShmLatestArray((image_words(self.config),))
        self.stop_flag = ShmLatestArray((1,))
        self.heartbeat = Heartbeat(period_s=max(HEARTBEAT_PERIOD_S, 1.0 / self.config.rate_hz))  # one beat per frame
        self.process = None
        self.frames = 0
        self._last_seq = 0
        self.t_first: float | None = None
        self.t_last = 0.0

    def start(self) -> None:
        self.stop_flag.publish(np.zeros(1))
        ctx = mp.get_context("spawn")
        self.process = ctx.Process(target=camera_process_main, name="teleop-camera", daemon=True,
                                   args=(self.qpos.name, self.nq, self.image.name, self.hand, self.config,
                                         self.stop_flag.name, os.getpid(), self.heartbeat.name))  # fmt: skip
        self.heartbeat.started()
        self.process.start()

    @property
    def alive(self) -> bool:
        return self.process is not None and self.process.is_alive()

    def ready(self) -> bool:
        """The child has rendered its first frame."""
        return self.image.read() is not None

    def latest_jpeg(self) -> tuple[bytes, int] | None:
        """The newest frame ``(jpeg, source stamp ns)`` if it is new since the last call."""
        try:
            msg = self.image.read()
        except TimeoutError:  # the child stopped mid-write (its heartbeat tells whether it is stalled)
            return None
        if msg is None or msg.seq == self._last_seq:
            return None
        self._last_seq = msg.seq
        now = time.monotonic()
        self.t_first = self.t_first or now
        self.t_last = now
        self.frames += 1
        return unpack_bytes(msg.value), msg.stamp_ns

    @property
    def achieved_rate_hz(self) -> float:
        if self.t_first is None or self.frames < 2 or self.t_last <= self.t_first:
            return 0.0
        return (self.frames - 1) / (self.t_last - self.t_first)

    def stop(self, timeout_s: float = 3.0) -> None:
        stop_child(self.process, self.stop_flag, timeout_s)

    def close(self) -> None:
        self.stop()
        for ch in (self.qpos, self.image, self.stop_flag):
            ch.close()
            ch.unlink()
        self.heartbeat.close()
