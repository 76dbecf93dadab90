"""The headset's uptime clock related to the host's; discovery per interface (loopback only here)."""

from __future__ import annotations

import ipaddress
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from teleopit_teleop.bridge import functions as fn
from teleopit_teleop.bridge.clock import HeadsetClock
from teleopit_teleop.bridge.discovery import (
    BroadcastTarget,
    DiscoveryBroadcaster,
    _parse_ip_addr,
    broadcast_targets,
)
from teleopit_teleop.bridge.protocol import HEAD_TO_HEADSET, Command, parse_frame

MS = 1_000_000


# ----------------------------------------------------------------------------------- clock
def test_offset_is_the_running_minimum_and_latency_the_excess():
    clock = HeadsetClock()
    offset = 1_700_000_000_000 * MS  # host clock minus the headset's uptime, unknown to the estimator
    delays_ms = [9, 4, 12, 3, 30, 3, 5]
    lat = []
    for i, d in enumerate(delays_ms):
        stamp = 5_000 * MS + i * 14 * MS  # 72 Hz uptime stamps
        lat.append(clock.observe(stamp, stamp + offset + d * MS))
    assert clock.offset_ns == offset + 3 * MS
    # each latency is measured against the minimum known at its arrival
    assert [round(x * 1e3) for x in lat] == [0, 0, 8, 0, 27, 0, 2]
    s = clock.summary()
    assert s["latency_ms_max"] == pytest.approx(27.0) and s["latency_ms_p50"] == pytest.approx(0.0)
    assert clock.to_host_ns(6_000 * MS) == 6_000 * MS + offset + 3 * MS


def test_the_minimum_follows_drift_through_its_window():
    clock = HeadsetClock(window_s=10.0, bucket_s=1.0)
    # the headset clock runs 100 ppm slow: a - s grows by 0.1 ms per second
    for k in range(300):
        t_ns = k * 100 * MS  # 10 Hz for 30 s
        clock.observe(t_ns + 1, t_ns + 1 + 5 * MS + k * 10_000)
    # the estimate is the minimum of the last 10 s, not of the whole run
    assert clock.offset_ns == pytest.approx(5 * MS + 200 * 10_000, abs=20_000)


def test_a_restarted_app_resets_the_estimate():
    clock = HeadsetClock()
    clock.observe(100_000 * MS, 200_000 * MS)
    clock.observe(100_014 * MS, 200_014 * MS)
    assert clock.observe(1_000 * MS, 200_030 * MS) == 0.0  # uptime went back: the app restarted
    assert clock.resets == 1 and clock.offset_ns == 199_030 * MS
    assert clock.observe(0, 5) is None  # no stamp


def test_the_bridge_reports_latency_from_the_app_stamps():
    from teleopit_teleop.bridge.client import ClientConfig, HeadsetClient
    from teleopit_teleop.bridge.server import BridgeConfig, BridgeServer
    from teleopit_teleop.bridge.tracking import UnityTracking

    got = []
    srv = BridgeServer(BridgeConfig(port=0), on_tracking=lambda tr, ns: got.append(tr))
    srv.start()
    try:
        c = HeadsetClient(ClientConfig(*srv.address))
        c.connect()
        frames = [(i / 72.0, UnityTracking(0, head_pose7_u=np.array([0, 1.6, 0, 0, 0, 0, 1.0]))) for i in range(10)]
        c.play(frames)  # restamped with the client's uptime, as the app does
        c.close()
        deadline = time.monotonic() + 5
        while len(got) < 10 and time.monotonic() < deadline:
            time.sleep(0.01)
        stamps = [t.timestamp_ns for t in got]
        assert len(stamps) == 10 and stamps == sorted(stamps) and stamps[0] < 60 * 1_000_000_000  # uptime, not Unix
        st = srv.stats()
        assert st.clock_offset_ns is not None and st.latency_ms["latency_ms_p50"] >= 0.0
    finally:
        srv.stop()


# ----------------------------------------------------------------------------------- discovery
IP_OUTPUT = """\
1: lo    inet 127.0.0.1/8 scope host lo\\       valid_lft forever preferred_lft forever
2: eth0    inet 192.168.1.20/24 brd 192.168.1.255 scope global eth0\\       valid_lft forever preferred_lft forever
3: wlan0    inet 10.0.7.3/16 brd 10.0.255.255 scope global dynamic wlan0\\       valid_lft 3000sec
4: tun0    inet 10.8.0.2/32 scope global tun0\\       valid_lft forever preferred_lft forever
5: eth1    inet 169.254.3.4/16 brd 169.254.255.255 scope link eth1\\       valid_lft forever preferred_lft forever
6: veth1@if5    inet 172.17.0.1/16 brd 172.17.255.255 scope global veth1\\       valid_lft forever preferred_lft forever
"""


def test_targets_one_per_interface_subnet_directed_with_its_own_address():
    targets = broadcast_targets(_parse_ip_addr(IP_OUTPUT))
    assert targets == [
        BroadcastTarget("eth0", "192.168.1.20", "192.168.1.255"),
        BroadcastTarget("wlan0", "10.0.7.3", "10.0.255.255"),
        BroadcastTarget("veth1", "172.17.0.1", "172.17.255.255"),
    ]  # not loopback, not a /32 tunnel, not link-local
    assert broadcast_targets(_parse_ip_addr(IP_OUTPUT), include_loopback=True)[0] == BroadcastTarget(
        "lo", "127.0.0.1", "127.255.255.255"
    )


def test_broadcaster_on_loopback_sends_one_datagram_per_target_with_that_address():
    """lo (127.0.0.1/8) as the one target: its datagram goes to 127.255.255.255 and carries 127.0.0.1."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    rx.bind(("127.255.255.255", 0))  # receives what is sent to lo's subnet-directed broadcast address
    rx.settimeout(5.0)
    port = rx.getsockname()[1]
    targets = broadcast_targets([("lo", ipaddress.IPv4Interface("127.0.0.1/8"))], include_loopback=True)
    b = DiscoveryBroadcaster(targets, data_port=63901, broadcast_port=port, period_s=60.0)
    try:
        assert b.send_once() == 1
        data, sender = rx.recvfrom(1024)
    finally:
        b.stop()
        rx.close()
    frame = parse_frame(data)
    assert frame.head == HEAD_TO_HEADSET and frame.command == Command.TCPIP
    assert fn.decode_address(frame.payload) == ("127.0.0.1", 63901)  # the interface's own address
    assert sender[0] == "127.0.0.1"  # sent from that interface's address


def test_no_interface_is_a_clear_error():
    with pytest.raises(ValueError, match="no IPv4 interface"):
        DiscoveryBroadcaster([], 63901)


def test_nothing_broadcasts_by_default():
    from teleopit_teleop.bridge.server import BridgeConfig, BridgeServer

    srv = BridgeServer(BridgeConfig(port=0))
    srv.start()
    try:
        assert not srv.discovery_running
    finally:
        srv.stop()


@pytest.mark.skipif(not shutil.which("unshare") or not shutil.which("ip"), reason="needs unshare and ip")
def test_interfaces_of_a_network_namespace_are_listed_without_sending():
    """In a fresh network namespace, lo given a second (LAN-like) address: enumeration only, nothing is sent."""
    root = str(Path(__file__).resolve().parents[2])
    script = (
        f"import sys; sys.path.insert(0, {root!r}); "
        "from teleopit_teleop.bridge.discovery import broadcast_targets, ipv4_interfaces; "
        "print([(t.interface, t.address, t.broadcast) for t in broadcast_targets(ipv4_interfaces())])"
    )
    cmd = f'ip link set lo up && ip addr add 10.77.5.9/24 dev lo && {sys.executable} -c "{script}"'
    res = subprocess.run(["unshare", "-rn", "sh", "-c", cmd], capture_output=True, text=True, timeout=60, check=False)
    if res.returncode != 0 and any(w in res.stderr for w in ("Operation not", "unshare", "RTNETLINK", "not supported")):
        pytest.skip(f"no user/network namespaces here: {res.stderr.strip()[:120]}")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[('lo', '10.77.5.9', '10.77.5.255')]"  # 127.0.0.1/8 of lo is left out
