"""The video sender inside the teleop runtime: what its non-critical worker does, given what it needs explicitly.

:class:`VideoWorker` holds a :class:`~teleopit_teleop.video.sender.WebRTCVideoSender` on the
bridge's listen address (``--listen``, 127.0.0.1 by default) and what its worker runs: the runtime hooks its sender's ``offer_frame`` to the camera worker (every new JPEG is offered,
latest-only) and runs :meth:`~VideoWorker.tick` at 10 Hz on a non-critical worker, with
:meth:`~VideoWorker.setup` on every (re)start. A tick arms/disarms the sender from the bridge's camera
functions, sends the headset app a ``WebRtcOffer`` over the bridge after each ``StartReceivePcCamera``
(:mod:`.signalling`; the HTTP ``/offer`` endpoint stays up for browsers), and raises when the sender's
threads died, so the supervisor restarts it (0.2 s back-off, at most 10 times) like the other
non-critical loops. Replays have no headset to send ``StartReceivePcCamera``, so there the sender is
armed from the start.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.video import aiortc_available
from teleopit_teleop.video.control import BridgeCameraControl
from teleopit_teleop.video.sender import VideoConfig, WebRTCVideoSender
from teleopit_teleop.video.signalling import BridgeVideoSignalling

RATE_HZ = 10.0
"""The video worker's rate."""


class VideoUnavailable(TeleopitTeleopError, ValueError):
    """The video sender cannot run here (aiortc missing); the message says why."""


class VideoWorker:
    """The sender and the worker's setup and tick (module docstring).

    Args:
        config: Where the sender listens.
        server: The bridge server now (``None``: none, e.g. an in-process replay).
        emit: ``emit(kind, detail)`` for the sender's events.
        arm_now: Arm at once, with this reason (replays: no headset will ask); ``None``: the headset arms it.
    """

    def __init__(self, config: VideoConfig, server: Callable[[], Any], emit: Callable[[str, str], None],
                 arm_now: str | None = None) -> None:  # fmt: skip
        why = aiortc_available()
        if why is not None:
            raise VideoUnavailable(why)
        self.sender = WebRTCVideoSender(config, on_event=emit)
        if arm_now is not None:
            self.sender.arm(arm_now)
        self.control = BridgeCameraControl(server)
        self.signalling = BridgeVideoSignalling(self.sender, server)

    def setup(self) -> None:
        if not self.sender.running:
            self.sender.stop()
            self.sender.start()

    def tick(self) -> None:
        if not self.sender.running:
            raise RuntimeError("video sender threads stopped")
        self.control.poll(self.sender)
        self.signalling.poll()
