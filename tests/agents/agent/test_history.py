"""The agent's bounded history: ring buffers per stream, range pages, snapshots by tick."""

from __future__ import annotations

import pytest

from agents.agent.history import DEFAULT_CAPACITY, KINDS, AgentHistory
from agents.protocol.messages import (
    AgentEvent,
    HistoryRequest,
    Measurement,
    State,
    decode,
    encode,
    measurement_id,
)
from agents.protocol.messages import HistoryReply as Reply


def state(seq: int) -> State:
    return State(vehicle="uav0", seq=seq, t_s=float(seq), kind="quadrotor",
                 pos_enu_m=(0.0, 0.0, 10.0), vel_enu_m_s=(0.0, 0.0, 0.0))


def meas(vid: str, seq: int) -> Measurement:
    return Measurement(id=measurement_id(vid, seq), vehicle=vid, seq=seq, t_s=2.0 * seq,
                       pos_enu_m=(0.0, 0.0, 10.0), value_kg_m3=1e-3, sigma_kg_m3=1e-5)


def test_every_backfilled_stream_has_a_documented_capacity() -> None:
    assert set(KINDS) == set(DEFAULT_CAPACITY) == {
        "measurement", "state", "estimate", "waypoints", "penalties", "events"}
    h = AgentHistory({"state": 7})
    assert h.capacity("state") == 7 and h.capacity("events") == DEFAULT_CAPACITY["events"]
    with pytest.raises(ValueError, match="unknown kind 'plan'"):
        AgentHistory({"plan": 3})
    with pytest.raises(ValueError, match=">= 1"):
        AgentHistory({"state": 0})


def test_the_ring_keeps_the_newest_and_says_what_is_gone() -> None:
    h = AgentHistory({"state": 5})
    for s in range(12):
        assert h.record("state", state(s), tick=s)
    assert not h.record("state", state(11))  # a re-publication is not kept twice
    page = h.page("state", 0)
    assert [m.seq for m in page.items] == [7, 8, 9, 10, 11]
    assert page.oldest_seq == 7 and page.next_seq is None
    assert h.newest("state") == 11 and len(h) == 5


def test_pages_cover_a_range_exactly_once() -> None:
    h = AgentHistory()
    for s in range(23):
        h.record("state", state(s), tick=s)
    got: list[int] = []
    seq: int | None = 3
    pages = 0
    while seq is not None:
        page = h.page("state", seq, 20, limit=5)
        got += [m.seq for m in page.items]
        seq = page.next_seq
        pages += 1
    assert got == list(range(3, 21)) and pages == 4
    # as_of_tick: only what was published by the end of that tick (lockstep determinism)
    assert [m.seq for m in h.page("state", 0, as_of_tick=4).items] == [0, 1, 2, 3, 4]


def test_answer_serves_range_mode_from_the_history_and_team_mode_from_the_store() -> None:
    h = AgentHistory()
    for s in range(4):
        h.record("events", AgentEvent(vehicle="uav0", seq=s, t_s=s, kind="design"), tick=s)
        h.record("measurement", meas("uav0", s), tick=s)
    store = [meas("uav0", s) for s in range(4)] + [meas("uav1", 0)]

    def team(have: dict[str, int], _tick: int | None) -> list[Measurement]:
        return [m for m in store if m.seq > have.get(m.vehicle, -1)]

    rep = h.answer(HistoryRequest(requester="backend", kind="events", seq_from=2),
                   responder="uav0", team=team)
    rep = decode(encode(rep), Reply)  # over the wire and back
    assert rep.kind == "events" and [e.seq for e in rep.items] == [2, 3]
    assert all(isinstance(e, AgentEvent) for e in rep.items) and rep.oldest_seq == 0
    rep = h.answer(HistoryRequest(requester="uav1", have={"uav0": 1}), responder="uav0",
                   team=team)
    assert [m.id for m in rep.measurements] == ["uav0:2", "uav0:3", "uav1:0"]
    assert rep.items == []
