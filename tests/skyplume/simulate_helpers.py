"""Small scenarios for the end-to-end simulate tests (point-mass plant, short runs)."""

from __future__ import annotations

from typing import Any

from agents.protocol.scenario import Scenario, parse_scenario


def small(vehicles: list[dict[str, Any]], *, duration: float = 10.0, **over: Any) -> Scenario:
    doc: dict[str, Any] = {
        "name": "e2e",
        "domain": {"x": [-500, 500], "y": [-500, 500], "z": [0, 100]},
        "duration": duration,
        "seed": 7,
        "puff_truth": {"Q": 1000, "Kx": 12, "x0": 2, "y0": 5, "z0": 0, "t0": -100},
        "initial_estimate": {"Q": 700, "Kx": 20, "x0": 40, "y0": 25, "z0": 1e-12, "t0": -70},
        "vehicles": vehicles,
        "objectives": {"waypoints": True, "checkpoints": False},
        "mpc": {"horizon": 6, "time_limit": 0.2},
        "plant": "point_mass",
    }
    doc.update(over)
    return parse_scenario(doc)


def quad(vid: str, x: float, y: float, z: float = 10.0) -> dict[str, Any]:
    return {"id": vid, "kind": "quadrotor", "start": [x, y, z], "v_max": 8, "u_max": 3}
