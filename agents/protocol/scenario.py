"""The scenario / mission document (DESIGN.md 2.2), one typed schema for every reader.

``skyplume simulate``, the agents and the REST API all parse a scenario with
:func:`parse_scenario`. Units are SI in the local ENU frame (x east, y north,
z up) in metres, times in seconds. Unknown keys and invalid values are rejected;
the error names the field by its dotted path (``vehicles.1.v_max``).
"""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
Interval = tuple[FiniteFloat, FiniteFloat]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Origin(_Strict):
    """Geodetic origin of the local ENU frame (WGS-84)."""

    lat: Annotated[float, Field(ge=-90.0, le=90.0)]
    lon: Annotated[float, Field(ge=-180.0, le=180.0)]
    alt: FiniteFloat = 0.0


class Domain(_Strict):
    """Axis-aligned work volume [m]; each axis is ``[min, max]``."""

    x: Interval
    y: Interval
    z: Interval

    @model_validator(mode="after")
    def _ordered(self) -> Domain:
        for axis in ("x", "y", "z"):
            lo, hi = getattr(self, axis)
            if not lo < hi:
                raise ValueError(f"domain.{axis}: min {lo} must be below max {hi}")
        if self.z[0] < 0.0:
            raise ValueError("domain.z: min must be >= 0 (ground)")
        return self

    def contains(self, p: tuple[float, float, float]) -> bool:
        return all(lo <= v <= hi for v, (lo, hi) in zip(p, (self.x, self.y, self.z)))


class PuffTruth(_Strict):
    """The true release, known only to the simulator (theta plus K_z and wind)."""

    Q: PositiveFloat
    Kx: PositiveFloat
    x0: FiniteFloat
    y0: FiniteFloat
    z0: NonNegFloat
    t0: FiniteFloat
    Kz: PositiveFloat = 0.2113
    wind: Vec3 = (0.5, 0.0, 0.0)

    @model_validator(mode="after")
    def _horizontal_wind(self) -> PuffTruth:
        if self.wind[2] != 0.0:
            raise ValueError("puff_truth.wind: the vertical component must be 0")
        return self


class InitialEstimate(_Strict):
    Q: PositiveFloat
    Kx: PositiveFloat
    x0: FiniteFloat
    y0: FiniteFloat
    z0: NonNegFloat
    t0: FiniteFloat


class Sensor(_Strict):
    snr: PositiveFloat = 1000.0
    dt_m: PositiveFloat = 2.0


Plant = Literal["rotorpy", "point_mass", "fixed_wing"]
Role = Literal["sensor", "bridge"]
"""A vehicle's task: ``sensor`` (default) follows its designed waypoints and
patrols checkpoints; ``bridge`` relays: it holds the midpoint between the two
vehicles named in ``connect`` (its neighbours in a communication chain, thesis
sec. 4.6.2; agents/agent/bridge.py), designs no waypoints and patrols nothing."""
VehicleId = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$")]


class Quadrotor(_Strict):
    id: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$")]
    kind: Literal["quadrotor"]
    start: Vec3
    v_max: PositiveFloat = 8.0
    u_max: PositiveFloat = 3.0
    plant: Plant | None = None
    role: Role = "sensor"
    connect: tuple[VehicleId, VehicleId] | None = None


class FixedWing(_Strict):
    """Fixed-wing UAV, limits as Table 3.1 (angles in degrees here)."""

    id: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$")]
    kind: Literal["fixed_wing"]
    start: Vec3
    heading_deg: FiniteFloat = 0.0
    speed: PositiveFloat = 18.0
    vz_max: PositiveFloat = 2.0
    omega_max: PositiveFloat = 9.0
    uz_max: PositiveFloat = 0.16
    uomega_max: PositiveFloat = 0.3
    plant: Plant | None = None
    role: Role = "sensor"
    connect: tuple[VehicleId, VehicleId] | None = None


Vehicle = Annotated[Quadrotor | FixedWing, Field(discriminator="kind")]


class Checkpoint(_Strict):
    id: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$")]
    position: Vec3
    penalty: NonNegFloat = 0.0
    priority: NonNegFloat = 1.0


class Objectives(_Strict):
    waypoints: bool = True
    checkpoints: bool = True


class Weights(_Strict):
    q1: NonNegFloat = 2.0
    q2: NonNegFloat = 1.0
    q3: NonNegFloat = 2000.0
    q4: NonNegFloat = 2000.0


class Mpc(_Strict):
    dt: PositiveFloat = 1.0
    horizon: Annotated[int, Field(ge=1, le=50)] = 10
    n_d: Annotated[int, Field(ge=4, le=64)] = 8
    d_check: PositiveFloat = 5.0
    d_col: PositiveFloat = 2.0
    weights: Weights = Weights()
    max_subsystem: Annotated[int, Field(ge=1, le=10)] = 3
    time_limit: PositiveFloat = 0.5


class Design(_Strict):
    criterion: Literal["A", "D", "E"] = "D"
    n_w: Annotated[int, Field(ge=1, le=20)] = 4
    extra: Annotated[int, Field(ge=0, le=10)] = 2
    mode: Literal["individual", "joint"] = "individual"


class Comm(_Strict):
    range: PositiveFloat = 1000.0
    loss: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    delay: NonNegFloat = 0.0


class Scenario(_Strict):
    """A mission: what flies where, what is known, and how the agents decide."""

    name: Annotated[str, Field(min_length=1, max_length=200)]
    origin: Origin | None = None
    domain: Domain
    duration: PositiveFloat
    seed: int = 0
    puff_truth: PuffTruth | None = None
    initial_estimate: InitialEstimate
    sensor: Sensor = Sensor()
    vehicles: Annotated[list[Vehicle], Field(min_length=1, max_length=50)]
    checkpoints: list[Checkpoint] = []
    objectives: Objectives = Objectives()
    mpc: Mpc = Mpc()
    design: Design = Design()
    comm: Comm = Comm()
    plant: Plant = "rotorpy"

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        for kind, items in (("vehicles", self.vehicles), ("checkpoints", self.checkpoints)):
            seen: set[str] = set()
            for i, item in enumerate(items):
                if item.id in seen:
                    raise ValueError(f"{kind}.{i}.id: duplicate id {item.id!r}")
                seen.add(item.id)
        for i, v in enumerate(self.vehicles):
            if not self.domain.contains(v.start):
                raise ValueError(f"vehicles.{i}.start: {list(v.start)} is outside the domain")
        ids = [v.id for v in self.vehicles]
        for i, v in enumerate(self.vehicles):
            if v.role == "sensor":
                if v.connect is not None:
                    raise ValueError(f"vehicles.{i}.connect: only a vehicle with role "
                                     "'bridge' connects others")
                continue
            if v.kind != "quadrotor":
                raise ValueError(f"vehicles.{i}.role: a bridge must be a quadrotor (it holds "
                                 f"a position), not a {v.kind}")
            if v.connect is None:
                raise ValueError(f"vehicles.{i}.connect: a bridge needs the two vehicle ids "
                                 "it keeps connected")
            for j, other in enumerate(v.connect):
                if other not in ids:
                    raise ValueError(f"vehicles.{i}.connect.{j}: unknown vehicle {other!r}")
                if other == v.id:
                    raise ValueError(f"vehicles.{i}.connect.{j}: a bridge cannot connect itself")
            if v.connect[0] == v.connect[1]:
                raise ValueError(f"vehicles.{i}.connect: needs two different vehicles")
        for i, c in enumerate(self.checkpoints):
            if not self.domain.contains(c.position):
                raise ValueError(
                    f"checkpoints.{i}.position: {list(c.position)} is outside the domain"
                )
        if self.objectives.checkpoints and not self.checkpoints and not self.objectives.waypoints:
            raise ValueError("objectives: nothing to do (no waypoints and no checkpoints)")
        return self


class ScenarioError(ValueError):
    """A scenario document is invalid; ``str()`` names every bad field."""


def _format(exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"] if p not in ("quadrotor", "fixed_wing"))
        msg = err["msg"].removeprefix("Value error, ")
        lines.append(f"{loc}: {msg}" if loc and not msg.startswith(loc) else msg)
    return "; ".join(lines)


def parse_scenario(data: str | bytes | dict[str, Any]) -> Scenario:
    """Validate a scenario given as JSON text or a decoded mapping.

    Raises:
        ScenarioError: with the dotted path of each bad field.
    """
    try:
        if isinstance(data, str | bytes):
            return Scenario.model_validate_json(data)
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_format(exc)) from None
    except json.JSONDecodeError as exc:  # pragma: no cover - pydantic wraps JSON errors
        raise ScenarioError(f"not valid JSON: {exc}") from None
