"""Fan-out of live mission data to WebSocket clients (one asyncio loop, any publishing thread).

The bridge calls :meth:`StreamHub.publish` on Zenoh threads and on its writer
thread; the hub hands each message to the event loop with
``loop.call_soon_threadsafe`` and puts it on every subscriber's bounded queue.
A client too slow to keep up loses the oldest messages (counted in
``Subscription.dropped``), never the service or the other clients: the
WebSocket is a live view, the database is the record.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

log = logging.getLogger(__name__)

#: Messages queued per WebSocket client before the oldest are dropped.
CLIENT_QUEUE_MAX = 2000


@dataclass(eq=False)
class Subscription:
    """One client's view of one mission's stream.

    Attributes:
        mission_id: the mission.
        queue: JSON texts to send, oldest first.
        dropped: messages dropped because the client was too slow.
    """

    mission_id: int
    queue: asyncio.Queue[str] = field(default_factory=lambda: asyncio.Queue(CLIENT_QUEUE_MAX))
    dropped: int = 0

    def offer(self, text: str) -> None:
        while True:
            try:
                self.queue.put_nowait(text)
                return
            except asyncio.QueueFull:
                try:
                    self.queue.get_nowait()
                    self.dropped += 1
                except asyncio.QueueEmpty:  # pragma: no cover - single consumer
                    pass


def _finite(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


class StreamHub:
    """Per-mission publish/subscribe between the bridge (threads) and WebSocket handlers."""

    def __init__(self) -> None:
        self._loop: asyncio.AbstractEventLoop | None = None
        self._lock = threading.Lock()
        self._subs: dict[int, set[Subscription]] = {}

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        """Use ``loop`` (the server's) for delivery; call from the app's lifespan."""
        self._loop = loop

    def has_subscribers(self, mission_id: int) -> bool:
        """Cheap check so publishers skip serialization when nobody listens."""
        return bool(self._subs.get(mission_id))

    def subscribe(self, mission_id: int) -> Subscription:
        """A new subscription (call on the event loop)."""
        sub = Subscription(mission_id)
        with self._lock:
            self._subs.setdefault(mission_id, set()).add(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        with self._lock:
            subs = self._subs.get(sub.mission_id)
            if subs is not None:
                subs.discard(sub)
                if not subs:
                    del self._subs[sub.mission_id]

    def publish(self, mission_id: int, stream: str, data: Mapping[str, Any]) -> None:
        """Send ``{"stream", "mission_id", "data"}`` to the mission's clients (any thread)."""
        loop = self._loop
        if loop is None or not self.has_subscribers(mission_id) or loop.is_closed():
            return
        doc = {"stream": stream, "mission_id": mission_id, "data": data}
        try:
            text = json.dumps(doc, separators=(",", ":"), allow_nan=False, default=str)
        except ValueError:  # a non-finite float (e.g. an unbounded covariance): null
            text = json.dumps(_finite(doc), separators=(",", ":"), default=str)
        with contextlib.suppress(RuntimeError):  # loop closed meanwhile (shutdown)
            loop.call_soon_threadsafe(self._deliver, mission_id, text)

    def _deliver(self, mission_id: int, text: str) -> None:
        with self._lock:
            subs = list(self._subs.get(mission_id, ()))
        for sub in subs:
            sub.offer(text)
