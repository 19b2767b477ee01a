"""Vehicle motion models (thesis sec. 2.4.1): quadrotor and fixed-wing."""

from __future__ import annotations

from agents.vehicles.models import (
    FIXED_WING_INPUT,
    FIXED_WING_STATE,
    QUADROTOR_INPUT,
    QUADROTOR_STATE,
    FixedWingSpec,
    QuadrotorSpec,
    VehicleKind,
    VehicleSpec,
    double_integrator_euler,
    double_integrator_exact,
    simulate_euler,
)

__all__ = [
    "FIXED_WING_INPUT",
    "FIXED_WING_STATE",
    "QUADROTOR_INPUT",
    "QUADROTOR_STATE",
    "FixedWingSpec",
    "QuadrotorSpec",
    "VehicleKind",
    "VehicleSpec",
    "double_integrator_euler",
    "double_integrator_exact",
    "simulate_euler",
]
