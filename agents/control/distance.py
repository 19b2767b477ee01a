"""Linearized Euclidean distances (2.32)/(2.33) and the polygonal work area (2.34).

The distance ``d`` between two points with difference ``r`` is modelled by
``n_dir`` rows ``g_i . r <= d`` (unit vectors ``g_i``) and ``d`` minimized by the
objective, so at the optimum ``d = max_i g_i . r =: d_lin(r)``.

* 2D (2.32): ``g_i = (sin 2 pi i / n_d, cos 2 pi i / n_d)``, ``i = 1..n_d``.
  ``cos(pi/n_d) |r| <= d_lin(r) <= |r|``.
* 3D (2.33): the same ``n_d`` directions in each of the xy, xz and yz planes
  (``3 n_d`` rows; duplicates such as the axis directions are kept only once).
  ``d_lin <= |r|`` still holds, but the lower factor is worse than in 2D
  because a diagonal direction such as ``(1, 1, 1)/sqrt 3`` has only
  ``sqrt(2/3)`` of its length in any coordinate plane:
  :func:`lower_factor` computes the true worst case ``min_{|r|=1} d_lin(r)``:
  ``sqrt(2/3) = 0.8165`` for ``n_d = 8`` (up to 18.4 % underestimate, along the
  space diagonal), vs ``cos(pi/8) = 0.9239`` in 2D. The naive product bound
  ``sqrt(2/3) cos(pi/n_d) = 0.754`` (24.6 %) is not attained for ``n_d = 8``
  because the diagonal's in-plane angle, 45 deg, is one of the directions.

A planned "within ``R``" test on ``d_lin`` therefore only guarantees a
Euclidean distance of ``R / lower_factor``; use :func:`conservative_radius` to
get a radius whose linearized test implies the Euclidean one.
"""

from __future__ import annotations

import math
from functools import lru_cache
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.control.milp import Milp

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@lru_cache(maxsize=64)
def _directions(dim: int, n_d: int) -> FloatArray:
    if n_d < 3:
        raise ValueError(f"n_d must be >= 3, got {n_d}")
    ang = 2.0 * math.pi * np.arange(1, n_d + 1) / n_d
    s, c = np.sin(ang), np.cos(ang)
    if dim == 2:
        g = np.stack([s, c], axis=1)
    elif dim == 3:
        z = np.zeros_like(s)
        g = np.concatenate([
            np.stack([s, c, z], axis=1),  # (2.33a) x-y
            np.stack([s, z, c], axis=1),  # (2.33b) x-z
            np.stack([z, s, c], axis=1),  # (2.33c) y-z
        ])
        # Drop exact duplicates (e.g. the +-z axis appears in both (b) and (c)).
        key = np.round(g, 12)
        _, first = np.unique(key, axis=0, return_index=True)
        g = g[np.sort(first)]
    else:
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    g = np.where(np.abs(g) < 1e-15, 0.0, g)
    g.setflags(write=False)
    return g


def directions(dim: int, n_d: int) -> FloatArray:
    """Unit vectors of the linearization, shape ``(n_dir, dim)`` (read-only).

    ``n_dir = n_d`` in 2D. In 3D the three planes of (2.33) share the coordinate
    axes, so ``3 n_d`` rows minus duplicates remain: ``3 n_d - 6`` when ``n_d`` is
    divisible by 4 (18 for ``n_d = 8``), ``3 n_d - 2`` for other even ``n_d``.
    """
    return _directions(int(dim), int(n_d))


def linear_distance(r: ArrayLike, *, n_d: int) -> FloatArray:
    """``d_lin(r) = max_i g_i . r`` for difference vectors ``r`` (..., dim)."""
    rv = np.asarray(r, dtype=float)
    g = directions(rv.shape[-1], n_d)
    return np.max(rv @ g.T, axis=-1)


def lower_factor_2d(n_d: int) -> float:
    """``min_{|r|=1} d_lin(r) = cos(pi / n_d)`` for (2.32)."""
    return math.cos(math.pi / n_d)


@lru_cache(maxsize=64)
def lower_factor(dim: int, n_d: int) -> float:
    """True worst case ``min_{|r|=1} d_lin(r)`` of the linearization.

    ``d_lin(r) <= 1`` describes the polytope ``{r : g_i . r <= 1}``; the worst
    direction is its vertex farthest from the origin, so the factor is
    ``1 / max_vertex |v|`` (exact vertex enumeration). 2D gives
    ``cos(pi/n_d)``; 3D with (2.33): 0.5774 (n_d=4), 0.7746 (6), 0.8165 (8, at
    ``(1,1,1)/sqrt 3``: ``sqrt(2/3)``), 0.7887 (12), 0.8165 (16) -- not
    monotone in ``n_d`` and never better than ``sqrt(2/3)``, because the space
    diagonal has only that fraction of its length in any coordinate plane.
    """
    if dim == 2:
        return lower_factor_2d(n_d)
    if dim != 3:
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    # Vertices: every triple of planes g_i.r = 1 with an invertible system whose
    # solution satisfies all other rows (plain numpy; no qhull import at run time).
    g = directions(3, n_d)
    tri = np.array(list(combinations(range(g.shape[0]), 3)), dtype=np.int64)
    mats = g[tri]  # (T, 3, 3)
    det = np.linalg.det(mats)
    ok = np.abs(det) > 1e-9
    verts = np.linalg.solve(mats[ok], np.ones((int(ok.sum()), 3, 1)))[..., 0]
    feasible = np.all(verts @ g.T <= 1.0 + 1e-9, axis=1)
    return float(1.0 / np.linalg.norm(verts[feasible], axis=1).max())


def conservative_radius(radius_m: float, *, dim: int, n_d: int) -> float:
    """Radius ``R'`` such that ``d_lin <= R'`` implies Euclidean distance ``<= radius_m``."""
    return radius_m * lower_factor(dim, n_d)


def add_distance(
    milp: Milp,
    pos: ArrayLike,
    target: ArrayLike,
    *,
    n_d: int,
    cost: ArrayLike = 0.0,
    other: ArrayLike | None = None,
    prune: bool = True,
) -> IntArray:
    """Add linearized distances ``d[k] >= g_i . (p[k] - t[k])`` (2.32)/(2.33).

    Args:
        milp: model to extend.
        pos: position columns, shape ``(K, dim)`` (e.g. a vehicle's ``pos``).
        target: fixed point(s) [m], shape ``(dim,)`` or ``(K, dim)``. Ignored
            (use zeros) when ``other`` is given.
        n_d: number of hyperplanes per plane.
        cost: objective coefficient(s) of ``d`` (the caller minimizes ``d`` to
            make it equal to ``d_lin``), broadcast to ``(K,)``.
        other: optional second position columns ``(K, dim)``: distance between
            two vehicles, ``g_i . (p[k] - q[k] - t[k])``.
        prune: leave out rows that cannot be the maximum anywhere in the
            columns' bounds (:func:`dominated_directions`); the optimal ``d``
            is unchanged and, far from the target, most rows go.

    Returns:
        Distance columns ``d``, shape ``(K,)``, with bounds from interval
        arithmetic (``lb = max_i min g_i.r``, ``ub = max_i max g_i.r``).
    """
    p = np.atleast_2d(np.asarray(pos, dtype=np.int64))
    k, dim = p.shape
    g = directions(dim, n_d)
    t = np.asarray(target, dtype=float)
    if other is not None:
        q = np.atleast_2d(np.asarray(other, dtype=np.int64))
        p = np.concatenate([p, q], axis=1)
        g_row = np.concatenate([g, -g], axis=1)
    else:
        g_row = g
    gt = (t @ g.T) if t.ndim == 1 else (np.broadcast_to(t, (k, dim)) @ g.T)
    return _add_distance_rows(milp, p, g_row, gt, k, cost, prune)


def dominated_directions(x_lo: FloatArray, x_hi: FloatArray, g_row: FloatArray,
                         gt: FloatArray, *, tol: float = 1e-9) -> NDArray[np.bool_]:
    """Rows of a linearized distance that can never be its maximum on a box.

    Row ``i`` of distance ``r`` is ``g_i . x - gt[r, i]``. It is dropped when some
    row ``j`` exceeds it by more than ``tol`` at every point of the column box
    ``[x_lo[r], x_hi[r]]`` (interval arithmetic on ``(g_j - g_i) . x``); strict
    domination is acyclic, so every point keeps a maximizing row and
    ``max_i`` -- hence the optimal ``d`` -- is unchanged.

    Args:
        x_lo, x_hi: column bounds per distance, shape ``(K, w)``.
        g_row: row coefficients, shape ``(n_dir, w)``.
        gt: row constants, shape ``(K, n_dir)``.
        tol: strictness margin.

    Returns:
        Boolean mask ``(K, n_dir)``, True where the row can be dropped.
    """
    k, nd = gt.shape
    out = np.zeros((k, nd), dtype=bool)
    fin = np.isfinite(x_lo).all(axis=1) & np.isfinite(x_hi).all(axis=1)
    if not fin.any():
        return out
    w_ij = (g_row[None, :, :] - g_row[:, None, :]).reshape(nd * nd, -1)  # [i, j] = g_j - g_i
    # min over the box of w . x = w+ . lo + w- . hi (two matrix products)
    m = x_lo[fin] @ np.maximum(w_ij, 0.0).T + x_hi[fin] @ np.minimum(w_ij, 0.0).T
    g = gt[fin]
    m = m.reshape(-1, nd, nd) - (g[:, None, :] - g[:, :, None])
    out[fin] = np.any(m > tol, axis=2)
    return out


def _add_distance_rows(milp: Milp, p: IntArray, g_row: FloatArray, gt: FloatArray, k: int,
                       cost: ArrayLike, prune: bool = True) -> IntArray:
    """Rows ``g_row . x[p[r]] - d_r <= gt`` for every ``r < k`` and direction."""
    nd, w = g_row.shape
    gt2 = np.broadcast_to(gt, (k, nd))
    idx = np.repeat(p, nd, axis=0)  # (k*nd, w)
    cof = np.tile(g_row, (k, 1))
    ub = gt2.reshape(-1)
    lo, hi = milp.expr_bounds(idx, cof, -ub)
    if prune:
        x_lo, x_hi = milp.bounds(p)
        keep = ~dominated_directions(x_lo, x_hi, g_row, gt2)
    else:
        keep = np.ones((k, nd), dtype=bool)
    lo2 = np.where(keep, lo.reshape(k, nd), -np.inf)
    hi2 = np.where(keep, hi.reshape(k, nd), -np.inf)
    d_lb = np.maximum(lo2.max(axis=1), 0.0)
    d_ub = np.maximum(hi2.max(axis=1), d_lb)
    d = milp.add_vars(k, lb=d_lb, ub=d_ub, cost=cost)
    flat = keep.reshape(-1)
    n_rows = int(flat.sum())
    idx_d = np.concatenate([idx[flat], np.repeat(d, nd)[flat][:, None]], axis=1)
    cof_d = np.concatenate([cof[flat], np.full((n_rows, 1), -1.0)], axis=1)
    milp.add_rows(idx_d, cof_d, ub=ub[flat])
    return d


def add_point_distances(
    milp: Milp, pos: ArrayLike, points: ArrayLike, *, n_d: int, cost: ArrayLike = 0.0,
    prune: bool = True,
) -> IntArray:
    """Distances from one trajectory to several fixed points in one call.

    Args:
        milp: model to extend.
        pos: position columns ``(K, dim)``.
        points: fixed points [m], shape ``(C, dim)``.
        n_d: hyperplanes per plane.
        cost: objective coefficient(s) broadcast to ``(C, K)``.
        prune: see :func:`add_distance`.

    Returns:
        Distance columns of shape ``(C, K)`` (same bounds as :func:`add_distance`).
    """
    p = np.atleast_2d(np.asarray(pos, dtype=np.int64))
    k, dim = p.shape
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    c = pts.shape[0]
    g = directions(dim, n_d)
    gt = np.repeat(pts @ g.T, k, axis=0)  # (C*K, nd)
    cst = np.broadcast_to(np.asarray(cost, dtype=float), (c, k)).reshape(-1)
    return _add_distance_rows(milp, np.tile(p, (c, 1)), g, gt, c * k, cst, prune).reshape(c, k)


def work_area_rows(
    milp: Milp, pos: ArrayLike, *, radius_m: float, n_d: int, center: ArrayLike = (0.0, 0.0)
) -> IntArray:
    """Polygonal circular work area (2.34): ``g_i . (p_xy - c) <= R`` for all steps.

    Args:
        milp: model to extend.
        pos: position columns ``(K, dim)``; only x and y are constrained.
        radius_m: work-area radius R_work [m] (the polygon's inradius).
        n_d: number of edges.
        center: circle centre (x, y) [m].

    Returns:
        The row indices added, ``K * n_d`` of them.
    """
    p = np.atleast_2d(np.asarray(pos, dtype=np.int64))[:, :2]
    k = p.shape[0]
    g = directions(2, n_d)
    c = np.asarray(center, dtype=float)
    idx = np.repeat(p, n_d, axis=0)
    cof = np.tile(g, (k, 1))
    ub = np.tile(radius_m + g @ c, k)
    return milp.add_rows(idx, cof, ub=ub)


def in_work_area(xy: ArrayLike, *, radius_m: float, n_d: int,
                 center: ArrayLike = (0.0, 0.0)) -> NDArray[np.bool_]:
    """Numpy check of (2.34) for points ``xy`` (..., 2)."""
    r = np.asarray(xy, dtype=float)[..., :2] - np.asarray(center, dtype=float)
    return linear_distance(r, n_d=n_d) <= radius_m + 1e-9
