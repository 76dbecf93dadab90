"""Payload encodings carried inside bridge frames.

* ``TO_CONTROLLER_FUNCTION`` / ``FROM_CONTROLLER_COMMON_FUNCTION``: JSON
  ``{"functionName": NAME, "value": VALUE}`` where ``VALUE`` is a JSON string or an object.
* ``CONNECT``: UTF-8 ``"SN|..."`` (the headset serial number first).
* ``TCPIP`` discovery and ``MEDIAIP``: UTF-8 ``"<ip>|<port>"``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from teleopit_teleop.errors import TeleopitTeleopError

TRACKING = "Tracking"
START_CAMERA = "StartReceivePcCamera"
STOP_CAMERA = "StopReceivePcCamera"


class PayloadError(TeleopitTeleopError, ValueError):
    """A payload that does not decode.

    Attributes:
        reason: Drop counter key (``not_utf8``, ``not_json``, ``bad_function``, ``bad_address``).
    """

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(f"payload rejected ({reason}): {message}")
        self.reason = reason


@dataclass(frozen=True)
class FunctionCall:
    """A decoded function payload.

    Attributes:
        name: ``functionName``.
        value: ``value`` as sent: a ``str`` (often JSON text), an object, or ``None``.
    """

    name: str
    value: Any = None


def _text(payload: bytes) -> str:
    try:
        return payload.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PayloadError("not_utf8", str(exc)) from None


def encode_function(name: str, value: Any = None, value_as_string: bool = True) -> bytes:
    """Encode a function payload.

    Args:
        name: Function name.
        value: A string, or a JSON-serialisable object.
        value_as_string: Serialise an object value to a JSON string first, as the
            headset app does for ``Tracking``.
    """
    if value_as_string and not isinstance(value, str) and value is not None:
        value = json.dumps(value, separators=(",", ":"), allow_nan=False)
    return json.dumps({"functionName": name, "value": value}, separators=(",", ":")).encode("utf-8")


def decode_function(payload: bytes) -> FunctionCall:
    """Decode a function payload.

    Raises:
        PayloadError: Not UTF-8, not JSON, or no string ``functionName``.
    """
    text = _text(payload)
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise PayloadError("not_json", str(exc)) from None
    if not isinstance(data, dict) or not isinstance(data.get("functionName"), str):
        raise PayloadError("bad_function", "expected an object with a string 'functionName'")
    return FunctionCall(name=data["functionName"], value=data.get("value"))


def decode_value_object(value: Any) -> Any:
    """Return ``value`` decoded from JSON if it is a string, else unchanged.

    Raises:
        PayloadError: A string value that is not JSON.
    """
    if isinstance(value, str):
        try:
            return json.loads(value)
        except ValueError as exc:
            raise PayloadError("not_json", f"value: {exc}") from None
    return value


def encode_connect(serial: str, *fields: str) -> bytes:
    """``CONNECT`` payload ``"SN|field|..."``."""
    return "|".join((serial, *fields)).encode("utf-8")


def decode_connect(payload: bytes) -> tuple[str, tuple[str, ...]]:
    """Split a ``CONNECT`` payload into ``(serial, other_fields)``."""
    parts = _text(payload).split("|")
    return parts[0], tuple(parts[1:])


def encode_address(ip: str, port: int) -> bytes:
    """``"<ip>|<port>"`` payload of ``TCPIP`` / ``MEDIAIP``."""
    return f"{ip}|{int(port)}".encode()


def decode_address(payload: bytes) -> tuple[str, int]:
    """Decode ``"<ip>|<port>"``.

    Raises:
        PayloadError: Malformed address.
    """
    text = _text(payload)
    ip, sep, port = text.rpartition("|")
    if not sep or not ip or not port.isdigit() or not 0 < int(port) < 65536:
        raise PayloadError("bad_address", repr(text))
    return ip, int(port)
