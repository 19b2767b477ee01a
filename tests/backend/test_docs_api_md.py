"""Every example in docs/api.md runs against a live ``skyplume serve``, on both databases.

The examples include the end-to-end script: a mission launched in fast
simulation (real agent processes over the service's Zenoh router), a priority
edited while it flies, telemetry, estimates and the result read back.

The ``sh`` blocks run in order as one bash script (``set -euo pipefail``), then
the ``python`` blocks in order as one Python script; other blocks are output
samples. The server is the real command on a free 127.0.0.1 port.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "api.md"
BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def blocks(language: str) -> list[str]:
    return [body for lang, body in BLOCK.findall(DOC.read_text()) if lang == language]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _env(database_url: str, base_url: str, tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["DATABASE_URL"] = database_url
    env["SKYPLUME_URL"] = base_url
    # the service's own Zenoh router on a free loopback port; launched agents end with it
    env["SKYPLUME_ZENOH_LISTEN"] = f"tcp/127.0.0.1:{_free_port()}"
    env["SKYPLUME_AGENT_LOG_DIR"] = str(tmp_path / "agents")
    env["SKYPLUME_STOP_AGENTS_ON_EXIT"] = "true"
    env.pop("SKYPLUME_BOOTSTRAP_TOKEN", None)
    return env


@pytest.fixture(params=["sqlite", "postgresql"])
def live_server(
    request: pytest.FixtureRequest, new_database: Callable[[str], str], tmp_path: Path
) -> Iterator[dict[str, str]]:
    database_url = new_database(request.param)
    port = _free_port()
    base_url = f"http://127.0.0.1:{port}"
    env = _env(database_url, base_url, tmp_path)
    proc = subprocess.Popen(
        [sys.executable, "-m", "skyplume.cli", "serve", "--port", str(port),
         "--log-level", "warning"],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        deadline = time.monotonic() + 90
        while True:
            if proc.poll() is not None:
                pytest.fail(f"skyplume serve exited: {proc.stdout.read() if proc.stdout else ''}")
            try:
                if httpx.get(f"{base_url}/api/health", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                pytest.fail("skyplume serve did not come up")
            time.sleep(0.2)
        yield env
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_doc_has_examples() -> None:
    assert len(blocks("sh")) >= 5 and len(blocks("python")) >= 1


def test_examples_run(live_server: dict[str, str]) -> None:
    script = "set -euo pipefail\n" + "\n".join(blocks("sh"))
    sh = subprocess.run(["bash", "-c", script], cwd=REPO, env=live_server,
                        capture_output=True, text=True, timeout=120)
    assert sh.returncode == 0, f"sh examples failed:\n{sh.stdout}\n{sh.stderr}"
    assert '"status":"ok"' in sh.stdout
    assert '"loc":["body","vehicles",1,"v_max"]' in sh.stdout
    assert "draft ['uav0', 'uav1']" in sh.stdout
    assert "launched: running" in sh.stdout
    assert "after stop: stopped result: True" in sh.stdout
    assert "x,y,z,t,value" in sh.stdout

    py = subprocess.run([sys.executable, "-c", "\n".join(blocks("python"))], cwd=REPO,
                        env=live_server, capture_output=True, text=True, timeout=120)
    assert py.returncode == 0, f"python example failed:\n{py.stdout}\n{py.stderr}"
    assert "every vehicle flies with checkpoint set version 4" in py.stdout
    assert "mission finished" in py.stdout
    assert "['add', 'edit'] edits of cp2" in py.stdout
    assert "launch again: 409" in py.stdout
