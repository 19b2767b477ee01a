"""Pydantic models of the REST API (Create / Update / Public split).

The mission body itself is the scenario document,
:class:`agents.protocol.scenario.Scenario`, reused as is.
"""
