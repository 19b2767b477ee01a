"""A/D/E criteria, numpy and CasADi (sec. 3.3.3)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from agents.design.criteria import (
    E_POWER,
    a_criterion,
    criterion_casadi,
    criterion_value,
    d_criterion,
    e_criterion,
    e_surrogate,
    log_det_packed,
    pack_lower,
)


def _random_spd(rng: np.random.Generator, spread: float = 4.0) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    lam = 10.0 ** rng.uniform(-spread / 2, spread / 2, 6)
    return (q * lam) @ q.T


def test_numpy_criteria_on_a_diagonal_matrix() -> None:
    d = np.array([1.0, 2.0, 4.0, 8.0, 0.5, 10.0])
    m = np.diag(d)
    assert a_criterion(m) == pytest.approx(np.sum(1 / d))
    assert d_criterion(m) == pytest.approx(-np.sum(np.log(d)))
    assert e_criterion(m) == pytest.approx(2.0)
    assert criterion_value(m, "E") == pytest.approx(2.0)


def test_singular_matrix_gives_infinite_criteria() -> None:
    m = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])
    assert d_criterion(m) == np.inf
    assert e_criterion(m) == np.inf


@pytest.mark.parametrize("crit", ["A", "D"])
def test_casadi_criteria_equal_numpy(crit: str) -> None:
    ms = ca.SX.sym("m", 6, 6)
    f = ca.Function("f", [ms], [criterion_casadi(ms, crit)])
    rng = np.random.default_rng(1)
    for _ in range(5):
        m = _random_spd(rng)
        assert float(f(m)) == pytest.approx(criterion_value(m, crit), rel=1e-9)


def test_e_surrogate_brackets_largest_eigenvalue_of_inverse() -> None:
    ms = ca.SX.sym("m", 6, 6)
    f = ca.Function("f", [ms], [criterion_casadi(ms, "E")])
    rng = np.random.default_rng(2)
    for _ in range(5):
        m = _random_spd(rng)
        val = float(f(m))
        lo = np.log(e_criterion(m))
        assert lo - 1e-9 <= val <= lo + np.log(6) / E_POWER + 1e-9
        assert val == pytest.approx(e_surrogate(m), rel=1e-9)


def test_casadi_gradient_of_d_matches_inverse() -> None:
    """d(-log det M)/dM = -M^-1: the NLP gets exact derivatives."""
    ms = ca.SX.sym("m", 6, 6)
    sym = 0.5 * (ms + ms.T)
    g = ca.Function("g", [ms], [ca.gradient(criterion_casadi(sym, "D"), ms)])
    m = _random_spd(np.random.default_rng(4))
    np.testing.assert_allclose(np.asarray(g(m)), -np.linalg.inv(m), rtol=1e-8, atol=1e-10)


def test_unknown_criterion_raises() -> None:
    with pytest.raises(ValueError, match="criterion"):
        criterion_value(np.eye(6), "G")
    with pytest.raises(ValueError, match="criterion"):
        criterion_casadi(ca.SX.sym("m", 6, 6), "X")


def test_packed_log_det_matches_slogdet_and_flags_indefinite() -> None:
    rng = np.random.default_rng(5)
    ms = np.stack([_random_spd(rng, spread=6.0) for _ in range(20)])
    ms[3] = np.diag([1.0, 2.0, 3.0, -1.0, 1.0, 1.0])  # indefinite
    ms[7] = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])  # singular
    got = log_det_packed(pack_lower(ms))
    sign, ref = np.linalg.slogdet(ms)
    ok = sign > 0
    ok[7] = False
    np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-10, atol=1e-10)
    assert got[3] == -np.inf and got[7] == -np.inf
    with pytest.raises(ValueError, match="21"):
        log_det_packed(np.zeros((20, 3)))
