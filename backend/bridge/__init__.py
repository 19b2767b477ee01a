"""The backend's Zenoh bridge: ingest, checkpoint sets, commands, live fan-out, back-fill.

* :mod:`backend.bridge.bridge` -- :class:`ZenohBridge`, the service's one Zenoh session;
* :mod:`backend.bridge.writer` -- :class:`IngestWriter`, the batching writer thread;
* :mod:`backend.bridge.hub` -- :class:`StreamHub`, live fan-out to WebSocket clients;
* :mod:`backend.bridge.rows` -- messages as database rows.
"""

from backend.bridge.bridge import BridgeConfig, MissionLink, ZenohBridge, zenoh_mission_id
from backend.bridge.hub import StreamHub
from backend.bridge.writer import IngestStats, IngestWriter

__all__ = [
    "BridgeConfig",
    "IngestStats",
    "IngestWriter",
    "MissionLink",
    "StreamHub",
    "ZenohBridge",
    "zenoh_mission_id",
]
