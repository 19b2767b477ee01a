from __future__ import annotations

import threading

import pytest

from agents.sim.clock import ScaledClock, SimClock, TickSchedule
from agents.sim.comm import CommFilter, CommModel


def test_out_of_range_messages_are_dropped() -> None:
    m = CommModel(range_m=100.0)
    assert m.delivery("a", "b", "a:0", (0, 0, 0), (99, 0, 0)) == 0.0
    assert m.delivery("a", "b", "a:0", (0, 0, 0), (101, 0, 0)) is None
    assert m.neighbors({"a": (0, 0, 0), "b": (50, 0, 0), "c": (20, 0, 0), "d": (500, 0, 0)},
                       "a") == ["c", "b"]  # fmt: skip


def test_loss_is_deterministic_and_near_the_requested_rate() -> None:
    m = CommModel(range_m=1000.0, loss=0.3, seed=4)
    outcomes = [m.delivery("a", "b", f"a:{i}", (0, 0, 0), (1, 0, 0)) for i in range(4000)]
    again = [m.delivery("a", "b", f"a:{i}", (0, 0, 0), (1, 0, 0)) for i in range(4000)]
    assert outcomes == again
    rate = sum(o is None for o in outcomes) / len(outcomes)
    assert rate == pytest.approx(0.3, abs=0.03)
    other_seed = CommModel(range_m=1000.0, loss=0.3, seed=5)
    assert outcomes != [other_seed.delivery("a", "b", f"a:{i}", (0, 0, 0), (1, 0, 0))
                        for i in range(4000)]  # fmt: skip


@pytest.mark.parametrize("kw", [{"range_m": 0.0}, {"range_m": 1.0, "loss": 1.0},
                                {"range_m": 1.0, "delay_s": -1.0}])  # fmt: skip
def test_bad_comm_settings(kw: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        CommModel(**kw)


def test_filter_applies_range_and_delay_on_the_receiver() -> None:
    f: CommFilter[str] = CommFilter("b", CommModel(range_m=100.0, delay_s=1.0))
    f.update_positions({"a": (0, 0, 0), "b": (50, 0, 0), "c": (500, 0, 0)})
    assert f.offer("a", "a:0", 10.0, "from a")
    assert not f.offer("c", "c:0", 10.0, "from c")
    assert f.offer("backend", "cmd-1", 10.0, "from backend")  # not a vehicle: passes
    assert f.release(10.0) == ["from backend"]
    assert f.release(11.0) == ["from a"]
    assert f.dropped == 1
    assert f.neighbors() == ["a"]


def test_sim_clock_moves_only_on_advance() -> None:
    c = SimClock()
    assert c.now() == 0.0
    assert not c.sleep_until(1.0, timeout_s=0.01)
    woke: list[bool] = []
    th = threading.Thread(target=lambda: woke.append(c.sleep_until(2.0, timeout_s=10)))
    th.start()
    c.advance(1.0)
    c.advance(2.0)
    th.join(timeout=10)
    assert woke == [True] and c.now() == 2.0
    c.advance(1.0)  # never backwards
    assert c.now() == 2.0


def test_tick_schedule_has_no_drift_and_scaled_clock_runs_faster() -> None:
    s = TickSchedule(dt_s=0.1, duration_s=150.0)
    assert s.n_ticks == 1500
    assert s.time(1500) == 150.0  # 1500 * 0.1, not a running float sum
    c = ScaledClock(1000.0)
    assert c.sleep_until(5.0, timeout_s=1.0)
    assert c.now() >= 5.0
    with pytest.raises(ValueError):
        ScaledClock(0.0)
