"""``xrobotoolkit``: the PICO headset through the XRoboToolkit PC Service's Python SDK.

The ``xrobotoolkit-sdk`` package (PyPI, module ``xrobotoolkit_sdk``, MIT; ``teleop`` extra) binds
the PC Service's C++ SDK: after ``init()`` it exposes the latest state the headset streamed to the
service. :class:`XRoboToolkitSource` polls it at ``poll_hz`` (default 120 Hz, above the headset's
72-90 Hz) and publishes a frame whenever the SDK's timestamps moved on:

================================  ====================================================
SDK call                          becomes (Unity space, x, y, z, qx, qy, qz, qw)
================================  ====================================================
``get_headset_pose()`` (7)        ``head_pose7_u``
``is_body_data_available()``,     ``body_pose7_u`` (24 SMPL-order joints), only when
``get_body_joints_pose()`` 24x7   available
``get_{left,right}_hand_tracking_state()`` 26x7,  hands (26 OpenXR joints),
``get_{left,right}_hand_is_active()``             ``is_active`` = quality != 0
``get_{left,right}_controller_pose()``, ``_trigger``, ``_grip``, ``_axis``, ``_axis_click``,
``_menu_button``, ``get_X/Y_button`` (left primary/secondary), ``get_A/B_button`` (right)
``get_time_stamp_ns()``           ``timestamp_ns``
================================  ====================================================

It is the same data (same Unity frame and order) the headset sends over the bridge protocol, so the
poll becomes a :class:`~teleopit_teleop.bridge.tracking.UnityTracking` and goes through the one
Unity converter (:func:`teleopit_teleop.frames.unity_to_xr_frame`): zero-norm quaternions (what the
SDK reports before tracking starts) mark untracked parts, and the runtime records the poll on
``/xr/raw`` like a bridge message. A poll with a wrong shape, NaN, an implausible pose (the bridge's
bounds, :mod:`teleopit_teleop.bridge.validate`) or an SDK exception is dropped and counted
(``stats()['dropped_<reason>']``); a poll with an unchanged timestamp is not republished
(``unchanged``), and a zero timestamp means the service has no headset yet (``no_data``).

The module is imported only when this input is built (:func:`import_sdk`); tests inject a fake.
"""

from __future__ import annotations

import importlib
import math
import threading
import time
from types import ModuleType
from typing import Any

import numpy as np

from teleopit_teleop.bridge.tracking import TrackingError, UnityController, UnityHand, UnityTracking
from teleopit_teleop.bridge.validate import TrackingValidator
from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.inputs.source import XRSource
from teleopit_teleop.skeleton import NUM_BODY_JOINTS, NUM_HAND_JOINTS

SDK_MODULE = "xrobotoolkit_sdk"


class XRoboToolkitError(TeleopitTeleopError, ValueError):
    """The SDK is missing or cannot start; the message says what to do."""


class _BadPoll(ValueError):
    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def import_sdk() -> ModuleType:
    """``xrobotoolkit_sdk``, or :class:`XRoboToolkitError` naming the package to install."""
    try:
        return importlib.import_module(SDK_MODULE)
    except ImportError as exc:
        raise XRoboToolkitError(
            f"input 'xrobotoolkit' needs the xrobotoolkit-sdk package ({exc}); "
            "install it with `pip install -e '.[teleop]'` (or `pip install xrobotoolkit-sdk`)"
        ) from exc


def _array(value: Any, shape: tuple[int, ...], reason: str, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _BadPoll(reason, f"{what}: not numbers") from None
    if arr.shape != shape:
        raise _BadPoll(reason, f"{what}: shape {arr.shape}, expected {shape}")
    if not np.isfinite(arr).all():
        raise _BadPoll(reason, f"{what}: non-finite value")
    return arr


def _scalar(value: Any, reason: str, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _BadPoll(reason, f"{what}: not a number") from None
    if not math.isfinite(v):
        raise _BadPoll(reason, f"{what}: non-finite")
    return v


def poll_tracking(sdk: Any) -> UnityTracking:
    """One poll of the SDK as a Unity-space message.

    Raises:
        _BadPoll: wrong shape / non-finite data (``bad_head``, ``bad_body``, ``bad_hand``, ``bad_controller``).
    """
    head = _array(sdk.get_headset_pose(), (7,), "bad_head", "get_headset_pose()")
    body = None
    if bool(sdk.is_body_data_available()):
        body = _array(sdk.get_body_joints_pose(), (NUM_BODY_JOINTS, 7), "bad_body", "get_body_joints_pose()")
    hands = []
    for side in ("left", "right"):
        joints = _array(getattr(sdk, f"get_{side}_hand_tracking_state")(), (NUM_HAND_JOINTS, 7), "bad_hand",
                        f"get_{side}_hand_tracking_state()")  # fmt: skip
        active = _scalar(getattr(sdk, f"get_{side}_hand_is_active")(), "bad_hand", f"get_{side}_hand_is_active()")
        hands.append(UnityHand(is_active=active != 0, joints_pose7_u=joints))
    ctrls = []
    for side, primary, secondary in (("left", "X", "Y"), ("right", "A", "B")):
        pose = _array(getattr(sdk, f"get_{side}_controller_pose")(), (7,), "bad_controller", f"get_{side}_controller_pose()")
        axis = _array(getattr(sdk, f"get_{side}_axis")(), (2,), "bad_controller", f"get_{side}_axis()")
        ctrls.append(UnityController(
            pose7_u=pose,
            axis_x=float(axis[0]),
            axis_y=float(axis[1]),
            grip=_scalar(getattr(sdk, f"get_{side}_grip")(), "bad_controller", f"get_{side}_grip()"),
            trigger=_scalar(getattr(sdk, f"get_{side}_trigger")(), "bad_controller", f"get_{side}_trigger()"),
            axis_click=bool(getattr(sdk, f"get_{side}_axis_click")()),
            primary_button=bool(getattr(sdk, f"get_{primary}_button")()),
            secondary_button=bool(getattr(sdk, f"get_{secondary}_button")()),
            menu_button=bool(getattr(sdk, f"get_{side}_menu_button")()),
        ))  # fmt: skip
    return UnityTracking(
        timestamp_ns=int(sdk.get_time_stamp_ns()),
        head_pose7_u=head,
        body_pose7_u=body,
        left_hand=hands[0],
        right_hand=hands[1],
        left_controller=ctrls[0],
        right_controller=ctrls[1],
    )


class XRoboToolkitSource(XRSource):
    """Poll the XRoboToolkit SDK and publish its frames (see the module docstring).

    Args:
        poll_hz: poll rate.
        sdk: the SDK module (default: :func:`import_sdk`; tests pass a fake).
    """

    def __init__(self, poll_hz: float = 120.0, sdk: Any | None = None) -> None:
        if not (math.isfinite(poll_hz) and 0 < poll_hz <= 1000):
            raise ValueError(f"xrobotoolkit poll rate must be in (0, 1000] Hz, got {poll_hz}")
        super().__init__("xrobotoolkit")
        self.sdk = sdk if sdk is not None else import_sdk()
        self.poll_hz = float(poll_hz)
        self.polls = 0
        self.unchanged = 0
        self.no_data = 0
        self.dropped: dict[str, int] = {}
        self.last_error = ""
        self._last_stamp: tuple[int, int] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._initialised = False
        self.validator = TrackingValidator()

    def start(self) -> None:
        try:
            self.sdk.init()
        except Exception as exc:  # the native SDK raises RuntimeError or others
            raise XRoboToolkitError(f"xrobotoolkit: init() failed ({exc}); is the XRoboToolkit PC Service running "
                                    "with the headset connected?") from exc  # fmt: skip
        self._initialised = True
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="xr-xrobotoolkit", daemon=True)
        self._thread.start()

    def poll_once(self, recv_ns: int | None = None) -> bool:
        """One poll; returns whether a frame was published."""
        self.polls += 1
        try:
            stamp = int(self.sdk.get_time_stamp_ns())
            body_stamp = int(self.sdk.get_body_timestamp_ns()) if bool(self.sdk.is_body_data_available()) else 0
            if stamp <= 0 and body_stamp <= 0:
                self.no_data += 1
                return False
            if self._last_stamp == (stamp, body_stamp):
                self.unchanged += 1
                return False
            tracking = self.validator.check(poll_tracking(self.sdk))
        except TrackingError as exc:  # implausible pose (bridge/validate.py): dropped before IK
            self._count(exc.reason, str(exc))
            return False
        except _BadPoll as exc:
            self._count(exc.reason, str(exc))
            return False
        except Exception as exc:  # noqa: BLE001 - a failing SDK call drops the poll, never the source
            self._count("sdk_error", repr(exc))
            return False
        self._last_stamp = (stamp, body_stamp)
        self.publish_unity(tracking, time.monotonic_ns() if recv_ns is None else recv_ns)
        return True

    def _count(self, reason: str, message: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        self.last_error = message

    def _run(self) -> None:
        period = 1.0 / self.poll_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            self.poll_once()
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -period:  # fell behind: do not burst to catch up
                next_t = time.monotonic()
            elif delay > 0 and self._stop.wait(delay):
                break

    def stop(self) -> None:
        self._stop_thread()
        if self._initialised:
            self._initialised = False
            try:
                self.sdk.close()
            except Exception as exc:  # noqa: BLE001 - stopping must finish
                self.last_error = f"close() failed: {exc!r}"

    def stats(self) -> dict[str, int]:
        out = {**super().stats(), "polls": self.polls, "unchanged": self.unchanged, "no_data": self.no_data}
        out.update({f"dropped_{k}": v for k, v in self.dropped.items()})
        return out
