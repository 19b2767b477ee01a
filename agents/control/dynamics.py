"""Double-integrator vehicle models for the MILP MPC, thesis sec. 2.4.1 (2.23)-(2.26).

A quadrotor is a point mass ``p'' = u`` with per-axis box limits
``|v_a| <= v_max[a]``, ``|u_a| <= u_max[a]``, in 2D or 3D. Two discretizations:

* ``"euler"`` (2.24): ``p+ = p + dt v``, ``v+ = v + dt u``;
* ``"exact"`` (2.26): ``p+ = p + dt v + dt^2/2 u``, ``v+ = v + dt u``.

:class:`DoubleIntegrator` implements the :class:`VehicleModel` protocol that the
subsystem problem (:mod:`agents.control.problem`) uses for every vehicle kind:
``add_to(milp, horizon=N, dt_s=dt, x0=state)`` adds the vehicle's columns and
dynamics rows and returns a :class:`VehicleVars` with position indices of shape
``(N+1, dim)``. The fixed-wing PWA model (``agents/control/fixed_wing.py``) plugs
in through the same protocol.

Positions get *reachability bounds*: interval propagation of the dynamics from
the (fixed) initial state with the box limits, intersected with an optional
domain box. They are implied by the constraints (so the optimum is unchanged)
but make the Big-M constants of every distance-based logic term (2.14)
tight instead of domain-sized.

If the measured initial speed exceeds ``v_max`` (plant overshoot, noise), the
velocity bound at step ``k`` is relaxed to ``max(v_max, |v0| - k dt u_max)`` --
"brake as hard as possible" -- so that the model stays feasible instead of
failing the step.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.control.milp import INF, Milp

Discretization = Literal["exact", "euler"]
IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class VehicleVars:
    """Column indices of one vehicle in a subsystem MILP.

    Attributes:
        kind: vehicle kind (``"quadrotor"``, ``"fixed_wing"``).
        pos: position columns, shape ``(N+1, dim)`` [m]; row 0 is the fixed
            initial position.
        vel: velocity columns ``(N+1, dim)`` [m/s] (``None`` if the model has
            no Cartesian velocity state).
        ctrl: control-input columns, shape ``(N, n_u)``.
        effort: columns whose L1 norm is the control effort (usually ``ctrl``).
        extra: model-specific columns (heading, partition binaries, ...).
    """

    kind: str
    pos: IntArray
    vel: IntArray | None
    ctrl: IntArray
    effort: IntArray
    extra: dict[str, IntArray] = field(default_factory=dict)

    @property
    def horizon(self) -> int:
        """Prediction horizon N."""
        return int(self.pos.shape[0] - 1)

    @property
    def dim(self) -> int:
        """Spatial dimension of ``pos`` (2 or 3)."""
        return int(self.pos.shape[1])


@runtime_checkable
class VehicleModel(Protocol):
    """A vehicle model the subsystem MPC can add to its MILP.

    ``kind`` and ``dim`` are read-only, so frozen dataclasses implement it.
    """

    @property
    def kind(self) -> str:
        """Vehicle kind label (``"quadrotor"``, ``"fixed_wing"``)."""
        ...

    @property
    def dim(self) -> int:
        """Spatial dimension of the position (2 or 3)."""
        ...

    def add_to(self, milp: Milp, *, horizon: int, dt_s: float, x0: ArrayLike,
               pos_lb: ArrayLike | None = None,
               pos_ub: ArrayLike | None = None) -> VehicleVars:
        """Add columns and dynamics rows for ``horizon`` steps from state ``x0``."""
        ...


def _per_axis(value: float | tuple[float, ...] | ArrayLike, dim: int, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    arr = np.full(dim, float(arr)) if arr.ndim == 0 else arr.astype(float)
    if arr.shape != (dim,):
        raise ValueError(f"{name} must be a scalar or have {dim} entries, got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be finite and > 0 per axis, got {arr}")
    return arr


def double_integrator_matrices(
    dt_s: float, *, dim: int = 3, discretization: Discretization = "exact"
) -> tuple[FloatArray, FloatArray]:
    """Discrete-time ``(A, B)`` of the double integrator, state ``(p, v)``.

    Args:
        dt_s: step size [s].
        dim: 2 or 3.
        discretization: ``"exact"`` (2.26) or ``"euler"`` (2.24).

    Returns:
        ``A`` of shape ``(2 dim, 2 dim)`` and ``B`` of shape ``(2 dim, dim)``.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    eye = np.eye(dim)
    a = np.block([[eye, dt_s * eye], [np.zeros((dim, dim)), eye]])
    if discretization == "exact":
        b = np.vstack([0.5 * dt_s**2 * eye, dt_s * eye])
    elif discretization == "euler":
        b = np.vstack([np.zeros((dim, dim)), dt_s * eye])
    else:
        raise ValueError(f"unknown discretization {discretization!r}")
    return a, b


@dataclass(frozen=True)
class DoubleIntegratorSpec:
    """Per-axis limits of a point-mass vehicle (control side).

    Attributes:
        v_max_m_s: speed limit per axis [m/s] (scalar or one per axis).
        u_max_m_s2: acceleration limit per axis [m/s^2] (scalar or one per axis).
        dim: 2 or 3.
    """

    v_max_m_s: float | tuple[float, ...] = 8.0
    u_max_m_s2: float | tuple[float, ...] = 3.0
    dim: int = 3

    def __post_init__(self) -> None:
        if self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {self.dim}")
        _per_axis(self.v_max_m_s, self.dim, "v_max_m_s")
        _per_axis(self.u_max_m_s2, self.dim, "u_max_m_s2")

    @cached_property
    def v_max(self) -> FloatArray:
        """Speed limit per axis [m/s], shape ``(dim,)`` (read-only)."""
        out = _per_axis(self.v_max_m_s, self.dim, "v_max_m_s")
        out.setflags(write=False)
        return out

    @cached_property
    def u_max(self) -> FloatArray:
        """Acceleration limit per axis [m/s^2], shape ``(dim,)`` (read-only)."""
        out = _per_axis(self.u_max_m_s2, self.dim, "u_max_m_s2")
        out.setflags(write=False)
        return out

    @classmethod
    def from_spec(cls, spec: object, *, dim: int = 3) -> DoubleIntegratorSpec:
        """From any spec with ``v_max_m_s``/``u_max_m_s2`` (e.g. ``QuadrotorSpec``)."""
        v = getattr(spec, "v_max_m_s", None)
        u = getattr(spec, "u_max_m_s2", None)
        if v is None or u is None:
            raise ValueError("spec needs v_max_m_s and u_max_m_s2 attributes")
        return cls(v_max_m_s=v, u_max_m_s2=u, dim=dim)


_BOUNDS_CACHE: OrderedDict[bytes, tuple[FloatArray, ...]] = OrderedDict()
_BOUNDS_CACHE_SIZE = 64


def _cached_bounds(x: FloatArray, horizon: int, dt_s: float, vm: FloatArray, um: FloatArray,
                   discretization: Discretization) -> tuple[FloatArray, ...]:
    """:func:`reachable_bounds` memoized on its inputs (every controller of a
    team and every heuristic LP of a step builds the same vehicles); copies."""
    key = b"".join([x.tobytes(), vm.tobytes(), um.tobytes(),
                    np.array([horizon, dt_s]).tobytes(), discretization.encode()])
    hit = _BOUNDS_CACHE.get(key)
    if hit is None:
        hit = reachable_bounds(x, horizon=horizon, dt_s=dt_s, v_max=vm, u_max=um,
                               discretization=discretization)
        _BOUNDS_CACHE[key] = hit
        if len(_BOUNDS_CACHE) > _BOUNDS_CACHE_SIZE:
            _BOUNDS_CACHE.popitem(last=False)
    else:
        _BOUNDS_CACHE.move_to_end(key)
    return tuple(a.copy() for a in hit)


def reachable_bounds(
    x0: ArrayLike,
    *,
    horizon: int,
    dt_s: float,
    v_max: ArrayLike,
    u_max: ArrayLike,
    discretization: Discretization = "exact",
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per-step interval bounds of position and velocity reachable from ``x0``.

    Interval propagation of the box-limited double integrator; every trajectory
    satisfying the model's constraints lies inside these boxes.

    Args:
        x0: initial state ``(p, v)``, shape ``(2 dim,)``.
        horizon: N.
        dt_s: step [s].
        v_max, u_max: per-axis limits, shape ``(dim,)``.
        discretization: ``"exact"`` or ``"euler"``.

    Returns:
        ``(p_lo, p_hi, v_lo, v_hi)``, each of shape ``(N+1, dim)``; the velocity
        bounds include the "brake as hard as possible" relaxation for
        ``|v0| > v_max``.
    """
    x = np.asarray(x0, dtype=float)
    dim = x.size // 2
    vm = np.broadcast_to(np.asarray(v_max, dtype=float), (dim,))
    um = np.broadcast_to(np.asarray(u_max, dtype=float), (dim,))
    v0 = x[dim:]
    k = np.arange(horizon + 1, dtype=float)[:, None]
    ramp = k * dt_s * um[None, :]
    v_lim = np.maximum(vm[None, :], np.abs(v0)[None, :] - ramp)
    # v_hi[k] = min_{j<=k} (lim_j + (k - j) dt u_max), lim_0 = v0: a min-plus scan
    up = v_lim.copy()
    up[0] = v0
    v_hi = np.minimum.accumulate(up - ramp, axis=0) + ramp
    v_hi = np.minimum(v_hi, np.where(k > 0, v_lim, np.inf))
    dn = -v_lim
    dn[0] = v0
    v_lo = np.maximum.accumulate(dn + ramp, axis=0) - ramp
    v_lo = np.maximum(v_lo, np.where(k > 0, -v_lim, -np.inf))
    p0 = x[:dim][None, :]
    if discretization == "euler":
        inc_lo, inc_hi = dt_s * v_lo[:-1], dt_s * v_hi[:-1]
    else:
        # p+ = p + dt (v + v+)/2 for the exact discretization
        inc_lo = 0.5 * dt_s * (v_lo[:-1] + v_lo[1:])
        inc_hi = 0.5 * dt_s * (v_hi[:-1] + v_hi[1:])
    p_lo = np.concatenate([p0, p0 + np.cumsum(inc_lo, axis=0)])
    p_hi = np.concatenate([p0, p0 + np.cumsum(inc_hi, axis=0)])
    return p_lo, p_hi, v_lo, v_hi


def add_double_integrator(
    milp: Milp,
    *,
    horizon: int,
    dt_s: float,
    x0: ArrayLike,
    v_max: ArrayLike,
    u_max: ArrayLike,
    discretization: Discretization = "exact",
    pos_lb: ArrayLike | None = None,
    pos_ub: ArrayLike | None = None,
    kind: str = "quadrotor",
) -> VehicleVars:
    """Add one double-integrator vehicle over ``horizon`` steps to ``milp``.

    Columns: ``pos``/``vel`` of shape ``(N+1, dim)`` (step 0 fixed to ``x0``),
    ``ctrl`` of shape ``(N, dim)`` with ``|u| <= u_max``. Rows: ``2 N dim``
    equalities (one per state component and step).

    Args:
        milp: model to extend.
        horizon: N >= 1.
        dt_s: step [s].
        x0: initial state ``(p, v)`` of shape ``(2 dim,)`` [m, m/s].
        v_max, u_max: per-axis limits [m/s], [m/s^2].
        discretization: ``"exact"`` (2.26) or ``"euler"`` (2.24).
        pos_lb, pos_ub: optional domain box [m], shape ``(dim,)``, applied for
            steps ``k >= 1`` (a step whose reachable box misses the domain on an
            axis keeps only the reachable bound there).
        kind: label stored in the returned :class:`VehicleVars`.

    Returns:
        The vehicle's :class:`VehicleVars`.
    """
    x = np.asarray(x0, dtype=float).ravel()
    if x.size not in (4, 6):
        raise ValueError(f"x0 must have 4 (2D) or 6 (3D) entries, got {x.size}")
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x0 must be finite")
    dim = x.size // 2
    n = horizon
    vm = _per_axis(v_max, dim, "v_max")
    um = _per_axis(u_max, dim, "u_max")
    p_lo, p_hi, v_lo, v_hi = _cached_bounds(x, n, float(dt_s), vm, um, discretization)
    if pos_lb is not None or pos_ub is not None:
        dlo = np.broadcast_to(np.asarray(-INF if pos_lb is None else pos_lb, float), (dim,))
        dhi = np.broadcast_to(np.asarray(INF if pos_ub is None else pos_ub, float), (dim,))
        lo = np.maximum(p_lo[1:], dlo)
        hi = np.minimum(p_hi[1:], dhi)
        ok = lo <= hi
        p_lo[1:] = np.where(ok, lo, p_lo[1:])
        p_hi[1:] = np.where(ok, hi, p_hi[1:])
    pos = milp.add_vars((n + 1, dim), lb=p_lo, ub=p_hi)
    vel = milp.add_vars((n + 1, dim), lb=v_lo, ub=v_hi)
    ctrl = milp.add_vars((n, dim), lb=-um, ub=um)
    # p[k+1] - p[k] - dt v[k] - c u[k] = 0 ; v[k+1] - v[k] - dt u[k] = 0
    cu = 0.5 * dt_s**2 if discretization == "exact" else 0.0
    p_idx = np.stack([pos[1:], pos[:-1], vel[:-1], ctrl], axis=-1).reshape(-1, 4)
    p_cof = np.array([1.0, -1.0, -dt_s, -cu])
    if cu == 0.0:
        p_idx, p_cof = p_idx[:, :3], p_cof[:3]
    milp.add_rows(p_idx, p_cof, lb=0.0, ub=0.0)
    v_idx = np.stack([vel[1:], vel[:-1], ctrl], axis=-1).reshape(-1, 3)
    milp.add_rows(v_idx, np.array([1.0, -1.0, -dt_s]), lb=0.0, ub=0.0)
    return VehicleVars(kind=kind, pos=pos, vel=vel, ctrl=ctrl, effort=ctrl)


@dataclass(frozen=True)
class DoubleIntegrator:
    """Double-integrator :class:`VehicleModel` (quadrotor), 2D or 3D.

    Attributes:
        spec: per-axis limits and dimension.
        discretization: ``"exact"`` (2.26) or ``"euler"`` (2.24; used by the
            thesis' patrol scenario, sec. 4.5.3).
        kind: vehicle kind label.
    """

    spec: DoubleIntegratorSpec = field(default_factory=DoubleIntegratorSpec)
    discretization: Discretization = "exact"
    kind: str = "quadrotor"

    @property
    def dim(self) -> int:
        """Spatial dimension."""
        return self.spec.dim

    def matrices(self, dt_s: float) -> tuple[FloatArray, FloatArray]:
        """``(A, B)`` for step ``dt_s``."""
        return double_integrator_matrices(dt_s, dim=self.dim, discretization=self.discretization)

    def step(self, x: ArrayLike, u: ArrayLike, dt_s: float) -> FloatArray:
        """One discrete step ``A x + B u`` (numpy)."""
        a, b = self.matrices(dt_s)
        return a @ np.asarray(x, dtype=float) + b @ np.asarray(u, dtype=float)

    def add_to(self, milp: Milp, *, horizon: int, dt_s: float, x0: ArrayLike,
               pos_lb: ArrayLike | None = None,
               pos_ub: ArrayLike | None = None) -> VehicleVars:
        """See :func:`add_double_integrator`."""
        if np.asarray(x0).size != 2 * self.dim:
            raise ValueError(f"x0 must have {2 * self.dim} entries for dim={self.dim}")
        return add_double_integrator(
            milp, horizon=horizon, dt_s=dt_s, x0=x0, v_max=self.spec.v_max,
            u_max=self.spec.u_max, discretization=self.discretization,
            pos_lb=pos_lb, pos_ub=pos_ub, kind=self.kind,
        )
