"""Host-side bridge server: one operator's headset at a time over TCP.

* Binds ``127.0.0.1`` by default; another address (e.g. ``0.0.0.0``) and the UDP discovery
  broadcast must be asked for explicitly.
* **One operator at a time, chosen explicitly.** The first connection is the operator and holds
  the bridge until it disconnects or sends nothing for ``client_timeout_s`` (the app sends a
  heartbeat every 10 s and tracking at up to 72 Hz). A second connection waits for its
  ``CONNECT`` and is then refused and closed (``refused`` event, one log line), unless it comes
  from the operator's own serial (the headset reconnecting after its Wi-Fi dropped: it replaces
  its stale link, ``reconnected``) or the server runs with ``takeover=True`` (``replaced``).
* **Optional shared token** (``token``, off by default: the PICO app cannot send one): then every
  connection, the first included, must send ``CONNECT`` with a ``token=<TOKEN>`` field
  (``"SN|-1|token=<TOKEN>"``) within ``connect_timeout_s`` before anything it sends is used;
  a wrong or missing token closes it (``auth_failed``).
* ``CLIENT_HEARTBEAT`` frames are echoed; ``Tracking`` functions are parsed
  (:mod:`.tracking`), checked against plausibility bounds (:mod:`.validate`) and handed to
  ``on_tracking``; their ``timeStampNs`` feeds the headset-clock estimate (:mod:`.clock`). Other
  functions go to handlers registered with :meth:`BridgeServer.on_function` (WebRTC signalling),
  camera start/stop, version and connect become events.
* Malformed or implausible input is dropped and counted per reason in :class:`BridgeStats`, with
  at most one log line per reason per second (:mod:`.droplog`), each also a ``dropped`` event
  (refused connections likewise: one ``refused`` / ``auth_failed`` line and event per second);
  a failing callback is counted too. Nothing a client sends can stop the server, and a length
  field above ``max_payload`` (64 KiB) is refused from the frame header.

Event kinds (:class:`BridgeEvent`): ``connected``, ``connected_sn``, ``version``,
``disconnected``, ``timeout``, ``refused``, ``replaced``, ``reconnected``, ``auth_failed``,
``camera_start``, ``camera_stop``, ``function``, ``custom``, ``dropped``.
"""

from __future__ import annotations

import hmac
import logging
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Self

from teleopit_teleop.bridge import functions as fn
from teleopit_teleop.bridge.clock import HeadsetClock
from teleopit_teleop.bridge.discovery import DiscoveryBroadcaster
from teleopit_teleop.bridge.droplog import DropLog
from teleopit_teleop.bridge.protocol import (
    DATA_PORT,
    DISCOVERY_PORT,
    HEAD_TO_HEADSET,
    HEAD_TO_HOST,
    HOST_MAX_PAYLOAD,
    MAX_PAYLOAD,
    Command,
    Frame,
    FrameDecoder,
    ProtocolError,
    pack,
)
from teleopit_teleop.bridge.tracking import TrackingError, UnityTracking, parse_tracking
from teleopit_teleop.bridge.validate import PlausibilityConfig, TrackingValidator

log = logging.getLogger(__name__)

_LOOPBACK = ("127.0.0.1", "localhost", "::1")
TOKEN_FIELD = "token="
"""Prefix of the ``CONNECT`` field that carries the shared token."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback listen address."""
    return host in _LOOPBACK or host.startswith("127.")


@dataclass(frozen=True)
class BridgeConfig:
    """Bridge server settings.

    Attributes:
        host: Listen address (loopback by default).
        port: TCP data port (63901; 0 picks a free one).
        discovery: Broadcast ``TCPIP`` discovery datagrams (needs a non-loopback host).
        discovery_port: UDP port of the broadcast.
        discovery_period_s: Seconds between broadcasts.
        advertise_ip: Only advertise this address (on the interface that has it); default: the listen
            address, or with ``0.0.0.0`` every interface's own address (:mod:`.discovery`).
        poll_s: Socket timeout used to notice ``stop()`` and timeouts.
        takeover: A second connection replaces the operator (else it is refused).
        token: Shared token the ``CONNECT`` payload must carry as ``token=<TOKEN>`` (``None``: off).
        connect_timeout_s: A connection that is not (yet) the operator must send ``CONNECT`` within this.
        client_timeout_s: The operator is dropped after this long without a byte.
        max_payload: Largest payload accepted; a bigger length field is refused from the header.
        max_pending: Connections waiting for their ``CONNECT`` at once; more are closed at accept.
        plausibility: Bounds on every tracked pose.
    """

    host: str = "127.0.0.1"
    port: int = DATA_PORT
    discovery: bool = False
    discovery_port: int = DISCOVERY_PORT
    discovery_period_s: float = 2.0
    advertise_ip: str | None = None
    poll_s: float = 0.1
    takeover: bool = False
    token: str | None = None
    connect_timeout_s: float = 3.0
    client_timeout_s: float = 15.0
    max_payload: int = HOST_MAX_PAYLOAD
    max_pending: int = 4
    plausibility: PlausibilityConfig = field(default_factory=PlausibilityConfig)

    def __post_init__(self) -> None:
        if not 0 <= self.port < 65536:
            raise ValueError(f"BridgeConfig.port: {self.port} is not a TCP port")
        if self.discovery and is_loopback(self.host):
            raise ValueError(
                "BridgeConfig.discovery: broadcasting a loopback address is useless; "
                "listen on a LAN address (e.g. --listen 0.0.0.0 --discovery)"
            )
        for name in ("discovery_period_s", "poll_s", "connect_timeout_s", "client_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"BridgeConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if self.token is not None and (not self.token or "|" in self.token or not self.token.isprintable()):
            raise ValueError("BridgeConfig.token must be a non-empty printable string without '|'")
        if not 0 < self.max_payload <= MAX_PAYLOAD:
            raise ValueError(f"BridgeConfig.max_payload must be in (0, {MAX_PAYLOAD}], got {self.max_payload}")
        if self.max_pending < 1:
            raise ValueError(f"BridgeConfig.max_pending must be >= 1, got {self.max_pending}")


@dataclass
class BridgeStats:
    """Counters of a :class:`BridgeServer` (read them with :meth:`BridgeServer.stats`).

    Attributes:
        connections: TCP connections accepted.
        clients_replaced: Operators replaced (``takeover`` or the same serial reconnecting).
        refused: Connections refused (another operator holds the bridge, too many pending, no CONNECT).
        auth_failed: Connections closed for a wrong or missing token.
        timeouts: Operators dropped for silence.
        frames: Valid frames per command.
        heartbeats_echoed: Heartbeats sent back.
        tracking_ok: ``Tracking`` messages delivered.
        absent: Inactive or empty sections per kind (``left_hand``, ``right_hand``, ``body``) of
            delivered messages.
        dropped: Dropped frames or messages per reason.
        functions: Function calls per name.
        latency_ms: Tracking latency above the fastest message (:mod:`.clock`): p50, p99, max.
        clock_offset_ns: Host monotonic ns minus headset ``timeStampNs`` for the fastest message.
    """

    connections: int = 0
    clients_replaced: int = 0
    refused: int = 0
    auth_failed: int = 0
    timeouts: int = 0
    frames: dict[str, int] = field(default_factory=dict)
    heartbeats_echoed: int = 0
    tracking_ok: int = 0
    absent: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)
    functions: dict[str, int] = field(default_factory=dict)
    latency_ms: dict[str, float] = field(default_factory=dict)
    clock_offset_ns: int | None = None

    def drop(self, reason: str, n: int = 1) -> None:
        """Count ``n`` drops for ``reason``."""
        self.dropped[reason] = self.dropped.get(reason, 0) + n


@dataclass(frozen=True)
class BridgeEvent:
    """Something a headset did or the bridge decided (for the ``/events`` topic and logs).

    Attributes:
        kind: One of the kinds in the module docstring.
        detail: Human-readable detail (peer, serial, version, function name, drop line...).
        time_ns: Host monotonic time.
    """

    kind: str
    detail: str
    time_ns: int


TrackingCallback = Callable[[UnityTracking, int], None]
EventCallback = Callable[[BridgeEvent], None]
FunctionHandler = Callable[[Any], None]


class _Client:
    def __init__(self, sock: socket.socket, peer: Any, max_payload: int) -> None:
        self.sock = sock
        self.peer = peer
        self.decoder = FrameDecoder(heads=(HEAD_TO_HOST,), max_payload=max_payload)
        self.send_lock = threading.Lock()
        self.accepted_ns = self.last_rx_ns = time.monotonic_ns()
        self.serial: str | None = None
        self.version: str | None = None
        self.operator = False
        self.closed = threading.Event()  # set when the server closed it (refused, replaced, timeout)

    def name(self) -> str:
        where = f"{self.peer[0]}:{self.peer[1]}" if isinstance(self.peer, tuple) and len(self.peer) >= 2 else str(self.peer)
        return f"{where} (serial {self.serial})" if self.serial else where


class BridgeServer:
    """TCP bridge server. Use as a context manager or call :meth:`start`/:meth:`stop`.

    Args:
        config: Settings.
        on_tracking: Called with ``(tracking, host_recv_monotonic_ns)`` per valid message.
        on_event: Called with each :class:`BridgeEvent`.
    """

    def __init__(
        self,
        config: BridgeConfig | None = None,
        on_tracking: TrackingCallback | None = None,
        on_event: EventCallback | None = None,
    ) -> None:
        self.config = config or BridgeConfig()
        self._on_tracking = on_tracking
        self._on_event = on_event
        self._functions: dict[str, FunctionHandler] = {}
        self._stats = BridgeStats()
        self._stats_lock = threading.Lock()
        self._client: _Client | None = None
        self._pending: set[_Client] = set()
        self._client_lock = threading.Lock()
        self._track_lock = threading.Lock()
        self._stop = threading.Event()
        self._listener: socket.socket | None = None
        self._threads: list[threading.Thread] = []
        self._discovery: Any = None
        self._bound: tuple[str, int] | None = None
        self.validator = TrackingValidator(self.config.plausibility)
        self.clock = HeadsetClock()
        self.drops = DropLog(log, on_report=lambda reason, line: self._event("dropped", line))
        self.refusals = DropLog(
            log, on_report=lambda reason, line: self._event(reason, line), verb="closed", noun="connection(s)"
        )
        self.camera_requested = False

    # lifecycle ---------------------------------------------------------------
    def start(self) -> tuple[str, int]:
        """Bind, listen and start serving; returns the bound ``(host, port)``."""
        cfg = self.config
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((cfg.host, cfg.port))
        sock.listen(cfg.max_pending + 1)
        sock.settimeout(cfg.poll_s)
        self._listener = sock
        host, port = sock.getsockname()[:2]
        self._bound = (str(host), int(port))
        if not is_loopback(cfg.host) and cfg.token is None:
            log.warning(
                "bridge: listening on %s:%d without a token: the first device on this network to connect "
                "becomes the operator (a second one is refused%s)",
                host, port, "" if not cfg.takeover else "; --takeover: a second one REPLACES it",
            )  # fmt: skip
        thread = threading.Thread(target=self._accept_loop, name="xr-bridge-accept", daemon=True)
        thread.start()
        self._threads.append(thread)
        if cfg.discovery:
            # listening on one address: announce that one only (a headset elsewhere could not connect)
            only = cfg.advertise_ip or (None if cfg.host in ("", "0.0.0.0") else cfg.host)
            try:
                self._discovery = DiscoveryBroadcaster.for_bridge(
                    self.address[1], cfg.discovery_port, cfg.discovery_period_s, only
                )
            except ValueError:
                self.stop()
                raise
            self._discovery.start()
        return self.address

    def stop(self) -> None:
        """Close every client and the listener and join the threads."""
        self._stop.set()
        if self._discovery is not None:
            self._discovery.stop()
        with self._client_lock:
            clients = [c for c in (self._client, *self._pending) if c is not None]
            self._client = None
            self._pending.clear()
        for client in clients:
            client.closed.set()
            _close(client.sock)
        if self._listener is not None:
            _close(self._listener)
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._threads.clear()

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def on_function(self, name: str, handler: FunctionHandler | None) -> None:
        """Call ``handler(value)`` for each ``name`` function the operator sends (``None`` removes it)."""
        if handler is None:
            self._functions.pop(name, None)
        else:
            self._functions[name] = handler

    # state -------------------------------------------------------------------
    @property
    def address(self) -> tuple[str, int]:
        """Bound ``(host, port)`` (kept after :meth:`stop`)."""
        if self._bound is None:
            raise RuntimeError("BridgeServer.address: server not started")
        return self._bound

    @property
    def discovery_running(self) -> bool:
        """Whether the UDP broadcast is active."""
        return self._discovery is not None

    @property
    def connected(self) -> bool:
        """Whether an operator's headset is connected."""
        return self._client is not None

    @property
    def client_serial(self) -> str | None:
        """Serial number the operator sent in ``CONNECT``."""
        client = self._client
        return client.serial if client else None

    @property
    def client_version(self) -> str | None:
        """Version string the operator sent."""
        client = self._client
        return client.version if client else None

    def seconds_since_rx(self) -> float | None:
        """Seconds since the operator last sent bytes (``None`` if none)."""
        client = self._client
        if client is None:
            return None
        return (time.monotonic_ns() - client.last_rx_ns) * 1e-9

    def stats(self) -> BridgeStats:
        """A snapshot copy of the counters (the operator's decoder drops merged into ``dropped``)."""
        with self._stats_lock:
            s = self._stats
            snap = BridgeStats(
                connections=s.connections, clients_replaced=s.clients_replaced, refused=s.refused,
                auth_failed=s.auth_failed, timeouts=s.timeouts, frames=dict(s.frames),
                heartbeats_echoed=s.heartbeats_echoed, tracking_ok=s.tracking_ok, absent=dict(s.absent),
                dropped=dict(s.dropped), functions=dict(s.functions),
            )  # fmt: skip
        with self._track_lock:
            snap.latency_ms = self.clock.summary()
            snap.clock_offset_ns = self.clock.offset_ns
        with self._client_lock:
            live = [c for c in (self._client, *self._pending) if c is not None]
        for client in live:
            for reason, n in dict(client.decoder.stats.dropped).items():
                snap.drop(reason, n)
        return snap

    # sending -----------------------------------------------------------------
    def send(self, command: Command, payload: bytes | str = b"") -> bool:
        """Send a host -> headset frame to the operator; False if none/failed."""
        client = self._client
        if client is None:
            return False
        return self._send_to(client, command, payload)

    def send_function(self, name: str, value: Any = None, value_as_string: bool = True) -> bool:
        """Send a ``FROM_CONTROLLER_COMMON_FUNCTION`` call to the operator's headset."""
        return self.send(Command.FROM_CONTROLLER_COMMON_FUNCTION, fn.encode_function(name, value, value_as_string))

    def _send_to(self, client: _Client, command: Command, payload: bytes | str) -> bool:
        data = pack(HEAD_TO_HEADSET, command, payload, int(time.time() * 1000))
        try:
            with client.send_lock:
                client.sock.sendall(data)
            return True
        except OSError:
            return False

    # internals: events and drops ---------------------------------------------
    def _event(self, kind: str, detail: str = "") -> None:
        if self._on_event is None:
            return
        try:
            self._on_event(BridgeEvent(kind, detail, time.monotonic_ns()))
        except Exception as exc:  # noqa: BLE001 - a consumer bug must not kill the bridge
            with self._stats_lock:
                self._stats.drop("callback_error")
            if kind != "dropped":
                self.drops.drop("callback_error", f"event callback: {exc!r}")

    def _count_drop(self, reason: str, detail: str = "", n: int = 1) -> None:
        with self._stats_lock:
            self._stats.drop(reason, n)
        self.drops.drop(reason, detail, n)

    def _count(self, name: str, n: int = 1) -> None:
        with self._stats_lock:
            setattr(self._stats, name, getattr(self._stats, name) + n)

    # internals: connections --------------------------------------------------
    def _accept_loop(self) -> None:
        assert self._listener is not None
        cfg = self.config
        while not self._stop.is_set():
            try:
                sock, peer = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.settimeout(cfg.poll_s)
            client = _Client(sock, peer, cfg.max_payload)
            self._count("connections")
            with self._client_lock:
                busy = len(self._pending) >= cfg.max_pending
                first = not busy and self._client is None and cfg.token is None
                if first:
                    self._client = client
                    client.operator = True
                elif not busy:
                    self._pending.add(client)
            if busy:
                self._refuse(client, f"{cfg.max_pending} connections already wait for their CONNECT")
                continue
            if first:
                self._new_operator(client, "connected")
            thread = threading.Thread(target=self._client_loop, args=(client,), name="xr-bridge-client", daemon=True)
            thread.start()
            self._threads = [t for t in self._threads if t.is_alive()] + [thread]

    def _new_operator(self, client: _Client, kind: str, detail: str = "") -> None:
        with self._track_lock:
            self.validator.reset()
            self.clock.reset()
        self._event(kind, detail or client.name())

    def _refuse(self, client: _Client, why: str, kind: str = "refused") -> None:
        """Close a connection that may not be the operator: counted, one log line and event per kind per second."""
        self._count("auth_failed" if kind == "auth_failed" else "refused")
        self.refusals.drop(kind, f"{client.name()}: {why}")
        client.closed.set()
        _close(client.sock)

    def _claim(self, client: _Client, serial: str, fields: tuple[str, ...]) -> None:
        """A connection that is not the operator sent ``CONNECT``: admit, replace or refuse it."""
        cfg = self.config
        if cfg.token is not None:
            want = (TOKEN_FIELD + cfg.token).encode()
            if not any(hmac.compare_digest(f.encode(), want) for f in fields):
                with self._client_lock:
                    self._pending.discard(client)
                self._refuse(client, "CONNECT without the bridge's token", "auth_failed")
                return
        old: _Client | None = None
        with self._client_lock:
            self._pending.discard(client)
            current = self._client
            if current is None:
                kind = "connected"
            elif cfg.takeover:
                kind = "replaced"
            elif current.serial is not None and current.serial == serial:
                kind = "reconnected"
            else:
                kind = "refused"
            if kind != "refused":
                old, self._client = current, client
                client.operator = True
        if kind == "refused":
            assert current is not None
            self._refuse(
                client, f"operator {current.name()} holds the bridge (the operator's own serial or --takeover replaces it)"
            )
            return
        if old is not None:
            self._count("clients_replaced")
            old.closed.set()
            _close(old.sock)
            log.warning("bridge: %s: %s by %s", kind, old.name(), client.name())
            self._new_operator(client, kind, f"{old.name()} {kind} by {client.name()}")
        else:
            self._new_operator(client, kind)

    def _client_loop(self, client: _Client) -> None:
        cfg = self.config
        timed_out = False
        while not self._stop.is_set() and not client.closed.is_set():
            try:
                data = client.sock.recv(65536)
            except TimeoutError:
                now = time.monotonic_ns()
                if not client.operator and now - client.accepted_ns > cfg.connect_timeout_s * 1e9:
                    with self._client_lock:
                        self._pending.discard(client)
                    self._refuse(client, f"no CONNECT within {cfg.connect_timeout_s:g} s")
                    break
                if client.operator and now - client.last_rx_ns > cfg.client_timeout_s * 1e9:
                    timed_out = True
                    break
                continue
            except OSError:
                break
            if not data:
                break
            client.last_rx_ns = time.monotonic_ns()
            before = dict(client.decoder.stats.dropped)
            frames = client.decoder.feed(data)
            self._report_decoder(client, before)
            for frame in frames:
                if client.closed.is_set():
                    break
                self._dispatch(client, frame)
        before = dict(client.decoder.stats.dropped)
        client.decoder.close()
        self._report_decoder(client, before)
        with self._stats_lock:
            for reason, n in client.decoder.stats.dropped.items():
                self._stats.drop(reason, n)
        client.decoder.stats.dropped.clear()
        with self._client_lock:
            current = self._client is client
            if current:
                self._client = None
            self._pending.discard(client)
        _close(client.sock)
        if current and timed_out:
            self._count("timeouts")
            log.warning("bridge: operator %s sent nothing for %g s; dropped", client.name(), cfg.client_timeout_s)
            self._event("timeout", f"{client.name()}: nothing for {cfg.client_timeout_s:g} s")
        elif current:
            self._event("disconnected", client.name())

    def _report_decoder(self, client: _Client, before: dict[str, int]) -> None:
        for reason, n in client.decoder.stats.dropped.items():
            if n > before.get(reason, 0):
                self.drops.drop(reason, f"bytes from {client.name()}", n - before.get(reason, 0))

    # internals: frames --------------------------------------------------------
    def _dispatch(self, client: _Client, frame: Frame) -> None:
        name = frame.command.name
        with self._stats_lock:
            self._stats.frames[name] = self._stats.frames.get(name, 0) + 1
        try:
            if frame.command == Command.CONNECT:
                serial, fields = fn.decode_connect(frame.payload)
                if not client.operator:
                    client.serial = serial
                    self._claim(client, serial, fields)
                elif client.serial is None:
                    client.serial = serial
                if client.operator and not client.closed.is_set():
                    self._event("connected_sn", client.serial or "")
            elif not client.operator:
                self._count_drop("not_operator", f"{name} from {client.name()} before its CONNECT was admitted")
            elif frame.command == Command.CLIENT_HEARTBEAT:
                if self._send_to(client, Command.CLIENT_HEARTBEAT, frame.payload):
                    self._count("heartbeats_echoed")
            elif frame.command == Command.SEND_VERSION:
                client.version = frame.payload.decode("utf-8", errors="replace")[:200]
                self._event("version", client.version)
            elif frame.command == Command.TO_CONTROLLER_FUNCTION:
                self._function(client, fn.decode_function(frame.payload))
            elif frame.command == Command.CUSTOM_TO_PC:
                self._event("custom", f"{len(frame.payload)} bytes")
            else:
                self._count_drop(f"unexpected_{name.lower()}", f"host-bound {name} from {client.name()}")
        except (fn.PayloadError, TrackingError, ProtocolError) as exc:
            self._count_drop(exc.reason, str(exc))
        except UnicodeDecodeError:
            self._count_drop("not_utf8", f"{name} payload is not UTF-8")
        except RecursionError:
            self._count_drop("too_deep", f"{name} payload nests too deep")
        except Exception as exc:  # last resort: never let one frame stop the bridge
            log.debug("bridge failed to handle a %s frame", name, exc_info=True)
            self._count_drop("internal_error", f"{name}: {exc!r}")

    def _function(self, client: _Client, call: fn.FunctionCall) -> None:
        with self._stats_lock:
            self._stats.functions[call.name] = self._stats.functions.get(call.name, 0) + 1
        if call.name == fn.TRACKING:
            self._tracking(client, call.value)
        elif call.name == fn.START_CAMERA:
            self.camera_requested = True
            self._event("camera_start", str(call.value)[:200])
        elif call.name == fn.STOP_CAMERA:
            self.camera_requested = False
            self._event("camera_stop", str(call.value)[:200])
        else:
            handler = self._functions.get(call.name)
            self._event("function", call.name[:100])
            if handler is not None:
                try:
                    handler(call.value)
                except Exception as exc:  # noqa: BLE001 - a handler bug must not kill the bridge
                    self._count_drop("callback_error", f"{call.name} handler: {exc!r}")

    def _tracking(self, client: _Client, value: Any) -> None:
        tracking = parse_tracking(fn.decode_value_object(value))
        with self._track_lock:
            if self._client is not client:
                return  # a replaced operator's last frame
            self.validator.check(tracking)
            recv_ns = time.monotonic_ns()
            self.clock.observe(tracking.timestamp_ns, recv_ns)
        with self._stats_lock:
            self._stats.tracking_ok += 1
            for kind in tracking.inactive:
                self._stats.absent[kind] = self._stats.absent.get(kind, 0) + 1
        if self._on_tracking is not None:
            try:
                self._on_tracking(tracking, recv_ns)
            except Exception as exc:  # noqa: BLE001 - a consumer bug must not kill the bridge
                self._count_drop("callback_error", f"tracking callback: {exc!r}")


def _close(sock: socket.socket) -> None:
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    try:
        sock.close()
    except OSError:
        pass
