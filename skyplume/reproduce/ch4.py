"""``skyplume reproduce fig4.9`` / ``fig4.10``: Table 4.1, waypoints-only / checkpoints-only / both.

Each run is a full ``simulate --fast`` mission (world process + one agent
process per vehicle over Zenoh) of ``scenarios/table41_<variant>.json`` with
seed ``seed + i``. The curves are the mean over the runs (and min/max band):

* Fig. 4.9: parameter RMSE over time for the three versions;
* Fig. 4.10: maximum and mean checkpoint penalty over time for
  checkpoints-only and both (waypoints-only has no patrol; its penalties are
  reported too, for reference).

Both figures share one set of runs: the curves are stored in
``ch4_table41.json`` in the output folder and reused by the other figure when
runs, seed and plant match. The plant is the scenario's (rotorpy) unless the
environment variable ``SKYPLUME_CH4_PLANT`` names another (``point_mass``).
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import os
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

VARIANTS = ("waypoints", "checkpoints", "both")
DEFAULT_RUNS = 10
CACHE = "ch4_table41.json"
_STYLE = {"checkpoints": ("tab:blue", "--"), "waypoints": ("tab:olive", "-."),
          "both": ("tab:red", ":")}


def _scenario_path(variant: str) -> Path:
    return Path(__file__).resolve().parents[2] / "scenarios" / f"table41_{variant}.json"


def _nan(xs: list[Any]) -> np.ndarray:
    return np.array([math.nan if x is None else float(x) for x in xs], dtype=float)


def run_variants(*, runs: int, seed: int, plant: str | None, progress: bool,
                 log_dir: Path | None = None,
                 variants: tuple[str, ...] = VARIANTS) -> dict[str, Any]:
    """Run each of ``variants`` ``runs`` times; per-run curves."""
    from agents.protocol.scenario import parse_scenario
    from skyplume.simulate.runner import SimulateOptions, run_simulation

    out: dict[str, Any] = {"runs": runs, "seed": seed, "plant": plant, "variants": {}}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=runs * len(variants), unit="run", desc="Table 4.1")
    for variant in variants:
        base = parse_scenario(_scenario_path(variant).read_text())
        curves: list[dict[str, Any]] = []
        for i in range(runs):
            sc = base.model_copy(update={"seed": seed + i})
            t0 = time.monotonic()
            doc = run_simulation(sc, SimulateOptions(
                fast=True, plant=plant, timeout_s=3600,
                log_dir=None if log_dir is None else log_dir / f"{variant}_{i}"))
            curves.append({
                "seed": seed + i, "times": doc["times"], "rmse": doc["rmse"],
                "crlb_rmse": doc["crlb_rmse"], "penalty_max": doc["penalty_max"],
                "penalty_mean": doc["penalty_mean"], "min_separation": doc["min_separation"],
                "collisions": doc["collisions"], "realtime_factor": doc["realtime_factor"],
                "measurements": doc["measurements"], "solve_time": doc["solve_time"],
                "vehicles_lost": doc["vehicles_lost"], "wall_s": time.monotonic() - t0,
                "theta_hat_final": doc["theta_hat"][-1] if doc["theta_hat"] else None})
            if bar is not None:
                bar.update(1)
        out["variants"][variant] = curves
    if bar is not None:
        bar.close()
    return out


def summarize(data: dict[str, Any]) -> dict[str, Any]:
    """Mean / min / max curves per variant and end-of-run numbers (NaN where no run has one)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns (early CRLB)
        return _summarize(data)


def _summarize(data: dict[str, Any]) -> dict[str, Any]:
    summary: dict[str, Any] = {}
    for variant, curves in data["variants"].items():
        t = np.asarray(curves[0]["times"], dtype=float)
        n = min(len(c["times"]) for c in curves)
        t = t[:n]
        r = np.vstack([_nan(c["rmse"])[:n] for c in curves])
        cr = np.vstack([_nan(c["crlb_rmse"])[:n] for c in curves])
        pm = np.vstack([_nan(c["penalty_max"])[:n] for c in curves])
        pa = np.vstack([_nan(c["penalty_mean"])[:n] for c in curves])
        summary[variant] = {
            "times": t.tolist(),
            "rmse_mean": np.nanmean(r, axis=0).tolist(),
            "rmse_min": np.nanmin(r, axis=0).tolist(),
            "rmse_max": np.nanmax(r, axis=0).tolist(),
            "crlb_rmse_mean": np.nanmean(np.where(np.isfinite(cr), cr, np.nan), axis=0).tolist(),
            "penalty_max_mean": np.nanmean(pm, axis=0).tolist(),
            "penalty_mean_mean": np.nanmean(pa, axis=0).tolist(),
            "final_rmse_mean": float(np.nanmean(r[:, -1])),
            "final_rmse_runs": [float(x) for x in r[:, -1]],
            "time_avg_penalty_max": float(np.nanmean(pm)),
            "time_avg_penalty_mean": float(np.nanmean(pa)),
            "min_separation": float(np.nanmin([c["min_separation"] or math.nan
                                               for c in curves])),
            "collisions": int(sum(c["collisions"] for c in curves)),
            "realtime_factor_mean": float(np.nanmean([c["realtime_factor"] or math.nan
                                                      for c in curves])),
            "vehicles_lost": int(sum(len(c["vehicles_lost"]) for c in curves)),
        }
    return summary


def _load_or_run(args: argparse.Namespace) -> dict[str, Any]:
    runs = args.runs or DEFAULT_RUNS
    plant = os.environ.get("SKYPLUME_CH4_PLANT") or None
    cache = Path(args.out) / CACHE
    if cache.exists():
        try:
            data = json.loads(cache.read_text())
            if (data.get("runs"), data.get("seed"), data.get("plant")) == (runs, args.seed, plant):
                log.info("reusing the runs in %s", cache)
                return dict(data)
        except (OSError, json.JSONDecodeError):
            pass
    from skyplume.simulate.result import json_safe

    data = run_variants(runs=runs, seed=args.seed, plant=plant,
                        progress=not getattr(args, "no_progress", False))
    data["summary"] = summarize(data)
    cache.write_text(json.dumps(json_safe(data), indent=1, allow_nan=False) + "\n")
    return data


def _write_csv(path: Path, summary: dict[str, Any], columns: list[str]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", *[f"{v}_{c}" for v in VARIANTS if v in summary for c in columns]])
        t = summary[VARIANTS[0]]["times"]
        for k, tk in enumerate(t):
            row: list[Any] = [tk]
            for v in VARIANTS:
                if v in summary:
                    row += [summary[v][c][k] for c in columns]
            w.writerow(row)


def fig49(args: argparse.Namespace) -> list[Path]:
    """Fig. 4.9: RMSE over time, 3 versions (mean of the runs, min-max band)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = _load_or_run(args)
    s = data["summary"]
    out = Path(args.out)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for v in ("checkpoints", "waypoints", "both"):
        color, ls = _STYLE[v]
        t = np.asarray(s[v]["times"])
        ax.plot(t, s[v]["rmse_mean"], ls, color=color, label=f"{v} only" if v != "both" else v)
        ax.fill_between(t, s[v]["rmse_min"], s[v]["rmse_max"], color=color, alpha=0.12)
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("RMSE of the parameter estimate")
    ax.set_title(f"Table 4.1, {data['runs']} runs each (mean, min-max band)")
    ax.legend()
    fig.tight_layout()
    png = out / "fig4_9.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    csv_path = out / "fig4_9.csv"
    _write_csv(csv_path, s, ["rmse_mean", "rmse_min", "rmse_max"])
    return [png, csv_path, out / CACHE]


def fig410(args: argparse.Namespace) -> list[Path]:
    """Fig. 4.10: mean of the maximum and mean checkpoint penalties over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = _load_or_run(args)
    s = data["summary"]
    out = Path(args.out)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for v in ("checkpoints", "both"):
        color, _ = _STYLE[v]
        t = np.asarray(s[v]["times"])
        name = "checkpoints only" if v == "checkpoints" else "both"
        ax.plot(t, s[v]["penalty_max_mean"], "-", color=color, label=f"max penalty, {name}")
        ax.plot(t, s[v]["penalty_mean_mean"], "--", color=color, label=f"mean penalty, {name}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("checkpoint penalty")
    ax.set_title(f"Table 4.1, mean of {data['runs']} runs")
    ax.legend()
    fig.tight_layout()
    png = out / "fig4_10.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    csv_path = out / "fig4_10.csv"
    _write_csv(csv_path, s, ["penalty_max_mean", "penalty_mean_mean"])
    return [png, csv_path, out / CACHE]
