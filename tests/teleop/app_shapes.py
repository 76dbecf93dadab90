"""``Tracking`` messages as the PICO headset app writes them, text built the way its sources build it.

Independent of our encoder (:func:`teleopit_teleop.bridge.tracking.encode_tracking`): each writer
below follows one ``Append*`` method of the app (``BotRunner64/pico-bridge``, ``Assets/Scripts/PicoBridge/``)
and is cited at its definition. What the app does that matters here:

* poses are ``"x,y,z,qx,qy,qz,qw"`` with C# ``F6`` (6 decimals, invariant culture), other numbers
  ``F4``, NaN/inf written as ``0``; booleans ``true``/``false``;
* ``Tracking/PicoTrackingCollector.cs`` ``CollectJson``: ``predictTime`` (us), ``appState``, then
  the enabled sections ``Head``, ``Controller``, ``Hand``, ``Body``, ``Motion`` in that order, then
  ``"Input":0`` and ``timeStampNs`` = ``Time.realtimeSinceStartupAsDouble * 1e9`` (uptime, not Unix);
* ``AppendController``: ``pose`` always; ``axisX, axisY, axisClick, grip, trigger, primaryButton,
  secondaryButton, menuButton`` only when an input device is found;
* ``AppendHand``: ``isActive`` (bool), ``count`` (joint count, 0 when the call failed), ``scale``
  (``F4``, 1.0 when failed), ``HandJointLocations``: 26 ``{"p", "s", "r"}`` when active, else ``[]``;
* ``AppendBody``: ``{"joints": [24 x {"p", "t", "va", "wva"}], "len": 24}``, or
  ``{"joints": [], "len": 0}`` without signal; ``AppendMotion``: ``{"joints": [], "len": 0}``;
* ``Tracking/MockTrackingData.cs`` (the editor's mock): every family, ``Head.status`` 3, hands
  ``"isActive":true,"count":26,"scale":1.0000``, ``Motion`` with 3 joints carrying an ``id``;
* ``Network/PicoTcpClient.cs`` ``SendLoop``: the frame payload is
  ``{"functionName":"Tracking","value":<that JSON>}``, the value a raw object; ``SendFunction`` puts
  other values in the same way (``StopReceivePcCamera`` sends the JSON string ``""``). The string
  form of the value (``"value":"{...}"``) is what XRoboToolkit-style senders and our old ``xr-send`` wrote;
  ``SendConnectInit``: ``CONNECT`` ``"<SN>|-1"`` then ``SEND_VERSION`` ``"PicoBridge|1.0.0"``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence

Vec = Sequence[float]


def num(value: float, digits: int) -> str:
    """C# ``value.ToString("F<digits>", InvariantCulture)``, NaN/inf as ``0`` (``JsonNumber``)."""
    if not math.isfinite(value):
        return "0"
    return f"{value:.{digits}f}"


def pose(p: Vec, q: Vec = (0.0, 0.0, 0.0, 1.0)) -> str:
    """``AppendPose``: seven ``F6`` components, Unity order x, y, z, qx, qy, qz, qw."""
    return ",".join(num(v, 6) for v in (*p, *q))


def b(flag: bool) -> str:
    """``BoolStr``."""
    return "true" if flag else "false"


def head(p: Vec, q: Vec = (0.0, 0.0, 0.0, 1.0), status: int = 3) -> str:
    """``PicoTrackingCollector.AppendHead``."""
    return f',"Head":{{"pose":"{pose(p, q)}","status":{status}}}'


def controller(side: str, p: Vec, q: Vec = (0.0, 0.0, 0.0, 1.0), inputs: dict | None = None) -> str:
    """``PicoTrackingCollector.AppendController``; ``inputs`` ``None``: no input device found."""
    out = f'"{side}":{{"pose":"{pose(p, q)}"'
    if inputs is not None:
        out += f',"axisX":{num(inputs["axisX"], 4)},"axisY":{num(inputs["axisY"], 4)}'
        out += f',"axisClick":{b(inputs["axisClick"])}'
        out += f',"grip":{num(inputs["grip"], 4)},"trigger":{num(inputs["trigger"], 4)}'
        out += f',"primaryButton":{b(inputs["primaryButton"])},"secondaryButton":{b(inputs["secondaryButton"])}'
        out += f',"menuButton":{b(inputs["menuButton"])}'
    return out + "}"


def controllers(left: str, right: str) -> str:
    """``PicoTrackingCollector.AppendControllers``: left, then right."""
    return f',"Controller":{{{left},{right}}}'


def hand(key: str, joints: Sequence[tuple[Vec, Vec]] | None, scale: float = 1.0, status: int = 15) -> str:
    """``PicoTrackingCollector.AppendHand``: ``joints`` ``None`` is a hand out of view."""
    if joints is None:
        return f'"{key}":{{"isActive":false,"count":0,"scale":{num(1.0, 4)},"HandJointLocations":[]}}'
    items = ",".join(f'{{"p":"{pose(p, q)}","s":{status},"r":{num(0.01, 4)}}}' for p, q in joints)
    return f'"{key}":{{"isActive":true,"count":{len(joints)},"scale":{num(scale, 4)},"HandJointLocations":[{items}]}}'


def hands(left: str, right: str) -> str:
    """``PicoTrackingCollector.AppendHands``."""
    return f',"Hand":{{{left},{right}}}'


def body(joints: Sequence[tuple[Vec, Vec]] | None) -> str:
    """``PicoTrackingCollector.AppendBody``: ``None`` is a body without signal."""
    if not joints:
        return ',"Body":{"joints":[],"len":0}'
    items = ",".join(f'{{"p":"{pose(p, q)}","t":{i},"va":"0,0,0,0,0,0","wva":"0,0,0,0,0,0"}}' for i, (p, q) in enumerate(joints))
    return f',"Body":{{"joints":[{items}],"len":{len(joints)}}}'


def motion(trackers: Sequence[Vec] = ()) -> str:
    """``PicoTrackingCollector.AppendMotion`` (empty) or ``MockTrackingData.AppendMotion`` (with ids)."""
    items = ",".join(
        f'{{"id":{i},"p":"{pose(p)}","t":{i},"va":"0,0,0,0,0,0","wva":"0,0,0,0,0,0"}}' for i, p in enumerate(trackers)
    )
    return f',"Motion":{{"joints":[{items}],"len":{len(trackers)}}}'


def message(*sections: str, stamp_ns: int, predict_us: int = 16000) -> str:
    """``PicoTrackingCollector.CollectJson``: the sections in the order given (the app's order)."""
    return (
        f'{{"predictTime":{predict_us},"appState":{{"focus":true}}' + "".join(sections) + f',"Input":0,"timeStampNs":{stamp_ns}}}'
    )


def payload(tracking_json: str, as_string: bool = False) -> bytes:
    """``PicoTcpClient.SendLoop``'s function payload (``as_string``: the value as a JSON string)."""
    value = json.dumps(tracking_json) if as_string else tracking_json
    return ('{"functionName":"Tracking","value":' + value + "}").encode("utf-8")


def connect_payload(serial: str) -> bytes:
    """``PicoTcpClient.SendConnectInit``'s ``CONNECT`` payload."""
    return f"{serial}|-1".encode()


VERSION_PAYLOAD = b"PicoBridge|1.0.0"
