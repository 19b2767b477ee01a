"""``skyplume agent`` start-up: the mission document over Zenoh, clear errors."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from agents.agent.mission import fetch_mission, serve_mission
from agents.protocol.keys import MissionKeys
from agents.protocol.scenario import parse_scenario
from agents.transport.zenoh_session import SessionConfig, free_port, loopback, open_session
from skyplume.cli import main

SCENARIO = Path(__file__).parents[3] / "scenarios" / "table41_both.json"


@pytest.fixture
def router() -> Iterator[tuple[zenoh.Session, str]]:
    ep = loopback(free_port())
    s = open_session(SessionConfig(mode="router", listen=(ep,)))
    yield s, ep
    s.close()


def test_agent_fetches_the_mission_document_by_id(router: tuple[zenoh.Session, str]) -> None:
    server, ep = router
    sc = parse_scenario(SCENARIO.read_text())
    keys = MissionKeys("m42")
    q = serve_mission(server, keys, sc)
    peer = open_session(SessionConfig(mode="peer", listen=(loopback(free_port()),),
                                      connect=(ep,)))
    try:
        got = fetch_mission(peer, keys, timeout_s=10.0)
        assert got == sc
        with pytest.raises(TimeoutError, match="other"):
            fetch_mission(peer, MissionKeys("other"), timeout_s=0.5)
    finally:
        q.undeclare()
        peer.close()


def test_agent_without_a_mission_server_fails_with_a_message(
        capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["agent", "--mission", "nobody", "--vehicle", "uav0", "--zenoh",
               loopback(free_port()), "--mission-timeout", "0.5"])
    assert rc == 2
    assert "mission 'nobody'" in capsys.readouterr().err


def test_agent_rejects_a_vehicle_that_is_not_in_the_mission(
        router: tuple[zenoh.Session, str], capsys: pytest.CaptureFixture[str]) -> None:
    server, ep = router
    q = serve_mission(server, MissionKeys("m43"), parse_scenario(SCENARIO.read_text()))
    try:
        rc = main(["agent", "--mission", "m43", "--vehicle", "uav9", "--zenoh", ep])
    finally:
        q.undeclare()
    assert rc == 2
    assert "uav9" in capsys.readouterr().err
    assert main(["agent", "--mission", "a/b", "--vehicle", "uav0"]) == 2
