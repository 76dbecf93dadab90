"""A replay over the loopback bridge survives its link failing: the stand-in headset reconnects and plays on."""

import socket
import time

from teleopit_teleop.sources import ReplaySource


def _wait(cond, timeout_s: float) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


def test_replay_reconnects_after_its_link_fails(short_session):
    src = ReplaySource(short_session, loop=True, transport="tcp")
    events = []
    src.add_event_listener(events.append)
    src.start()
    try:
        assert _wait(lambda: src.channel.published >= 10, 30.0)
        first = src.client
        first._sock.shutdown(socket.SHUT_RDWR)  # the link fails under the stand-in: its next send raises
        assert _wait(lambda: src.link_errors == 1 and src.client is not first, 30.0)
        n = src.channel.published
        assert _wait(lambda: src.channel.published >= n + 10, 30.0)  # frames flow again, over the new link
        kinds = [e.kind for e in events]
        after = kinds[kinds.index("replay_link_error") :]  # the new link: the old one seen closed, or replaced
        assert "connected" in after or "reconnected" in after
        assert src.stats()["link_errors"] == 1 and not src.finished.is_set()
    finally:
        src.stop()
    assert src.finished.is_set()
