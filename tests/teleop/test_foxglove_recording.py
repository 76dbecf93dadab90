"""A recording opened by Foxglove's own MCAP reader (``@mcap/core`` in Node) fills Foxglove's panels: image,
log (``foxglove.Log`` from ``/events``), transforms (``foxglove.FrameTransforms``: world -> pelvis -> tracked
links and the neck camera) and the scene, every such message valid against Foxglove's published JSON schema
(``@foxglove/schemas``), and ``/xr/raw`` with numeric poses.

``tests/teleop/foxglove_reader/`` pins the npm packages; the first run installs them with ``npm ci``
(``node_modules`` is ignored by git). Without Node/npm, or without the npm registry, the test skips and says so.
"""

from __future__ import annotations

import io
import json
import shutil
import subprocess
from pathlib import Path

import mujoco
import numpy as np
import pytest
from PIL import Image

from teleopit_envs.robots import g1_constants as g1
from teleopit_teleop.bridge.tracking import encode_tracking
from teleopit_teleop.recording import topics as T
from teleopit_teleop.recording.foxglove import CAMERA_FRAME, FOXGLOVE_TOPICS, kinematic_model
from teleopit_teleop.recording.mcap_writer import McapRecorder

READER_DIR = Path(__file__).with_name("foxglove_reader")
TICK_NS = 33_333_333


def _node_reader() -> list[str]:
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("Foxglove's MCAP reader runs in Node: node/npm are not installed")
    if not (READER_DIR / "node_modules" / "@mcap" / "core").exists():
        proc = subprocess.run(
            [npm, "ci", "--no-audit", "--no-fund"], cwd=READER_DIR, check=False, capture_output=True, text=True, timeout=300
        )
        if proc.returncode != 0:
            pytest.skip(f"npm ci in {READER_DIR} failed (no npm registry?): {proc.stderr.strip()[-500:]}")
    # coreutils' timeout bounds the reader by itself (once, under a fully loaded suite, a reader ran on for 17 min
    # past subprocess.run's own timeout); the Python timeout stays as a second bound.
    guard = [t, "-k", "5", "100"] if (t := shutil.which("timeout")) else []
    return [*guard, node, str(READER_DIR / "read_mcap.mjs")]


def _state(k: int) -> dict:
    q = 0.3 * np.sin(0.2 * k + np.arange(43.0))
    return T.robot_state_msg(
        0, q, np.zeros(43), np.array([0.02 * k, 0.01 * k, 0.78]), np.array([np.cos(0.05 * k), 0, 0, np.sin(0.05 * k)]), "MOCAP"
    )


@pytest.fixture(scope="module")
def foxglove_view(tmp_path_factory, short_session):
    cmd = _node_reader()
    path = tmp_path_factory.mktemp("foxglove") / "session.mcap"
    buf = io.BytesIO()
    Image.fromarray(np.full((240, 320, 3), 90, np.uint8)).save(buf, "JPEG")
    states = []
    with McapRecorder(path) as rec:
        assert rec.views is not None and rec.views.unavailable is None
        for k in range(30):
            t = 1_000_000_000 + k * TICK_NS
            states.append(_state(k))
            rec.write(T.ROBOT_STATE, {**states[-1], "timestamp_ns": t}, t)
            rec.write(T.XR_RAW, T.xr_raw_msg(t, encode_tracking(short_session.frames[k])), t)
            if k % 3 == 0:
                rec.write(T.CAMERA_NECK, T.compressed_image_msg(t, buf.getvalue()), t)
            if k in (2, 20):
                detail = "STANDING -> MOCAP" if k == 2 else "MOCAP -> DAMPING (fall)"
                rec.write(T.EVENTS, T.event_msg(t, "mode", detail), t)
    proc = subprocess.run([*cmd, str(path)], check=False, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout), states


def test_image_log_transform_and_scene_channels_have_valid_messages(foxglove_view):
    out, _ = foxglove_view
    assert out["foxgloveSchemasKnown"] > 40  # the published schemas were loaded
    ch = {c["topic"]: c for c in out["channels"]}
    expected = {"/camera/neck/compressed": ("foxglove.CompressedImage", 10), "/log": ("foxglove.Log", 2),
                "/tf": ("foxglove.FrameTransforms", 30), "/scene": ("foxglove.SceneUpdate", 30)}  # fmt: skip
    for topic, (schema, n) in expected.items():
        assert ch[topic]["schema"] == schema and ch[topic]["messageEncoding"] == "json", topic
        assert ch[topic]["messages"] == n and ch[topic]["invalid"] == 0, (topic, ch[topic]["firstError"])
    assert {t.topic for t in FOXGLOVE_TOPICS} <= set(ch)
    assert out["imageBytes"] > 100
    assert out["firstLog"]["message"] == "mode: STANDING -> MOCAP" and out["firstLog"]["level"] == 2  # INFO
    assert out["firstLog"]["timestamp"] == {"sec": 1, "nsec": 2 * TICK_NS}
    assert out["lastLog"]["message"] == "mode: MOCAP -> DAMPING (fall)" and out["lastLog"]["level"] == 3  # WARNING


def test_transform_tree_places_the_links_as_mujoco_does(foxglove_view):
    out, states = foxglove_view
    frames = {*g1.TRACKED_BODIES, CAMERA_FRAME}
    assert set(out["tfParents"]) == frames and all(out["tfReachesWorld"].values())
    assert out["tfParents"]["pelvis"] == "world" and out["tfParents"]["left_knee_link"] == "left_hip_roll_link"
    assert out["firstTfTranslation"] != out["lastTfTranslation"]  # the robot moves
    # Composed in Node along the tree, the last /tf matches MuJoCo's full forward pass of the last state.
    m = kinematic_model()
    d = mujoco.MjData(m)
    s = states[-1]
    root = m.jnt_qposadr[m.body("pelvis").jntadr[0]]
    d.qpos[root : root + 3], d.qpos[root + 3 : root + 7] = s["root_pos_w"], s["root_quat_w"]
    for i, name in enumerate(g1.JOINT_NAMES):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = s["joint_pos"][i]
    for name, v in zip(("neck_yaw", "neck_pitch"), s["joint_pos"][-2:]):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = v
    mujoco.mj_forward(m, d)
    for name in g1.TRACKED_BODIES:
        p = out["tfWorldPositions"][name]
        np.testing.assert_allclose([p["x"], p["y"], p["z"]], d.xpos[m.body(name).id], atol=1e-5, err_msg=name)
    cam = m.camera(CAMERA_FRAME).id
    p = out["tfWorldPositions"][CAMERA_FRAME]
    np.testing.assert_allclose([p["x"], p["y"], p["z"]], d.cam_xpos[cam], atol=1e-5)
    # Optical convention: the frame's +z is where the camera looks (MuJoCo's -z), its +y is down (MuJoCo's -y).
    r = out["tfWorldRotations"][CAMERA_FRAME]
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.array([r["w"], r["x"], r["y"], r["z"]]))
    np.testing.assert_allclose(rot.reshape(3, 3)[:, 2], -d.cam_xmat[cam].reshape(3, 3)[:, 2], atol=1e-5)
    np.testing.assert_allclose(rot.reshape(3, 3)[:, 1], -d.cam_xmat[cam].reshape(3, 3)[:, 1], atol=1e-5)
    assert out["sceneSpheres"] == len(frames) and out["sceneLinePoints"] == 2 * (len(frames) - 1)


def test_xr_raw_has_a_schema_and_numeric_poses(foxglove_view, short_session):
    out, _ = foxglove_view
    ch = {c["topic"]: c for c in out["channels"]}["/xr/raw"]
    assert ch["schema"] == "teleopit.XRRaw" and ch["schemaBytes"] > 500 and ch["messages"] == 30
    assert out["xrBodyCount"] == 24 and out["xrHeadType"] == "number"
    body0 = short_session.frames[0].body_pose7_u[0]
    got = out["xrBody0"]
    np.testing.assert_allclose([got["position"][k] for k in "xyz"], body0[:3], atol=1e-6)
    np.testing.assert_allclose([got["orientation"][k] for k in "xyzw"], body0[3:], atol=1e-6)
