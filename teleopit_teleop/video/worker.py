"""The video sender inside the teleop runtime: a non-critical worker fed by the camera worker.

:func:`add_video` builds a :class:`~teleopit_teleop.video.sender.WebRTCVideoSender` on the bridge's
listen address (``--listen``, 127.0.0.1 by default), hooks it to the camera worker (every new JPEG is
offered, latest-only), and adds a ``video`` worker at 10 Hz that arms/disarms it from the bridge's
camera functions, sends the headset app a ``WebRtcOffer`` over the bridge after each
``StartReceivePcCamera`` (:mod:`.signalling`; the HTTP ``/offer`` endpoint stays up for browsers), and
raises when the sender's threads died, so the supervisor restarts it (0.2 s back-off, at most 10 times)
like the other non-critical loops. Replays have no headset to send ``StartReceivePcCamera``, so there
the sender is armed from the start.
"""

from __future__ import annotations

from teleopit_teleop.video.sender import VideoConfig, WebRTCVideoSender


def add_video(runtime) -> WebRTCVideoSender:
    """Add the sender and its worker to a :class:`~teleopit_teleop.runtime.runtime.TeleopRuntime` being built."""
    from teleopit_teleop.runtime.runtime import TeleopError
    from teleopit_teleop.runtime.workers import Worker
    from teleopit_teleop.video import aiortc_available
    from teleopit_teleop.video.control import BridgeCameraControl
    from teleopit_teleop.video.signalling import BridgeVideoSignalling

    c = runtime.config
    if runtime.camera is None:
        raise TeleopError(f"--video {c.video} needs the neck camera: --robot sim with --camera on")
    why = aiortc_available()
    if why is not None:
        raise TeleopError(f"--video {c.video}: {why}")
    sender = WebRTCVideoSender(VideoConfig(host=c.listen, port=c.video_port), on_event=runtime.events.emit)
    runtime.camera_hooks.append(sender.offer_frame)
    if c.input != "pico":
        sender.arm("replay input: no headset to send StartReceivePcCamera")
    control = BridgeCameraControl(lambda: getattr(runtime.source, "server", None))
    signalling = BridgeVideoSignalling(sender, lambda: getattr(runtime.source, "server", None))

    def setup() -> None:
        if not sender.running:
            sender.stop()
            sender.start()

    def tick() -> None:
        if not sender.running:
            raise RuntimeError("video sender threads stopped")
        control.poll(sender)
        signalling.poll()

    runtime.supervisor.add(Worker("video", tick, 10.0, critical=False, setup=setup))
    return sender
