"""Re-export of the agent -> orchestrator messages (moved to :mod:`agents.protocol.messages`).

:class:`AgentEvent` (key ``vehicle/<vid>/events``) and :class:`AgentReport`
(key ``vehicle/<vid>/report``) are defined with every other payload in
:mod:`agents.protocol.messages` (schema version 2); import them from there.
This module keeps old imports working.
"""

from __future__ import annotations

from agents.protocol.messages import AgentEvent, AgentReport

__all__ = ["AgentEvent", "AgentReport"]
