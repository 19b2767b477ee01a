"""``skyplume estimate READINGS.csv --initial JSON``: fit the puff parameters (3.24).

READINGS.csv has the header ``x,y,z,t,value`` (m, m, m, s, kg/m^3; extra columns
are ignored). The result is JSON with ``theta`` (the six names), ``covariance``
(6x6, units of theta), ``std``, ``iterations``, ``converged`` and fit
diagnostics, printed to stdout and written to ``--out`` if given.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from skyplume.cli import CliError

HELP = "estimate the puff parameters from a CSV of readings (weighted NLLSQ, eq. 3.24)"

COLUMNS: tuple[str, ...] = ("x", "y", "z", "t", "value")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("readings", type=Path, metavar="READINGS.csv",
                   help="CSV with header x,y,z,t,value (m, s, kg/m^3)")
    p.add_argument("--initial", required=True, metavar="JSON",
                   help='initial estimate, e.g. \'{"Q":700,"Kx":20,"x0":40,"y0":25,'
                        '"z0":1,"t0":30}\'')
    p.add_argument("--kz", type=float, default=0.2113, help="vertical diffusivity K_z [m^2/s]")
    p.add_argument("--wind", default="0.5,0,0", metavar="VX,VY,VZ",
                   help="constant wind [m/s] (VZ must be 0); write a negative "
                        "first component as --wind=-0.5,0,0")
    p.add_argument("--snr", type=float, default=1000.0, help="sensor SNR alpha^2")
    p.add_argument("--sigma-floor", type=float, default=None,
                   help="absolute sensor noise floor [kg/m^3] for the weights")
    p.add_argument("--no-prior", action="store_true",
                   help="disable the damping prior around --initial (plain 3.24)")
    p.add_argument("--out", type=Path, default=None, metavar="EST.json",
                   help="also write the JSON result here")


def read_readings(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Points (m, 4) and values (m,) from a readings CSV.

    Raises:
        CliError: naming the file, row (1-based, header = row 1) and column.
    """
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            header = [h.strip() for h in (reader.fieldnames or [])]
            missing = [c for c in COLUMNS if c not in header]
            if not header:
                raise CliError(f"{path}: empty file (expected header {','.join(COLUMNS)})")
            if missing:
                raise CliError(f"{path}: missing column(s) {', '.join(missing)} "
                               f"(expected header {','.join(COLUMNS)})")
            reader.fieldnames = header
            rows: list[list[float]] = []
            for row in reader:
                line = reader.line_num
                if all((v or "").strip() == "" for v in row.values() if isinstance(v, str)):
                    continue  # blank line
                vals: list[float] = []
                for col in COLUMNS:
                    raw = row.get(col)
                    if raw is None or raw.strip() == "":
                        raise CliError(f"{path}: row {line}: column '{col}' is empty")
                    try:
                        x = float(raw)
                    except ValueError:
                        raise CliError(f"{path}: row {line}: column '{col}' is not a number: "
                                       f"{raw.strip()!r}") from None
                    if not math.isfinite(x):
                        raise CliError(f"{path}: row {line}: column '{col}' is not finite: "
                                       f"{raw.strip()!r}")
                    vals.append(x)
                if vals[4] < 0.0:
                    raise CliError(f"{path}: row {line}: column 'value' is a negative "
                                   f"concentration: {vals[4]}")
                rows.append(vals)
    except FileNotFoundError:
        raise CliError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise CliError(f"{path}: is a directory") from None
    except UnicodeDecodeError:
        raise CliError(f"{path}: not a text CSV file") from None
    except csv.Error as exc:
        raise CliError(f"{path}: malformed CSV: {exc}") from None
    data = np.array(rows, dtype=float).reshape(-1, 5)
    return data[:, :4], data[:, 4]


def _parse_initial(text: str) -> np.ndarray:
    from agents.model.puff import theta_from_mapping

    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CliError(f"--initial: not valid JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise CliError("--initial: must be a JSON object with keys Q, Kx, x0, y0, z0, t0")
    for k, v in obj.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise CliError(f"--initial: {k!r} must be a number, got {v!r}")
    try:
        return theta_from_mapping(obj)
    except ValueError as exc:
        raise CliError(f"--initial: {exc}") from None


def _parse_wind(text: str) -> tuple[float, float, float]:
    parts = [p.strip() for p in text.split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise CliError(f"--wind: expected three numbers VX,VY,VZ, got {text!r}") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise CliError(f"--wind: expected three finite numbers VX,VY,VZ, got {text!r}")
    return vals[0], vals[1], vals[2]


def run(args: argparse.Namespace) -> int:
    from agents.estimation.nllsq import EstimatorSettings, estimate
    from agents.model.puff import N_THETA, THETA_NAMES, THETA_UNITS, PuffConstants
    from agents.model.sensor import SensorModel

    theta0 = _parse_initial(args.initial)
    wind = _parse_wind(args.wind)
    try:
        consts = PuffConstants(kz_m2_s=args.kz, wind_m_s=wind)
    except ValueError as exc:
        raise CliError(f"--kz/--wind: {exc}") from None
    sensor_kw: dict[str, Any] = {"snr": args.snr}
    if args.sigma_floor is not None:
        sensor_kw["sigma_floor_kg_m3"] = args.sigma_floor
    try:
        sensor = SensorModel(**sensor_kw)
    except ValueError as exc:
        raise CliError(f"--snr/--sigma-floor: {exc}") from None
    points, values = read_readings(args.readings)
    if points.shape[0] < N_THETA:
        raise CliError(f"{args.readings}: {points.shape[0]} reading(s); at least {N_THETA} "
                       f"are needed to estimate the {N_THETA} parameters")
    settings = EstimatorSettings(prior_rel_std=None) if args.no_prior else EstimatorSettings()
    try:
        res = estimate(points, values, theta0, consts=consts, sensor=sensor, settings=settings)
    except ValueError as exc:
        raise CliError(str(exc)) from None

    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    doc = {
        "theta": {n: float(v) for n, v in zip(THETA_NAMES, res.theta_hat)},
        "units": dict(zip(THETA_NAMES, THETA_UNITS)),
        "covariance": [[float(c) for c in row] for row in res.covariance],
        "std": {n: float(s) for n, s in zip(THETA_NAMES, res.std)},
        "iterations": res.iterations,
        "converged": res.converged,
        "status": res.status,
        "readings": res.n_readings,
        "positive_readings": res.n_positive,
        "cost": num(res.cost),
        "chi2_per_dof": num(res.chi2_per_dof),
        "max_abs_normalized_residual": num(res.max_abs_normalized_residual),
        "prior_weight": res.prior_weight,
        "covariance_rank": res.rank,
        "initial": {n: float(v) for n, v in zip(THETA_NAMES, theta0)},
        "settings": {"kz": consts.kz_m2_s, "wind": list(consts.wind_m_s), "snr": sensor.snr,
                     "sigma_floor": sensor.sigma_floor_kg_m3, "prior": not args.no_prior},
    }
    text = json.dumps(doc, indent=2)
    if args.out is not None:
        try:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(text + "\n")
        except OSError as exc:
            raise CliError(f"--out: cannot write {args.out}: {exc}") from None
    print(text)
    return 0 if res.converged else 1
