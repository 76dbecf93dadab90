"""Operator inputs behind one interface, :class:`XRSource`.

A source publishes :class:`~teleopit_teleop.xr_frame.XRFrame` samples (project frame)
into a :class:`~teleopit_teleop.channels.LatestChannel`, stamped with the host
monotonic time of arrival. Specs understood by :func:`make_source`:

* ``pico`` - the bridge server for the PICO headset app (binds 127.0.0.1 unless
  ``listen`` says otherwise; discovery only with ``discovery=True``; one operator at a time, a
  second headset refused unless ``takeover``; an optional shared ``token`` in ``CONNECT``).
* ``replay:builtin`` - the synthetic operator of :mod:`teleopit_teleop.synthetic`.
* ``replay:FILE`` - a recorded session (``.jsonl[.gz]`` or a ``--record`` ``.mcap``).
* ``replay:FILE.bvh[?mapping=NAME]`` - a BVH take at its real frame rate
  (:class:`~teleopit_teleop.inputs.bvh.BvhReplaySource`); the body mapping is detected from the
  joint names (``xsens``, ``lafan1``) unless named (a shipped name or a ``.toml`` path).
* ``bvh-udp[:PORT][?header=FILE&mapping=NAME&avatar=I]`` - BVH MOTION lines over UDP from a mocap
  suit's streamer (:class:`~teleopit_teleop.inputs.bvh.BvhUdpSource`; wire format in
  :mod:`teleopit_teleop.inputs.bvh`), port 7002 by default, bound to ``listen`` (127.0.0.1).
* ``xrobotoolkit`` - the XRoboToolkit PC Service through the ``xrobotoolkit-sdk`` package
  (:class:`~teleopit_teleop.inputs.xrobotoolkit.XRoboToolkitSource`, ``teleop`` extra; the SDK is
  imported only when this input is built).

Replays of sessions go over the real protocol by default: a bridge server on an ephemeral
loopback port and a headset stand-in client playing the session into it
(``transport="inproc"`` skips the network). Replays never start discovery.

The base class :class:`~teleopit_teleop.inputs.source.XRSource` lives in :mod:`teleopit_teleop.inputs.source`
(re-exported here). Each source declares :attr:`XRSource.body_spec`: the skeleton its ``XRFrame`` bodies carry and
the body mapping that retargets it (the PICO SMPL 24 with ``pico_smpl`` unless it says otherwise).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from teleopit_teleop.bridge.client import ClientConfig, HeadsetClient
from teleopit_teleop.bridge.server import BridgeConfig, BridgeEvent, BridgeServer
from teleopit_teleop.inputs.bvh import DEFAULT_UDP_PORT, BvhReplaySource, BvhUdpSource
from teleopit_teleop.inputs.source import RawListener, XRSource
from teleopit_teleop.inputs.xrobotoolkit import XRoboToolkitSource
from teleopit_teleop.session import Session, load_session
from teleopit_teleop.synthetic import synthetic_operator

__all__ = ["BridgeSource", "RawListener", "ReplaySource", "SourceOptions", "XRSource", "bridge_stats", "load_replay",
           "make_source"]  # fmt: skip


class BridgeSource(XRSource):
    """The PICO headset over the bridge protocol.

    Args:
        config: Bridge server settings (loopback, no discovery by default).
    """

    def __init__(self, config: BridgeConfig | None = None) -> None:
        super().__init__("pico")
        self.server = BridgeServer(config, on_tracking=self.publish_unity, on_event=self._emit_event)

    def start(self) -> None:
        self.server.start()

    def stop(self) -> None:
        self.server.stop()

    def stats(self) -> dict[str, float]:
        out = super().stats()
        out.update(bridge_stats(self.server))
        return out


def bridge_stats(server: BridgeServer) -> dict[str, float]:
    """A bridge server's counters, flattened for reports: connections, refusals, tracking, absent
    sections and drops per kind, latency above the fastest message (:mod:`.bridge.clock`)."""
    st = server.stats()
    out: dict[str, float] = {"connections": st.connections, "clients_replaced": st.clients_replaced, "refused": st.refused,
                             "auth_failed": st.auth_failed, "timeouts": st.timeouts, "tracking_ok": st.tracking_ok}  # fmt: skip
    out.update({f"absent_{k}": v for k, v in st.absent.items()})
    out.update({f"dropped_{k}": v for k, v in st.dropped.items()})
    out.update(st.latency_ms)
    return out


class ReplaySource(XRSource):
    """A session played at its real rate.

    Over ``tcp`` a failure of the loopback link while playing (the headset stand-in's send timed out
    because the bridge fell behind on a loaded machine) is not the end of the replay: the stand-in
    reconnects (the bridge takes the same serial back: ``connected``, or ``reconnected`` if the old link
    was not seen closed yet) and plays on from the next frame; each is counted (``stats()['link_errors']``) and reported (``replay_link_error`` event).

    Args:
        session: What to play.
        loop: Repeat forever (else stop after one pass; ``finished`` becomes set).
        transport: ``"tcp"`` (bridge server + headset client over loopback) or ``"inproc"``.
        max_loops: Stop after this many passes when looping (``None``: never).
    """

    def __init__(self, session: Session, loop: bool = True, transport: str = "tcp", max_loops: int | None = None) -> None:
        if transport not in ("tcp", "inproc"):
            raise ValueError(f"ReplaySource.transport must be 'tcp' or 'inproc', got {transport!r}")
        super().__init__(f"replay:{session.name}")
        self.session = session
        self.loop = loop
        self.transport = transport
        self.max_loops = max_loops
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.server: BridgeServer | None = None
        self.client: HeadsetClient | None = None
        self.link_errors = 0

    def start(self) -> None:
        if self.transport == "tcp":
            self.server = BridgeServer(
                BridgeConfig(host="127.0.0.1", port=0, discovery=False),
                on_tracking=self.publish_unity,
                on_event=self._emit_event,
            )
            self.server.start()
            self._connect()
        self._thread = threading.Thread(target=self._run, name=f"xr-{self.name}", daemon=True)
        self._thread.start()

    def _connect(self) -> None:
        assert self.server is not None
        host, port = self.server.address
        self.client = HeadsetClient(ClientConfig(host=host, port=port, serial="TELEOPIT-REPLAY"))
        self.client.connect()

    def _play_tcp(self, frames) -> None:
        """Play over the loopback link; reconnect and play on after a link failure (class docstring)."""
        while not self._stop.is_set():
            try:
                self.client.play(frames, stop=self._stop)  # type: ignore[union-attr]
                return  # played out, or stopped
            except OSError as exc:
                if self._stop.is_set():
                    return  # the link went away during stop()
                self.link_errors += 1
                self._emit_event(BridgeEvent("replay_link_error", f"{exc!r}; reconnecting", time.monotonic_ns()))
            self.client.close()  # type: ignore[union-attr]
            while not self._stop.is_set():
                try:
                    self._connect()
                    break
                except OSError:
                    self._stop.wait(0.5)

    def _run(self) -> None:
        frames = self.session.timed(loop=self.loop, max_loops=self.max_loops)
        try:
            if self.client is not None:
                self._play_tcp(frames)
            else:
                start = time.monotonic()
                for t_s, tracking in frames:
                    delay = start + t_s - time.monotonic()
                    if delay > 0 and self._stop.wait(delay):
                        break
                    if self._stop.is_set():
                        break
                    self.publish_unity(tracking, time.monotonic_ns())
        except OSError:
            pass  # the loopback link went away during stop()
        finally:
            self.finished.set()

    def stop(self) -> None:
        self._stop_thread()
        if self.client is not None:
            self.client.close()
        if self.server is not None:
            self.server.stop()

    def stats(self) -> dict[str, float]:
        out = super().stats()
        if self.server is not None:
            out.update(bridge_stats(self.server))
            out["link_errors"] = self.link_errors
        return out


@dataclass(frozen=True)
class SourceOptions:
    """Options of :func:`make_source`.

    Attributes:
        listen: Bridge listen address for ``pico`` (loopback default).
        port: Bridge TCP port for ``pico``.
        discovery: Broadcast discovery for ``pico`` (refused for replays).
        loop: Loop replays.
        transport: Replay transport, ``"tcp"`` or ``"inproc"`` (session replays).
        body_mapping: Body mapping for BVH inputs (overrides detection; the spec's ``?mapping=`` wins).
        takeover: ``pico``: a second headset replaces the operator (else it is refused).
        token: ``pico``: shared token the headset's ``CONNECT`` must carry (``token=<TOKEN>``).

    ``listen`` is also the ``bvh-udp`` listen address.
    """

    listen: str = "127.0.0.1"
    port: int = 63901
    discovery: bool = False
    loop: bool = True
    transport: str = "tcp"
    body_mapping: str | None = None
    takeover: bool = False
    token: str | None = None


def load_replay(target: str) -> Session:
    """The session named by the part after ``replay:`` (``builtin`` or a file)."""
    if target == "builtin":
        return synthetic_operator()
    return load_session(target)


_QUERY_KEYS = {"replay": ("mapping",), "bvh-udp": ("header", "mapping", "avatar"), "xrobotoolkit": ("rate",)}


def _split_query(spec: str, kind: str) -> tuple[str, dict[str, str]]:
    """``"base?k=v&k2=v2"`` -> ``("base", {...})``; keys checked against ``_QUERY_KEYS[kind]``."""
    base, sep, query = spec.partition("?")
    params: dict[str, str] = {}
    if sep:
        for item in query.split("&"):
            key, eq, value = item.partition("=")
            if key not in _QUERY_KEYS[kind] or not eq or not value:
                raise ValueError(f"input {spec!r}: bad option {item!r}; valid for {kind}: "
                                 f"{', '.join(k + '=...' for k in _QUERY_KEYS[kind])}")  # fmt: skip
            params[key] = value
    return base, params


def _int_option(spec: str, name: str, value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"input {spec!r}: {name} must be an integer, got {value!r}") from None


def make_source(spec: str, options: SourceOptions | None = None) -> XRSource:
    """Build a source from a spec string (see the module docstring).

    Raises:
        ValueError: Unknown spec, bad option, or discovery asked for a replay (a
            :class:`~teleopit_envs.body.BodyInputError` for a bad BVH file or mapping).
        SessionError: A session file that cannot be used.
    """
    opts = options or SourceOptions()
    if spec.startswith("replay:"):
        if opts.discovery:
            raise ValueError("replay inputs never start discovery; drop --discovery")
        target, params = _split_query(spec[len("replay:") :], "replay")
        if target.lower().endswith(".bvh"):
            return BvhReplaySource(target, params.get("mapping", opts.body_mapping), loop=opts.loop)
        if params:
            raise ValueError(f"input {spec!r}: '?mapping=' applies to .bvh replays only")
        return ReplaySource(load_replay(target), loop=opts.loop, transport=opts.transport)
    if spec == "pico":
        return BridgeSource(BridgeConfig(host=opts.listen, port=opts.port, discovery=opts.discovery,
                                         takeover=opts.takeover, token=opts.token))  # fmt: skip
    if spec == "bvh-udp" or spec.startswith(("bvh-udp:", "bvh-udp?")):
        base, params = _split_query(spec, "bvh-udp")
        port = DEFAULT_UDP_PORT if base == "bvh-udp" else _int_option(spec, "PORT", base[len("bvh-udp:") :])
        avatar = _int_option(spec, "avatar", params["avatar"]) if "avatar" in params else None
        return BvhUdpSource(opts.listen, port, params.get("header"), params.get("mapping", opts.body_mapping), avatar)
    if spec == "xrobotoolkit" or spec.startswith("xrobotoolkit?"):
        _, params = _split_query(spec, "xrobotoolkit")
        if "rate" not in params:
            return XRoboToolkitSource()
        try:
            rate = float(params["rate"])
        except ValueError:
            raise ValueError(f"input {spec!r}: rate must be a number (Hz), got {params['rate']!r}") from None
        return XRoboToolkitSource(poll_hz=rate)
    raise ValueError(
        f"unknown input {spec!r}; expected 'pico', 'replay:builtin', 'replay:FILE' (.jsonl[.gz], .mcap, .bvh), "
        f"'bvh-udp[:PORT]' or 'xrobotoolkit'"
    )
