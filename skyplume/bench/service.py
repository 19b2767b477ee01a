"""Bench sections ``ingest`` and ``rest`` (DESIGN.md 2.5): the mission service under load.

``ingest`` -- sustained ingest of ``State`` messages from N Zenoh publishers
into SQLite and into PostgreSQL through the real bridge
(:class:`backend.bridge.ZenohBridge`: router session, typed subscriber,
:class:`~backend.bridge.IngestWriter` batches with ON CONFLICT dedup). The
publishers are separate processes (client sessions of the bridge's router),
each owning some vehicles and publishing their states back to back with
congestion control BLOCK, so the rate measured is the bridge's capacity, not
the publishers' drop policy. Rate = rows stored / (first publish -> last row
committed); ``lost`` = sent - stored (target 0). Target >= 10,000 msg/s.
PostgreSQL is the local server of ``SKYPLUME_BENCH_POSTGRES`` (default
``postgresql://postgres@127.0.0.1:5432``; a scratch database is created and
dropped); unreachable -> ``postgres_msgs_per_s: null`` with the reason.

``rest`` -- latency of mission and telemetry queries (``GET /api/missions/{id}``
and a 100-row telemetry page of one vehicle, alternating) from 50 concurrent
clients on loopback against ``skyplume serve`` (SQLite, 20 vehicles x 500
states stored, a subprocess). Each client waits ``think_ms`` between its
requests (an operator console polling at 2 Hz); ``p50_ms`` / ``p99_ms`` are
over every request after a warm-up. ``closed_loop`` repeats it with no think
time (capacity; latency there is queueing: 50 requests in flight). Target p99
< 50 ms.

``--quick``: about 15 s for both sections.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import multiprocessing as mp
import os
import secrets
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[2]
PG_SERVER = os.environ.get("SKYPLUME_BENCH_POSTGRES", "postgresql://postgres@127.0.0.1:5432")


def _scenario(n_vehicles: int) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads((REPO / "scenarios" / "table41_both.json").read_text())
    doc["name"] = f"bench-{n_vehicles}"
    doc["vehicles"] = [{"id": f"uav{i}", "kind": "quadrotor",
                        "start": [-400 + 40 * (i % 20), -400 + 40 * (i // 20), 10],
                        "v_max": 8, "u_max": 3} for i in range(n_vehicles)]
    return doc


# ------------------------------------------------------------------ ingest
def _publisher(endpoint: str, mission: str, vids: list[str], n_each: int,
               ready: Any, go: Any, out: Any, done: Any) -> None:
    """Child process: publish ``n_each`` states per vehicle, interleaved, as fast as allowed.

    The session stays open until the parent says ``done``: closing it would drop
    what is still queued in its transmit buffers.
    """
    import zenoh

    from agents.protocol.keys import MissionKeys
    from agents.protocol.messages import State, encode
    from agents.transport.zenoh_session import SessionConfig, declare_alive, open_session

    keys = MissionKeys(mission)
    session = open_session(SessionConfig(mode="client", connect=(endpoint,)))
    pubs = [session.declare_publisher(keys.state(v), congestion_control=
                                      zenoh.CongestionControl.BLOCK) for v in vids]
    tokens = [declare_alive(session, keys.alive(v)) for v in vids]
    ready.put(len(tokens))
    go.wait()
    t0 = time.perf_counter()
    sent = 0
    for seq in range(n_each):
        for v, pub in zip(vids, pubs):
            pub.put(encode(State(vehicle=v, seq=seq, t_s=0.1 * seq, kind="quadrotor",
                                 pos_enu_m=(1.0, 2.0, 10.0), vel_enu_m_s=(0.5, 0.0, 0.0))))
            sent += 1
    out.put((sent, t0, time.perf_counter()))
    done.wait(300)
    session.close()


def _pg_database() -> tuple[str | None, Callable[[], None], str | None]:
    """A scratch PostgreSQL database URL and its drop function, or (None, noop, why)."""
    import psycopg
    from sqlalchemy.engine import make_url

    url = make_url(PG_SERVER)
    kw: dict[str, Any] = {"host": url.host, "port": url.port or 5432,
                          "user": url.username or "postgres", "dbname": "postgres",
                          "autocommit": True, "connect_timeout": 3}
    if url.password:
        kw["password"] = url.password
    name = f"skyplume_bench_{secrets.token_hex(5)}"
    try:
        with psycopg.connect(**kw) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
    except psycopg.Error as exc:
        return None, lambda: None, str(exc).strip().splitlines()[0]

    def drop() -> None:
        with psycopg.connect(**kw) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')

    return str(url.set(drivername="postgresql+psycopg", database=name)), drop, None


def ingest_once(url: str, *, vehicles: int, publishers: int, n_each: int,
                timeout_s: float = 120.0) -> dict[str, Any]:
    """One ingest run into the database at ``url`` (migrated here); returns the numbers."""
    from agents.protocol.scenario import parse_scenario
    from agents.transport.zenoh_session import free_port, loopback
    from backend.bridge import BridgeConfig, ZenohBridge, zenoh_mission_id
    from backend.crud.missions import create_mission
    from backend.db import migrate
    from backend.db.engine import create_db_engine, make_session_factory
    from backend.db.ingest import sequence_gaps

    engine = create_db_engine(url)
    try:
        migrate.upgrade(engine)
        factory = make_session_factory(engine)
        scenario = parse_scenario(_scenario(vehicles))
        with factory() as db:
            mid = create_mission(db, scenario, actor="bench").id
        ep = loopback(free_port())
        bridge = ZenohBridge(factory, BridgeConfig(listen=(ep,), agent_endpoint=ep))
        bridge.start()
        try:
            bridge.attach(mid, scenario)
            link = bridge.link(mid)
            assert link is not None
            ctx = mp.get_context("spawn")
            ready, out, go, done = ctx.Queue(), ctx.Queue(), ctx.Event(), ctx.Event()
            vids = [v.id for v in scenario.vehicles]
            groups = [vids[i::publishers] for i in range(publishers)]
            procs = [ctx.Process(target=_publisher,
                                 args=(ep, zenoh_mission_id(mid), g, n_each, ready, go, out, done),
                                 daemon=True) for g in groups]
            for p in procs:
                p.start()
            for _ in procs:
                ready.get(timeout=60)
            deadline = time.monotonic() + 30
            while sum(1 for up in link.alive.values() if up) < vehicles:
                if time.monotonic() > deadline:
                    raise RuntimeError("publishers did not connect")
                time.sleep(0.05)
            time.sleep(0.5)  # subscriptions reach the publishers
            stored0 = bridge.writer.stats.stored
            go.set()
            t_go = time.perf_counter()
            total = vehicles * n_each
            last_change, last = time.perf_counter(), -1
            while True:
                stored = bridge.writer.stats.stored - stored0
                now = time.perf_counter()
                if stored != last:
                    last, last_change = stored, now
                if stored >= total or now - last_change > 5.0 or now - t_go > timeout_s:
                    break
                time.sleep(0.005)
            t_done = last_change
            done.set()
            results = [out.get(timeout=30) for _ in procs]
            for p in procs:
                p.join(timeout=10)
            sent = sum(r[0] for r in results)
            pub_s = max(r[2] for r in results) - min(r[1] for r in results)
            bridge.writer.flush()
            with factory() as db:
                in_db = sum(sequence_gaps(db, "telemetry", mid, v).count for v in vids)
            elapsed = max(t_done - t_go, 1e-9)
            return {"msgs_per_s": in_db / elapsed, "sent": sent, "stored": in_db,
                    "lost": sent - in_db, "seconds": elapsed, "publish_seconds": pub_s,
                    "vehicles": vehicles, "publishers": publishers,
                    "batches": bridge.writer.stats.batches,
                    "duplicates": bridge.writer.stats.duplicates}
        finally:
            bridge.close()
    finally:
        engine.dispose()


def run_ingest(*, quick: bool, progress: bool) -> dict[str, Any]:
    n_each = 2000 if quick else 10000
    vehicles = 20
    publishers = 2 if quick else 4
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="skyplume-bench-") as tmp:
        url = f"sqlite:///{Path(tmp) / 'ingest.db'}"
        r = ingest_once(url, vehicles=vehicles, publishers=publishers, n_each=n_each)
        out["sqlite_msgs_per_s"] = round(r["msgs_per_s"], 1)
        out["sqlite"] = r
        if progress:
            print(f"ingest sqlite: {r['msgs_per_s']:.0f} msg/s, lost {r['lost']}", file=sys.stderr)
    pg_url, drop, why = _pg_database()
    if pg_url is None:
        out["postgres_msgs_per_s"] = None
        out["postgres_error"] = why
    else:
        try:
            r = ingest_once(pg_url, vehicles=vehicles, publishers=publishers, n_each=n_each)
            out["postgres_msgs_per_s"] = round(r["msgs_per_s"], 1)
            out["postgres"] = r
            if progress:
                print(f"ingest postgres: {r['msgs_per_s']:.0f} msg/s, lost {r['lost']}",
                      file=sys.stderr)
        finally:
            drop()
    out["target_msgs_per_s"] = 10000
    return out


# ------------------------------------------------------------------ rest
def _prepare_rest_db(url: str, *, vehicles: int, states: int) -> tuple[int, str]:
    from agents.protocol.scenario import parse_scenario
    from backend.core.security import Role
    from backend.crud.missions import create_mission
    from backend.crud.tokens import create_token
    from backend.db import migrate
    from backend.db.engine import create_db_engine, make_session_factory
    from backend.db.ingest import insert_batch

    engine = create_db_engine(url)
    try:
        migrate.upgrade(engine)
        with make_session_factory(engine)() as db:
            mid = create_mission(db, parse_scenario(_scenario(vehicles)), actor="bench").id
            rows = [{"mission_id": mid, "vehicle_id": f"uav{v}", "seq": k, "t": float(k),
                     "x": 1.0, "y": 2.0, "z": 10.0, "vx": 0.0, "vy": 0.0, "vz": 0.0,
                     "mode": "flying", "battery": None, "extra": None}
                    for v in range(vehicles) for k in range(states)]
            for i in range(0, len(rows), 5000):
                insert_batch(db, "telemetry", rows[i:i + 5000])
            db.commit()
            token = create_token(db, role=Role.viewer, name="bench")[1]
        return mid, token
    finally:
        engine.dispose()


async def _load(base: str, token: str, mid: int, *, clients: int, seconds: float,
                warmup_s: float, think_s: float, vehicles: int) -> tuple[list[float], int]:
    import httpx

    latencies: list[float] = []
    errors = 0
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=base, limits=limits, timeout=30,
                                 headers={"Authorization": f"Bearer {token}"}) as http:
        t_start = time.perf_counter()
        t_measure = t_start + warmup_s
        t_end = t_measure + seconds

        async def client(i: int) -> None:
            nonlocal errors
            k = i
            while True:
                now = time.perf_counter()
                if now >= t_end:
                    return
                if k % 2:
                    path = f"/api/missions/{mid}/telemetry"
                    params: dict[str, Any] = {"vehicle": f"uav{k % vehicles}", "limit": 100,
                                              "t_min": float(k % 300)}
                else:
                    path, params = f"/api/missions/{mid}", {}
                t0 = time.perf_counter()
                r = await http.get(path, params=params)
                dt = time.perf_counter() - t0
                if r.status_code != 200:
                    errors += 1
                elif t0 >= t_measure:
                    latencies.append(dt)
                k += 1
                if think_s > 0:
                    await asyncio.sleep(think_s)

        await asyncio.gather(*(client(i) for i in range(clients)))
    return latencies, errors


def _pct(samples: list[float], q: float) -> float:
    import numpy as np

    return float(np.percentile(np.asarray(samples), q)) * 1000.0 if samples else math.nan


def run_rest(*, quick: bool, progress: bool) -> dict[str, Any]:
    from agents.transport.zenoh_session import free_port

    clients, vehicles, states = 50, 20, 500
    seconds = 4.0 if quick else 15.0
    closed_s = 2.0 if quick else 8.0
    think_s = 0.5
    with tempfile.TemporaryDirectory(prefix="skyplume-bench-") as tmp:
        url = f"sqlite:///{Path(tmp) / 'rest.db'}"
        mid, token = _prepare_rest_db(url, vehicles=vehicles, states=states)
        port = free_port()
        env = dict(os.environ, DATABASE_URL=url)
        server = subprocess.Popen(
            [sys.executable, "-m", "skyplume.cli", "serve", "--port", str(port), "--no-demo",
             "--no-zenoh", "--log-level", "warning"], env=env, cwd=tmp,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        base = f"http://127.0.0.1:{port}"
        try:
            import httpx

            deadline = time.monotonic() + 60
            while True:
                try:
                    if httpx.get(f"{base}/api/health", timeout=2).status_code == 200:
                        break
                except httpx.TransportError:
                    pass
                if server.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("skyplume serve did not start for the REST bench")
                time.sleep(0.1)
            lat, err = asyncio.run(_load(base, token, mid, clients=clients, seconds=seconds,
                                         warmup_s=1.0, think_s=think_s, vehicles=vehicles))
            closed, err2 = asyncio.run(_load(base, token, mid, clients=clients,
                                             seconds=closed_s, warmup_s=0.5, think_s=0.0,
                                             vehicles=vehicles))
        finally:
            server.terminate()
            try:
                server.wait(timeout=10)
            except subprocess.TimeoutExpired:
                server.kill()
    out = {
        "p50_ms": round(_pct(lat, 50), 2), "p99_ms": round(_pct(lat, 99), 2),
        "max_ms": round(max(lat) * 1000, 2) if lat else None,
        "requests": len(lat), "req_per_s": round(len(lat) / seconds, 1), "errors": err,
        "clients": clients, "think_ms": think_s * 1000, "seconds": seconds,
        "closed_loop": {"p50_ms": round(_pct(closed, 50), 2),
                        "p99_ms": round(_pct(closed, 99), 2),
                        "req_per_s": round(len(closed) / closed_s, 1), "errors": err2},
        "target_p99_ms": 50,
    }
    if progress:
        print(f"rest: p50 {out['p50_ms']} ms, p99 {out['p99_ms']} ms "
              f"({out['req_per_s']} req/s)", file=sys.stderr)
    return out
