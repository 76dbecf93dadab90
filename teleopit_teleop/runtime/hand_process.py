"""Hand retargeting in its own process (SLSQP's Python-level objective would hold the GIL ~25 % of a core).

Shared memory in both directions (:class:`~teleopit_teleop.shm_channel.ShmLatestArray`, latest only):

* in (written by the XR capture worker on every frame): ``[left 26x3, right 26x3, left active, right active]``
  stamped with the frame's arrival time;
* out (written by the child, at most ``rate_hz``): the two hands' active joints, stamped with the
  arrival time of the frame they came from, so the parent measures arrival -> command latency.

The parent's ``hands`` worker polls the out channel (2 ms), sends new commands to the
:class:`~teleopit_teleop.hands_driver.HandDriver`, and raises when the child died or stopped beating
(:mod:`.heartbeat`: a stalled child is killed first), which makes the supervisor restart worker and
process. The child beats on every loop pass and exits when its stop flag is set or its parent dies.
"""

from __future__ import annotations

import os
import time

import numpy as np

from teleopit_teleop.runtime.heartbeat import Heartbeat, HeartbeatWriter
from teleopit_teleop.shm_channel import ShmLatestArray, stop_child

IN_SIZE = 2 * 26 * 3 + 2


def pack_hands(frame) -> np.ndarray:
    """The in-channel row of an :class:`~teleopit_teleop.xr_frame.XRFrame` (an absent hand: zeros, inactive)."""
    row = np.zeros(IN_SIZE)
    for k, hand in enumerate((frame.left_hand, frame.right_hand)):
        if hand is not None:
            row[k * 78 : (k + 1) * 78] = np.asarray(hand.joint_pos_w).reshape(-1)
            row[156 + k] = float(hand.is_active)
    return row


class HandRelax:
    """A hand that goes inactive or absent holds its last command ``hold_s``, then eases to the open pose.

    Per hand ``k`` inactive since ``t0`` with command ``q_held`` then:
    ``q = q_held + (q_open - q_held) * clip((t - t0 - hold_s) / relax_s, 0, 1)``.

    Args:
        q_open: Both hands' open pose (left then right).
        hold_s: Seconds the last command is held.
        relax_s: Seconds of the linear ease to the open pose.
    """

    def __init__(self, q_open: np.ndarray, hold_s: float = 0.5, relax_s: float = 1.0) -> None:
        self.q_open = np.asarray(q_open, float).copy()
        self.hold_s, self.relax_s = hold_s, relax_s
        self._since: list[float | None] = [None, None]
        self._held: list[np.ndarray | None] = [None, None]

    def step(self, q: np.ndarray, active: np.ndarray, now_s: float) -> np.ndarray:
        """``q`` with each inactive hand's part held or eased (``active``: two flags)."""
        n = len(q) // 2
        for k in range(2):
            part = slice(k * n, (k + 1) * n)
            if active[k]:
                self._since[k] = self._held[k] = None
                continue
            if self._since[k] is None:
                self._since[k], self._held[k] = now_s, q[part].copy()
            w = float(np.clip((now_s - self._since[k] - self.hold_s) / self.relax_s, 0.0, 1.0))
            q[part] = self._held[k] + (self.q_open[part] - self._held[k]) * w
        return q


def retarget_row(row: np.ndarray, retargeters: list, q: np.ndarray) -> np.ndarray:
    """Update ``q`` (both hands' active joints) from one in-channel row; inactive or bad hands hold."""
    from teleopit_envs.hands.keypoints import check_keypoints, match_side, openxr26_to_mediapipe21, to_wrist_frame

    n = len(q) // 2
    for k, side in enumerate(("left", "right")):
        if row[156 + k] <= 0:
            continue
        kp = openxr26_to_mediapipe21(row[k * 78 : (k + 1) * 78].reshape(26, 3))
        kp = match_side(kp, side, retargeters[k].kin.hand.config.side)  # mirrored only onto a model of the other side
        if check_keypoints(kp):
            q[k * n : (k + 1) * n] = retargeters[k].retarget(to_wrist_frame(kp)).q
    return q


def hand_process_main(in_name: str, out_name: str, stop_name: str, n: int, q0: list[float], hand: str,
                      max_iter: int, rate_hz: float, parent_pid: int, beat_name: str) -> None:  # fmt: skip
    """Child entry point."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    from teleopit_envs.hands import SlsqpRetargeter, SolverSettings
    from teleopit_envs.hands.sides import side_hands

    settings = SolverSettings(max_iter=max_iter, output_ema=0.92)
    retargeters = [SlsqpRetargeter(h, settings=settings) for h in side_hands(hand)]  # left model, right model
    print(f"hand process: left hand -> {retargeters[0].hand.name}, right hand -> {retargeters[1].hand.name}", flush=True)
    ch_in = ShmLatestArray((IN_SIZE,), name=in_name)
    ch_out = ShmLatestArray((n,), name=out_name)
    ch_stop = ShmLatestArray((1,), name=stop_name)
    heartbeat = HeartbeatWriter(beat_name)
    q = np.asarray(q0, dtype=float).copy()
    relax = HandRelax(q)
    ch_out.publish(q, 0)  # ready
    min_period = 1.0 / rate_hz
    last_seq, last_t = 0, 0.0
    while True:
        heartbeat.beat()
        stop = ch_stop.read()
        if (stop is not None and stop.value[0] > 0) or os.getppid() != parent_pid:
            break
        wait = last_t + min_period - time.monotonic()
        time.sleep(wait if wait > 0 else 0.0005)
        msg = ch_in.read()
        if msg is None or msg.seq == last_seq:
            continue
        last_seq, last_t = msg.seq, time.monotonic()
        q = relax.step(retarget_row(msg.value, retargeters, q), msg.value[156:158] > 0, last_t)
        ch_out.publish(q, msg.stamp_ns)


class HandProcess:
    """Parent side of the hand process."""

    def __init__(self, hand: str, num_joints: int, q0: np.ndarray, rate_hz: float = 60.0, max_iter: int = 12) -> None:
        self.hand, self.n, self.q0, self.rate_hz, self.max_iter = hand, num_joints, np.asarray(q0, float), rate_hz, max_iter
        self.ch_in = ShmLatestArray((IN_SIZE,))
        self.ch_out = ShmLatestArray((num_joints,))
        self.ch_stop = ShmLatestArray((1,))
        self.heartbeat = Heartbeat()
        self.process = None
        self._seq = 0

    def start(self) -> None:
        import multiprocessing as mp

        self.ch_stop.publish(np.zeros(1))
        self.process = mp.get_context("spawn").Process(
            target=hand_process_main, name="teleop-hands", daemon=True,
            args=(self.ch_in.name, self.ch_out.name, self.ch_stop.name, self.n, self.q0.tolist(), self.hand,
                  self.max_iter, self.rate_hz, os.getpid(), self.heartbeat.name),
        )  # fmt: skip
        self.heartbeat.started()
        self.process.start()

    @property
    def alive(self) -> bool:
        return self.process is not None and self.process.is_alive()

    def ready(self) -> bool:
        """The child has built its retargeters (published its first command)."""
        return self.ch_out.read() is not None

    def submit(self, frame, stamp_ns: int) -> None:
        self.ch_in.publish(pack_hands(frame), stamp_ns)

    def take(self):
        """The newest command if new: ``Stamped`` (q, arrival stamp of its frame), else ``None``."""
        try:
            msg = self.ch_out.read()
        except TimeoutError:  # the child stopped mid-write (its heartbeat tells whether it is stalled)
            return None
        if msg is None or msg.seq == self._seq or msg.stamp_ns == 0:
            return None
        self._seq = msg.seq
        return msg

    def close(self) -> None:
        stop_child(self.process, self.ch_stop)  # a stopped (SIGSTOP) child ends at the SIGKILL
        for ch in (self.ch_in, self.ch_out, self.ch_stop):
            ch.close()
            ch.unlink()
        self.heartbeat.close()
