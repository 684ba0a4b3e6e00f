"""Largest Lyapunov exponent from a delay embedding: Rosenstein's and Kantz's divergence curves.

Both follow pairs of nearby delay vectors (neighbours outside a Theiler window, found on a
KD-tree, memory O(n_ref k)) and average the logarithm of their separation over ``n_ref``
reference points as the pairs evolve:

* Rosenstein et al. (1993): the nearest neighbour of each reference, S(k) = <ln |y_{i+k} - y_{j+k}|>.
* Kantz (1994): every neighbour within a radius eps, S(k) = <ln <|y_{i+k} - y_{j+k}|>_j>_i.

The slope of S against time over its linear scaling region (between the initial alignment
and the saturation at the attractor size) is lambda_max.  The region is found automatically:
the window of the curve, below the saturation plateau, that a straight line fits to within
``LINEAR_TOL`` of its rise and over which S rises most.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.spatial import cKDTree

from .embedding import neighbours_outside

#: A window is linear when the rms residual of its straight-line fit is below this share of its rise.
LINEAR_TOL = 0.03
#: A scaling region must span at least this many nats of growth (e-folds of the separation).
MIN_RISE_NATS = 1.0
#: Separations (of unit-variance channels) below this are round-off, read as this value.
SEPARATION_FLOOR = 1e-9
#: A curve staying this many nats below the attractor's size is bounded (regular) divergence.  A
#: phase-coherent chaotic flow saturates below the size too (the phase of neighbours hardly
#: diffuses over the horizon): Rossler 0.5-1.1 nats below; noisy limit cycles 1.3-1.7, the
#: quasi-periodic signal 2-4 (bench/data_chaos.py series, seeds 0-1).
BOUNDED_NATS = 1.25
#: Points of the curve on which candidate windows start and end.
WINDOW_GRID = 80
#: Windows end below the saturation plateau: this share of the curve's total rise under its maximum.
SATURATION_MARGIN = 0.25


@dataclass
class DivergenceCurve:
    """S(k) [ln of a separation] at times ``t`` [s] and its fitted scaling region."""

    method: str
    dimension: int
    radius: float | None
    t: np.ndarray
    s: np.ndarray
    slope: float                 # 1/s over the region (or over the whole curve when none)
    region: tuple[float, float]  # [s]
    has_region: bool

    def brief(self) -> dict:
        return {"method": self.method, "dimension": self.dimension, "radius": self.radius,
                "slope": self.slope, "region_s": list(self.region), "scaling_region": self.has_region}


def reference_points(n_valid: int, n_ref: int) -> np.ndarray:
    return np.unique(np.linspace(0, n_valid - 1, min(n_ref, n_valid)).astype(int))


@numba.njit(cache=True)
def _separations(y: np.ndarray, refs: np.ndarray, nbr: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """|y_{i+k} - y_{j+k}| for each reference row, neighbour column and step: (n_ref, k, steps).
    Compiled: numpy's fancy-index gathers were 28 % of a live measured update."""
    out = np.empty((nbr.shape[0], nbr.shape[1], len(steps)))
    for row in range(nbr.shape[0]):
        for col in range(nbr.shape[1]):
            for s, step in enumerate(steps):
                a, b, acc = refs[row] + step, nbr[row, col] + step, 0.0
                for d in range(y.shape[1]):
                    acc += (y[b, d] - y[a, d]) ** 2
                out[row, col, s] = np.sqrt(acc)
    return out


def rosenstein(y: np.ndarray, dt: float, theiler: int, horizon: int, n_ref: int = 2000,
               n_steps: int = 240, tree: cKDTree | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], S(t)) of Rosenstein's method on delay vectors ``y`` sampled every ``dt``."""
    steps = _steps(horizon, n_steps)
    n_valid = len(y) - horizon
    refs = reference_points(n_valid, n_ref)
    tree = cKDTree(y[:n_valid]) if tree is None else tree
    j, d = neighbours_outside(y[:n_valid], refs, theiler, k=1, tree=tree)
    keep = j[:, 0] >= 0
    sep = _separations(y, refs[keep], j[keep], steps)[:, 0, :]
    return steps * dt, _mean_log(sep)


def kantz(y: np.ndarray, dt: float, theiler: int, horizon: int, radii: np.ndarray, n_ref: int = 2000,
          k: int = 8, n_steps: int = 240, tree: cKDTree | None = None) -> tuple[np.ndarray, list[np.ndarray]]:
    """(t [s], [S(t) for each radius]) of Kantz's method, neighbours among the k nearest valid ones."""
    steps = _steps(horizon, n_steps)
    n_valid = len(y) - horizon
    refs = reference_points(n_valid, n_ref)
    tree = cKDTree(y[:n_valid]) if tree is None else tree
    j, d = neighbours_outside(y[:n_valid], refs, theiler, k=k, tree=tree)
    sep = _separations(y, refs, np.where(j >= 0, j, refs[:, None]), steps)   # (n_ref, k, steps)
    curves = []
    for eps in radii:
        inside = d <= eps
        rows = inside.any(axis=1)
        if not rows.any():
            curves.append(np.full(len(steps), np.nan))
            continue
        w = inside[rows][:, :, None]
        mean_sep = np.sum(sep[rows] * w, axis=1) / np.sum(w, axis=1)
        curves.append(_mean_log(mean_sep))
    return steps * dt, curves


def _steps(horizon: int, n_steps: int) -> np.ndarray:
    return np.unique(np.round(np.linspace(0, horizon, min(n_steps, horizon + 1))).astype(int))


def _mean_log(sep: np.ndarray) -> np.ndarray:
    """<ln max(sep, SEPARATION_FLOOR)> over the references: an exactly repeating signal has
    neighbours at round-off distance whose "growth" is round-off, so it reads flat here."""
    logs = np.log(np.maximum(sep, SEPARATION_FLOOR))
    return np.nanmean(logs, axis=0) if len(logs) else np.full(sep.shape[-1], np.nan)


def scaling_region(t: np.ndarray, s: np.ndarray, start: float = 0.0) -> tuple[float, tuple[float, float], bool]:
    """(slope [1/s], (t_start, t_end) [s], found) of the linear region of a divergence curve
    starting no earlier than ``start`` [s] (after the separations' alignment).

    Candidates are windows on a grid of the curve, ending below the saturation plateau (the
    top tenth of the curve's total rise); among those a straight line fits to LINEAR_TOL of
    their rise, the one with the largest rise wins; it counts as a scaling region if that rise
    is at least MIN_RISE_NATS.  Without one, the slope is the fit over the first half."""
    good = np.isfinite(s)
    t, s = t[good], s[good]
    if len(t) < 4:
        return float("nan"), (float("nan"), float("nan")), False
    s_sat = np.max(s)
    ceiling = s_sat - SATURATION_MARGIN * (s_sat - np.min(s))
    grid = np.unique(np.linspace(0, len(t) - 1, min(WINDOW_GRID, len(t))).astype(int))
    a, b = np.meshgrid(grid, grid, indexing="ij")
    slope, icpt, rms = _window_fits(t, s, a.ravel(), b.ravel())
    rise = slope * (t[b.ravel()] - t[a.ravel()])
    ok = (b.ravel() >= a.ravel() + 2) & (t[a.ravel()] >= start) & (s[b.ravel()] <= ceiling) & (rise > 0) & (rms <= LINEAR_TOL * rise)
    best = None
    if ok.any():
        w = np.flatnonzero(ok)[np.argmax(rise[ok])]
        best = (rise[w], slope[w], a.ravel()[w], b.ravel()[w])
    if best is not None and best[0] >= MIN_RISE_NATS:
        _, slope, a, b = best
        return float(slope), (float(t[a]), float(t[b])), True
    half = max(2, len(t) // 2)
    slope = np.polyfit(t[:half], s[:half], 1)[0]
    return float(slope), (float(t[0]), float(t[half - 1])), False


def _window_fits(t, s, a, b):
    """Least-squares line over every window [a_i, b_i] (inclusive) from cumulative sums:
    (slope, intercept, rms residual) arrays."""
    c = [np.r_[0.0, np.cumsum(v)] for v in (np.ones_like(t), t, s, t * t, t * s, s * s)]
    n, st, ss, stt, sts, sss = (v[b + 1] - v[a] for v in c)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (n * sts - st * ss) / (n * stt - st * st)
        icpt = (ss - slope * st) / n
        sse = sss - 2 * slope * sts - 2 * icpt * ss + slope ** 2 * stt + 2 * slope * icpt * st + n * icpt ** 2
        rms = np.sqrt(np.maximum(sse, 0.0) / n)
    bad = ~(np.isfinite(slope) & np.isfinite(rms))        # single-point windows
    return np.where(bad, 0.0, slope), np.where(bad, 0.0, icpt), np.where(bad, np.inf, rms)


def log_typical_distance(y: np.ndarray, rng: np.random.Generator, pairs: int = 2000) -> float:
    """The mean ln distance between random pairs of delay vectors: the attractor's size in the
    units of the curves (a mean of logs, where they saturate; the log of the mean distance lies
    0.3-0.5 nats higher)."""
    i, j = rng.integers(0, len(y), (2, pairs))
    d = np.linalg.norm(y[i] - y[j], axis=1)
    return float(np.mean(np.log(d[d > 0]))) if np.any(d > 0) else 0.0


def saturation_time(t: np.ndarray, s: np.ndarray, share: float = 0.9) -> float:
    """The first time [s] at which the curve has covered ``share`` of its total rise."""
    good = np.isfinite(s)
    t, s = t[good], s[good]
    if len(s) < 2:
        return float("inf")
    level = s[0] + share * (np.max(s) - s[0])
    return float(t[np.argmax(s >= level)])


def fitted(method: str, dimension: int, radius: float | None, t: np.ndarray, s: np.ndarray,
           log_size: float, start: float = 0.0) -> DivergenceCurve:
    """The curve with its scaling region (from ``start`` [s] on, see :func:`scaling_region`).  A curve that never comes within BOUNDED_NATS of the
    attractor's size ``log_size`` over the horizon is bounded divergence (neighbours stay
    neighbours: regular motion); its slope is the long-time one, over the second half."""
    if np.nanmax(s) < log_size - BOUNDED_NATS:
        half = len(t) // 2
        slope = float(np.polyfit(t[half:], s[half:], 1)[0])
        return DivergenceCurve(method, dimension, radius, t, s, slope, (float(t[half]), float(t[-1])), False)
    slope, region, found = scaling_region(t, s, start)
    return DivergenceCurve(method, dimension, radius, t, s, slope, region, found)
