"""UDP discovery, only when asked for: per interface, subnet-directed, that interface's address.

What the headset app listens for (``BotRunner64/pico-bridge``,
``Assets/Scripts/PicoBridge/Network/UdpDiscovery.cs``): any datagram on UDP port 29888 that is
one bridge frame with command ``TCPIP`` (0x7E) and the payload ``"<ip>|<port>"``; it connects to
the first address it hears. The PC receiver of the same repository
(``pc_receiver/src/pico_bridge/discovery.py``) sends, every 2 s, one such datagram per IPv4
interface, to that interface's subnet-directed broadcast address (``192.168.1.255`` for
``192.168.1.20/24``), carrying that interface's own address, so a headset on any of the host's
networks hears an address it can reach. This module does the same:

* :func:`ipv4_interfaces` lists the host's IPv4 interfaces (``ip -o -4 addr show up``; Linux
  ``ioctl`` as a fallback);
* :func:`broadcast_targets` keeps those a headset could be on: not loopback (unless asked, for
  tests), not link-local, not /31 or /32 (no broadcast address there);
* :class:`DiscoveryBroadcaster` sends one datagram per target per period from a socket bound to
  that interface's address.

Nothing broadcasts by default: the server starts a broadcaster only with
``BridgeConfig(host=<LAN address>, discovery=True)`` (``--listen 0.0.0.0 --discovery``), never for
``replay:*`` inputs; the tests use loopback targets only (``127.255.255.255``).
"""

from __future__ import annotations

import fcntl
import ipaddress
import logging
import re
import socket
import struct
import subprocess
import threading
import time
from dataclasses import dataclass

from teleopit_teleop.bridge.functions import encode_address
from teleopit_teleop.bridge.protocol import DISCOVERY_PORT, HEAD_TO_HEADSET, Command, pack

log = logging.getLogger(__name__)

_SIOCGIFADDR = 0x8915
_SIOCGIFNETMASK = 0x891B


def discovery_datagram(ip: str, port: int, timestamp_ms: int = 0) -> bytes:
    """The datagram announcing the data port ``port`` on ``ip``."""
    return pack(HEAD_TO_HEADSET, Command.TCPIP, encode_address(ip, port), timestamp_ms)


@dataclass(frozen=True)
class BroadcastTarget:
    """One interface to announce the bridge on.

    Attributes:
        interface: Interface name (``eth0``, ``wlan0``).
        address: The interface's IPv4 address: put in the datagram and bound as its source.
        broadcast: The interface's subnet-directed broadcast address.
    """

    interface: str
    address: str
    broadcast: str


def _parse_ip_addr(output: str) -> list[tuple[str, ipaddress.IPv4Interface]]:
    out = []
    for line in output.splitlines():
        m = re.match(r"\s*\d+:\s+(\S+)\s+inet\s+(\d+\.\d+\.\d+\.\d+/\d+)", line)
        if m:
            out.append((m.group(1).split("@")[0], ipaddress.IPv4Interface(m.group(2))))
    return out


def _ioctl_interfaces() -> list[tuple[str, ipaddress.IPv4Interface]]:
    out = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for _, name in socket.if_nameindex():
            req = struct.pack("256s", name.encode()[:15])
            try:
                addr = socket.inet_ntoa(fcntl.ioctl(sock.fileno(), _SIOCGIFADDR, req)[20:24])
                mask = socket.inet_ntoa(fcntl.ioctl(sock.fileno(), _SIOCGIFNETMASK, req)[20:24])
            except OSError:
                continue  # no IPv4 address
            out.append((name, ipaddress.IPv4Interface(f"{addr}/{mask}")))
    return out


def ipv4_interfaces() -> list[tuple[str, ipaddress.IPv4Interface]]:
    """``(name, address/prefix)`` of every IPv4 address of the interfaces that are up (no packet is sent)."""
    try:
        res = subprocess.run(["ip", "-o", "-4", "addr", "show", "up"], capture_output=True, text=True, timeout=2, check=False)
        if res.returncode == 0:
            return _parse_ip_addr(res.stdout)
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        return _ioctl_interfaces()
    except (ImportError, OSError):
        return []


def broadcast_targets(
    interfaces: list[tuple[str, ipaddress.IPv4Interface]], include_loopback: bool = False
) -> list[BroadcastTarget]:
    """The interfaces a headset could be on, with their subnet-directed broadcast addresses."""
    targets: list[BroadcastTarget] = []
    for name, iface in interfaces:
        ip = iface.ip
        if ip.is_loopback and not include_loopback:
            continue
        if ip.is_link_local or ip.is_multicast or ip.is_unspecified or iface.network.prefixlen >= 31:
            continue
        target = BroadcastTarget(name, str(ip), str(iface.network.broadcast_address))
        if target not in targets:
            targets.append(target)
    return targets


class DiscoveryBroadcaster:
    """Announce the bridge on each target every ``period_s`` from a background thread.

    Args:
        targets: Where to announce (see :func:`broadcast_targets`).
        data_port: TCP data port advertised.
        broadcast_port: UDP destination port (29888).
        period_s: Seconds between rounds (2.0, as the app's PC receiver).
    """

    def __init__(self, targets: list[BroadcastTarget], data_port: int, broadcast_port: int = DISCOVERY_PORT,
                 period_s: float = 2.0) -> None:  # fmt: skip
        if not targets:
            raise ValueError(
                "discovery: no IPv4 interface with a broadcast address is up; connect the headset's network "
                "or enter the host's address in the headset app"
            )
        self.targets = list(targets)
        self._data_port = data_port
        self._port = broadcast_port
        self._period_s = period_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._socks: list[socket.socket] = []
        self.sent = 0
        self.errors = 0

    @classmethod
    def for_bridge(cls, data_port: int, broadcast_port: int = DISCOVERY_PORT, period_s: float = 2.0,
                   advertise_ip: str | None = None) -> DiscoveryBroadcaster:  # fmt: skip
        """Targets from this host's interfaces (only the one holding ``advertise_ip`` if given)."""
        targets = broadcast_targets(ipv4_interfaces())
        if advertise_ip is not None:
            targets = [t for t in targets if t.address == advertise_ip]
            if not targets:
                raise ValueError(f"discovery: advertise_ip {advertise_ip!r} is not the address of an interface that is up")
        return cls(targets, data_port, broadcast_port, period_s)

    def _open(self) -> None:
        for t in self.targets:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
            try:
                sock.bind((t.address, 0))  # leave by that interface, with its address as the source
            except OSError as exc:
                log.warning("discovery: cannot bind %s (%s): %s", t.address, t.interface, exc)
            self._socks.append(sock)

    def send_once(self) -> int:
        """One round: one datagram per target; returns how many were sent."""
        if not self._socks:
            self._open()
        sent = 0
        stamp = int(time.time() * 1000)
        for t, sock in zip(self.targets, self._socks):
            try:
                sock.sendto(discovery_datagram(t.address, self._data_port, stamp), (t.broadcast, self._port))
                sent += 1
            except OSError as exc:
                self.errors += 1
                log.debug("discovery: send to %s failed: %s", t.broadcast, exc)
        self.sent += sent
        return sent

    def start(self) -> None:
        """Start broadcasting (logs the targets once)."""
        log.info("discovery: announcing port %d on %s", self._data_port,
                 ", ".join(f"{t.interface} {t.address} -> {t.broadcast}:{self._port}" for t in self.targets))  # fmt: skip
        self._thread = threading.Thread(target=self._run, name="xr-discovery", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop broadcasting, join the thread and close the sockets."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for sock in self._socks:
            sock.close()
        self._socks.clear()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.send_once()
            self._stop.wait(self._period_s)
