"""The local-subsystem MPC problem (thesis sec. 2.3.3, 2.4.3): a skeleton to compose.

A :class:`SubsystemProblem` holds one MILP over the horizon ``N`` for the
vehicles of one vehicle's local subsystem -- the own vehicle first, then its
teammates (nearest first) -- each added through its
:class:`~agents.control.dynamics.VehicleModel`. Mission terms are composable
functions in ``agents/control/terms/<name>.py`` with the signature
``add_<term>(problem, ..., weight=...)``; each adds its columns and rows and
registers its objective contribution under a name with
:meth:`SubsystemProblem.add_objective`, so that after a solve
:meth:`SubsystemProblem.term_values` reports every term's share of the cost.

Example:
    >>> from agents.control.dynamics import DoubleIntegrator, DoubleIntegratorSpec
    >>> from agents.control.terms.effort import add_effort
    >>> model = DoubleIntegrator(DoubleIntegratorSpec(dim=2))
    >>> prob = SubsystemProblem.build([model], [[0, 0, 1, 0]], horizon=3, dt_s=1.0)
    >>> _ = add_effort(prob, weight=0.1)
    >>> prob.solve(time_limit_s=1.0).status
    'optimal'
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.control.dynamics import VehicleModel, VehicleVars
from agents.control.milp import Milp, MilpResult

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass
class TermRecord:
    """Bookkeeping of one named objective term.

    Attributes:
        name: term name (e.g. ``"effort"``, ``"collision"``).
        idx: columns of the term's objective contribution.
        coefs: their (weighted) objective coefficients.
        const: constant part of the contribution.
        data: term-specific column index arrays (e.g. binaries), for callers
            and tests; a key written twice keeps the list of all arrays.
    """

    name: str
    idx: list[IntArray] = field(default_factory=list)
    coefs: list[FloatArray] = field(default_factory=list)
    const: float = 0.0
    data: dict[str, Any] = field(default_factory=dict)

    def value(self, x: ArrayLike) -> float:
        """The term's objective contribution at the column vector ``x``."""
        xv = np.asarray(x, dtype=float)
        tot = self.const
        for i, c in zip(self.idx, self.coefs):
            tot += float(c @ xv[i])
        return tot


@dataclass
class SubsystemProblem:
    """One vehicle's local MPC problem: a MILP, horizon, step and vehicles.

    Attributes:
        milp: the model being built.
        horizon: prediction horizon N.
        dt_s: control interval [s].
        vehicles: per vehicle its :class:`VehicleVars`; index 0 is the own one.
        models: the vehicle models, same order.
        n_d: hyperplanes per plane of the distance linearization (2.32)/(2.33).
        terms: objective terms by name.
    """

    milp: Milp
    horizon: int
    dt_s: float
    vehicles: list[VehicleVars]
    models: list[VehicleModel]
    n_d: int = 8
    terms: dict[str, TermRecord] = field(default_factory=dict)

    @classmethod
    def build(
        cls,
        models: Sequence[VehicleModel],
        states: Sequence[ArrayLike],
        *,
        horizon: int,
        dt_s: float,
        n_d: int = 8,
        pos_lb: ArrayLike | None = None,
        pos_ub: ArrayLike | None = None,
    ) -> SubsystemProblem:
        """Create the MILP with every vehicle's dynamics.

        Args:
            models: vehicle models, own vehicle first (all of the same ``dim``).
            states: each vehicle's current state in its model's layout.
            horizon: N >= 1.
            dt_s: control interval [s].
            n_d: hyperplanes of the distance linearization.
            pos_lb, pos_ub: optional domain box [m] applied to predicted positions.
        """
        if len(models) == 0 or len(models) != len(states):
            raise ValueError("need one state per model and at least one vehicle")
        dims = {m.dim for m in models}
        if len(dims) != 1:
            raise ValueError(f"all vehicles must share one spatial dimension, got {dims}")
        milp = Milp()
        vehicles = [
            m.add_to(milp, horizon=horizon, dt_s=dt_s, x0=s, pos_lb=pos_lb, pos_ub=pos_ub)
            for m, s in zip(models, states)
        ]
        return cls(milp=milp, horizon=horizon, dt_s=dt_s, vehicles=vehicles,
                   models=list(models), n_d=n_d)

    # ------------------------------------------------------------------ access
    @property
    def dim(self) -> int:
        """Spatial dimension (2 or 3)."""
        return self.vehicles[0].dim

    @property
    def own(self) -> VehicleVars:
        """The controlled vehicle's variables."""
        return self.vehicles[0]

    @property
    def num_vehicles(self) -> int:
        """Vehicles in the subsystem."""
        return len(self.vehicles)

    def pairs(self) -> list[tuple[int, int]]:
        """All vehicle pairs ``(i, j)``, ``i < j``."""
        n = self.num_vehicles
        return [(i, j) for i in range(n) for j in range(i + 1, n)]

    def term(self, name: str) -> TermRecord:
        """The record of term ``name`` (created empty on first use)."""
        rec = self.terms.get(name)
        if rec is None:
            rec = TermRecord(name)
            self.terms[name] = rec
        return rec

    def add_objective(self, name: str, idx: ArrayLike, coefs: ArrayLike,
                      const: float = 0.0) -> None:
        """Add ``coefs . x[idx] + const`` to the objective under term ``name``."""
        i = np.asarray(idx, dtype=np.int64).ravel()
        c = np.broadcast_to(np.asarray(coefs, dtype=float), np.shape(idx)).ravel().copy()
        self.milp.add_cost(i, c, const)
        rec = self.term(name)
        rec.idx.append(i)
        rec.coefs.append(c)
        rec.const += float(const)

    def record(self, name: str, key: str, value: Any) -> None:
        """Store term-specific data (e.g. binaries) under ``terms[name].data[key]``."""
        data = self.term(name).data
        if key in data:
            prev = data[key]
            data[key] = (prev if isinstance(prev, list) else [prev]) + [value]
        else:
            data[key] = value

    # ----------------------------------------------------------------- results
    def solve(self, **kwargs: Any) -> MilpResult:
        """:meth:`Milp.solve` with the same keyword options."""
        return self.milp.solve(**kwargs)

    def term_values(self, x: ArrayLike) -> dict[str, float]:
        """Each term's objective contribution at ``x``."""
        return {name: rec.value(x) for name, rec in self.terms.items()}

    def positions(self, x: ArrayLike) -> FloatArray:
        """Predicted positions [m], shape ``(n_vehicles, N+1, dim)``."""
        xv = np.asarray(x, dtype=float)
        return np.stack([xv[v.pos] for v in self.vehicles])

    def velocities(self, x: ArrayLike) -> FloatArray:
        """Predicted Cartesian velocities [m/s], ``(n_vehicles, N+1, dim)`` (nan if none)."""
        xv = np.asarray(x, dtype=float)
        out = np.full((self.num_vehicles, self.horizon + 1, self.dim), np.nan)
        for n, v in enumerate(self.vehicles):
            if v.vel is not None:
                out[n] = xv[v.vel]
        return out

    def controls(self, x: ArrayLike, vehicle: int = 0) -> FloatArray:
        """Control sequence of ``vehicle``, shape ``(N, n_u)``."""
        return np.asarray(x, dtype=float)[self.vehicles[vehicle].ctrl]
