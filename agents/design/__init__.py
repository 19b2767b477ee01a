"""Sequential optimum experimental design (thesis sec. 3.3.3-3.4).

* :mod:`agents.design.information` -- weighted sensitivities, information
  matrix (3.29) and its extension by future waypoints (3.30), normalized theta.
* :mod:`agents.design.criteria` -- A/D/E criteria (numpy and CasADi).
* :mod:`agents.design.guess` -- cheap candidate trajectories (initial guesses,
  fallbacks) and the terminal braking condition.
* :mod:`agents.design.problem` -- the waypoint design NLP (3.31):
  :func:`design_waypoints`, :class:`DesignSettings`, :class:`VehicleDesignInput`,
  :class:`DesignResult`.
"""

from __future__ import annotations

from agents.design.criteria import CRITERIA, criterion_value, log_det
from agents.design.information import (
    default_scale,
    extended_information,
    information_matrix,
    to_physical,
    weighted_sensitivities,
)
from agents.design.problem import (
    DesignResult,
    DesignSettings,
    VehicleDesignInput,
    design_waypoints,
)

__all__ = [
    "CRITERIA",
    "DesignResult",
    "DesignSettings",
    "VehicleDesignInput",
    "criterion_value",
    "default_scale",
    "design_waypoints",
    "extended_information",
    "information_matrix",
    "log_det",
    "to_physical",
    "weighted_sensitivities",
]
