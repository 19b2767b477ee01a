"""Communication model (the thesis' /communicationNode, sec. 4.4.1).

Decides whether a message from vehicle A reaches vehicle B: only within
``range_m`` of each other (distance at sending time), optionally lost with
probability ``loss`` and delivered ``delay_s`` late. Loss is decided by a hash
of (seed, sender, receiver, message id), not by a shared random stream, so the
outcome is the same whatever order threads see messages in: a seeded run is
reproducible.

The model is applied on the receiving side (:class:`CommFilter`), fed with the
true positions the world publishes in each :class:`~agents.protocol.messages.Tick`.
In flight the filter is simply not used: the radio does the job.
"""

from __future__ import annotations

import hashlib
import heapq
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

T = TypeVar("T")
Vec3 = Sequence[float]


@dataclass(frozen=True)
class CommModel:
    """Range / loss / delay link model.

    Attributes:
        range_m: communication range d_com [m].
        loss: probability that a message in range is lost (0 <= loss < 1).
        delay_s: delivery delay of every message [s].
        seed: scenario seed (loss decisions depend on it).
    """

    range_m: float
    loss: float = 0.0
    delay_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.range_m > 0.0:
            raise ValueError(f"range_m must be > 0, got {self.range_m}")
        if not 0.0 <= self.loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {self.loss}")
        if not self.delay_s >= 0.0:
            raise ValueError(f"delay_s must be >= 0, got {self.delay_s}")

    @classmethod
    def from_scenario(cls, scenario: Any) -> CommModel:
        c = scenario.comm
        return cls(range_m=c.range, loss=c.loss, delay_s=c.delay, seed=scenario.seed)

    def in_range(self, a: Vec3, b: Vec3) -> bool:
        return math.dist(a, b) <= self.range_m

    def _uniform(self, src: str, dst: str, msg_id: str) -> float:
        h = hashlib.blake2b(f"{self.seed}|{src}|{dst}|{msg_id}".encode(), digest_size=8)
        return int.from_bytes(h.digest(), "big") / 2.0**64

    def delivery(self, src: str, dst: str, msg_id: str, src_pos: Vec3,
                 dst_pos: Vec3) -> float | None:  # fmt: skip
        """Delay [s] with which message ``msg_id`` from ``src`` reaches ``dst``; None if not."""
        if src == dst:
            return 0.0
        if not self.in_range(src_pos, dst_pos):
            return None
        if self.loss > 0.0 and self._uniform(src, dst, msg_id) < self.loss:
            return None
        return self.delay_s

    def neighbors(self, positions: Mapping[str, Vec3], vid: str) -> list[str]:
        """Teammates within range of ``vid``, nearest first (ties by id)."""
        if vid not in positions:
            return []
        me = positions[vid]
        d = [(math.dist(me, p), other) for other, p in positions.items() if other != vid]
        return [o for dist, o in sorted(d) if dist <= self.range_m]


class CommFilter(Generic[T]):
    """Receiver-side application of a :class:`CommModel` for vehicle ``me``.

    Feed it the latest true positions (:meth:`update_positions`, from each Tick),
    :meth:`offer` every received teammate message, and :meth:`release` what is
    due at the current simulated time. Own messages and messages from
    non-vehicles (backend, world) pass unchanged.
    """

    def __init__(self, me: str, model: CommModel) -> None:
        self.me = me
        self.model = model
        self.positions: dict[str, tuple[float, ...]] = {}
        self._heap: list[tuple[float, int, T]] = []
        self._order = itertools.count()
        self.dropped = 0

    def update_positions(self, positions: Mapping[str, Vec3]) -> None:
        self.positions = {k: tuple(v) for k, v in positions.items()}

    def offer(self, src: str, msg_id: str, t_sent_s: float, item: T) -> bool:
        """Queue ``item`` if it reaches ``me``; False if dropped (out of range / lost)."""
        if src == self.me or src not in self.positions:
            heapq.heappush(self._heap, (t_sent_s, next(self._order), item))
            return True
        if self.me not in self.positions:
            self.dropped += 1
            return False
        delay = self.model.delivery(src, self.me, msg_id, self.positions[src],
                                    self.positions[self.me])  # fmt: skip
        if delay is None:
            self.dropped += 1
            return False
        heapq.heappush(self._heap, (t_sent_s + delay, next(self._order), item))
        return True

    def release(self, t_now_s: float) -> list[T]:
        """Items due by ``t_now_s``, in delivery order."""
        out: list[T] = []
        while self._heap and self._heap[0][0] <= t_now_s + 1e-9:
            out.append(heapq.heappop(self._heap)[2])
        return out

    def neighbors(self) -> list[str]:
        return self.model.neighbors(self.positions, self.me)
