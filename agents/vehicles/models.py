"""Vehicle motion models of thesis sec. 2.4.1 for design and control.

Two kinds, each a frozen spec with its limits (Table 3.1 defaults) and its
discrete-time dynamics available both as numpy (simulation, checks) and as
CasADi expressions (the design NLP 3.31, any other optimizer):

* :class:`QuadrotorSpec` -- point-mass double integrator (2.23).
  State ``x = (x, y, z, vx, vy, vz)`` [m, m/s], input ``u = (ux, uy, uz)``
  [m/s^2]. Euler step (2.24); exact discretization (2.26) via
  :func:`double_integrator_exact`.
* :class:`FixedWingSpec` -- basic second-order airplane model (2.27) with a
  constant forward speed ``s``. State ``x = (x, y, z, phi, vz, omega)``
  [m, m, m, rad, m/s, rad/s], input ``u = (uz, uomega)`` [m/s^2, rad/s^2].
  Euler step (2.28).

Frame: local ENU [m] (x east, y north, z up); heading ``phi`` is measured from
the x axis counter-clockwise (``dx/dt = s cos phi``, ``dy/dt = s sin phi``).

Limits are per axis (boxes), as in the thesis: ``|v_i| <= v_max``,
``|u_i| <= u_max``. Heading ``phi`` is unbounded (no wrap is needed by the
smooth model; the MPC's PWA form wraps it itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

VehicleKind = Literal["quadrotor", "fixed_wing"]

QUADROTOR_STATE: tuple[str, ...] = ("x", "y", "z", "vx", "vy", "vz")
QUADROTOR_INPUT: tuple[str, ...] = ("ux", "uy", "uz")
FIXED_WING_STATE: tuple[str, ...] = ("x", "y", "z", "phi", "vz", "omega")
FIXED_WING_INPUT: tuple[str, ...] = ("uz", "uomega")


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _as_vector(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    return arr


@dataclass(frozen=True)
class QuadrotorSpec:
    """Quadrotor limits (Table 3.1) and double-integrator dynamics (2.23).

    Attributes:
        v_max_m_s: maximum speed per axis |v_x|, |v_y|, |v_z| [m/s].
        u_max_m_s2: maximum acceleration per axis [m/s^2].
    """

    v_max_m_s: float = 10.0
    u_max_m_s2: float = 3.0

    kind: ClassVar[VehicleKind] = "quadrotor"
    n_x: ClassVar[int] = 6
    n_u: ClassVar[int] = 3

    def __post_init__(self) -> None:
        _positive("v_max_m_s", self.v_max_m_s)
        _positive("u_max_m_s2", self.u_max_m_s2)

    @property
    def state_names(self) -> tuple[str, ...]:
        return QUADROTOR_STATE

    @property
    def input_names(self) -> tuple[str, ...]:
        return QUADROTOR_INPUT

    def position(self, x: ArrayLike) -> NDArray[np.float64]:
        """Position (x, y, z) [m] of state(s) ``x`` (..., 6)."""
        return np.asarray(x, dtype=float)[..., 0:3]

    def velocity_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bounds of the non-position states (vx, vy, vz) [m/s]."""
        v = np.full(3, self.v_max_m_s)
        return -v, v

    def input_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bounds of u = (ux, uy, uz) [m/s^2]."""
        u = np.full(3, self.u_max_m_s2)
        return -u, u

    def f(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """Continuous dynamics (2.23), numpy, one state (6,) and input (3,)."""
        xv = _as_vector("x", x, 6)
        uv = _as_vector("u", u, 3)
        return np.concatenate([xv[3:6], uv])

    def euler_step(self, x: ArrayLike, u: ArrayLike, dt_s: float) -> NDArray[np.float64]:
        """Euler step (2.24): ``x + dt f(x, u)``."""
        return np.asarray(x, dtype=float) + dt_s * self.f(x, u)

    def f_casadi(self, x: Any, u: Any, params: Any = None) -> Any:
        """(2.23) on CasADi symbols; ``params`` is unused (no model parameter)."""
        return ca.vertcat(x[3], x[4], x[5], u[0], u[1], u[2])

    def euler_step_casadi(self, x: Any, u: Any, dt_s: Any, params: Any = None) -> Any:
        """(2.24) on CasADi symbols; ``dt_s`` may be a number or a symbol."""
        return x + dt_s * self.f_casadi(x, u, params)

    def model_params(self) -> NDArray[np.float64]:
        """Numeric parameters the CasADi dynamics take (none for a quadrotor)."""
        return np.zeros(0)


@dataclass(frozen=True)
class FixedWingSpec:
    """Fixed-wing limits (Table 3.1) and second-order airplane model (2.27).

    Attributes:
        speed_m_s: constant forward speed s [m/s].
        vz_max_m_s: maximum climb/descent rate |v_z| [m/s].
        omega_max_rad_s: maximum turn rate |omega| [rad/s] (Table 3.1: 9 deg/s).
        uz_max_m_s2: maximum climb acceleration |u_z| [m/s^2].
        uomega_max_rad_s2: maximum angular acceleration |u_omega| [rad/s^2]
            (Table 3.1: 0.3 deg/s^2).
    """

    speed_m_s: float = 18.0
    vz_max_m_s: float = 2.0
    omega_max_rad_s: float = math.radians(9.0)
    uz_max_m_s2: float = 0.16
    uomega_max_rad_s2: float = math.radians(0.3)

    kind: ClassVar[VehicleKind] = "fixed_wing"
    n_x: ClassVar[int] = 6
    n_u: ClassVar[int] = 2

    def __post_init__(self) -> None:
        for name in ("speed_m_s", "vz_max_m_s", "omega_max_rad_s", "uz_max_m_s2",
                     "uomega_max_rad_s2"):
            _positive(name, float(getattr(self, name)))

    @property
    def state_names(self) -> tuple[str, ...]:
        return FIXED_WING_STATE

    @property
    def input_names(self) -> tuple[str, ...]:
        return FIXED_WING_INPUT

    def position(self, x: ArrayLike) -> NDArray[np.float64]:
        """Position (x, y, z) [m] of state(s) ``x`` (..., 6)."""
        return np.asarray(x, dtype=float)[..., 0:3]

    def velocity_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bounds of the non-position states (phi, vz, omega); phi is unbounded."""
        hi = np.array([np.inf, self.vz_max_m_s, self.omega_max_rad_s])
        return -hi, hi

    def input_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bounds of u = (uz [m/s^2], uomega [rad/s^2])."""
        u = np.array([self.uz_max_m_s2, self.uomega_max_rad_s2])
        return -u, u

    def f(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """Continuous dynamics (2.27), numpy, one state (6,) and input (2,)."""
        xv = _as_vector("x", x, 6)
        uv = _as_vector("u", u, 2)
        s = self.speed_m_s
        return np.array([s * math.cos(xv[3]), s * math.sin(xv[3]), xv[4], xv[5], uv[0], uv[1]])

    def euler_step(self, x: ArrayLike, u: ArrayLike, dt_s: float) -> NDArray[np.float64]:
        """Euler step (2.28): ``x + dt f(x, u)``."""
        return np.asarray(x, dtype=float) + dt_s * self.f(x, u)

    def f_casadi(self, x: Any, u: Any, params: Any = None) -> Any:
        """(2.27) on CasADi symbols; ``params[0]`` overrides the speed if given
        (lets a cached NLP take the speed as a parameter)."""
        s = self.speed_m_s if params is None else params[0]
        return ca.vertcat(s * ca.cos(x[3]), s * ca.sin(x[3]), x[4], x[5], u[0], u[1])

    def euler_step_casadi(self, x: Any, u: Any, dt_s: Any, params: Any = None) -> Any:
        """(2.28) on CasADi symbols."""
        return x + dt_s * self.f_casadi(x, u, params)

    def model_params(self) -> NDArray[np.float64]:
        """Numeric parameters the CasADi dynamics take: (speed_m_s,)."""
        return np.array([self.speed_m_s])


VehicleSpec = QuadrotorSpec | FixedWingSpec


def double_integrator_exact(dt_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact zero-order-hold discretization (2.26) of the quadrotor model (2.25).

    Returns:
        ``(A_d, B_d)`` with ``x[k+1] = A_d x[k] + B_d u[k]`` (the offset a_d is 0);
        shapes (6, 6) and (6, 3).
    """
    _positive("dt_s", dt_s)
    a = np.eye(6)
    a[0:3, 3:6] = dt_s * np.eye(3)
    b = np.vstack([0.5 * dt_s**2 * np.eye(3), dt_s * np.eye(3)])
    return a, b


def double_integrator_euler(dt_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Euler discretization (2.24) of (2.25) as matrices ``(A, B)``."""
    _positive("dt_s", dt_s)
    a = np.eye(6)
    a[0:3, 3:6] = dt_s * np.eye(3)
    b = np.vstack([np.zeros((3, 3)), dt_s * np.eye(3)])
    return a, b


def simulate_euler(spec: VehicleSpec, x0: ArrayLike, controls: ArrayLike,
                   dt_s: float) -> NDArray[np.float64]:
    """Roll the Euler model forward.

    Args:
        spec: vehicle model.
        x0: initial state (6,).
        controls: inputs (N, n_u).
        dt_s: step [s].

    Returns:
        States (N + 1, 6) including ``x0`` as row 0.
    """
    u = np.asarray(controls, dtype=float)
    if u.ndim != 2 or u.shape[1] != spec.n_u:
        raise ValueError(f"controls must have shape (N, {spec.n_u}), got {u.shape}")
    xs = np.empty((u.shape[0] + 1, spec.n_x))
    xs[0] = _as_vector("x0", x0, spec.n_x)
    for k in range(u.shape[0]):
        xs[k + 1] = spec.euler_step(xs[k], u[k], dt_s)
    return xs
