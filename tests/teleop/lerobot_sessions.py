"""Constructed sessions for the LeRobot export tests: ticks at 30 Hz with jitter and a lost-tick gap,
neck-camera JPEGs at 10 Hz whose colour encodes the frame, and the answers the export must reproduce."""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from PIL import Image

from teleopit_teleop.recording import topics as T
from teleopit_teleop.recording.mcap_writer import McapRecorder

TICK_NS = 33_333_333  # 30 Hz
T0_NS = 1_000_000_000


@dataclass
class Constructed:
    """What was written: per synchronised tick its log time, state and reference; per camera frame its mean colour."""

    tick_ns: np.ndarray  # (T,)
    state: np.ndarray  # (T, 43)
    action: np.ndarray  # (T, 50)
    cam_ns: np.ndarray  # (C,)
    cam_rgb_mean: np.ndarray  # (C, 3) in [0, 1], of the decoded JPEG


def write_session(path, n: int = 90, gap_at: int | None = 40, lost: int = 2, seed: int = 0) -> Constructed:
    """``n`` synchronised ticks; before tick ``gap_at`` ``lost`` ticks are missing (a loaded machine's skipped ticks)."""
    rng = np.random.default_rng(seed)
    ticks, states, actions, cam_t, cam_mean = [], [], [], [], []
    with McapRecorder(path) as rec:
        slot = 0
        for k in range(n):
            if k == gap_at:
                slot += lost
            t = T0_NS + slot * TICK_NS + int(rng.integers(0, 2_000_000))  # up to 2 ms late
            slot += 1
            q = np.sin(0.1 * k + np.arange(43.0))
            ref = np.concatenate([[0.01 * k, 0.0, 0.78, 1.0, 0.0, 0.0, 0.0], q + 0.05])
            rec.write(
                T.ROBOT_STATE,
                T.robot_state_msg(t, q, np.zeros(43), np.array([0.01 * k, 0, 0.78]), np.array([1.0, 0, 0, 0]), "MOCAP"),
                t,
            )
            rec.write(T.REFERENCE_ACTION, T.reference_action_msg(t, ref), t)
            if k % 3 == 0:
                img = np.zeros((240, 320, 3), np.uint8)
                img[..., 0] = (k * 7) % 256
                img[:, : (k * 3) % 320, 1] = 200
                buf = io.BytesIO()
                Image.fromarray(img).save(buf, "JPEG", quality=90)
                rec.write(T.CAMERA_NECK, T.compressed_image_msg(t, buf.getvalue()), t)
                cam_t.append(t)
                cam_mean.append(np.asarray(Image.open(io.BytesIO(buf.getvalue())).convert("RGB")).reshape(-1, 3).mean(0) / 255.0)
            if k == 5:
                rec.write(T.EVENTS, T.event_msg(t, "mode", "STANDING -> MOCAP"), t)
            ticks.append(t)
            states.append(q)
            actions.append(ref)
    return Constructed(np.array(ticks), np.array(states), np.array(actions), np.array(cam_t), np.array(cam_mean))


def expected_image_mean(c: Constructed, frame: int) -> np.ndarray:
    """The mean colour a tick must show: the newest camera frame logged at or before it."""
    i = int(np.searchsorted(c.cam_ns, c.tick_ns[frame], side="right") - 1)
    return c.cam_rgb_mean[max(i, 0)]
