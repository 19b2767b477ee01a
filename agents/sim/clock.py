"""Injected time: wall clock (live), scaled clock (``--speed X``), simulated clock (``--fast``).

Everything in skyplume asks a :class:`Clock` for the mission time; nothing reads
``time.time()`` directly. Mission time starts at 0 at mission start.

* :class:`WallClock` -- live flights: seconds since start (monotonic).
* :class:`ScaledClock` -- ``--speed X``: X simulated seconds per wall second.
* :class:`SimClock` -- ``--fast``: time moves only when the world's lockstep
  ticks say so (:meth:`SimClock.advance`); as fast as the machine allows and
  deterministic for a seed. ``sleep_until`` blocks until a tick reaches the time.
* :class:`TickSchedule` -- exact tick times ``t_k = t0 + k dt`` (no drift from
  summing floats), used by the world's lockstep loop.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Mission time [s]."""
        ...

    def sleep_until(self, t_s: float, *, timeout_s: float | None = None) -> bool:
        """Block until mission time ``t_s``; False if ``timeout_s`` (wall) ran out first."""
        ...


class ScaledClock:
    """``speed`` mission seconds per wall-clock second, starting at ``t0_s``."""

    def __init__(self, speed: float = 1.0, *, t0_s: float = 0.0) -> None:
        if not speed > 0.0:
            raise ValueError(f"speed must be > 0, got {speed}")
        self.speed = speed
        self._t0 = t0_s
        self._wall0 = time.monotonic()

    def now(self) -> float:
        return self._t0 + (time.monotonic() - self._wall0) * self.speed

    def sleep_until(self, t_s: float, *, timeout_s: float | None = None) -> bool:
        wait = max(0.0, (t_s - self.now()) / self.speed)
        if timeout_s is not None and wait > timeout_s:
            time.sleep(timeout_s)
            return False
        time.sleep(wait)
        return True


class WallClock(ScaledClock):
    """Live flights: mission time = wall seconds since start."""

    def __init__(self, *, t0_s: float = 0.0) -> None:
        super().__init__(1.0, t0_s=t0_s)


class SimClock:
    """Simulated time advanced by lockstep ticks (thread-safe)."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self._t = t0_s
        self._cond = threading.Condition()
        self._stopped = False

    def now(self) -> float:
        with self._cond:
            return self._t

    def advance(self, t_s: float) -> None:
        """Move time to ``t_s`` (never backwards)."""
        with self._cond:
            if t_s > self._t:
                self._t = t_s
            self._cond.notify_all()

    def stop(self) -> None:
        """Wake every sleeper (the mission is over)."""
        with self._cond:
            self._stopped = True
            self._cond.notify_all()

    @property
    def stopped(self) -> bool:
        return self._stopped

    def sleep_until(self, t_s: float, *, timeout_s: float | None = None) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: self._t >= t_s or self._stopped, timeout=timeout_s) \
                and self._t >= t_s


@dataclass(frozen=True)
class TickSchedule:
    """Tick k is at ``t0_s + k * dt_s``; the run ends at ``duration_s``."""

    dt_s: float
    duration_s: float
    t0_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.dt_s > 0.0 or not self.duration_s > 0.0:
            raise ValueError("dt_s and duration_s must be > 0")

    def time(self, k: int) -> float:
        return self.t0_s + k * self.dt_s

    @property
    def n_ticks(self) -> int:
        """Number of steps: the last tick is at (or just past) ``t0 + duration``."""
        return max(1, round(self.duration_s / self.dt_s))
