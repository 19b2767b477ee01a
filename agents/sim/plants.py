"""Simulated vehicles ("plants") that follow velocity commands (thesis sec. 4.4.1).

The MPC plans with simple models (double integrator 2.23, airplane 2.27) but
sends *velocity* set-points, the way the thesis drove Gazebo's ``/cmd_vel``.
The plants here are deliberately not the MPC's own models:

* :class:`RotorpyPlant` -- rotorpy's multirotor physics (rotor dynamics, drag)
  driven through its ``cmd_vel`` control abstraction, behind a small autopilot
  layer (set-point slew limit and velocity integral, as a real flight controller
  has; rotorpy's bare P loop saturates the motors on a velocity step and keeps a
  drag-induced steady-state error). Optional Dryden gusts. Integrated in
  ``substep_s`` steps (default 0.02 s, 50 Hz): its zero-order-hold attitude loop
  goes unstable at 0.1 s.
* :class:`PointMassPlant` -- first-order lag on the velocity command with
  per-axis speed and acceleration limits and process noise: cheap what-if runs.
* :class:`FixedWingPlant` -- the kinematics of (2.27)/(4.1) with first-order
  actuator lags on speed, climb rate and turn rate, the rate limits of Table 3.1,
  and wind drift.

Common interface (one ``step``)::

    plant.reset(PlantState(...))
    state = plant.step(VelocityCommand-like cmd, dt_s)

Random generators are always injected, so runs are reproducible for a seed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.sim.wind import DrydenGust

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlantState:
    """True vehicle state in the local ENU frame.

    Attributes:
        t_s: simulated time [s].
        pos_enu_m: position [m].
        vel_enu_m_s: inertial velocity [m/s].
        heading_rad: heading phi, CCW from east [rad] (yaw for a quadrotor).
        yaw_rate_rad_s: d(phi)/dt [rad/s].
    """

    t_s: float
    pos_enu_m: tuple[float, float, float]
    vel_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    heading_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0

    @property
    def pos(self) -> NDArray[np.float64]:
        return np.asarray(self.pos_enu_m, dtype=float)

    @property
    def vel(self) -> NDArray[np.float64]:
        return np.asarray(self.vel_enu_m_s, dtype=float)


@dataclass(frozen=True)
class PlantCommand:
    """A velocity set-point (fields as :class:`agents.protocol.messages.VelocityCommand`).

    Attributes:
        vel_enu_m_s: quadrotor velocity set-point; fixed-wing uses only [2] (v_z).
        yaw_rate_rad_s: fixed-wing turn-rate set-point omega_phi.
        speed_m_s: fixed-wing airspeed set-point s (None: nominal).
    """

    vel_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rate_rad_s: float = 0.0
    speed_m_s: float | None = None

    @classmethod
    def of(cls, cmd: Any) -> PlantCommand:
        """From any object with the same attribute names (e.g. a VelocityCommand)."""
        if isinstance(cmd, PlantCommand):
            return cmd
        v = tuple(float(x) for x in cmd.vel_enu_m_s)
        if len(v) != 3 or not all(math.isfinite(x) for x in v):
            raise ValueError(f"vel_enu_m_s must be 3 finite numbers, got {cmd.vel_enu_m_s!r}")
        return cls((v[0], v[1], v[2]), float(getattr(cmd, "yaw_rate_rad_s", 0.0)),
                   getattr(cmd, "speed_m_s", None))  # fmt: skip


class Plant(Protocol):
    """What the world process steps."""

    def reset(self, state: PlantState) -> None: ...

    def step(self, cmd: PlantCommand, dt_s: float) -> PlantState: ...

    @property
    def state(self) -> PlantState: ...


def _tuple3(a: ArrayLike) -> tuple[float, float, float]:
    x = np.asarray(a, dtype=float).reshape(3)
    return (float(x[0]), float(x[1]), float(x[2]))


def _check_dt(dt_s: float) -> None:
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s must be a finite number > 0, got {dt_s!r}")


# --------------------------------------------------------------------- point mass


@dataclass(frozen=True)
class PointMassOptions:
    """Point mass with a first-order velocity lag.

    Attributes:
        tau_s: velocity time constant [s].
        v_max_m_s: per-axis speed limit of the set-point [m/s].
        a_max_m_s2: per-axis acceleration limit [m/s^2].
        noise_m_s2: process noise, std of a white acceleration [m/s^2]
            (velocity random walk sigma*sqrt(dt)).
    """

    tau_s: float = 0.5
    v_max_m_s: float = 8.0
    a_max_m_s2: float = 3.0
    noise_m_s2: float = 0.05


class PointMassPlant:
    """Velocity-commanded point mass: ``dv/dt = (sat(v_cmd) - v)/tau``, limited."""

    def __init__(self, initial: PlantState, *, options: PointMassOptions | None = None,
                 rng: np.random.Generator) -> None:  # fmt: skip
        self.options = options or PointMassOptions()
        self._rng = rng
        self._state = initial

    @property
    def state(self) -> PlantState:
        return self._state

    def reset(self, state: PlantState) -> None:
        self._state = state

    def step(self, cmd: PlantCommand, dt_s: float) -> PlantState:
        _check_dt(dt_s)
        o = self.options
        s = self._state
        v0 = s.vel
        v_cmd = np.clip(np.asarray(PlantCommand.of(cmd).vel_enu_m_s), -o.v_max_m_s, o.v_max_m_s)
        decay = math.exp(-dt_s / o.tau_s)
        dv = (v_cmd - v0) * (1.0 - decay)
        dv = np.clip(dv, -o.a_max_m_s2 * dt_s, o.a_max_m_s2 * dt_s)
        v1 = v0 + dv
        if o.noise_m_s2 > 0.0:
            v1 = v1 + o.noise_m_s2 * math.sqrt(dt_s) * self._rng.standard_normal(3)
        p1 = s.pos + 0.5 * (v0 + v1) * dt_s
        heading = math.atan2(v1[1], v1[0]) if math.hypot(v1[0], v1[1]) > 0.2 else s.heading_rad
        self._state = PlantState(s.t_s + dt_s, _tuple3(p1), _tuple3(v1), heading,
                                 (heading - s.heading_rad) / dt_s)  # fmt: skip
        return self._state


# --------------------------------------------------------------------- rotorpy


@dataclass(frozen=True)
class RotorpyOptions:
    """rotorpy multirotor behind a velocity autopilot.

    Attributes:
        substep_s: physics / inner-loop step [s]; <= 0.05 (0.1 s is unstable).
        slew_m_s2: set-point slew limit (norm) [m/s^2]: how fast the autopilot
            moves its velocity set-point towards the command.
        ki_1_s: integral gain of the velocity loop [1/s] (removes drag offset).
        v_max_m_s: per-axis limit of the set-point [m/s].
        aero: rotorpy aerodynamic drag on.
        wind_mean_m_s: mean wind (ENU) [m/s] seen by the airframe.
        gust_sigma_m_s: Dryden gust intensity per axis [m/s]; 0 disables gusts.
        integrator: keyword arguments for scipy's solve_ivp inside rotorpy.
            RK23 with loose tolerances gives the same trajectory as rotorpy's
            default RK45 here to centimetres at about half the CPU.
    """

    substep_s: float = 0.02
    slew_m_s2: float = 3.0
    ki_1_s: float = 1.0
    v_max_m_s: float = 8.0
    aero: bool = True
    wind_mean_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma_m_s: float = 0.0
    integrator: dict[str, Any] = field(
        default_factory=lambda: {"method": "RK23", "rtol": 1e-2, "atol": 1e-2}
    )

    def __post_init__(self) -> None:
        if not 0.0 < self.substep_s <= 0.05:
            raise ValueError(f"substep_s must be in (0, 0.05] s, got {self.substep_s}")


class RotorpyPlant:
    """rotorpy ``Multirotor`` (AscTec Hummingbird parameters) following velocity set-points."""

    def __init__(self, initial: PlantState, *, options: RotorpyOptions | None = None,
                 rng: np.random.Generator,
                 quad_params: dict[str, Any] | None = None) -> None:  # fmt: skip
        from rotorpy.vehicles.hummingbird_params import quad_params as default_params
        from rotorpy.vehicles.multirotor import Multirotor

        self.options = options or RotorpyOptions()
        self._params = dict(quad_params or default_params)
        self._params["motor_noise_std"] = 0.0  # rotorpy would draw it from the global RNG
        self._rng = rng
        self._mr = Multirotor(self._params, control_abstraction="cmd_vel", aero=self.options.aero,
                              integrator_kwargs=dict(self.options.integrator))  # fmt: skip
        self._hover = math.sqrt(self._params["mass"] * 9.81 / (self._params["num_rotors"]
                                                                 * self._params["k_eta"]))
        o = self.options
        self._gust = (DrydenGust(sigma_m_s=o.gust_sigma_m_s, rng=rng)
                      if o.gust_sigma_m_s > 0.0 else None)  # fmt: skip
        self._t_acc = 0.0
        self.reset(initial)

    def reset(self, state: PlantState) -> None:
        yaw = state.heading_rad
        self._rs: dict[str, NDArray[np.float64]] = {
            "x": state.pos.copy(),
            "v": state.vel.copy(),
            "q": np.array([0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)]),
            "w": np.zeros(3),
            "wind": np.asarray(self.options.wind_mean_m_s, dtype=float).copy(),
            "rotor_speeds": np.full(self._params["num_rotors"], self._hover),
        }
        self._setpoint = state.vel.copy()
        self._integral = np.zeros(3)
        self._state = state

    @property
    def state(self) -> PlantState:
        return self._state

    def _publish_state(self, t_s: float) -> PlantState:
        rs = self._rs
        qx, qy, qz, qw = (float(x) for x in rs["q"])
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        # body yaw rate ~ world z rate for small tilt
        return PlantState(t_s, _tuple3(rs["x"]), _tuple3(rs["v"]), yaw, float(rs["w"][2]))

    def step(self, cmd: PlantCommand, dt_s: float) -> PlantState:
        _check_dt(dt_s)
        o = self.options
        target = np.clip(np.asarray(PlantCommand.of(cmd).vel_enu_m_s), -o.v_max_m_s, o.v_max_m_s)
        n = max(1, math.ceil(dt_s / o.substep_s - 1e-9))
        h = dt_s / n
        for _ in range(n):
            d = target - self._setpoint
            nd = float(np.linalg.norm(d))
            lim = o.slew_m_s2 * h
            self._setpoint = target.copy() if nd <= lim else self._setpoint + d * (lim / nd)
            self._integral += (self._setpoint - self._rs["v"]) * h
            if self._gust is not None:
                self._rs["wind"] = np.asarray(o.wind_mean_m_s) + self._gust.step(h)
            control = {"cmd_v": self._setpoint + o.ki_1_s * self._integral}
            self._rs = self._mr.step(self._rs, control, h)
            if not np.all(np.isfinite(self._rs["x"])):
                raise FloatingPointError("rotorpy state diverged (non-finite position)")
        self._state = self._publish_state(self._state.t_s + dt_s)
        return self._state


# --------------------------------------------------------------------- fixed wing


@dataclass(frozen=True)
class FixedWingOptions:
    """Fixed-wing kinematics (2.27) with actuator lags (not the MPC's model).

    Attributes:
        speed_m_s: nominal airspeed s [m/s] (Table 3.1: 18).
        vz_max_m_s: climb-rate limit [m/s].
        omega_max_rad_s: turn-rate limit [rad/s] (Table 3.1: 9 deg/s).
        uz_max_m_s2: climb acceleration limit [m/s^2].
        uomega_max_rad_s2: turn acceleration limit [rad/s^2] (Table 3.1: 0.3 deg/s^2).
        tau_vz_s, tau_omega_s, tau_speed_s: first-order lags of the autopilot [s].
        wind_m_s: wind (ENU) [m/s]: the airframe drifts with it.
        substep_s: integration step [s].
    """

    speed_m_s: float = 18.0
    vz_max_m_s: float = 2.0
    omega_max_rad_s: float = math.radians(9.0)
    uz_max_m_s2: float = 0.16
    uomega_max_rad_s2: float = math.radians(0.3)
    tau_vz_s: float = 1.0
    tau_omega_s: float = 1.5
    tau_speed_s: float = 3.0
    wind_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    substep_s: float = 0.05


class FixedWingPlant:
    """``dx = s cos(phi) + w_x, dy = s sin(phi) + w_y, dz = v_z``; v_z, omega, s lag commands."""

    def __init__(self, initial: PlantState, *, options: FixedWingOptions | None = None,
                 rng: np.random.Generator) -> None:  # fmt: skip
        self.options = options or FixedWingOptions()
        self._rng = rng
        self.reset(initial)

    def reset(self, state: PlantState) -> None:
        self._phi = state.heading_rad
        self._vz = float(state.vel_enu_m_s[2])
        self._omega = state.yaw_rate_rad_s
        horiz = math.hypot(state.vel_enu_m_s[0], state.vel_enu_m_s[1])
        self._speed = horiz if horiz > 1.0 else self.options.speed_m_s
        self._pos = state.pos.copy()
        self._state = self._make(state.t_s)

    @property
    def state(self) -> PlantState:
        return self._state

    def _make(self, t_s: float) -> PlantState:
        w = self.options.wind_m_s
        vel = (self._speed * math.cos(self._phi) + w[0], self._speed * math.sin(self._phi) + w[1],
               self._vz + w[2])  # fmt: skip
        return PlantState(t_s, _tuple3(self._pos), vel, self._phi, self._omega)

    @staticmethod
    def _lag(x: float, target: float, tau: float, rate_max: float, h: float) -> float:
        dx = (target - x) * (1.0 - math.exp(-h / tau))
        return x + max(-rate_max * h, min(rate_max * h, dx))

    def step(self, cmd: PlantCommand, dt_s: float) -> PlantState:
        _check_dt(dt_s)
        o = self.options
        c = PlantCommand.of(cmd)
        vz_cmd = max(-o.vz_max_m_s, min(o.vz_max_m_s, c.vel_enu_m_s[2]))
        om_cmd = max(-o.omega_max_rad_s, min(o.omega_max_rad_s, c.yaw_rate_rad_s))
        s_cmd = o.speed_m_s if c.speed_m_s is None else float(c.speed_m_s)
        n = max(1, math.ceil(dt_s / o.substep_s - 1e-9))
        h = dt_s / n
        w = o.wind_m_s
        for _ in range(n):
            self._vz = self._lag(self._vz, vz_cmd, o.tau_vz_s, o.uz_max_m_s2, h)
            self._omega = self._lag(self._omega, om_cmd, o.tau_omega_s, o.uomega_max_rad_s2, h)
            self._speed = self._lag(self._speed, s_cmd, o.tau_speed_s, 1.0, h)
            phi_mid = self._phi + 0.5 * h * self._omega
            self._pos += h * np.array([self._speed * math.cos(phi_mid) + w[0],
                                       self._speed * math.sin(phi_mid) + w[1], self._vz + w[2]])
            self._phi = math.remainder(self._phi + h * self._omega, 2.0 * math.pi)
        self._state = self._make(self._state.t_s + dt_s)
        return self._state


# --------------------------------------------------------------------- factory


def make_plant(vehicle: Any, plant: str, *, rng: np.random.Generator, t0_s: float = 0.0,
               wind_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
               gust_sigma_m_s: float = 0.0) -> Plant:  # fmt: skip
    """Build the plant for a scenario vehicle (``agents.protocol.scenario`` types).

    Args:
        vehicle: a scenario ``Quadrotor`` or ``FixedWing``.
        plant: ``"rotorpy"``, ``"point_mass"`` or ``"fixed_wing"`` (the vehicle's own
            ``plant`` field wins if set). A fixed-wing vehicle always flies the
            fixed-wing plant.
        wind_m_s: wind the airframe feels (not the puff's advection wind unless given).
    """
    chosen = getattr(vehicle, "plant", None) or plant
    start = _tuple3(vehicle.start)
    if vehicle.kind == "fixed_wing" or chosen == "fixed_wing":
        heading = math.radians(float(getattr(vehicle, "heading_deg", 0.0)))
        opts = FixedWingOptions(
            speed_m_s=float(getattr(vehicle, "speed", 18.0)),
            vz_max_m_s=float(getattr(vehicle, "vz_max", 2.0)),
            omega_max_rad_s=math.radians(float(getattr(vehicle, "omega_max", 9.0))),
            uz_max_m_s2=float(getattr(vehicle, "uz_max", 0.16)),
            uomega_max_rad_s2=math.radians(float(getattr(vehicle, "uomega_max", 0.3))),
            wind_m_s=wind_m_s,
        )
        vel = (opts.speed_m_s * math.cos(heading), opts.speed_m_s * math.sin(heading), 0.0)
        return FixedWingPlant(PlantState(t0_s, start, vel, heading), options=opts, rng=rng)
    v_max = float(getattr(vehicle, "v_max", 8.0))
    u_max = float(getattr(vehicle, "u_max", 3.0))
    init = PlantState(t0_s, start)
    if chosen == "point_mass":
        return PointMassPlant(init, options=PointMassOptions(v_max_m_s=v_max, a_max_m_s2=u_max),
                              rng=rng)  # fmt: skip
    if chosen == "rotorpy":
        ro = RotorpyOptions(v_max_m_s=v_max, slew_m_s2=u_max, wind_mean_m_s=wind_m_s,
                            gust_sigma_m_s=gust_sigma_m_s)  # fmt: skip
        return RotorpyPlant(init, options=ro, rng=rng)
    raise ValueError(f"unknown plant {chosen!r} (rotorpy, point_mass, fixed_wing)")


__all__ = [
    "FixedWingOptions", "FixedWingPlant", "Plant", "PlantCommand", "PlantState", "PointMassOptions",
    "PointMassPlant", "RotorpyOptions", "RotorpyPlant", "make_plant",
]  # fmt: skip
