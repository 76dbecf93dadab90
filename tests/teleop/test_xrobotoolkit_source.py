"""The ``xrobotoolkit`` input against a pure-Python fake of ``xrobotoolkit_sdk`` (no PC Service or headset here).

The fake implements the functions of the real package's API (``xrobotoolkit-sdk`` 1.1.0); when the real
package is installed, a test checks that every function the adapter calls exists in it.
"""

from __future__ import annotations

import importlib.util
import math
import sys
import time
import types

import numpy as np
import pytest

from teleopit_teleop.inputs.xrobotoolkit import SDK_MODULE, XRoboToolkitError, XRoboToolkitSource, import_sdk
from teleopit_teleop.sources import make_source

S45 = math.sin(math.pi / 4)


class FakeSdk(types.ModuleType):
    """The SDK's functions over settable state (Unity space, x, y, z, qx, qy, qz, qw)."""

    def __init__(self) -> None:
        super().__init__(SDK_MODULE)
        self.calls: list[str] = []
        self.stamp = 1_000
        self.head = [1.0, 2.0, 3.0, 0.0, S45, 0.0, S45]  # 90 deg about Unity Y
        self.body: list | None = None
        self.body_stamp = 0
        self.hand = {"left": [[0.01 * i, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] for i in range(26)],
                     "right": [[0.0] * 7 for _ in range(26)]}  # fmt: skip
        self.hand_active = {"left": 1, "right": 0}
        self.ctrl = {"left": [0.1, 0.2, -0.3, 0.0, 0.0, 0.0, 1.0], "right": [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]}
        self.buttons = {"X": True, "Y": False, "A": False, "B": True}
        self.fail: str | None = None
        for side in ("left", "right"):
            setattr(self, f"get_{side}_controller_pose", lambda s=side: list(self.ctrl[s]))
            setattr(self, f"get_{side}_trigger", lambda s=side: 0.5 if s == "left" else 0.0)
            setattr(self, f"get_{side}_grip", lambda s=side: 0.25 if s == "left" else 1.0)
            setattr(self, f"get_{side}_axis", lambda s=side: [0.1, -0.2] if s == "left" else [0.0, 0.0])
            setattr(self, f"get_{side}_axis_click", lambda s=side: s == "right")
            setattr(self, f"get_{side}_menu_button", lambda s=side: False)
            setattr(self, f"get_{side}_hand_tracking_state", lambda s=side: self._hand(s))
            setattr(self, f"get_{side}_hand_is_active", lambda s=side: self.hand_active[s])
        for b in "XYAB":
            setattr(self, f"get_{b}_button", lambda b=b: self.buttons[b])

    def _hand(self, side):
        if self.fail == "hand":
            raise RuntimeError("SDK hiccup")
        return [list(j) for j in self.hand[side]]

    def init(self):
        self.calls.append("init")

    def close(self):
        self.calls.append("close")

    def get_time_stamp_ns(self):
        return self.stamp

    def get_headset_pose(self):
        return list(self.head)

    def is_body_data_available(self):
        return self.body is not None

    def get_body_joints_pose(self):
        return self.body

    def get_body_timestamp_ns(self):
        return self.body_stamp


@pytest.fixture
def sdk(monkeypatch):
    fake = FakeSdk()
    monkeypatch.setitem(sys.modules, SDK_MODULE, fake)
    return fake


def _publish_log(src):
    got = []
    src.add_raw_listener(lambda tracking, recv_ns: got.append(tracking))
    return got


def test_conversion_of_a_constructed_pose(sdk):
    src = make_source("xrobotoolkit")
    assert isinstance(src, XRoboToolkitSource) and src.sdk is sdk
    assert src.poll_once(recv_ns=123)
    f = src.latest().value
    assert f.timestamp_ns == 1_000 and src.latest().stamp_ns == 123
    # Unity (x, y, z) -> (x, -z, y); a quaternion's vector part the same way: Unity +Y -> project +Z.
    np.testing.assert_allclose(f.head_pos_w, [1.0, -3.0, 2.0])
    np.testing.assert_allclose(f.head_quat_w, [S45, 0.0, 0.0, S45], atol=1e-12)  # 90 deg about project Z
    lc, rc = f.left_controller, f.right_controller
    np.testing.assert_allclose(lc.pos_w, [0.1, 0.3, 0.2])
    assert (lc.trigger, lc.grip, lc.axis_x, lc.axis_y) == (0.5, 0.25, pytest.approx(0.1), pytest.approx(-0.2))
    assert lc.primary_button and not lc.secondary_button and not lc.axis_click  # X, Y
    assert not rc.primary_button and rc.secondary_button and rc.axis_click  # A, B
    np.testing.assert_allclose(rc.pos_w, [0.0, 0.0, 1.0])
    assert f.left_hand.is_active and f.left_hand.joint_pos_w.shape == (26, 3)
    np.testing.assert_allclose(f.left_hand.joint_pos_w[5], [0.05, 0.0, 0.0])
    assert not f.right_hand.is_active  # quality 0 and zero-norm quaternions: inactive, not dropped
    assert f.body_joint_pos_w is None  # body tracking not available


def test_body_inactive_hand_and_untracked_head(sdk):
    src = XRoboToolkitSource(sdk=sdk)
    body = np.zeros((24, 7))
    body[:, 6] = 1.0
    body[:, 1] = np.arange(24) * 0.05  # Unity y up
    sdk.body, sdk.body_stamp = body.tolist(), 5
    sdk.hand_active["left"] = 0
    sdk.head = [0.0] * 7  # before tracking starts the SDK reports zeros
    assert src.poll_once()
    f = src.latest().value
    np.testing.assert_allclose(f.body_joint_pos_w[:, 2], np.arange(24) * 0.05)
    np.testing.assert_allclose(f.body_quat_w, np.tile([1.0, 0, 0, 0], (24, 1)))
    assert f.head_pos_w is None and f.head_quat_w is None
    assert not f.left_hand.is_active and not f.right_hand.is_active


def test_bad_polls_are_dropped_and_counted(sdk):
    src = XRoboToolkitSource(sdk=sdk)
    assert src.poll_once()
    assert not src.poll_once()  # same timestamps
    sdk.stamp = 2_000
    sdk.head = [math.nan] + [0.0] * 6
    assert not src.poll_once()
    sdk.head = [0.0, 1.6, 0.0, 0.0, 0.0, 0.0, 1.0]
    sdk.body, sdk.body_stamp = [[0.0] * 7] * 23, 9  # 23 joints
    assert not src.poll_once()
    sdk.body = None
    sdk.hand["left"] = [[0.0] * 7] * 25
    assert not src.poll_once()
    sdk.hand["left"] = [[0.0, 0, 0, 0, 0, 0, 1]] * 26
    sdk.ctrl["right"] = ["a"] * 7
    assert not src.poll_once()
    sdk.ctrl["right"] = [0.0] * 6 + [1.0]
    sdk.fail = "hand"
    assert not src.poll_once()
    sdk.fail = None
    sdk.stamp = 0
    assert not src.poll_once()
    sdk.stamp = 3_000
    assert src.poll_once()
    st = src.stats()
    assert st["published"] == 2 and st["unchanged"] == 1 and st["no_data"] == 1
    assert src.dropped == {"bad_head": 1, "bad_body": 1, "bad_hand": 1, "bad_controller": 1, "sdk_error": 1}
    assert "SDK hiccup" in src.last_error or "get_right_controller_pose" in src.last_error


def test_polling_thread_publishes_at_its_rate_and_closes(sdk):
    src = XRoboToolkitSource(poll_hz=100.0, sdk=sdk)
    real_stamp = sdk.get_time_stamp_ns
    sdk.get_time_stamp_ns = lambda: time.monotonic_ns()  # new data on every poll
    with src:
        time.sleep(0.5)
    sdk.get_time_stamp_ns = real_stamp
    assert sdk.calls == ["init", "close"]
    assert 30 <= src.channel.published <= 55  # 100 Hz for 0.5 s (a shared machine: a wide band)


def test_missing_sdk_and_failed_init(monkeypatch, sdk):
    sdk.init = lambda: (_ for _ in ()).throw(RuntimeError("no service"))
    src = XRoboToolkitSource(sdk=sdk)
    with pytest.raises(XRoboToolkitError, match="PC Service"):
        src.start()
    src.stop()  # nothing to close
    assert "close" not in sdk.calls
    monkeypatch.setitem(sys.modules, SDK_MODULE, None)  # import fails as if not installed
    with pytest.raises(XRoboToolkitError, match=r"\[teleop\]"):
        import_sdk()
    with pytest.raises(ValueError, match="rate must be"):
        make_source("xrobotoolkit?rate=fast")


def test_runtime_retargets_the_sdk_body(sdk, short_session):
    """The fake SDK serves the synthetic operator's frames; the runtime retargets them (pico_smpl) and records /xr/raw."""
    from teleopit_teleop.hands_driver import MockHandDriver
    from teleopit_teleop.robot.fake import FakeRobot
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.runtime.safety import SafetyConfig

    class ZeroPolicy:
        use_history = True

        def __call__(self, obs, hist=None):
            return np.zeros((1, 29))

    t0 = time.monotonic()

    def current():
        k = int((time.monotonic() - t0) * short_session.rate_hz) % len(short_session.frames)
        return k, short_session.frames[k]

    sdk.get_time_stamp_ns = lambda: 1 + current()[0]
    sdk.get_body_timestamp_ns = lambda: 1 + current()[0]
    sdk.get_headset_pose = lambda: current()[1].head_pose7_u.tolist()
    sdk.get_body_joints_pose = lambda: current()[1].body_pose7_u.tolist()
    sdk.body = True  # is_body_data_available()
    src = XRoboToolkitSource(sdk=sdk)
    cfg = TeleopConfig(robot="fake", auto_mocap_s=0.2, safety=SafetyConfig(kp_ramp_s=0.3), hands_process=False)
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), robot=FakeRobot(), hand_driver=MockHandDriver(12), source=src)
    started = []

    def on_tick(r):
        started.append(time.monotonic()) if not started else None
        if time.monotonic() - started[0] > 2.0:
            r.supervisor.stop_requested.set()

    assert rt.run(on_tick) == 0
    s = rt.summary()
    assert s["body"]["mapping"] == "pico_smpl" and s["body"]["human_height"] == 1.70
    assert s["body"]["frames_out"] > 20 and rt.control.policy_steps > 20
    assert rt.raw_tap.latest is not None  # the poll reaches the /xr/raw tap like a bridge message
    assert rt.view.TORSO_JOINT == 9  # PICO keeps the SMPL spine3 default


@pytest.mark.skipif(importlib.util.find_spec(SDK_MODULE) is None, reason="xrobotoolkit-sdk not installed (teleop extra)")
def test_real_sdk_has_every_function_the_adapter_calls(monkeypatch):
    monkeypatch.delitem(sys.modules, SDK_MODULE, raising=False)
    real = import_sdk()  # importing does not contact the PC Service; init() (never called here) does
    fake = FakeSdk()
    used = [n for n in dir(fake) if n.startswith(("get_", "is_")) or n in ("init", "close")]
    missing = [n for n in used if not callable(getattr(real, n, None))]
    assert not missing, f"xrobotoolkit_sdk lacks {missing}"


def test_an_implausible_poll_is_dropped_before_ik(sdk):
    """The bridge's plausibility bounds apply to SDK polls too: a head 1e6 m away is dropped, the next poll is used."""
    src = XRoboToolkitSource(sdk=sdk)
    got = _publish_log(src)
    assert src.poll_once()
    sdk.stamp += 1
    sdk.head = [1e6, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0]
    assert not src.poll_once()
    sdk.stamp += 1
    sdk.head = [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0]
    assert src.poll_once()
    assert len(got) == 2 and src.stats()["dropped_far_from_origin"] == 1
