"""What runs in a simulated mission: one declarative table, one supervisor.

The table (:func:`mission_table`) lists every process -- the world and one
agent per vehicle -- as a :class:`ProcessSpec` (the shape of openpilot's
``process_config.py``). :class:`Supervisor` starts them all, watches them,
kills single ones on request (fault tests), and stops the rest at the end:
SIGTERM, then SIGKILL after a grace period. A process that dies does not stop
the others; its exit status is recorded.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ProcessSpec:
    """One process of the table.

    Attributes:
        name: unique name (``world``, ``agent:<vid>``).
        argv: command line.
        vehicle: vehicle id for agents, None otherwise.
        critical: the mission cannot go on without it (the world).
        env: extra environment variables.
    """

    name: str
    argv: tuple[str, ...]
    vehicle: str | None = None
    critical: bool = False
    env: tuple[tuple[str, str], ...] = ()


def mission_table(mission: str, endpoint: str, vehicles: Sequence[str], *, fast: bool,
                  speed: float | None = None, plant: str | None = None,
                  verbose: bool = False, mpc_effort: int | None = None) -> list[ProcessSpec]:
    """The processes of one simulated mission.

    Args:
        mission: mission id.
        endpoint: Zenoh endpoint every process connects to (the router).
        vehicles: vehicle ids (one agent each).
        fast: lockstep simulated clock.
        speed: real-time multiple when not fast.
        plant: plant override for the world.
        verbose: debug logging in the children.
        mpc_effort: fast mode: the agents' MPC effort (``skyplume agent
            --mpc-effort``); None: the agent's default.
    """
    py = sys.executable
    v = ("-v",) if verbose else ()
    world = [py, "-m", "skyplume.simulate.world", *v, "--mission", mission, "--zenoh", endpoint]
    if not fast:
        world += ["--speed", str(speed or 1.0)]
    if plant:
        world += ["--plant", plant]
    table = [ProcessSpec("world", tuple(world), critical=True)]
    for vid in vehicles:
        argv = [py, "-m", "skyplume.cli", *v, "agent", "--mission", mission, "--vehicle", vid,
                "--zenoh", endpoint]
        if fast:
            argv.append("--fast")
            if mpc_effort is not None:
                argv += ["--mpc-effort", str(int(mpc_effort))]
        table.append(ProcessSpec(f"agent:{vid}", tuple(argv), vehicle=vid))
    return table


def _die_with_parent() -> None:
    """Child side (Linux): get SIGTERM when the supervising process dies, even by SIGKILL,
    so that no world or agent outlives its mission."""
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


@dataclass
class _Running:
    spec: ProcessSpec
    proc: subprocess.Popen[bytes]
    started_s: float
    log_file: IO[bytes] | None = None
    returncode: int | None = None
    killed: bool = False


@dataclass
class ProcessExit:
    """How a process ended: ``returncode`` (negative: signal) and whether we killed it."""

    name: str
    returncode: int | None
    killed: bool
    runtime_s: float


@dataclass
class Supervisor:
    """Starts and watches the processes of a table.

    Args:
        table: the processes.
        log_dir: where each process's stdout/stderr goes (``<name>.log``); None:
            inherit (shown on the terminal).
    """

    table: Sequence[ProcessSpec]
    log_dir: Path | None = None
    _running: dict[str, _Running] = field(default_factory=dict)

    def start(self) -> None:
        """Start every process of the table."""
        for spec in self.table:
            env = dict(os.environ)
            env.update(dict(spec.env))
            env.setdefault("PYTHONUNBUFFERED", "1")
            out: IO[bytes] | None = None
            if self.log_dir is not None:
                self.log_dir.mkdir(parents=True, exist_ok=True)
                out = open(self.log_dir / f"{spec.name.replace(':', '_')}.log", "wb")  # noqa: SIM115
            proc = subprocess.Popen(spec.argv, env=env, stdout=out,
                                    stderr=subprocess.STDOUT if out else None,
                                    start_new_session=True, preexec_fn=_die_with_parent)
            self._running[spec.name] = _Running(spec, proc, time.monotonic(), out)
            log.info("started %s (pid %d)", spec.name, proc.pid)

    def pid(self, name: str) -> int:
        return self._running[name].proc.pid

    def poll(self) -> list[ProcessExit]:
        """Processes that ended since the last call."""
        out = []
        for r in self._running.values():
            if r.returncode is None:
                rc = r.proc.poll()
                if rc is not None:
                    r.returncode = rc
                    out.append(ProcessExit(r.spec.name, rc, r.killed,
                                           time.monotonic() - r.started_s))
                    if rc != 0 and not r.killed:
                        log.warning("%s exited with status %d", r.spec.name, rc)
        return out

    def alive(self, name: str) -> bool:
        r = self._running.get(name)
        return r is not None and r.proc.poll() is None

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to one process (fault injection, or a hard stop)."""
        r = self._running[name]
        if r.proc.poll() is None:
            r.killed = True
            os.kill(r.proc.pid, sig)

    def wait(self, names: Sequence[str], timeout_s: float) -> bool:
        """Wait until every process in ``names`` has ended; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all(self._running[n].proc.poll() is not None for n in names):
                return True
            time.sleep(0.05)
        return False

    def stop(self, *, grace_s: float = 5.0) -> dict[str, ProcessExit]:
        """SIGTERM every live process, SIGKILL what is left after ``grace_s``."""
        for r in self._running.values():
            if r.proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(r.proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for r in self._running.values():
            try:
                r.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop; killing it", r.spec.name)
                r.killed = True
                r.proc.kill()
                r.proc.wait()
        out = {}
        for name, r in self._running.items():
            if r.log_file is not None:
                r.log_file.close()
            out[name] = ProcessExit(name, r.proc.returncode, r.killed,
                                    time.monotonic() - r.started_s)
        return out
