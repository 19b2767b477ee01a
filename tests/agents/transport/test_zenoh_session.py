"""Real zenoh sessions on loopback (multicast off, explicit free ports)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator

import pytest
import zenoh

from agents.protocol.keys import MissionKeys
from agents.protocol.messages import (
    HistoryReply,
    HistoryRequest,
    Measurement,
    ProtocolError,
    State,
)
from agents.transport.zenoh_session import (
    LivelinessWatcher,
    QueueSubscriber,
    SessionConfig,
    declare_alive,
    free_port,
    loopback,
    open_session,
    publisher,
    request,
    serve,
    subscribe,
)

KEYS = MissionKeys("t1")


def _state(seq: int, vid: str = "uav0") -> State:
    return State(vehicle=vid, seq=seq, t_s=float(seq), kind="quadrotor",
                 pos_enu_m=(1.0, 2.0, 3.0), vel_enu_m_s=(0.0, 0.0, 0.0))  # fmt: skip


def _wait(cond: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


@pytest.fixture
def opened() -> Iterator[Callable[[SessionConfig], zenoh.Session]]:
    sessions: list[zenoh.Session] = []

    def _open(cfg: SessionConfig) -> zenoh.Session:
        s = open_session(cfg)
        sessions.append(s)
        return s

    yield _open
    for s in sessions:
        if not s.is_closed():
            s.close()


def _peer(listen_port: int, *connect_ports: int) -> SessionConfig:
    return SessionConfig(mode="peer", listen=(loopback(listen_port),),
                         connect=tuple(loopback(p) for p in connect_ports))  # fmt: skip


def test_config_always_disables_multicast_and_uses_explicit_endpoints() -> None:
    cfg = _peer(7001, 7002).to_zenoh()

    def get(c: zenoh.Config, key: str) -> object:
        return json.loads(c.get_json(key))

    assert get(cfg, "scouting/multicast/enabled") is False
    assert get(cfg, "listen/endpoints") == ["tcp/127.0.0.1:7001"]
    assert get(cfg, "connect/endpoints") == ["tcp/127.0.0.1:7002"]
    assert get(cfg, "scouting/gossip/enabled") is True
    # no listen endpoints given -> none, never the all-interfaces default
    assert get(SessionConfig(mode="peer").to_zenoh(), "listen/endpoints") == []
    router = SessionConfig(mode="router", listen=(loopback(7447),)).to_zenoh()
    assert get(router, "scouting/multicast/enabled") is False


@pytest.mark.parametrize("kwargs", [
    {"listen": ("tcp/0.0.0.0:7447",)},
    {"listen": ("tcp/[::]:7447",)},
    {"connect": ("127.0.0.1:7447",)},
    {"mode": "client"},
    {"mode": "client", "connect": ("tcp/127.0.0.1:1",), "listen": ("tcp/127.0.0.1:2",)},
    {"mode": "broker"},
])  # fmt: skip
def test_bad_configs_are_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        SessionConfig(**kwargs)  # type: ignore[arg-type]


Opener = Callable[[SessionConfig], zenoh.Session]


def test_pub_sub_round_trip_between_two_peers(opened: Opener) -> None:
    pa, pb = free_port(), free_port()
    a = opened(_peer(pa))
    b = opened(_peer(pb, pa))
    got: list[tuple[str, State]] = []
    sub = subscribe(b, KEYS.wildcard("state"), State, lambda k, msg: got.append((k, msg)))
    q = QueueSubscriber(b, KEYS.wildcard("state"), State)
    pub = publisher(a, KEYS, "state", "uav0")
    # publish until the route is up, then check content and order
    assert _wait(lambda: (pub.put(_state(0)), bool(got))[1])
    for i in range(1, 6):
        pub.put(_state(i))
    assert _wait(lambda: len({m.seq for _, m in got}) == 6)
    key, msg = got[-1]
    assert key == KEYS.state("uav0") and msg == _state(5)
    assert KEYS.vehicle_of(key) == "uav0"
    seqs = [m.seq for _, m in got]
    assert seqs == sorted(seqs)
    # the queue subscriber saw the same stream
    items = q.drain()
    assert {m.seq for _, m in items} == set(range(6))
    # garbage on the same key is dropped and counted, never delivered
    n = len(got)
    a.put(KEYS.state("uav0"), b"garbage")
    assert _wait(lambda: sub.dropped == 1)
    assert len(got) == n
    # a typed message of the wrong class on the key is dropped too
    a.put(KEYS.state("uav0"), b'{"type":"command","v":1,"id":"x","seq":0,"action":"stop"}')
    assert _wait(lambda: sub.dropped == 2)
    assert q.get(timeout_s=0.05) is None


def test_liveliness_delete_seen_when_a_session_closes(
    opened: Callable[[SessionConfig], zenoh.Session],
) -> None:
    pa, pb = free_port(), free_port()
    watcher_session = opened(_peer(pa))
    agent = opened(_peer(pb, pa))
    changes: list[tuple[str, bool]] = []
    watcher = LivelinessWatcher(watcher_session, KEYS.all_alive(),
                                on_change=lambda k, up: changes.append((k, up)))  # fmt: skip
    token = declare_alive(agent, KEYS.alive("uav0"))  # dropping the token undeclares it
    assert watcher.wait_for(lambda alive: KEYS.alive("uav0") in alive, timeout_s=10)
    # a late watcher sees the token through history
    late = LivelinessWatcher(agent, KEYS.all_alive())
    assert late.wait_for(lambda alive: KEYS.alive("uav0") in alive, timeout_s=10)
    agent.close()
    del token
    assert watcher.wait_for(lambda alive: KEYS.alive("uav0") not in alive, timeout_s=10)
    assert changes == [(KEYS.alive("uav0"), True), (KEYS.alive("uav0"), False)]


def test_peers_keep_talking_after_the_router_dies(
    opened: Callable[[SessionConfig], zenoh.Session],
) -> None:
    pr, p1, p2 = free_port(), free_port(), free_port()
    router = opened(SessionConfig(mode="router", listen=(loopback(pr),)))
    a = opened(_peer(p1, pr))  # both peers only know the router ...
    b = opened(_peer(p2, pr))
    got: list[int] = []
    subscribe(b, KEYS.wildcard("state"), State, lambda k, m: got.append(m.seq))
    pub = publisher(a, KEYS, "state", "uav0")
    assert _wait(lambda: (pub.put(_state(0)), bool(got))[1])
    # ... and gossip gave them a direct link
    assert _wait(lambda: b.zid() in a.info.peers_zid())
    router.close()
    before = len(got)
    assert _wait(lambda: (pub.put(_state(100 + len(got))), len(got) > before + 3)[1])
    assert max(got) >= 100


def test_client_fails_at_once_when_its_router_is_down() -> None:
    cfg = SessionConfig(mode="client", connect=(loopback(free_port()),), open_timeout_s=0.5)
    with pytest.raises(ConnectionError, match="client"):
        open_session(cfg)


def test_typed_query_reply_and_error_reply(opened: Opener) -> None:
    pa, pb = free_port(), free_port()
    a = opened(_peer(pa))
    b = opened(_peer(pb, pa))
    meas = [Measurement(id=f"uav0:{i}", vehicle="uav0", seq=i, t_s=float(i), pos_enu_m=(0, 0, 0),
                        value_kg_m3=1e-4, sigma_kg_m3=1e-6) for i in range(5)]  # fmt: skip

    def handler(req: HistoryRequest) -> HistoryReply:
        have = req.have.get("uav0", -1)
        return HistoryReply(responder="uav0", measurements=[x for x in meas if x.seq > have])

    serve(a, KEYS.history("uav0"), HistoryRequest, handler)
    key = KEYS.history("uav0")
    reply = None
    deadline = time.monotonic() + 10
    while reply is None and time.monotonic() < deadline:
        try:
            reply = request(b, key, HistoryRequest(requester="uav1", have={"uav0": 2}),
                            HistoryReply, timeout_s=1.0)  # fmt: skip
        except TimeoutError:
            time.sleep(0.05)
    assert reply is not None
    assert [x.id for x in reply.measurements] == ["uav0:3", "uav0:4"]
    # a request of the wrong type gets an error reply naming the problem
    with pytest.raises(ProtocolError, match="HistoryRequest"):
        request(b, key, _state(0), HistoryReply, timeout_s=2.0)
    with pytest.raises(TimeoutError):
        request(b, KEYS.history("nobody"), HistoryRequest(requester="x"), HistoryReply,
                timeout_s=0.3)  # fmt: skip
