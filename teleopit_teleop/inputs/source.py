"""The operator-input base class, :class:`XRSource` (the factory and the bridge/replay sources: :mod:`teleopit_teleop.sources`).

A source publishes :class:`~teleopit_teleop.xr_frame.XRFrame` samples (project frame) into a
:class:`~teleopit_teleop.channels.LatestChannel`, stamped with the host monotonic time of arrival, and
offers two public hooks: event listeners (connected, refused, dropped...: the runtime's ``/events``)
and raw listeners (each Unity-space message as received: the runtime's ``/xr/raw``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Self

from teleopit_teleop.bridge.server import BridgeEvent
from teleopit_teleop.bridge.tracking import UnityTracking
from teleopit_teleop.channels import LatestChannel, Stamped
from teleopit_teleop.frames import unity_to_xr_frame
from teleopit_teleop.inputs.body import BodySpec, pico_body_spec
from teleopit_teleop.xr_frame import XRFrame

RawListener = Callable[[UnityTracking, int], None]
"""``(tracking, host receive monotonic ns)`` per raw message."""


class XRSource(ABC):
    """An operator tracking input.

    Subclasses implement :meth:`start` and :meth:`stop` and publish into ``self.channel``: Unity-space
    messages through :meth:`publish_unity` (which also hands them to the raw listeners), other inputs
    as ``XRFrame`` s directly. Use as a context manager.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.channel: LatestChannel[XRFrame] = LatestChannel(f"xr/{name}")
        self.events: LatestChannel[BridgeEvent] = LatestChannel(f"xr/{name}/events")
        self._event_listeners: list[Callable[[BridgeEvent], None]] = []
        self._raw_listeners: list[RawListener] = []

    def add_event_listener(self, listener: Callable[[BridgeEvent], None]) -> None:
        """Also call ``listener`` with every event of this source (the runtime records them in ``/events``).

        Events also go to ``self.events`` (latest only); a listener sees each one.
        """
        self._event_listeners.append(listener)

    def _emit_event(self, event: BridgeEvent) -> None:
        self.events.publish(event)
        for listener in list(self._event_listeners):
            listener(event)

    @abstractmethod
    def start(self) -> None:
        """Begin producing frames (non-blocking)."""

    @abstractmethod
    def stop(self) -> None:
        """Stop producing frames and release resources."""

    def _stop_thread(self, timeout_s: float = 2.0) -> None:
        """For sources that produce on a thread of their own: set ``self._stop`` and join ``self._thread``."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)

    @property
    def body_spec(self) -> BodySpec | None:
        """The skeleton of this source's ``XRFrame`` bodies (``None``: not known yet, e.g. before a
        ``bvh-udp`` header). Default: the PICO SMPL 24 with the ``pico_smpl`` mapping."""
        return pico_body_spec()

    def latest(self) -> Stamped[XRFrame] | None:
        """The newest frame, or ``None`` before the first."""
        return self.channel.latest()

    def stats(self) -> dict[str, float]:
        """Counters for reports (published, overwritten, dropped...)."""
        return {"published": self.channel.published, "overwritten": self.channel.overwritten}

    def add_raw_listener(self, listener: RawListener) -> None:
        """Also call ``listener(tracking, recv_ns)`` with every raw Unity-space message this source publishes
        (:meth:`publish_unity`; the runtime's recorder writes them to ``/xr/raw``). Sources whose input is
        not Unity tracking (BVH) have none to give."""
        self._raw_listeners.append(listener)

    def publish_unity(self, tracking: UnityTracking, recv_ns: int) -> None:
        """Publish one raw Unity-space message: to the raw listeners, then as a project-frame ``XRFrame``."""
        for listener in list(self._raw_listeners):
            listener(tracking, recv_ns)
        self.channel.publish(unity_to_xr_frame(tracking), recv_ns)

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
