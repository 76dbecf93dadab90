"""meshcat's ZMQ + web server, bound to 127.0.0.1 only, run inside the viewer's own process.

``meshcat.Visualizer()`` starts ``meshcat.servers.zmqserver`` as a separate process in a new
session (it survives a killed parent) and its web server listens on *all* interfaces (tornado's
``listen(port)`` without an address). :class:`LocalMeshcatServer` uses meshcat's own
:class:`~meshcat.servers.zmqserver.ZMQWebSocketBridge` (the same scene tree, the same page and
websocket protocol) with both sockets on 127.0.0.1, in the calling thread's tornado loop, so the
server lives and dies with the viewer process. Ports are meshcat's: the first free from 6000 (ZMQ)
and 7000 (web), found by binding; :meth:`close` closes both.

Clients: a browser at :attr:`web_url`; any ``meshcat.Visualizer(zmq_url=server.zmq_url)`` (the tests
hide the robot that way); and the viewer itself, which applies commands in process with
:meth:`send` (no ZMQ round trip per transform).
"""

from __future__ import annotations

import asyncio

import meshcat.servers.zmqserver as zs
import umsgpack
from meshcat.servers.zmqserver import ZMQWebSocketBridge, find_node
from tornado.websocket import WebSocketClosedError

HOST = "127.0.0.1"


class _Bridge(ZMQWebSocketBridge):
    """meshcat's bridge with its web server listening on :data:`HOST` only (the ZMQ socket already is)."""

    def make_app(self):
        app = super().make_app()
        listen = app.listen
        self.http_servers = []

        def listen_local(port, **kwargs):
            server = listen(port, address=self.host, **kwargs)
            self.http_servers.append(server)
            return server

        app.listen = listen_local
        return app


class LocalMeshcatServer:
    """The bridge on a new asyncio/tornado loop owned by the calling thread.

    Args:
        zmq_port, web_port: Where the free-port search starts (meshcat's defaults 6000 / 7000).
    """

    def __init__(self, zmq_port: int | None = None, web_port: int | None = None) -> None:
        self._loop = asyncio.new_event_loop()
        asyncio.set_event_loop(self._loop)
        saved = zs.DEFAULT_ZMQ_PORT, zs.DEFAULT_FILESERVER_PORT
        zs.DEFAULT_ZMQ_PORT, zs.DEFAULT_FILESERVER_PORT = zmq_port or saved[0], web_port or saved[1]
        try:
            self.bridge = _Bridge(host=HOST)
        finally:
            zs.DEFAULT_ZMQ_PORT, zs.DEFAULT_FILESERVER_PORT = saved
        self.ioloop = self.bridge.ioloop
        self.zmq_url: str = self.bridge.zmq_url
        self.web_url: str = self.bridge.web_url
        self.zmq_port = int(self.zmq_url.rsplit(":", 1)[1])
        self.web_port = int(self.bridge.fileserver_port)
        self.sent = 0
        self.closed = False

    @property
    def clients(self) -> int:
        """Connected browsers."""
        return len(self.bridge.websocket_pool)

    def backlogged(self) -> bool:
        """A browser has not drained what was written to it (its socket buffer is full)."""
        for ws in self.bridge.websocket_pool:
            conn = ws.ws_connection
            stream = getattr(conn, "stream", None)
            if stream is not None and stream.writing():
                return True
        return False

    def send(self, command: dict) -> None:
        """Apply one meshcat command (``SetObject(...).lower()`` and friends) to the tree and the browsers.

        The same bookkeeping as the bridge's ZMQ handler, without the round trip; call on the loop's thread.
        """
        kind = command["type"]
        path = [p for p in command["path"].split("/") if p]
        data = umsgpack.packb(command)
        node = find_node(self.bridge.tree, path)
        if kind == "set_object" and node.object == data:
            return
        for ws in list(self.bridge.websocket_pool):
            try:
                ws.write_message(data, binary=True)
            except WebSocketClosedError:  # the browser went away; its handler leaves the pool on close
                pass
        self.sent += 1
        if kind == "set_transform":
            node.transform = data
        elif kind == "set_object":
            node.object = data
            node.properties = []
        elif kind == "set_property":
            node.properties = [p for p in node.properties if umsgpack.unpackb(p).get("property") != command["property"]]
            node.properties.append(data)
        else:
            raise ValueError(f"LocalMeshcatServer.send: command type {kind!r} not supported")

    def run(self) -> None:
        """Serve until :meth:`stop` (blocks)."""
        self.ioloop.start()

    def stop(self) -> None:
        """Make :meth:`run` return (thread-safe)."""
        self.ioloop.add_callback(self.ioloop.stop)

    def close(self) -> None:
        """Close the browsers' connections and both listening sockets (after :meth:`run` returned)."""
        if self.closed:
            return
        self.closed = True
        b = self.bridge
        for ws in list(b.websocket_pool):
            ws.close()
        for server in b.http_servers:
            server.stop()
        b.zmq_stream.close()
        b.zmq_socket.close(linger=0)
        self._loop.run_until_complete(asyncio.sleep(0))
        self.ioloop.close(all_fds=True)
        asyncio.set_event_loop(None)
