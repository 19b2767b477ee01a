"""Simulated vehicles ("plants") that follow velocity commands (thesis sec. 4.4.1).

The MPC plans with simple models (double integrator 2.23, airplane 2.27) but
sends *velocity* set-points, the way the thesis drove Gazebo's ``/cmd_vel``.
The plants here are deliberately not the MPC's own models:

* :class:`RotorpyPlant` -- rotorpy's multirotor physics (rotor dynamics, drag)
  driven through its ``cmd_vel`` control abstraction, behind a small autopilot
  layer (set-point slew limit, set-point filter, descent limit and velocity
  integral, as a real flight controller has; rotorpy's bare P loop saturates
  the motors on a velocity step, keeps a drag-induced steady-state error and
  tumbles on set-point reversals). Optional Dryden gusts. Control at
  ``substep_s`` (default 0.02 s, 50 Hz: the zero-order-hold attitude loop
  oscillates from 0.0625 s); rotorpy's equations (:class:`RotorpyModel`)
  stepped with fixed-step RK4 and an exact motor lag, ~40x cheaper than
  rotorpy's ``solve_ivp`` step (docs/numerics.md, "Simulation plants").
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
from typing import Any, Literal, Protocol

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
        substep_s: control period [s]: rotorpy's ``cmd_vel`` loop (velocity P,
            SE(3) attitude PD, allocation) is evaluated once per substep and its
            motor-speed command held, exactly as rotorpy's ``Multirotor.step``
            holds it over one call. Must be <= 0.05: the zero-order-hold attitude
            loop (``kd_att = 46.6 1/s``) starts to oscillate at 0.0625 s.
        rk4_steps: fixed RK4 steps of the rigid body per substep (``integrator="rk4"``).
        integrator: ``"rk4"`` (default): rotorpy's equations of motion stepped
            with classical RK4, the first-order motor lag solved exactly over
            the held command (see docs/numerics.md, "Simulation plants");
            ``"solve_ivp"``: rotorpy's own ``Multirotor.step`` (scipy
            ``solve_ivp`` each substep, ~30x the CPU), the reference.
        solve_ivp_kwargs: keyword arguments for scipy's ``solve_ivp`` in the
            ``"solve_ivp"`` path; empty: rotorpy's default (RK45, rtol 1e-3).
        slew_m_s2: set-point slew limit (norm) [m/s^2]: how fast the autopilot
            moves its velocity set-point towards the command.
        smooth_s: time constant [s] of a first-order filter after the slew
            limit; it bounds the set-point jerk by ``2 slew_m_s2 / smooth_s``.
            0 disables it (then set-point reversals make rotorpy's controller
            saturate the mixer and tumble the vehicle; docs/numerics.md).
        ki_1_s: integral gain of the velocity loop [1/s] (removes drag offset).
        v_max_m_s: per-axis limit of the set-point [m/s].
        vz_down_max_m_s: descent-rate limit of the set-point [m/s] (a real
            autopilot's, e.g. PX4 ``MPC_Z_VEL_MAX_DN``): in a fast descent the
            Hummingbird's induced-inflow lift leaves its rotors too little
            speed margin for attitude control.
        aero: rotorpy aerodynamic drag on.
        wind_mean_m_s: mean wind (ENU) [m/s] seen by the airframe.
        gust_sigma_m_s: Dryden gust intensity per axis [m/s]; 0 disables gusts.
    """

    substep_s: float = 0.02
    rk4_steps: int = 1
    integrator: Literal["rk4", "solve_ivp"] = "rk4"
    solve_ivp_kwargs: dict[str, Any] = field(default_factory=dict)
    slew_m_s2: float = 3.0
    smooth_s: float = 0.3
    ki_1_s: float = 1.0
    v_max_m_s: float = 8.0
    vz_down_max_m_s: float = 3.0
    aero: bool = True
    wind_mean_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma_m_s: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.substep_s <= 0.05:
            raise ValueError(f"substep_s must be in (0, 0.05] s, got {self.substep_s}")
        if self.rk4_steps < 1:
            raise ValueError(f"rk4_steps must be >= 1, got {self.rk4_steps}")
        if self.smooth_s < 0.0 or self.vz_down_max_m_s <= 0.0:
            raise ValueError("smooth_s must be >= 0 and vz_down_max_m_s > 0")
        if self.integrator not in ("rk4", "solve_ivp"):
            raise ValueError(f"integrator must be 'rk4' or 'solve_ivp', got {self.integrator!r}")


_Vec3 = tuple[float, float, float]


def _quat_to_matrix(q0: float, q1: float, q2: float, q3: float) -> tuple[float, ...]:
    """Row-major rotation matrix of quaternion ``[i, j, k, w]`` (normalized first, as scipy)."""
    s = 2.0 / (q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    xx, yy, zz = s * q0 * q0, s * q1 * q1, s * q2 * q2
    xy, xz, yz = s * q0 * q1, s * q0 * q2, s * q1 * q2
    xw, yw, zw = s * q0 * q3, s * q1 * q3, s * q2 * q3
    return (1.0 - yy - zz, xy - zw, xz + yw,
            xy + zw, 1.0 - xx - zz, yz - xw,
            xz - yw, yz + xw, 1.0 - xx - yy)  # fmt: skip


class RotorpyModel:
    """rotorpy's ``Multirotor`` equations with ``cmd_vel``, evaluated on Python floats.

    A transcription, term for term, of ``Multirotor._s_dot_fn`` /
    ``compute_body_wrench`` (rigid body, rotor thrust and yaw moments, parasitic
    drag, rotor drag, induced inflow, translational lift, flapping) and of the
    ``cmd_vel`` branch of ``Multirotor.get_cmd_motor_speeds`` plus the clip to
    the rotor speed limits. Every parameter is read from a rotorpy
    ``Multirotor`` instance, so the physics is rotorpy's; only the per-call cost
    differs (rotorpy's numpy code on 3-vectors costs ~100-250 us per
    derivative, this ~8 us). ``tests/agents/sim/test_sim_plants.py`` checks both
    functions against rotorpy's to 1e-9 on random states. Ground contact is off
    (rotorpy's default), as in :class:`RotorpyPlant`.

    State layout (rigid body, 13 floats): ``x(3), v(3), q(4, [i, j, k, w]), w(3)``,
    the first 13 entries of rotorpy's packed state; rotor speeds and wind are
    passed separately (rotorpy keeps the wind constant during a step).
    """

    def __init__(self, multirotor: Any) -> None:
        mr = multirotor
        self.mass_kg = float(mr.mass)
        self.g_m_s2 = float(mr.g)
        self._inertia = tuple(float(v) for v in np.asarray(mr.inertia).ravel())
        self._inv_inertia = tuple(float(v) for v in np.asarray(mr.inv_inertia).ravel())
        self._rotors = tuple(
            (float(r[0]), float(r[1]), float(r[2]), float(d))
            for r, d in zip(np.asarray(mr.rotor_geometry), np.asarray(mr.rotor_dir))
        )
        self.num_rotors = len(self._rotors)
        self._k_eta = float(mr.k_eta)
        self._k_m = float(mr.k_m)
        self._k_d = float(mr.k_d)
        self._k_z = float(mr.k_z)
        self._k_h = float(mr.k_h)
        self._k_flap = float(mr.k_flap)
        self._c_d = (float(mr.c_Dx), float(mr.c_Dy), float(mr.c_Dz))
        self.aero = bool(mr.aero)
        self.tau_m_s = float(mr.tau_m)
        self._k_v = float(mr.k_v)
        self._kp_att = float(mr.kp_att)
        self._kd_att = float(mr.kd_att)
        self.rotor_min = float(mr.rotor_speed_min)
        self.rotor_max = float(mr.rotor_speed_max)
        self._tm_to_f = tuple(tuple(float(v) for v in row) for row in np.asarray(mr.TM_to_f))

    def hover_speed(self) -> float:
        """Rotor speed [rad/s] whose thrust carries the weight (no wind)."""
        return math.sqrt(self.mass_kg * self.g_m_s2 / (self.num_rotors * self._k_eta))

    def motor_command(self, s: list[float], cmd_v: _Vec3) -> list[float]:
        """rotorpy's ``cmd_vel`` controller: rotor speed commands [rad/s], clipped.

        Args:
            s: rigid-body state (13 floats).
            cmd_v: commanded inertial velocity [m/s].
        """
        m, k, g = self.mass_kg, self._k_v, self.g_m_s2
        fx = m * (-k * (s[3] - cmd_v[0]))
        fy = m * (-k * (s[4] - cmd_v[1]))
        fz = m * (-k * (s[5] - cmd_v[2]) + g)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _quat_to_matrix(s[6], s[7], s[8], s[9])
        thrust = fx * r02 + fy * r12 + fz * r22
        nf = math.sqrt(fx * fx + fy * fy + fz * fz)
        if nf > 1e-12:
            b3x, b3y, b3z = fx / nf, fy / nf, fz / nf
        else:  # commanded free fall: rotorpy divides by zero; keep the attitude
            b3x, b3y, b3z = r02, r12, r22
        n2 = math.sqrt(b3y * b3y + b3z * b3z)  # |b3_des x e1|
        if n2 > 1e-12:
            b2x, b2y, b2z = 0.0, b3z / n2, -b3y / n2
        else:  # thrust along e1: rotorpy divides by zero
            b2x, b2y, b2z = 0.0, 1.0, 0.0
        b1x = b2y * b3z - b2z * b3y
        b1y = b2z * b3x - b2x * b3z
        b1z = b2x * b3y - b2y * b3x
        # S = (R_des^T R - R^T R_des)/2, S_ij = (d_i . r_j - r_i . d_j)/2 with the
        # columns d_i of R_des = [b1 b2 b3] and r_j of R; att_err = vee(S)
        e_x = -0.5 * ((b2x * r02 + b2y * r12 + b2z * r22) - (r01 * b3x + r11 * b3y + r21 * b3z))
        e_y = 0.5 * ((b1x * r02 + b1y * r12 + b1z * r22) - (r00 * b3x + r10 * b3y + r20 * b3z))
        e_z = -0.5 * ((b1x * r01 + b1y * r11 + b1z * r21) - (r00 * b2x + r10 * b2y + r20 * b2z))
        wx, wy, wz = s[10], s[11], s[12]
        kp, kd = self._kp_att, self._kd_att
        ax, ay, az = -kp * e_x - kd * wx, -kp * e_y - kd * wy, -kp * e_z - kd * wz
        i00, i01, i02, i10, i11, i12, i20, i21, i22 = self._inertia
        iwx = i00 * wx + i01 * wy + i02 * wz
        iwy = i10 * wx + i11 * wy + i12 * wz
        iwz = i20 * wx + i21 * wy + i22 * wz
        mx = i00 * ax + i01 * ay + i02 * az + (wy * iwz - wz * iwy)
        my = i10 * ax + i11 * ay + i12 * az + (wz * iwx - wx * iwz)
        mz = i20 * ax + i21 * ay + i22 * az + (wx * iwy - wy * iwx)
        lo, hi, k_eta = self.rotor_min, self.rotor_max, self._k_eta
        out = []
        for a0, a1, a2, a3 in self._tm_to_f:
            f = (a0 * thrust + a1 * mx + a2 * my + a3 * mz) / k_eta
            out.append(min(hi, max(lo, math.copysign(math.sqrt(abs(f)), f))))
        return out

    def rigid_dot(self, s: list[float], rotor_speeds: list[float], wind: _Vec3) -> list[float]:
        """d/dt of the rigid-body state (rotorpy's ``_s_dot_fn`` entries 0-12).

        Args:
            s: rigid-body state (13 floats).
            rotor_speeds: actual rotor speeds [rad/s].
            wind: wind velocity (ENU) [m/s].
        """
        vx, vy, vz, q0, q1, q2, q3, wx, wy, wz = s[3:13]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _quat_to_matrix(q0, q1, q2, q3)
        dvx, dvy, dvz = vx - wind[0], vy - wind[1], vz - wind[2]
        ux = r00 * dvx + r10 * dvy + r20 * dvz  # body-frame airspeed R^T (v - wind)
        uy = r01 * dvx + r11 * dvy + r21 * dvz
        uz = r02 * dvx + r12 * dvy + r22 * dvz
        fx = fy = fz = mx = my = mz = 0.0
        k_eta, k_m, k_d, k_z, k_h, k_flap = (self._k_eta, self._k_m, self._k_d, self._k_z,
                                             self._k_h, self._k_flap)  # fmt: skip
        aero = self.aero
        for (rx, ry, rz, direction), om in zip(self._rotors, rotor_speeds):
            om2 = om * om
            if aero:
                lx = ux + wy * rz - wz * ry  # local airspeed at the hub: u + w x r
                ly = uy + wz * rx - wx * rz
                lz = uz + wx * ry - wy * rx
                hx = -om * k_d * lx
                hy = -om * k_d * ly
                hz = k_eta * om2 + k_h * (lx * lx + ly * ly) - om * k_z * lz
                mx -= k_flap * om * ly
                my += k_flap * om * lx
            else:
                hx = hy = 0.0
                hz = k_eta * om2
            fx += hx
            fy += hy
            fz += hz
            mx += ry * hz - rz * hy
            my += rz * hx - rx * hz
            mz += rx * hy - ry * hx + direction * k_m * om2
        if aero:
            speed = math.sqrt(ux * ux + uy * uy + uz * uz)
            fx -= speed * self._c_d[0] * ux
            fy -= speed * self._c_d[1] * uy
            fz -= speed * self._c_d[2] * uz
        m = self.mass_kg
        i00, i01, i02, i10, i11, i12, i20, i21, i22 = self._inertia
        iwx = i00 * wx + i01 * wy + i02 * wz
        iwy = i10 * wx + i11 * wy + i12 * wz
        iwz = i20 * wx + i21 * wy + i22 * wz
        tx = mx - (wy * iwz - wz * iwy)
        ty = my - (wz * iwx - wx * iwz)
        tz = mz - (wx * iwy - wy * iwx)
        j00, j01, j02, j10, j11, j12, j20, j21, j22 = self._inv_inertia
        return [
            vx, vy, vz,
            (r00 * fx + r01 * fy + r02 * fz) / m,
            (r10 * fx + r11 * fy + r12 * fz) / m,
            (r20 * fx + r21 * fy + r22 * fz - m * self.g_m_s2) / m,
            0.5 * (q3 * wx - q2 * wy + q1 * wz),
            0.5 * (q2 * wx + q3 * wy - q0 * wz),
            0.5 * (-q1 * wx + q0 * wy + q3 * wz),
            0.5 * (-q0 * wx - q1 * wy - q2 * wz),
            j00 * tx + j01 * ty + j02 * tz,
            j10 * tx + j11 * ty + j12 * tz,
            j20 * tx + j21 * ty + j22 * tz,
        ]  # fmt: skip

    def advance(
        self, s: list[float], rotor_speeds: list[float], cmd_rotor_speeds: list[float],
        wind: _Vec3, h_s: float, *, steps: int = 1,
    ) -> tuple[list[float], list[float]]:  # fmt: skip
        """Integrate over ``h_s`` with the rotor speed command held (rotorpy's step).

        The rotor lag ``d(om)/dt = (om_cmd - om)/tau_m`` does not depend on the
        rest of the state, so it is solved exactly,
        ``om(t) = om_cmd + (om_0 - om_cmd) exp(-t/tau_m)``; the rigid body is
        stepped with classical RK4 seeing those exact rotor speeds at its stage
        times. The quaternion is renormalized after each step, as rotorpy does.

        Returns:
            the rigid-body state and rotor speeds at ``h_s``.
        """
        h = h_s / steps
        decay = math.exp(-0.5 * h / self.tau_m_s)
        om0 = rotor_speeds
        h2, h6 = 0.5 * h, h / 6.0
        f = self.rigid_dot
        for _ in range(steps):
            om_mid = [c + (o - c) * decay for o, c in zip(om0, cmd_rotor_speeds)]
            om_end = [c + (o - c) * decay for o, c in zip(om_mid, cmd_rotor_speeds)]
            k1 = f(s, om0, wind)
            k2 = f([a + h2 * b for a, b in zip(s, k1)], om_mid, wind)
            k3 = f([a + h2 * b for a, b in zip(s, k2)], om_mid, wind)
            k4 = f([a + h * b for a, b in zip(s, k3)], om_end, wind)
            s = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4)
                 for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]  # fmt: skip
            inv_n = 1.0 / math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9])
            s[6:10] = [s[6] * inv_n, s[7] * inv_n, s[8] * inv_n, s[9] * inv_n]
            om0 = om_end
        return s, om0


class RotorpyPlant:
    """rotorpy ``Multirotor`` (AscTec Hummingbird parameters) following velocity set-points.

    Per substep: the autopilot moves its set-point towards the (clipped)
    command at ``slew_m_s2``, smooths it (``smooth_s``), integrates the
    velocity error, and hands ``set-point + ki * integral`` to rotorpy's
    ``cmd_vel`` controller, whose motor command is held over the substep (see
    :class:`RotorpyOptions`).
    rotorpy's ``cmd_vel`` controller always commands zero yaw (its desired
    body x axis is built from the world x axis), so the heading settles to 0.
    """

    def __init__(self, initial: PlantState, *, options: RotorpyOptions | None = None,
                 rng: np.random.Generator,
                 quad_params: dict[str, Any] | None = None) -> None:  # fmt: skip
        from rotorpy.vehicles.hummingbird_params import quad_params as default_params
        from rotorpy.vehicles.multirotor import Multirotor

        self.options = options or RotorpyOptions()
        o = self.options
        self._params = dict(quad_params or default_params)
        self._params["motor_noise_std"] = 0.0  # rotorpy would draw it from the global RNG
        self._rng = rng
        self._mr = Multirotor(self._params, control_abstraction="cmd_vel", aero=o.aero,
                              integrator_kwargs=dict(o.solve_ivp_kwargs) or None)  # fmt: skip
        self.model = RotorpyModel(self._mr)
        self._gust = (DrydenGust(sigma_m_s=o.gust_sigma_m_s, rng=rng)
                      if o.gust_sigma_m_s > 0.0 else None)  # fmt: skip
        self.reset(initial)

    def reset(self, state: PlantState) -> None:
        yaw = state.heading_rad
        p, v = state.pos_enu_m, state.vel_enu_m_s
        self._s = [float(p[0]), float(p[1]), float(p[2]), float(v[0]), float(v[1]), float(v[2]),
                   0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0), 0.0, 0.0, 0.0]  # fmt: skip
        self._rotors = [self.model.hover_speed()] * self.model.num_rotors
        self._wind = _tuple3(self.options.wind_mean_m_s)
        self._setpoint = [float(v[0]), float(v[1]), float(v[2])]
        self._smoothed = list(self._setpoint)
        self._integral = [0.0, 0.0, 0.0]
        self._state = state

    @property
    def state(self) -> PlantState:
        return self._state

    def _publish_state(self, t_s: float) -> PlantState:
        s = self._s
        qx, qy, qz, qw = s[6], s[7], s[8], s[9]
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        # body yaw rate ~ world z rate for small tilt
        return PlantState(t_s, (s[0], s[1], s[2]), (s[3], s[4], s[5]), yaw, s[12])

    def _step_solve_ivp(self, cmd_v: _Vec3, h: float) -> None:
        """One substep through rotorpy's own ``Multirotor.step`` (scipy solve_ivp)."""
        s = self._s
        rs = {"x": np.array(s[0:3]), "v": np.array(s[3:6]), "q": np.array(s[6:10]),
              "w": np.array(s[10:13]), "wind": np.array(self._wind),
              "rotor_speeds": np.array(self._rotors)}  # fmt: skip
        out = self._mr.step(rs, {"cmd_v": np.array(cmd_v)}, h)
        self._s = [float(x) for k in ("x", "v", "q", "w") for x in out[k]]
        self._rotors = [float(x) for x in out["rotor_speeds"]]

    def step(self, cmd: PlantCommand, dt_s: float) -> PlantState:
        _check_dt(dt_s)
        o = self.options
        vm = o.v_max_m_s
        c = PlantCommand.of(cmd).vel_enu_m_s
        tx, ty = max(-vm, min(vm, float(c[0]))), max(-vm, min(vm, float(c[1])))
        tz = max(-min(vm, o.vz_down_max_m_s), min(vm, float(c[2])))
        n = max(1, math.ceil(dt_s / o.substep_s - 1e-9))
        h = dt_s / n
        lim, ki = o.slew_m_s2 * h, o.ki_1_s
        a = 1.0 - math.exp(-h / o.smooth_s) if o.smooth_s > 0.0 else 1.0
        sp, sf, integ, model = self._setpoint, self._smoothed, self._integral, self.model
        for _ in range(n):
            dx, dy, dz = tx - sp[0], ty - sp[1], tz - sp[2]
            nd = math.sqrt(dx * dx + dy * dy + dz * dz)
            if nd <= lim:
                sp = [tx, ty, tz]
            else:
                r = lim / nd
                sp = [sp[0] + dx * r, sp[1] + dy * r, sp[2] + dz * r]
            sf = [sf[0] + a * (sp[0] - sf[0]), sf[1] + a * (sp[1] - sf[1]),
                  sf[2] + a * (sp[2] - sf[2])]  # fmt: skip
            s = self._s
            integ = [integ[0] + (sf[0] - s[3]) * h, integ[1] + (sf[1] - s[4]) * h,
                     integ[2] + (sf[2] - s[5]) * h]  # fmt: skip
            if self._gust is not None:
                g = self._gust.step(h)
                w = o.wind_mean_m_s
                self._wind = (w[0] + float(g[0]), w[1] + float(g[1]), w[2] + float(g[2]))
            cmd_v = (sf[0] + ki * integ[0], sf[1] + ki * integ[1], sf[2] + ki * integ[2])
            if o.integrator == "rk4":
                om_cmd = model.motor_command(s, cmd_v)
                self._s, self._rotors = model.advance(s, self._rotors, om_cmd, self._wind, h,
                                                      steps=o.rk4_steps)  # fmt: skip
            else:
                self._step_solve_ivp(cmd_v, h)
        self._setpoint, self._smoothed, self._integral = sp, sf, integ
        if not all(math.isfinite(x) for x in self._s):
            raise FloatingPointError("rotorpy state diverged (non-finite state)")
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
    "PointMassPlant", "RotorpyModel", "RotorpyOptions", "RotorpyPlant", "make_plant",
]  # fmt: skip
