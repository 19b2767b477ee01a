"""Dryden-type gusts with an injected random generator.

rotorpy ships a Dryden model (``rotorpy.wind.dryden_winds``), but it imports
torch at module level and draws from numpy's global RNG, so it is neither
installable here at a sensible cost nor reproducible. This is the first-order
(Gauss-Markov) form of the Dryden longitudinal spectrum, applied per axis:
``H(s) = sigma * sqrt(2 L / (pi V)) / (1 + (L/V) s)``, discretized exactly:
``g[k+1] = a g[k] + sigma sqrt(1 - a^2) n[k]`` with ``a = exp(-V dt / L)``, so
the stationary standard deviation is ``sigma`` and the correlation time L/V.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


class DrydenGust:
    """Gust velocity (ENU, zero mean) [m/s]; call :meth:`step` once per time step.

    Args:
        sigma_m_s: gust intensity (stationary std) per axis [m/s].
        length_m: turbulence length scale L [m] (low altitude: ~ 50-200 m).
        airspeed_m_s: speed V through the air mass [m/s]; L/V is the correlation time.
        rng: injected random generator.
    """

    def __init__(self, *, sigma_m_s: float, rng: np.random.Generator, length_m: float = 100.0,
                 airspeed_m_s: float = 5.0) -> None:  # fmt: skip
        if sigma_m_s < 0.0 or length_m <= 0.0 or airspeed_m_s <= 0.0:
            raise ValueError("sigma_m_s must be >= 0, length_m and airspeed_m_s > 0")
        self.sigma_m_s = sigma_m_s
        self.tau_s = length_m / airspeed_m_s
        self._rng = rng
        self._g = sigma_m_s * rng.standard_normal(3)

    def step(self, dt_s: float) -> NDArray[np.float64]:
        a = math.exp(-dt_s / self.tau_s)
        noise = self.sigma_m_s * math.sqrt(1.0 - a * a) * self._rng.standard_normal(3)
        self._g = a * self._g + noise
        return self._g.copy()
