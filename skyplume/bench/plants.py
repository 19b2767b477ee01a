"""Micro-benchmark of the simulation plants (``agents.sim.plants``).

CPU seconds per simulated second per vehicle (``time.process_time``, so other
processes on the machine do not count), stepped the way the world process
steps them: one ``step(cmd, 1 s)`` per tick under a varied velocity-command
profile. For rotorpy it also times rotorpy's own ``solve_ivp`` step and
reports how far the fixed-step RK4 trajectory ends from it.

Meant to be included by the ``simulate`` section of ``skyplume bench``
(``bench_plants(quick=...)``); ``run`` has the SECTIONS signature.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from agents.sim.plants import (
    FixedWingPlant,
    Plant,
    PlantCommand,
    PlantState,
    PointMassPlant,
    RotorpyOptions,
    RotorpyPlant,
)


def command_profile(n: int, *, seed: int = 1) -> list[PlantCommand]:
    """``n`` piecewise-constant velocity commands (1 s each): steps, reversals, climbs."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        v = rng.uniform(-6.0, 6.0, 3) * np.array([1.0, 1.0, 0.3])
        out.append(PlantCommand((float(v[0]), float(v[1]), float(v[2])),
                                yaw_rate_rad_s=float(rng.uniform(-0.2, 0.2))))  # fmt: skip
    return out


def _fly(plant: Plant, cmds: list[PlantCommand], dt_s: float) -> tuple[float, PlantState]:
    t0 = time.process_time()
    s = plant.state
    for c in cmds:
        s = plant.step(c, dt_s)
    return time.process_time() - t0, s


def _make(kind: str, **kw: Any) -> Plant:
    rng = np.random.default_rng(0)
    start = PlantState(0.0, (0.0, 0.0, 20.0))
    if kind == "point_mass":
        return PointMassPlant(start, rng=rng)
    if kind == "fixed_wing":
        return FixedWingPlant(PlantState(0.0, (0.0, 0.0, 50.0), (18.0, 0.0, 0.0)), rng=rng)
    return RotorpyPlant(start, rng=rng, options=RotorpyOptions(**kw))


def bench_plants(quick: bool) -> dict[str, Any]:
    """CPU cost of each plant and the rotorpy RK4-vs-solve_ivp trajectory gap.

    Returns:
        ``{"sim_s", "cpu_s_per_sim_s": {point_mass, rotorpy, rotorpy_gust,
        fixed_wing, rotorpy_solve_ivp}, "rotorpy_vs_solve_ivp_m": {ref_sim_s,
        rk45_default}}``: ``rk45_default`` is the distance [m] between the RK4
        plant and rotorpy's own step (default RK45) after ``ref_sim_s``
        simulated seconds of the same commands.
    """
    sim_s = 30 if quick else 150
    ref_s = 5 if quick else 30
    dt = 1.0
    cmds = command_profile(sim_s)
    cpu: dict[str, float] = {}
    for kind in ("point_mass", "rotorpy", "fixed_wing"):
        cpu_s, _ = _fly(_make(kind), cmds, dt)
        cpu[kind] = cpu_s / (sim_s * dt)
    cpu_s, _ = _fly(_make("rotorpy", gust_sigma_m_s=1.0, wind_mean_m_s=(2.0, 0.0, 0.0)), cmds, dt)
    cpu["rotorpy_gust"] = cpu_s / (sim_s * dt)

    ref_cmds = cmds[:ref_s]
    _, fast = _fly(_make("rotorpy"), ref_cmds, dt)
    cpu_s, ref = _fly(_make("rotorpy", integrator="solve_ivp"), ref_cmds, dt)
    cpu["rotorpy_solve_ivp"] = cpu_s / (ref_s * dt)
    gap = {"ref_sim_s": float(ref_s), "rk45_default": math.dist(fast.pos_enu_m, ref.pos_enu_m)}
    return {"sim_s": float(sim_s), "cpu_s_per_sim_s": cpu, "rotorpy_vs_solve_ivp_m": gap}


def run(*, quick: bool, progress: bool = False) -> dict[str, Any]:
    """SECTIONS-style entry point (``progress`` is unused: one short loop)."""
    return bench_plants(quick)


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    print(json.dumps(bench_plants("--quick" in sys.argv), indent=2))
