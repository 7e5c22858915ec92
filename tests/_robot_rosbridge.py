"""A server speaking the rosbridge v2 protocol on 127.0.0.1, for the ROS4HRI adapter's tests.

rosbridge's protocol (RobotWebTools' rosbridge_suite, ``ROSBRIDGE_PROTOCOL.md``) is JSON over a
WebSocket: a client sends ``{"op": "subscribe", "id": ..., "topic": ..., "type": ...}`` (and
``unsubscribe``), the bridge sends every message published on a subscribed topic as
``{"op": "publish", "topic": ..., "msg": {...}}``. This server is that bridge without ROS: a test
publishes messages in the real message layouts (``hri_msgs/IdsList``, ``tf2_msgs/TFMessage``,
``std_msgs/Bool`` ...) with :meth:`RosbridgeServer.publish`, and reads back what clients asked for.
"""

from __future__ import annotations

import json
import threading
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.server import ServerConnection, serve


class RosbridgeServer:
    """A rosbridge on 127.0.0.1 (a free port); :attr:`url` is where to connect."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.received: list[dict] = []  # every op a client sent, in order
        self.subscriptions: dict[str, set[ServerConnection]] = {}
        self.connections: set[ServerConnection] = set()
        self._server = serve(self._handle, "127.0.0.1", 0)
        self.port = self._server.socket.getsockname()[1]
        self.url = f"ws://127.0.0.1:{self.port}"
        self._thread = threading.Thread(target=self._server.serve_forever, name="rosbridge", daemon=True)
        self._thread.start()

    def _handle(self, connection: ServerConnection) -> None:
        with self.lock:
            self.connections.add(connection)
        try:
            for text in connection:
                message = json.loads(text)
                with self.lock:
                    self.received.append(message)
                    topic = message.get("topic")
                    if message.get("op") == "subscribe":
                        self.subscriptions.setdefault(topic, set()).add(connection)
                    elif message.get("op") == "unsubscribe":
                        self.subscriptions.get(topic, set()).discard(connection)
        except ConnectionClosed:
            pass
        finally:
            with self.lock:
                self.connections.discard(connection)
                for clients in self.subscriptions.values():
                    clients.discard(connection)

    def subscribed(self, topics, timeout_s: float = 5.0) -> None:
        """Wait until every topic of ``topics`` has a subscriber."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self.lock:
                missing = [t for t in topics if not self.subscriptions.get(t)]
            if not missing:
                return
            if time.monotonic() > deadline:
                raise AssertionError(f"no subscriber for {missing}")
            time.sleep(0.005)

    def publish(self, topic: str, msg: dict) -> int:
        """Send a message to the topic's subscribers, as the bridge relays a ROS publication; how many got it."""
        text = json.dumps({"op": "publish", "topic": topic, "msg": msg})
        with self.lock:
            clients = list(self.subscriptions.get(topic, ()))
        for connection in clients:
            connection.send(text)
        return len(clients)

    def ops(self, op: str) -> list[str]:
        """The topics of every ``op`` (``subscribe``, ``unsubscribe``) clients sent, in order."""
        with self.lock:
            return [m.get("topic") for m in self.received if m.get("op") == op]

    def close(self) -> None:
        """Stop listening and close every connection (a client sees the bridge die)."""
        self._server.shutdown()
        with self.lock:
            connections = list(self.connections)
        for connection in connections:
            connection.close()
        self._thread.join(5.0)
