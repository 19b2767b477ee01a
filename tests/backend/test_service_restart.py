"""Reliability: the service killed (SIGKILL) and restarted mid-mission.

The real ``skyplume serve`` (router on its own loopback port) launches a
simulated mission in real time; the test kills the server, waits, starts
it again on the same database and endpoints. The agents (peers with their own
listeners) keep flying meanwhile; the restarted service resumes the mission and
back-fills what it missed from the agents' bounded history (states,
measurements, estimates, designs, penalties, events): no sequence gaps
afterwards in telemetry, measurements, estimates or designs, and the mission
finishes with a result.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from polling import wait_until

from agents.transport.zenoh_session import free_port, loopback
from backend.core.security import Role
from backend.crud.tokens import create_token
from backend.db import migrate
from backend.db.engine import create_db_engine, make_session_factory

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
#: the service may be between restarts: a refused connection counts as "not yet"
wait_for = functools.partial(wait_until, retry_on=(httpx.TransportError,), interval_s=0.2)


class Server:
    def __init__(self, env: dict[str, str], port: int, log: Path) -> None:
        self.env, self.port, self.log = env, port, log
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        out = open(self.log, "ab")  # noqa: SIM115 - closed with the process
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "skyplume.cli", "serve", "--port", str(self.port),
             "--no-demo", "--log-level", "warning"],
            cwd=REPO, env=self.env, stdout=out, stderr=subprocess.STDOUT)
        out.close()
        url = f"http://127.0.0.1:{self.port}/api/health"

        def up() -> bool:
            assert self.proc is not None and self.proc.poll() is None, self.log.read_text()
            return httpx.get(url, timeout=2).status_code == 200

        wait_for(up, 60, "skyplume serve up")

    def kill(self, sig: int) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def setup(new_database: Callable[[str], str], tmp_path: Path) -> Iterator[dict[str, Any]]:
    url = new_database("sqlite")
    engine = create_db_engine(url)
    migrate.upgrade(engine)
    with make_session_factory(engine)() as db:
        token = create_token(db, role=Role.operator, name="restart")[1]
    engine.dispose()
    env = dict(os.environ)
    env.update(DATABASE_URL=url, SKYPLUME_ZENOH_LISTEN=loopback(free_port()),
               SKYPLUME_AGENT_LOG_DIR=str(tmp_path / "agents"),
               SKYPLUME_STOP_AGENTS_ON_EXIT="false")
    env.pop("SKYPLUME_BOOTSTRAP_TOKEN", None)
    port = free_port()
    pids: list[int] = []
    server = Server(env, port, tmp_path / "serve.log")
    yield {"server": server, "token": token, "base": f"http://127.0.0.1:{port}/api",
           "pids": pids, "tmp": tmp_path}
    server.kill(signal.SIGINT)
    for pid in pids:  # nothing outlives the test
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def test_service_killed_mid_mission_resumes_and_backfills_without_gaps(
        setup: dict[str, Any]) -> None:
    server: Server = setup["server"]
    base = setup["base"]
    api = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {setup['token']}"},
                       timeout=10)
    doc: dict[str, Any] = json.loads((REPO / "scenarios" / "table41_both.json").read_text())
    doc.update(name="restart", duration=36, plant="point_mass")
    doc["mpc"].update(horizon=6, time_limit=0.2)

    server.start()
    mid = api.post("/missions", json=doc).raise_for_status().json()["id"]
    api.post(f"/missions/{mid}/launch", json={"speed": 1.0}).raise_for_status()
    started = wait_for(lambda: api.get(f"/missions/{mid}/events",  # written by the bridge
                                       params={"kind": "agents_started"}).json()["items"],
                       10, "agents_started event")
    pids = started[0]["data"]["pids"]
    setup["pids"].extend(pids.values())

    def flying() -> bool:
        rows = api.get(f"/missions/{mid}/telemetry", params={"limit": 5000}).json()["items"]
        return {r["vehicle_id"] for r in rows if r["t"] >= 3} == {"uav0", "uav1"}

    wait_for(flying, 60, "both vehicles flying")
    before = {vid: api.get(f"/missions/{mid}/vehicles/{vid}/sequence",
                           params={"stream": "telemetry"}).json()["last"]
              for vid in ("uav0", "uav1")}
    server.kill(signal.SIGKILL)
    time.sleep(3.0)
    for name, pid in pids.items():
        os.kill(pid, 0)  # the agents and the world fly on without the service
        assert name  # (ProcessLookupError above would fail the test)
    server.start()

    wait_for(lambda: api.get(f"/missions/{mid}").json()["status"] == "finished", 90,
             "the resumed mission finishes")
    kinds = [e["kind"] for e in
             api.get(f"/missions/{mid}/events", params={"limit": 5000}).json()["items"]]
    assert "resumed" in kinds and "vehicle_lost" not in kinds
    resumed = api.get(f"/missions/{mid}/events", params={"kind": "resumed"}).json()["items"][0]
    assert set(resumed["data"]["processes_found"]) == set(pids)  # the same processes
    backfills = api.get(f"/missions/{mid}/events", params={"kind": "backfill"}).json()["items"]
    assert backfills and sum(b["data"]["stored"] for b in backfills) > 0
    # the service really missed the states of its downtime (>= 3 s at 1 Hz per vehicle)
    assert sum(b["data"]["by_stream"].get("telemetry", 0) for b in backfills) >= 2 * 3
    assert all(b["data"]["unavailable"] == {} for b in backfills)  # the history held it all

    def sequence(vid: str, stream: str) -> dict[str, Any]:
        seq: dict[str, Any] = api.get(f"/missions/{mid}/vehicles/{vid}/sequence",
                                      params={"stream": stream}).json()
        return seq

    for vid in ("uav0", "uav1"):
        meas = sequence(vid, "measurements")
        assert meas["gaps"] == [] and meas["first"] == 0, meas
        assert meas["count"] == meas["last"] + 1 >= 12  # readings every 2 s over 36 s
        tel = sequence(vid, "telemetry")
        assert tel["gaps"] == [] and tel["first"] == 0, tel
        assert tel["count"] == tel["last"] + 1, tel
        # the agents' own count went on (never restarted) and they flew to the end
        assert tel["last"] >= before[vid] + 10, (before, tel)
        for stream in ("estimates", "designs"):
            seq = sequence(vid, stream)
            assert seq["count"] >= 1 and seq["first"] == 0 and seq["gaps"] == [], (stream, seq)
            assert seq["count"] == seq["last"] + 1, (stream, seq)
    result = api.get(f"/missions/{mid}/result").raise_for_status().json()
    assert result["times"][-1] >= 30.0 and result["vehicles_lost"] == {}
    assert result["measurements"] == sum(
        api.get(f"/missions/{mid}/vehicles/{v}/sequence",
                params={"stream": "measurements"}).json()["count"] for v in ("uav0", "uav1"))
