"""``--viewer mujoco``: MuJoCo's own passive viewer window, in the viewer's process.

Same parent side and shared-memory rows as the meshcat viewer (:class:`~teleopit_teleop.viewer.process.ViewerProcess`
with ``kind="mujoco"``); the child opens ``mujoco.viewer.launch_passive`` on the viewer model (G1 +
hands with meshes + neck), and at ``rate_hz`` writes the newest robot row into ``qpos``, runs
``mj_kinematics`` and ``sync()``s; the reference's tracked links are drawn as translucent spheres in
the viewer's user scene. Closing the window ends the child (the runtime restarts it, as for any
non-critical helper). It needs a display: :func:`display_error` says why not, and the CLI exits 2 with
that line instead of starting (headless machines: use ``--viewer meshcat``).
"""

from __future__ import annotations

import os
import sys
import threading
import time

import numpy as np

from teleopit_teleop.runtime.heartbeat import HeartbeatWriter
from teleopit_teleop.shm_channel import ShmLatestArray
from teleopit_teleop.viewer.status import EXIT_BAD_ROWS, FAILED, STATUS_DIM, S, mark_ready, mark_update


def display_error() -> str | None:
    """Why a window cannot open here (``None``: a display is available)."""
    if sys.platform == "darwin" or os.name == "nt":
        return None
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    return (
        "--viewer mujoco needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); use --viewer meshcat on a headless machine"
    )


def mujoco_viewer_main(robot_name: str, ref_name: str, status_name: str, stop_name: str, hand: str | None,
                       num_hand_joints: int, config, parent_pid: int, beat_name: str) -> None:  # fmt: skip
    """Child entry point (see the module docstring)."""
    os.environ.pop("MUJOCO_GL", None)  # the window uses GLFW; an inherited MUJOCO_GL=egl is for offscreen rendering
    # mujoco (and the modules that import it) only now: the GL backend is chosen at its import
    import mujoco
    import mujoco.viewer

    from teleopit_teleop.viewer.model import RowToQpos, build_viewer_model, row_dim
    from teleopit_teleop.viewer.scene import REFERENCE_OPACITY

    heartbeat = HeartbeatWriter(beat_name)
    status_ch = ShmLatestArray((STATUS_DIM,), name=status_name)
    stop_ch = ShmLatestArray((1,), name=stop_name)
    status = np.zeros(STATUS_DIM)
    t0 = time.monotonic()
    model, hand_joints = build_viewer_model(hand)
    rows = RowToQpos(model, hand_joints)
    if rows.dim != row_dim(num_hand_joints):
        print(f"viewer: the robot has {num_hand_joints} hand joints, the viewer model has {len(hand_joints)}", file=sys.stderr)
        status[S["state"]] = FAILED
        status_ch.publish(status)
        sys.exit(EXIT_BAD_ROWS)
    robot_ch = ShmLatestArray((rows.dim,), name=robot_name)
    ref_ch = ShmLatestArray((1 + rows.dim,), name=ref_name)
    data, ref_data = mujoco.MjData(model), mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
    with handle.lock():  # follow the pelvis from the front-left
        handle.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        handle.cam.trackbodyid = model.body("pelvis").id
        handle.cam.distance, handle.cam.elevation, handle.cam.azimuth = 3.0, -15.0, 150.0
    mark_ready(status, time.monotonic() - t0)
    status_ch.publish(status)
    period = 1.0 / config.rate_hz
    rgba = np.array([1.0, 0.5, 0.05, REFERENCE_OPACITY], dtype=np.float32)
    try:
        while handle.is_running():
            heartbeat.beat()
            stop = stop_ch.read()
            if (stop is not None and stop.value[0] > 0) or os.getppid() != parent_pid:
                break
            time.sleep(period)
            msg, ref = robot_ch.read(), ref_ch.read()
            with handle.lock():
                if msg is not None:
                    rows(msg.value, data.qpos)
                    mujoco.mj_kinematics(model, data)
                handle.user_scn.ngeom = 0
                if ref is not None and ref.value[0] > 0:
                    rows(ref.value[1:], ref_data.qpos, body_only=True)
                    mujoco.mj_kinematics(model, ref_data)
                    for p in ref_data.xpos[rows.idx.tracked_body_ids]:
                        g = handle.user_scn.geoms[handle.user_scn.ngeom]
                        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.035, 0, 0]), p, np.eye(3).ravel(), rgba)
                        handle.user_scn.ngeom += 1
            handle.sync()
            mark_update(status, 1, 0)
            status_ch.publish(status)
    finally:
        handle.close()
        for t in threading.enumerate():  # the window's thread: let it tear GLFW down before the interpreter exits
            if t is not threading.main_thread():
                t.join(3.0)
        for ch in (robot_ch, ref_ch, status_ch, stop_ch, heartbeat.channel):
            ch.close()
