"""The meshcat viewer in its own process (``teleopit teleop --viewer meshcat``).

Parent side (:class:`ViewerProcess`, driven by the runtime's non-critical ``viewer`` worker): it
publishes the newest robot state row and reference row into shared memory
(:class:`~teleopit_teleop.shm_channel.ShmLatestArray`, latest only, never blocking) and reads the
child's status (ports, updates sent, frames skipped, CPU time). Control never waits on it.

Child (:func:`viewer_process_main`, spawned): builds the viewer model (G1 + hands with meshes + neck),
starts :class:`~teleopit_teleop.viewer.server.LocalMeshcatServer` on 127.0.0.1 (free ports, in this
process), sends the geometry once, then at ``rate_hz`` (tornado ``PeriodicCallback``) turns the
newest rows into ``set_transform`` commands for the bodies that moved. While a browser has not drained
its socket the frame is skipped (latest-only: the next frame carries the newest pose; counted). The
child stops when its stop flag is set or its parent died (checked every 0.1 s); both servers close
with it, and a killed child takes its sockets with it (no separate server process exists).

The child beats a heartbeat (:mod:`teleopit_teleop.runtime.heartbeat`) on every pass of its loop, the
skipped frames of a backlogged browser included, and from its stop watcher (every 0.1 s); the
``viewer`` worker checks it on every tick (:func:`~teleopit_teleop.runtime.heartbeat.check_child`): a
child silent for 3 s (60 s before its first beat) is reported (``child_stalled``), killed and restarted.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time

import numpy as np
from tornado.ioloop import PeriodicCallback

from teleopit_teleop.runtime.heartbeat import HEARTBEAT_PERIOD_S, Heartbeat, HeartbeatWriter
from teleopit_teleop.shm_channel import ShmLatestArray, stop_child
from teleopit_teleop.viewer.config import ViewerConfig
from teleopit_teleop.viewer.model import build_viewer_model, row_dim
from teleopit_teleop.viewer.mujoco_viewer import mujoco_viewer_main
from teleopit_teleop.viewer.scene import RobotScene
from teleopit_teleop.viewer.server import LocalMeshcatServer
from teleopit_teleop.viewer.status import (
    EXIT_BAD_ROWS,
    FAILED,
    READY,
    STATUS_DIM,
    STATUS_FIELDS,
    S,
    mark_ready,
    mark_update,
)


def robot_row(meas) -> np.ndarray:
    """The state row of a :class:`~teleopit_teleop.robot.base.RobotMeasurement` (root 7, body 29, hands, neck 2)."""
    return np.concatenate([meas.root_pos_w, meas.root_quat_w, meas.joint_pos, meas.hand_pos, meas.neck_pos])


def viewer_process_main(robot_name: str, ref_name: str, status_name: str, stop_name: str, hand: str | None,
                        num_hand_joints: int, config: ViewerConfig, parent_pid: int, beat_name: str) -> None:  # fmt: skip
    """Child entry point (see the module docstring)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    heartbeat = HeartbeatWriter(beat_name)
    status_ch = ShmLatestArray((STATUS_DIM,), name=status_name)
    stop_ch = ShmLatestArray((1,), name=stop_name)
    status = np.zeros(STATUS_DIM)
    t0 = time.monotonic()
    model, hand_joints = build_viewer_model(hand)
    scene = RobotScene(model, hand_joints, tol=config.tol, mesh_cell=config.mesh_cell_m)
    if scene.rows.dim != row_dim(num_hand_joints):
        print(f"viewer: the robot has {num_hand_joints} hand joints, the viewer model of hand {hand!r} "
              f"has {len(hand_joints)}", file=sys.stderr)  # fmt: skip
        status[S["state"]] = FAILED
        status_ch.publish(status)
        sys.exit(EXIT_BAD_ROWS)
    robot_ch = ShmLatestArray((scene.rows.dim,), name=robot_name)
    ref_ch = ShmLatestArray((1 + scene.rows.dim,), name=ref_name)
    server = LocalMeshcatServer(config.zmq_port, config.web_port)
    for cmd in scene.load_commands():
        server.send(cmd)
    mark_ready(status, time.monotonic() - t0, server.zmq_port, server.web_port, server.sent)
    status_ch.publish(status)
    heartbeat.beat()
    seen = {"robot": 0, "ref": 0}

    def update() -> None:
        heartbeat.beat()  # also while the browser is backlogged: the loop is alive
        if server.backlogged():
            status[S["skipped"]] += 1
            return
        cmds = []
        msg = robot_ch.read()
        if msg is not None and msg.seq != seen["robot"]:
            seen["robot"] = msg.seq
            cmds += scene.robot_commands(msg.value)
        ref = ref_ch.read()
        if ref is not None and ref.seq != seen["ref"]:
            seen["ref"] = ref.seq
            cmds += scene.reference_commands(ref.value[1:] if ref.value[0] > 0 else None)
        for cmd in cmds:
            server.send(cmd)
        mark_update(status, server.clients, server.sent)
        status_ch.publish(status)

    def watch() -> None:
        heartbeat.beat()
        stop = stop_ch.read()
        if (stop is not None and stop.value[0] > 0) or os.getppid() != parent_pid:
            server.stop()

    ticker = PeriodicCallback(update, 1000.0 / config.rate_hz)
    watcher = PeriodicCallback(watch, 100.0)
    ticker.start()
    watcher.start()
    try:
        server.run()
    finally:
        ticker.stop()
        watcher.stop()
        server.close()
        for ch in (robot_ch, ref_ch, status_ch, stop_ch, heartbeat.channel):
            ch.close()


class ViewerProcess:
    """Parent side: owns the shared-memory channels and the child (see the module docstring).

    Args:
        num_hand_joints: Active hand joints of the robot (both hands), i.e. the rows' hand part.
        hand: Hand config on both wrists (``None``: no hands).
        config: Viewer settings.
        kind: ``meshcat`` (browser, :func:`viewer_process_main`) or ``mujoco``
            (window, :func:`~teleopit_teleop.viewer.mujoco_viewer.mujoco_viewer_main`).
    """

    def __init__(self, num_hand_joints: int, hand: str | None = "linkerhand_l6_right", config: ViewerConfig | None = None,
                 kind: str = "meshcat") -> None:  # fmt: skip
        if kind not in ("meshcat", "mujoco"):
            raise ValueError(f"ViewerProcess.kind={kind!r}; valid: meshcat, mujoco")
        self.kind = kind
        self.config = config or ViewerConfig()
        self.hand = hand
        self.num_hand_joints = int(num_hand_joints)
        self.dim = row_dim(self.num_hand_joints)
        self.robot = ShmLatestArray((self.dim,))
        self.reference = ShmLatestArray((1 + self.dim,))
        self.status = ShmLatestArray((STATUS_DIM,))
        self.stop_flag = ShmLatestArray((1,))
        self.heartbeat = Heartbeat(period_s=max(HEARTBEAT_PERIOD_S, 1.0 / self.config.rate_hz))  # a beat per frame at least
        self.process = None
        self.starts = 0
        self._no_ref = np.zeros(1 + self.dim)
        self._final: np.ndarray | None = None

    def start(self) -> None:
        """Spawn the child (a restart gets fresh ports; meshcat's search usually finds the same ones)."""
        self.stop_flag.publish(np.zeros(1))
        self.status.publish(np.zeros(STATUS_DIM))
        ctx = mp.get_context("spawn")
        target = mujoco_viewer_main if self.kind == "mujoco" else viewer_process_main
        self.process = ctx.Process(target=target, name=f"teleop-viewer-{self.kind}", daemon=True,
                                   args=(self.robot.name, self.reference.name, self.status.name, self.stop_flag.name,
                                         self.hand, self.num_hand_joints, self.config, os.getpid(),
                                         self.heartbeat.name))  # fmt: skip
        self.process.start()
        self.heartbeat.started()
        self.starts += 1

    @property
    def alive(self) -> bool:
        return self.process is not None and self.process.is_alive()

    @property
    def exitcode(self) -> int | None:
        return None if self.process is None else self.process.exitcode

    def field(self, name: str) -> float:
        """One status field (:data:`STATUS_FIELDS`)."""
        return float(self.state()[S[name]])

    def state(self) -> np.ndarray:
        """The child's status vector (see :data:`STATUS_DIM`; after :meth:`close`, the last one)."""
        if self._final is not None:
            return self._final
        msg = self.status.read()
        return msg.value if msg is not None else np.zeros(STATUS_DIM)

    def ready(self) -> bool:
        """The servers are up and the geometry is loaded."""
        return self.field("state") == READY

    @property
    def web_url(self) -> str | None:
        """``http://127.0.0.1:<port>/static/`` once ready (meshcat)."""
        port = int(self.field("web_port"))
        return f"http://127.0.0.1:{port}/static/" if self.ready() and port > 0 else None

    @property
    def zmq_url(self) -> str | None:
        """meshcat's command socket (``meshcat.Visualizer(zmq_url=...)`` drives the same scene)."""
        port = int(self.field("zmq_port"))
        return f"tcp://127.0.0.1:{port}" if self.ready() and port > 0 else None

    def stats(self) -> dict:
        """The child's counters since its current start: updates and their rate, skipped frames, browsers,
        load time, commands sent, CPU seconds and CPU share (cores) of the drawing loop after loading."""
        s = {name: float(v) for name, v in zip(STATUS_FIELDS, self.state(), strict=True)}
        span = s["t_last"] - s["t_ready"]
        return {"kind": self.kind, "starts": self.starts, "ready": s["state"] == READY, "web_url": self.web_url,
                "updates": int(s["updates"]), "rate_hz": (s["updates"] - 1) / span if s["updates"] > 1 and span > 0 else 0.0,
                "skipped": int(s["skipped"]), "clients": int(s["clients"]), "load_s": s["load_s"],
                "commands": int(s["commands"]), "cpu_s": s["cpu_s"],
                "cpu_cores": (s["cpu_s"] - s["cpu_ready_s"]) / span if span > 0 else 0.0}  # fmt: skip

    def publish_robot(self, row: np.ndarray) -> None:
        self.robot.publish(row)

    def publish_reference(self, row: np.ndarray | None) -> None:
        """The reference row, or ``None`` (no reference: the skeleton is hidden)."""
        if row is None:
            self.reference.publish(self._no_ref)
        else:
            self.reference.publish(np.concatenate([[1.0], row]))

    def wait_ready(self, timeout_s: float = 30.0) -> bool:
        """Block until :meth:`ready` (or the child died / the timeout passed)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if self.ready():
                return True
            if self.process is not None and self.process.exitcode is not None:
                return False
            time.sleep(0.05)
        return False

    def stop(self, timeout_s: float = 3.0) -> None:
        """Ask the child to stop (it closes both servers), then make sure it is gone."""
        stop_child(self.process, self.stop_flag, timeout_s)

    def close(self) -> None:
        """Stop the child, keep its last status, release the shared memory."""
        if self._final is not None:
            return
        self.stop()
        self._final = self.state().copy()
        for ch in (self.robot, self.reference, self.status, self.stop_flag):
            ch.close()
            ch.unlink()
        self.heartbeat.close()
