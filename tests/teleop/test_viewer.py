"""The live viewer: geometry and transforms, 127.0.0.1-only servers on free ports that stop on close,
a real headless browser (Debian's chromium) showing the robot, and a viewer death inside a teleop run."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
import urllib.request

import mujoco
import numpy as np
import pytest

pytest.importorskip("meshcat", reason="meshcat is not installed (the [teleop] extra)")

from teleopit_envs.robots import g1_constants as g1
from teleopit_teleop.viewer.geometry import bone_matrix, capsule_mesh, cluster_mesh, pose_matrix
from teleopit_teleop.viewer.model import ViewerModelError, build_viewer_model, row_dim
from teleopit_teleop.viewer.process import ViewerConfig, ViewerProcess
from teleopit_teleop.viewer.scene import REFERENCE, ROBOT, RobotScene, camera_commands

HAND = "linkerhand_l6_right"


def _hand_available() -> bool:
    try:
        from teleopit_envs.hands.model import load_hand

        load_hand(HAND, meshes=True)
        return True
    except Exception:  # noqa: BLE001 - model files absent
        return False


needs_hand = pytest.mark.skipif(not _hand_available(), reason=f"hand model {HAND} not found under the shared data")


@pytest.fixture(scope="module")
def scene() -> RobotScene:
    model, joints = build_viewer_model(HAND if _hand_available() else None)
    return RobotScene(model, joints, mesh_cell=0.003)


def _row(root=(0.0, 0.0, 0.79), hands=0.0, n_hand=12) -> np.ndarray:
    q = g1.default_joint_pos()
    return np.concatenate([root, [1.0, 0.0, 0.0, 0.0], q, np.full(n_hand, hands), [0.3, 0.2]])


# ----------------------------------------------------------------------------------------- pure geometry
def test_pose_matrix_matches_mujoco_and_bone_matrix_maps_the_unit_cylinder():
    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    m = pose_matrix([1, 2, 3], q)
    np.testing.assert_allclose(m[:3, :3], mat.reshape(3, 3), atol=1e-12)
    np.testing.assert_allclose(m[:3, 3], [1, 2, 3])
    a, b = np.array([0.1, -0.2, 0.5]), np.array([0.4, 0.3, 0.1])
    bm = bone_matrix(a, b)
    np.testing.assert_allclose(bm @ [0, -0.5, 0, 1], [*a, 1], atol=1e-12)  # the cylinder's ends land on a and b
    np.testing.assert_allclose(bm @ [0, 0.5, 0, 1], [*b, 1], atol=1e-12)
    radial = bm[:3, :3] @ [1, 0, 0]
    assert abs(np.linalg.norm(radial) - 1) < 1e-12 and abs(radial @ (b - a)) < 1e-12  # radius kept, perpendicular
    assert np.linalg.det(bm[:3, :3] / np.array([1, np.linalg.norm(b - a), 1])) == pytest.approx(1.0)


def test_cluster_mesh_stays_within_a_cell_and_capsule_mesh_is_a_capsule():
    v, f = capsule_mesh(0.05, 0.1, segments=24, rings=6)
    r = np.hypot(v[:, 0], v[:, 1])
    zc = np.clip(v[:, 2], -0.1, 0.1)
    np.testing.assert_allclose(np.hypot(r, v[:, 2] - zc), 0.05, atol=1e-12)  # every vertex 5 cm from the axis segment
    assert f.max() < len(v) and len(f) == 2 * 24 * 13
    same_v, same_f = cluster_mesh(v, f, 0.0)
    assert np.array_equal(same_v, v) and np.array_equal(same_f, f)
    cell = 0.02
    cv, cf = cluster_mesh(v, f, cell)
    assert len(cv) < len(v) and len(cf) < len(f) and cf.max() < len(cv)
    d_out = np.linalg.norm(cv[:, None] - v[None], axis=2)
    assert d_out.min(axis=1).max() <= np.sqrt(3) * cell  # each new vertex near an old one
    assert d_out.min(axis=0).max() <= np.sqrt(3) * cell  # each old vertex near a new one
    assert np.all((cf[:, 0] != cf[:, 1]) & (cf[:, 1] != cf[:, 2]) & (cf[:, 0] != cf[:, 2]))
    assert len(np.unique(np.sort(cf, axis=1), axis=0)) == len(cf)


def test_camera_commands_in_meshcat_rotated_frame():
    tf, prop = camera_commands(np.array([1.0, 2.0, 3.0]))
    assert tf["path"] == "/Cameras/default" and np.allclose(tf["matrix"], np.eye(4).reshape(-1))
    # rotated frame = +90 deg about x: (x, y, z)_rotated -> (x, -z, y)_world, so world (1, 2, 3) is (1, 3, -2)
    assert prop["path"] == "/Cameras/default/rotated/<object>" and prop["value"] == [1.0, 3.0, -2.0]


# ----------------------------------------------------------------------------------------- model and scene
@needs_hand
def test_rows_map_to_qpos_with_coupled_fingers_and_hand_meshes_at_the_fingertips(scene):
    from teleopit_envs.hands.model import load_hand

    m = scene.model
    hand = load_hand(HAND)
    q_active = np.linspace(0.2, 0.9, 6) * hand.coupling.upper
    row = np.concatenate([[0.1, -0.2, 0.8], [0.96, 0.0, 0.0, 0.28], g1.default_joint_pos(), np.zeros(6), q_active, [0.3, 0.2]])
    qpos = scene.rows(row, np.zeros(m.nq))
    np.testing.assert_allclose(qpos[3:7], row[3:7] / np.linalg.norm(row[3:7]))
    full = hand.coupling.expand(q_active)  # the hand model's own coupling map (teleopit_envs)
    for j in range(hand.model.njnt):
        name = hand.model.joint(j).name
        assert qpos[m.jnt_qposadr[m.joint(f"right_hand_{name}").id]] == pytest.approx(full[hand.model.jnt_qposadr[j]], abs=1e-9)
    for name, value in zip(("neck_yaw", "neck_pitch"), (0.3, 0.2), strict=True):
        assert qpos[m.jnt_qposadr[m.joint(name).id]] == value
    with pytest.raises(ViewerModelError, match=r"shape \(49,\)"):
        scene.rows(row[:-1], qpos)
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    for side in ("left", "right"):  # each fingertip keypoint site lies on its finger's (copied) mesh
        for tip, body in (("index_tip", "index_distal"), ("thumb_tip", "thumb_distal"), ("little_tip", "pinky_distal")):
            site = d.site_xpos[m.site(f"{side}_hand_kp_{tip}").id]
            geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body(f"{side}_hand_{body}").id and m.geom_type[g] == 7]
            assert len(geoms) == 1
            g = geoms[0]
            mid = m.geom_dataid[g]
            verts = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
            world = verts @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
            assert np.linalg.norm(world - site, axis=1).min() < 0.006, (side, tip)


@needs_hand
def test_left_hand_meshes_are_the_right_ones_mirrored(scene):
    """The left wrist carries the mirrored model, so its copied meshes are reflected: with a mirror-symmetric
    row every left vertex is its right twin's at ``y -> -y`` (up to the G1's 10 µm shoulder offset) and every
    face normal the right one's reflected (the faces' winding reversed: outward still)."""
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[:] = scene.rows(_row(root=(0.0, 0.0, 0.79), hands=0.5), np.zeros(m.nq))
    mujoco.mj_kinematics(m, d)
    mirror = np.array([1.0, -1.0, 1.0])
    offset = d.xpos[m.body("left_shoulder_pitch_link").id] - mirror * d.xpos[m.body("right_shoulder_pitch_link").id]

    def world(mesh: str) -> tuple[np.ndarray, np.ndarray]:
        mid = m.mesh(mesh).id
        g = int(np.flatnonzero(m.geom_dataid == mid)[0])
        verts = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        faces = m.mesh_face[m.mesh_faceadr[mid] : m.mesh_faceadr[mid] + m.mesh_facenum[mid]]
        v = verts @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        return v, np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])

    meshes = [m.mesh(i).name for i in range(m.nmesh) if m.mesh(i).name.startswith("viewer_left_hand_")]
    assert meshes
    for name in meshes:
        (vl, nl), (vr, nr) = world(name), world(name.replace("_left_", "_right_"))
        np.testing.assert_allclose(vl, mirror * vr + offset, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(nl, mirror * nr, atol=1e-9, err_msg=name)


def test_scene_sends_moved_bodies_only(scene):
    m = scene.model
    row = _row()
    scene.resend_all()
    first = scene.robot_commands(row)
    assert {c["path"] for c in first} == set(scene.body_paths)
    assert scene.robot_commands(row) == []  # nothing moved, nothing sent
    knee = m.body("left_knee_link").id
    moved = row.copy()
    moved[7 + g1.JOINT_NAMES.index("left_knee_joint")] += 0.3

    def below_knee(b):
        while b > 0:
            if b == knee:
                return True
            b = int(m.body_parentid[b])
        return False

    expected = {p for b, p in zip(scene.bodies, scene.body_paths, strict=True) if below_knee(int(b))}
    got = {c["path"] for c in scene.robot_commands(moved)}
    assert got == expected and len(got) >= 3  # the knee link (its joint turns it) and the links below it
    cmd = next(c for c in scene.robot_commands(row) if c["path"].endswith("left_ankle_roll_link"))
    d = mujoco.MjData(m)
    scene.rows(row, d.qpos)
    mujoco.mj_kinematics(m, d)
    b = m.body("left_ankle_roll_link").id
    mat = np.array(cmd["matrix"]).reshape(4, 4).T  # column-major, as meshcat's SetTransform
    np.testing.assert_allclose(mat[:3, 3], d.xpos[b], atol=1e-12)
    np.testing.assert_allclose(mat[:3, :3], d.xmat[b].reshape(3, 3), atol=1e-12)


def test_reference_skeleton_is_the_reference_fk(scene):
    from teleopit_teleop.reference_processor import G1Kinematics, RefPose

    rng = np.random.default_rng(1)
    q = g1.default_joint_pos() + rng.uniform(-0.3, 0.3, g1.NUM_JOINTS)
    quat = np.array([0.9, 0.1, -0.05, 0.3])
    quat /= np.linalg.norm(quat)
    row = np.concatenate([[0.3, 0.4, 0.75], quat, q, np.zeros(len(scene.rows.hand_adr)), [0.0, 0.0]])
    expected, _ = G1Kinematics()(RefPose(np.array([0.3, 0.4, 0.75]), quat, q))  # the bare G1 (another model)
    np.testing.assert_allclose(scene.reference_points(row), expected, atol=1e-9)
    assert scene.reference_commands(None) == []  # hidden and still hidden: nothing to send
    cmds = scene.reference_commands(row)
    assert cmds[-1] == {"type": "set_property", "path": REFERENCE, "property": "visible", "value": True}
    assert len(cmds) == 1 + len(scene.tracked) + len(scene.bones) and len(scene.bones) == len(scene.tracked) - 1
    assert scene.reference_commands(None)[-1]["value"] is False


# ----------------------------------------------------------------------------------------- servers
def _serve_in_thread():
    from teleopit_teleop.viewer.server import LocalMeshcatServer

    box = {}
    ready = threading.Event()

    def run():
        box["server"] = LocalMeshcatServer()
        ready.set()
        box["server"].run()
        box["server"].close()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    assert ready.wait(10)
    return box["server"], t


def _listening(pid: int) -> list:
    import psutil

    return [c for c in psutil.Process(pid).net_connections(kind="inet") if c.status == "LISTEN"]


def test_server_loopback_only_free_ports_and_closed_on_close():
    pytest.importorskip("psutil")
    a, ta = _serve_in_thread()
    b, tb = _serve_in_thread()  # same search start: must find other ports
    try:
        assert {a.zmq_port, a.web_port}.isdisjoint({b.zmq_port, b.web_port})
        ports = {a.zmq_port, a.web_port, b.zmq_port, b.web_port}
        mine = [c for c in _listening(os.getpid()) if c.laddr.port in ports]
        assert {c.laddr.port for c in mine} == ports and {c.laddr.ip for c in mine} == {"127.0.0.1"}
        page = urllib.request.urlopen(a.web_url, timeout=10).read().decode()
        assert a.web_url.startswith("http://127.0.0.1:") and "MeshCat" in page
    finally:
        for s, t in ((a, ta), (b, tb)):
            s.stop()
            t.join(10)
    assert not ta.is_alive() and not tb.is_alive() and a.closed and b.closed
    # Both servers' sockets are closed. ZeroMQ closes its listening socket on its own I/O thread after
    # ``close(linger=0)`` returns, so allow it a moment (seen here: still listed once under full-suite load).
    deadline = time.monotonic() + 10.0
    while [c for c in _listening(os.getpid()) if c.laddr.port in ports] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [c for c in _listening(os.getpid()) if c.laddr.port in ports]


@pytest.fixture(scope="module")
def viewer():
    v = ViewerProcess(12, HAND, ViewerConfig(rate_hz=30.0))
    v.start()
    assert v.wait_ready(90), f"viewer did not start (exit code {v.exitcode})"
    yield v
    v.close()


def test_viewer_process_binds_loopback_only_and_runs_no_other_process(viewer):
    import psutil

    listening = _listening(viewer.process.pid)
    s = viewer.stats()
    assert {c.laddr.port for c in listening} == {
        int(viewer.zmq_url.rsplit(":", 1)[1]),
        int(viewer.web_url.split(":")[2].split("/")[0]),
    }
    assert {c.laddr.ip for c in listening} == {"127.0.0.1"}  # nothing on 0.0.0.0 or ::
    assert psutil.Process(viewer.process.pid).children(recursive=True) == []  # the servers live in the viewer process
    assert s["ready"] and s["load_s"] > 0
    time.sleep(1.0)
    s = viewer.stats()
    # paced at 30 Hz, never faster; how close it gets under load is `bench teleop`'s figure, not a test's
    assert 0.0 < s["rate_hz"] <= 31.0 and s["updates"] >= 5


# ----------------------------------------------------------------------------------------- browser
def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _project(points: np.ndarray, cam: np.ndarray, width: int, height: int, fovy_deg: float = 75.0) -> np.ndarray:
    """Pixel coordinates of world points seen by a pinhole camera at ``cam`` looking at the origin, z up."""
    f = -cam / np.linalg.norm(cam)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    rel = points - cam
    depth = rel @ f
    t = np.tan(np.radians(fovy_deg) / 2)
    x, y = (rel @ r) / depth / (t * width / height), (rel @ u) / depth / t
    return np.column_stack([(x + 1) / 2 * width, (1 - y) / 2 * height])


def _box_masks(px: np.ndarray, shape, margin: int):
    h, w = shape
    x0, y0 = np.floor(px.min(axis=0)).astype(int)
    x1, y1 = np.ceil(px.max(axis=0)).astype(int)
    assert 0 <= x0 < x1 < w and 0 <= y0 < y1 < h, f"box {x0, y0, x1, y1} not inside the {w}x{h} image"
    inside = np.zeros((h, w), bool)
    inside[y0 : y1 + 1, x0 : x1 + 1] = True
    outside = np.ones((h, w), bool)
    outside[max(0, y0 - margin) : y1 + margin + 1, max(0, x0 - margin) : x1 + margin + 1] = False
    return inside, outside


@pytest.mark.skipif(_chromium() is None, reason="chromium is not installed (apt-get install --no-install-recommends chromium)")
def test_headless_chromium_shows_robot_and_reference(viewer, scene):
    import meshcat
    import zmq

    cam = np.array([1.9, -1.1, 1.0])
    row = _row(hands=0.6)
    ref = _row(root=(0.0, 0.75, 0.79))  # the reference skeleton 0.75 m to the robot's left
    viewer.publish_robot(row)
    viewer.publish_reference(ref)
    vis = meshcat.Visualizer(zmq_url=viewer.zmq_url)
    vis.window.zmq_socket.setsockopt(zmq.RCVTIMEO, 120_000)  # a browser that never connects fails the test, not hangs it
    for c in camera_commands(cam):
        if c["type"] == "set_transform":
            vis[c["path"]].set_transform(np.array(c["matrix"]).reshape(4, 4).T)
        else:
            vis[c["path"]].set_property(c["property"], c["value"])
    profile = tempfile.mkdtemp(prefix="teleopit-chromium-")
    browser = subprocess.Popen(
        [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=800,600", viewer.web_url],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        # meshcat's capture: the browser renders its canvas after every command before it and sends it back
        shown = np.asarray(vis.get_image().convert("RGB"), dtype=int)
        vis[ROBOT].set_property("visible", False)
        hidden = np.asarray(vis.get_image().convert("RGB"), dtype=int)
        vis[REFERENCE].set_property("visible", False)
        empty = np.asarray(vis.get_image().convert("RGB"), dtype=int)
        vis[ROBOT].set_property("visible", True)
        vis[REFERENCE].set_property("visible", True)
    finally:
        os.killpg(browser.pid, signal.SIGTERM)
        browser.wait(20)
        shutil.rmtree(profile, ignore_errors=True)
    h, w = shown.shape[:2]
    assert shown.std() > 10  # a rendered scene, not a blank canvas
    for before, after, points in (
        (shown, hidden, scene.robot_screen_points(row)),
        (hidden, empty, scene.reference_points(ref)),
    ):
        changed = np.abs(before - after).max(axis=2) > 24
        pts = points if len(points) > 100 else np.vstack([points + d for d in 0.035 * np.vstack([np.eye(3), -np.eye(3)])])
        px = _project(pts, cam, w, h)
        inside, outside = _box_masks(px, (h, w), margin=4)
        assert changed[inside].mean() > 0.15 and changed[inside].sum() > 300, (
            f"only {changed[inside].mean():.3f} of the box changed"
        )
        assert changed[outside].sum() <= 25, f"{changed[outside].sum()} pixels changed outside the box"
        ys, xs = np.nonzero(changed)  # and the box is tight: what changed reaches each of its sides
        np.testing.assert_allclose([xs.min(), ys.min(), xs.max(), ys.max()], [*px.min(axis=0), *px.max(axis=0)], atol=4)


# ----------------------------------------------------------------------------------------- runtime
def test_viewer_death_is_restarted_and_control_goes_on(short_session, capsys):
    from teleopit_teleop.hands_driver import MockHandDriver
    from teleopit_teleop.robot.fake import FakeRobot
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.runtime.safety import SafetyConfig
    from teleopit_teleop.sources import ReplaySource

    class ZeroPolicy:
        use_history = True

        def __call__(self, obs, hist=None):
            return np.zeros((1, 29))

    cfg = TeleopConfig(robot="fake", auto_mocap_s=0.2, safety=SafetyConfig(kp_ramp_s=0.3), hands_process=False, viewer="meshcat")
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), robot=FakeRobot(), hand_driver=MockHandDriver(12),
                       source=ReplaySource(short_session, loop=True, transport="inproc"))  # fmt: skip
    state: dict = {}
    t0 = time.monotonic()

    def on_tick(r):
        v = r.viewer
        if "killed" not in state and v.ready() and r.control.policy_steps > 10:
            state.update(killed=v.process.pid, ports=(v.zmq_url, v.web_url), steps=r.control.policy_steps)
            os.kill(v.process.pid, signal.SIGKILL)
        done = "killed" in state and r.events.kinds().count("viewer_ready") >= 2
        if done or time.monotonic() - t0 > 90:
            state["steps_end"] = r.control.policy_steps
            r.supervisor.stop_requested.set()

    assert rt.run(on_tick) == 0
    err = capsys.readouterr().err
    kinds = rt.events.kinds()
    assert "killed" in state, "the viewer never became ready"
    assert rt.supervisor.workers["viewer"].restarts >= 1 and rt.viewer.starts >= 2
    assert any(k == "worker_failed" and d.startswith("viewer:") for _, k, d in rt.events.events)
    assert any(k == "worker_restarted" and d.startswith("viewer") for _, k, d in rt.events.events)
    assert kinds.count("viewer_ready") >= 2 and err.count("teleop: viewer (meshcat) at http://127.0.0.1:") >= 2
    assert not rt.supervisor.critical_failed.is_set() and state["steps_end"] > state["steps"]
    assert rt.summary()["viewer"]["starts"] >= 2
    assert not rt.viewer.alive  # stop() closed it (its sockets went with it: the servers live in that process)
    import psutil

    for pid in (state["killed"], rt.viewer.process.pid):  # no viewer process (and so no server) is left
        assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def test_cli_mujoco_viewer_without_display_exits_2(monkeypatch, capsys):
    from teleopit_teleop.cli import teleop_main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    assert teleop_main(["--viewer", "mujoco", "--duration", "1", "--no-keyboard"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "needs a display" in err and "--viewer meshcat" in err
    with pytest.raises(ValueError, match="viewer='web'"):
        from teleopit_teleop.runtime.runtime import TeleopConfig

        TeleopConfig(viewer="web")
    assert row_dim(12) == 50


def _xwd_rgb(path) -> np.ndarray:
    """(H, W, 3) pixels of Xvfb's ``-fbdir`` screen file (X window dump, 32 bits per pixel, BGRX)."""
    import struct

    with open(path, "rb") as fh:
        raw = fh.read()
    hdr = struct.unpack(">25I", raw[:100])
    size, w, h, bits, line, ncolors = hdr[0], hdr[4], hdr[5], hdr[11], hdr[12], hdr[19]
    assert bits == 32, f"{path}: {bits} bits per pixel"
    start = size + 12 * ncolors
    px = np.frombuffer(raw[start : start + line * h], dtype=np.uint8).reshape(h, line)[:, : 4 * w].reshape(h, w, 4)
    return px[:, :, [2, 1, 0]].astype(int)


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed (apt-get install --no-install-recommends xvfb); "
                    "--viewer mujoco needs a display")  # fmt: skip
def test_mujoco_viewer_window_on_a_virtual_display(monkeypatch, tmp_path):
    from teleopit_teleop.viewer.mujoco_viewer import display_error

    n = next(k for k in range(90, 200) if not os.path.exists(f"/tmp/.X11-unix/X{k}") and not os.path.exists(f"/tmp/.X{k}-lock"))
    xvfb = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "800x600x24", "-fbdir", str(tmp_path), "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    screen = tmp_path / "Xvfb_screen0"
    v = None
    try:
        t0 = time.monotonic()
        while not (screen.exists() and os.path.exists(f"/tmp/.X11-unix/X{n}")) and time.monotonic() - t0 < 20:
            time.sleep(0.05)
        monkeypatch.setenv("DISPLAY", f":{n}")
        assert display_error() is None
        v = ViewerProcess(12, HAND, ViewerConfig(rate_hz=30.0), kind="mujoco")
        v.start()
        assert v.wait_ready(90), f"mujoco viewer did not open (exit code {v.exitcode})"

        def frame_after(row):
            v.publish_robot(row)
            target = v.stats()["updates"] + 5
            t = time.monotonic()
            while v.stats()["updates"] < target and time.monotonic() - t < 30:
                time.sleep(0.05)
            return _xwd_rgb(screen)

        standing = frame_after(_row())
        arms_up = _row()
        for name in ("left_shoulder_pitch_joint", "right_shoulder_pitch_joint"):
            arms_up[7 + g1.JOINT_NAMES.index(name)] = -2.0
        raised = frame_after(arms_up)
        t = time.monotonic()  # the window's own thread renders what the last sync handed it, at its pace
        while (np.abs(standing - raised).max(axis=2) > 24).sum() <= 500 and time.monotonic() - t < 15:
            time.sleep(0.2)
            raised = _xwd_rgb(screen)
        assert standing.std() > 10  # the window shows a rendered scene
        assert (np.abs(standing - raised).max(axis=2) > 24).sum() > 500  # and follows the robot's pose
        v.close()
        assert v.exitcode == 0 and not v.alive
    finally:
        if v is not None:
            v.close()
        xvfb.terminate()
        xvfb.wait(10)
