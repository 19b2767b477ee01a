"""``skyplume reproduce fig3.*``: end-to-end through the CLI on one run; aggregation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from skyplume.cli import main
from skyplume.reproduce import FIGURES
from skyplume.reproduce.ch3 import FIG3_8, Config, aggregate, run_config


def test_figures_are_registered() -> None:
    for name in ("fig3.5", "fig3.8", "fig3.12", "fig3.13", "fig3.14"):
        assert FIGURES[name][0] == "skyplume.reproduce.ch3"


@pytest.mark.slow
def test_fig3_12_one_run_end_to_end(tmp_path: Path) -> None:
    rc = main(["reproduce", "fig3.12", "--runs", "1", "--out", str(tmp_path), "--no-progress"])
    assert rc == 0
    png, js, cs = (tmp_path / f"fig3.12.{ext}" for ext in ("png", "json", "csv"))
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    doc = json.loads(js.read_text())
    assert doc["runs"] == 1 and doc["default_runs"] == 50
    assert set(doc["code_version"]) == {"commit", "dirty"}
    assert set(doc["curves"]) == {"individual (Option 1)", "joint (Option 2)"}
    for cur in doc["curves"].values():
        assert len(cur["times"]) == 26 and cur["times"][0] == 100.0 and cur["times"][-1] == 150.0
        assert cur["rmse_mean"][0] == pytest.approx(124.37, abs=0.01)  # initial estimate
        assert cur["rmse_mean"][-1] < cur["rmse_mean"][0]
        assert cur["design_times"] == [100.0, 108.0, 116.0, 124.0, 132.0, 140.0, 148.0]
        assert cur["readings_final"] == 52
        assert cur["readings_outside_domain"] == 0
        assert cur["crlb_median"][-1] is not None and cur["crlb_median"][-1] > 0
    lines = cs.read_text().splitlines()
    assert lines[0].startswith("config,t,rmse_mean")
    assert len(lines) == 1 + 2 * 26


@pytest.mark.slow
def test_fig3_14_heterogeneous_one_run(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "fig3.14", "--runs", "1", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(tmp_path / f"fig3.14.{e}") for e in ("png", "json", "csv")]
    doc = json.loads((tmp_path / "fig3.14.json").read_text())
    cur = doc["curves"]["quadrotor + fixed-wing"]
    assert cur["readings_final"] == 52
    assert cur["rmse_mean"][-1] < 0.5 * cur["rmse_mean"][0]


def test_baseline_config_and_aggregate() -> None:
    cfg = next(c for c in FIG3_8.configs if c.kind == "hilbert")
    rs = [run_config(cfg, i, seed=3) for i in range(2)]
    assert rs[0].n_readings[-1] == 26
    agg = aggregate(rs)
    rm = np.array([r.rmse for r in rs])
    np.testing.assert_allclose(agg["rmse_mean"], rm.mean(axis=0))
    np.testing.assert_allclose(agg["rmse_p75"], np.percentile(rm, 75, axis=0))
    assert agg["runs"] == 2 and agg["design_solve_time_s"] is None
    # run i uses wind WINDS[i % 4]: runs 0 and 1 differ
    assert not np.array_equal(rs[0].values, rs[1].values)
    # common random numbers: the same run index gives the same draws
    np.testing.assert_array_equal(run_config(cfg, 1, seed=3).values, rs[1].values)


def test_unknown_config_kind() -> None:
    with pytest.raises(ValueError, match="kind"):
        run_config(Config("x", kind="spiral"), 0, seed=0)


def test_reproduce_rejects_bad_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "fig3.8", "--runs", "0", "--out", str(tmp_path)]) == 2
    assert "--runs" in capsys.readouterr().err
