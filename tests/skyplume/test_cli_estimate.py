"""``skyplume estimate``: the real console entry on good and bad readings files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.model.puff import THETA_NAMES, PuffConstants, concentration
from agents.model.sensor import SensorModel
from skyplume.cli import main

TRUTH = np.array([1000.0, 12.0, 2.0, 5.0, 4.0, 0.0])
INITIAL = '{"Q": 900, "Kx": 14, "x0": 8, "y0": 0, "z0": 3, "t0": 10}'
SKYPLUME = Path(sys.executable).with_name("skyplume")


def _points(n: int, wind: float = 0.5) -> np.ndarray:
    rng = np.random.default_rng(11)
    t = rng.uniform(100.0, 150.0, n)
    sx = np.sqrt(24.0 * t)
    return np.column_stack([2 + wind * t + rng.uniform(-1.5, 1.5, n) * sx,
                            5 + rng.uniform(-1.5, 1.5, n) * sx, rng.uniform(0, 12, n), t])


def _write(path: Path, rows: list[list[object]], header: str = "x,y,z,t,value") -> Path:
    path.write_text(header + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return path


@pytest.fixture()
def readings(tmp_path: Path) -> Path:
    pts = _points(50)
    v = concentration(TRUTH, pts, PuffConstants(wind_m_s=(0.5, 0, 0)))
    return _write(tmp_path / "r.csv", [list(p) + [c] for p, c in zip(pts, v)])


def test_console_script_estimates_noise_free_truth(readings: Path, tmp_path: Path) -> None:
    out = tmp_path / "sub" / "est.json"
    proc = subprocess.run([str(SKYPLUME), "estimate", str(readings), "--initial", INITIAL,
                           "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    printed = json.loads(proc.stdout)
    doc = json.loads(out.read_text())
    assert printed == doc
    assert list(doc["theta"]) == list(THETA_NAMES)
    np.testing.assert_allclose([doc["theta"][n] for n in THETA_NAMES], TRUTH, rtol=1e-6,
                               atol=1e-6)
    cov = np.array(doc["covariance"])
    assert cov.shape == (6, 6)
    np.testing.assert_allclose(cov, cov.T, rtol=1e-9, atol=1e-300)
    assert doc["converged"] is True and doc["iterations"] >= 1
    assert doc["readings"] == 50
    assert doc["std"]["Q"] == pytest.approx(np.sqrt(cov[0, 0]))


def test_noisy_readings_with_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    wind = 1.0
    pts = _points(60, wind)
    c = concentration(TRUTH, pts, PuffConstants(kz_m2_s=0.3, wind_m_s=(wind, 0, 0)))
    v = SensorModel(snr=500).simulate(c, np.random.default_rng(2))
    path = _write(tmp_path / "r.csv", [list(p) + [x] for p, x in zip(pts, v)],
                  header="x,y,z,t,value")
    rc = main(["estimate", str(path), "--initial", INITIAL, "--kz", "0.3", "--wind", "1,0,0",
               "--snr", "500"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    est = np.array([doc["theta"][n] for n in THETA_NAMES])
    std = np.array([doc["std"][n] for n in THETA_NAMES])
    assert np.all(np.abs(est - TRUTH) < 4 * std)
    assert doc["settings"]["snr"] == 500 and doc["settings"]["wind"] == [1.0, 0.0, 0.0]


def test_negative_wind_with_equals_sign(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    pts = _points(30, wind=-0.5)
    v = concentration(TRUTH, pts, PuffConstants(wind_m_s=(-0.5, 0, 0)))
    path = _write(tmp_path / "r.csv", [list(p) + [c] for p, c in zip(pts, v)])
    assert main(["estimate", str(path), "--initial", INITIAL, "--wind=-0.5,0,0"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["settings"]["wind"] == [-0.5, 0.0, 0.0]
    assert doc["theta"]["x0"] == pytest.approx(2.0, abs=1e-4)


def test_extra_columns_and_any_column_order(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    pts = _points(30)  # >= prior_fade_readings: the plain (unbiased) fit
    v = concentration(TRUTH, pts, PuffConstants())
    rows = [[vv, "uav0", p[3], p[2], p[1], p[0]] for p, vv in zip(pts, v)]
    path = _write(tmp_path / "r.csv", rows, header="value,vehicle,t,z,y,x")
    assert main(["estimate", str(path), "--initial", INITIAL]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["theta"]["Q"] == pytest.approx(1000.0, rel=1e-5)


def _bad_rows() -> list[list[object]]:
    pts = _points(8)
    return [list(p) + [1e-4] for p in pts]


@pytest.mark.parametrize(
    ("mutate", "header", "message"),
    [
        (None, "x,y,z,t", "missing column(s) value"),
        (None, "x,y,t,value", "missing column(s) z"),
        (lambda r: r[2].__setitem__(4, "nan"), None, "row 4: column 'value' is not finite"),
        (lambda r: r[0].__setitem__(1, "abc"), None, "row 2: column 'y' is not a number"),
        (lambda r: r[5].__setitem__(4, -1e-5), None, "row 7: column 'value' is a negative"),
        (lambda r: r[3].__setitem__(3, ""), None, "row 5: column 't' is empty"),
        (lambda r: r.__delitem__(slice(3, None)), None, "3 reading(s); at least 6"),
    ],
)
def test_bad_readings_exit_nonzero_naming_the_problem(tmp_path: Path, mutate, header: str | None,
                                                      message: str) -> None:
    rows = _bad_rows()
    if header is not None:
        n = len(header.split(","))
        rows = [r[:n] for r in rows]
    if mutate is not None:
        mutate(rows)
    path = _write(tmp_path / "bad.csv", rows, header=header or "x,y,z,t,value")
    proc = subprocess.run([str(SKYPLUME), "estimate", str(path), "--initial", INITIAL],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--initial", "{not json"], "--initial: not valid JSON"),
        (["--initial", "[1, 2]"], "--initial: must be a JSON object"),
        (["--initial", '{"Q": 1}'], "missing parameter(s)"),
        (["--initial", INITIAL[:-1] + ', "Kz": 1}'], "unknown parameter name(s) ['Kz']"),
        (["--initial", INITIAL.replace("900", '"big"')], "'Q' must be a number"),
        (["--initial", INITIAL, "--wind", "1,0"], "--wind"),
        (["--initial", INITIAL, "--wind", "1,0,1"], "vertical"),
        (["--initial", INITIAL, "--kz", "-1"], "kz_m2_s"),
        (["--initial", INITIAL, "--snr", "0"], "snr"),
    ],
)
def test_bad_options_exit_2(readings: Path, args: list[str], message: str,
                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["estimate", str(readings), *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1


def test_missing_file_and_empty_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["estimate", str(tmp_path / "nope.csv"), "--initial", INITIAL]) == 2
    assert "no such file" in capsys.readouterr().err
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    assert main(["estimate", str(empty), "--initial", INITIAL]) == 2
    assert "empty file" in capsys.readouterr().err
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00\x01garbage")
    assert main(["estimate", str(binary), "--initial", INITIAL]) == 2
    assert "bin.csv" in capsys.readouterr().err


def test_all_zero_readings_report_not_converged(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path / "zero.csv", [list(p) + [0.0] for p in _points(8)])
    assert main(["estimate", str(path), "--initial", INITIAL]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["converged"] is False
    assert "no positive reading" in doc["status"]
