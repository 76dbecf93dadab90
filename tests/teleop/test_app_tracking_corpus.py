"""Golden corpus: every ``Tracking`` shape the PICO headset app sends, parsed field by field.

The payloads are written by :mod:`app_shapes`, which follows the app's own sources
(``BotRunner64/pico-bridge``; each case below names the file and method whose output it is),
not our encoder. Each case is checked through :func:`parse_tracking`, through
:func:`unity_to_xr_frame`, and over a real bridge connection on loopback.
"""

from __future__ import annotations

import json
import time

import app_shapes as app
import numpy as np
import pytest

from teleopit_teleop.bridge import functions as fn
from teleopit_teleop.bridge.protocol import HEAD_TO_HOST, HOST_MAX_PAYLOAD, Command, pack
from teleopit_teleop.bridge.server import BridgeConfig
from teleopit_teleop.bridge.tracking import parse_tracking
from teleopit_teleop.frames import unity_to_xr_frame
from teleopit_teleop.sources import BridgeSource

COLLECTOR = "Assets/Scripts/PicoBridge/Tracking/PicoTrackingCollector.cs"
MOCK = "Assets/Scripts/PicoBridge/Tracking/MockTrackingData.cs"

STAMP = 5_123_456_789  # 5.1 s after the app started (realtimeSinceStartup), not a Unix time
HEAD_P, HEAD_Q = (0.05, 1.62, -0.1), (0.0, 0.0998334, 0.0, 0.9950042)  # 11.5 deg about Unity +Y
INPUTS_L = {
    "axisX": -0.35,
    "axisY": 0.15,
    "axisClick": True,
    "grip": 0.25,
    "trigger": 0.75,
    "primaryButton": True,
    "secondaryButton": False,
    "menuButton": False,
}
INPUTS_R = {
    "axisX": 0.0,
    "axisY": -1.0,
    "axisClick": False,
    "grip": 1.0,
    "trigger": 0.0,
    "primaryButton": False,
    "secondaryButton": True,
    "menuButton": True,
}


def hand_joints(side: float) -> list[tuple[tuple[float, float, float], tuple[float, float, float, float]]]:
    """26 joints around a palm 0.28 m to the side, 1.12 m up, 0.45 m ahead (the mock's layout)."""
    return [((side * 0.28 + 0.004 * i, 1.12 + 0.006 * i, -0.45 - 0.002 * i), (0.0, 0.0, 0.0, 1.0)) for i in range(26)]


def body_joints() -> list[tuple[tuple[float, float, float], tuple[float, float, float, float]]]:
    """24 SMPL joints, pelvis 0.95 m up, the rest within 0.8 m of it."""
    return [((0.01 * (i % 5) - 0.02, 0.95 + 0.03 * (i - 12), -0.08), (0.0, 0.0, 0.0, 1.0)) for i in range(24)]


def _ctrls(inputs: bool = True) -> str:
    return app.controllers(
        app.controller("left", (-0.24, 1.08, -0.38), inputs=INPUTS_L if inputs else None),
        app.controller("right", (0.24, 1.08, -0.38), (0.0, 0.0, 0.7071068, 0.7071068), inputs=INPUTS_R if inputs else None),
    )


def _both_hands() -> str:
    return app.hands(app.hand("leftHand", hand_joints(-1.0), scale=0.98), app.hand("rightHand", hand_joints(1.0)))


# name -> (source file and method the shape comes from, tracking JSON text, expected active sections, inactive)
CASES: dict[str, tuple[str, str, set[str], tuple[str, ...]]] = {
    "both_hands": (
        f"{COLLECTOR} CollectJson with the default streams (Head, Controller, Hand; Body off)",
        app.message(app.head(HEAD_P, HEAD_Q), _ctrls(), _both_hands(), stamp_ns=STAMP),
        {"head", "left_controller", "right_controller", "left_hand", "right_hand"},
        (),
    ),
    "left_hand_out_of_view": (
        f"{COLLECTOR} AppendHand when GetJointLocations fails or isActive is 0",
        app.message(
            app.head(HEAD_P, HEAD_Q),
            _ctrls(),
            app.hands(app.hand("leftHand", None), app.hand("rightHand", hand_joints(1.0))),
            stamp_ns=STAMP,
        ),
        {"head", "left_controller", "right_controller", "right_hand"},
        ("left_hand",),
    ),
    "both_hands_out_of_view": (
        f"{COLLECTOR} AppendHand, both hands untracked (controllers in hand)",
        app.message(
            app.head(HEAD_P, HEAD_Q), _ctrls(), app.hands(app.hand("leftHand", None), app.hand("rightHand", None)), stamp_ns=STAMP
        ),
        {"head", "left_controller", "right_controller"},
        ("left_hand", "right_hand"),
    ),
    "controllers_only": (
        f"{COLLECTOR} CollectJson with only ControllerEnabled",
        app.message(_ctrls(), stamp_ns=STAMP),
        {"left_controller", "right_controller"},
        (),
    ),
    "controllers_without_input_device": (
        f"{COLLECTOR} AppendController when InputDevices finds no device: pose only",
        app.message(app.head(HEAD_P, HEAD_Q), _ctrls(inputs=False), stamp_ns=STAMP),
        {"head", "left_controller", "right_controller"},
        (),
    ),
    "body_without_signal": (
        f"{COLLECTOR} AppendBody without a valid body signal, AppendMotion (every stream on in the panel)",
        app.message(app.head(HEAD_P, HEAD_Q), _ctrls(), _both_hands(), app.body(None), app.motion(), stamp_ns=STAMP),
        {"head", "left_controller", "right_controller", "left_hand", "right_hand"},
        ("body",),
    ),
    "body_with_signal": (
        f"{COLLECTOR} AppendBody with 24 role datas",
        app.message(app.head(HEAD_P, HEAD_Q), _ctrls(), _both_hands(), app.body(body_joints()), app.motion(), stamp_ns=STAMP),
        {"head", "left_controller", "right_controller", "left_hand", "right_hand", "body"},
        (),
    ),
    "editor_mock": (
        f"{MOCK} GenerateJson: every family, Motion with 3 trackers",
        app.message(
            app.head(HEAD_P, HEAD_Q, status=3),
            _ctrls(),
            _both_hands(),
            app.body(body_joints()),
            app.motion([(-0.45, 0.72, -0.62), (0.0, 0.8, -0.57), (0.45, 0.7, -0.62)]),
            stamp_ns=STAMP,
        ),
        {"head", "left_controller", "right_controller", "left_hand", "right_hand", "body"},
        (),
    ),
}

SECTIONS = {
    "head": lambda t: t.head_pose7_u,
    "body": lambda t: t.body_pose7_u,
    "left_hand": lambda t: t.left_hand,
    "right_hand": lambda t: t.right_hand,
    "left_controller": lambda t: t.left_controller,
    "right_controller": lambda t: t.right_controller,
}


def _value(name: str, form: str):
    """The ``value`` field as the server sees it after ``decode_function`` of the app's payload."""
    text = CASES[name][1]
    call = fn.decode_function(app.payload(text, as_string=(form == "string")))
    assert call.name == "Tracking"
    assert isinstance(call.value, dict if form == "object" else str)
    return call.value


def test_corpus_text_is_json_and_the_app_writes_raw_objects():
    for name, (_, text, _, _) in CASES.items():
        obj = json.loads(text)
        assert obj["timeStampNs"] == STAMP and obj["Input"] == 0 and obj["appState"] == {"focus": True}, name
    raw = app.payload(CASES["both_hands"][1]).decode()
    assert raw.startswith('{"functionName":"Tracking","value":{"predictTime":16000,')


@pytest.mark.parametrize("form", ["object", "string"])
@pytest.mark.parametrize("name", list(CASES))
def test_each_app_shape_parses_with_the_right_sections(name, form):
    _, _, active, inactive = CASES[name]
    tr = parse_tracking(_value(name, form))
    present = {k for k, get in SECTIONS.items() if get(tr) is not None}
    assert present == active
    assert tr.inactive == inactive
    assert tr.timestamp_ns == STAMP


@pytest.mark.parametrize("form", ["object", "string"])
def test_fields_of_the_full_message(form):
    tr = parse_tracking(_value("editor_mock", form))
    np.testing.assert_allclose(tr.head_pose7_u, [0.05, 1.62, -0.1, 0.0, 0.099833, 0.0, 0.995004], atol=1e-9)
    lc, rc = tr.left_controller, tr.right_controller
    assert (lc.axis_x, lc.axis_y, lc.grip, lc.trigger) == (-0.35, 0.15, 0.25, 0.75)
    assert (lc.axis_click, lc.primary_button, lc.secondary_button, lc.menu_button) == (True, True, False, False)
    assert (rc.axis_x, rc.axis_y, rc.grip, rc.trigger) == (0.0, -1.0, 1.0, 0.0)
    assert (rc.axis_click, rc.primary_button, rc.secondary_button, rc.menu_button) == (False, False, True, True)
    np.testing.assert_allclose(rc.pose7_u, [0.24, 1.08, -0.38, 0.0, 0.0, 0.707107, 0.707107], atol=1e-9)
    assert tr.left_hand.is_active and tr.left_hand.scale == 0.98 and tr.right_hand.scale == 1.0
    np.testing.assert_allclose(tr.left_hand.joints_pose7_u[25, :3], [-0.28 + 0.1, 1.12 + 0.15, -0.45 - 0.05], atol=1e-9)
    np.testing.assert_allclose(tr.right_hand.joints_pose7_u[0], [0.28, 1.12, -0.45, 0, 0, 0, 1], atol=1e-9)
    assert tr.body_pose7_u.shape == (24, 7)
    np.testing.assert_allclose(tr.body_pose7_u[12, :3], [0.0, 0.95, -0.08], atol=1e-9)


def test_controllers_without_input_device_read_as_released():
    tr = parse_tracking(_value("controllers_without_input_device", "object"))
    lc = tr.left_controller
    assert (lc.axis_x, lc.axis_y, lc.grip, lc.trigger, lc.axis_click, lc.primary_button) == (0, 0, 0, 0, False, False)
    np.testing.assert_allclose(lc.pose7_u, [-0.24, 1.08, -0.38, 0, 0, 0, 1])


def test_conversion_keeps_the_active_sections():
    f = unity_to_xr_frame(parse_tracking(_value("left_hand_out_of_view", "object")))
    assert f.left_hand is None and f.right_hand is not None and f.right_hand.is_active
    np.testing.assert_allclose(f.head_pos_w, [0.05, 0.1, 1.62], atol=1e-9)  # Unity (x, y, z) -> (x, -z, y)
    assert f.left_controller.primary_button and f.body_joint_pos_w is None
    f = unity_to_xr_frame(parse_tracking(_value("body_with_signal", "string")))
    assert f.body_joint_pos_w.shape == (24, 3)
    np.testing.assert_allclose(f.body_joint_pos_w[0], [-0.02, 0.08, 0.95 - 0.36], atol=1e-9)


def test_a_tracking_message_fits_far_under_the_host_payload_limit():
    size = len(app.payload(CASES["editor_mock"][1]))
    assert size < HOST_MAX_PAYLOAD / 4, size


def _wait(cond, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.005)
    return cond()


def test_every_shape_over_the_bridge_reaches_the_source_with_absent_sections_counted():
    import socket

    src = BridgeSource(BridgeConfig(port=0))
    got = []
    src.add_raw_listener(lambda tr, ns: got.append(tr))
    src.start()
    try:
        with socket.create_connection(src.server.address, timeout=2.0) as sock:
            sock.sendall(pack(HEAD_TO_HOST, Command.CONNECT, app.connect_payload("PA7N10MGH1234567")))
            sock.sendall(pack(HEAD_TO_HOST, Command.SEND_VERSION, app.VERSION_PAYLOAD))
            n = 0
            for form in ("object", "string"):
                for _, text, _, _ in CASES.values():
                    sock.sendall(pack(HEAD_TO_HOST, Command.TO_CONTROLLER_FUNCTION, app.payload(text, form == "string")))
                    n += 1
            assert _wait(lambda: len(got) == n)
        st = src.server.stats()
        assert st.tracking_ok == n and st.dropped == {}
        # per form: left hand absent in 2 cases, right hand in 1, body in 1
        assert st.absent == {"left_hand": 4, "right_hand": 2, "body": 2}
        assert src.stats()["absent_left_hand"] == 4
        assert _wait(lambda: src.channel.published == n)
        frame = src.latest().value  # the last case (editor mock): every family
        assert frame.body_joint_pos_w is not None and frame.left_hand is not None and frame.head_pos_w is not None
    finally:
        src.stop()
