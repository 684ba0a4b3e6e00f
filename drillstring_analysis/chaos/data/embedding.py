"""Delay embedding of measured series: delay from mutual information, dimension by Cao's method.

A series is an array ``(n,)`` or ``(n, channels)``; every channel gets its own delay (in
samples) and the same number of delay coordinates ``m``, so a multichannel vector is
``[x1(t), x1(t + tau1), ..., x1(t + (m-1) tau1), x2(t), ...]`` (channels scaled to unit
standard deviation first, so no sensor dominates the distances).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

#: Cao's E1 counts as saturated once it reaches this value (Cao 1997: E1 -> 1).
E1_SATURATION = 0.9
#: |E2 - 1| below this for every dimension flags a stochastic series (Cao 1997, Sec. 3).
E2_STOCHASTIC_TOL = 0.1
#: Distances (unit-variance channels) below this are exact repeats, not neighbours.
ROUND_OFF = 1e-9


def as_channels(x) -> np.ndarray:
    """(n,) or (n, c) -> float (n, c) with every channel centred and scaled to unit std."""
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"series: expected (n,) or (n, channels) with n >= 2, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("series: contains NaN or infinite values")
    std = x.std(axis=0)
    if np.any(std == 0):
        raise ValueError("series: a channel is constant")
    return (x - x.mean(axis=0)) / std


def mutual_information(x: np.ndarray, max_lag: int, bins: int | None = None) -> np.ndarray:
    """Average mutual information I(tau) [nats] of a scalar series for tau = 0 .. max_lag.

    Equiprobable bins (ranks), so the marginal entropies are fixed and only the joint
    histogram depends on the lag; each lag is one ``bincount`` (O(n))."""
    n = len(x)
    bins = bins or int(np.clip(np.sqrt(n / 10.0), 8, 32))
    codes = (np.argsort(np.argsort(x, kind="stable"), kind="stable") * bins) // n
    out = np.zeros(max_lag + 1)
    for lag in range(max_lag + 1):
        a, b = codes[:n - lag], codes[lag:]
        joint = np.bincount(a * bins + b, minlength=bins * bins).reshape(bins, bins) / len(a)
        pa, pb = joint.sum(axis=1), joint.sum(axis=0)
        nz = joint > 0
        out[lag] = np.sum(joint[nz] * np.log(joint[nz] / np.outer(pa, pb)[nz]))
    return out


def autocorrelation_time(x: np.ndarray, max_lag: int) -> int:
    """The first lag [samples] where the autocorrelation falls below 1/e (max_lag if it never
    does).  Signed: an anti-correlation at lag 1 is a series that alternates from sample to
    sample (the Lozi map: -0.54), decorrelated for an embedding; on a sampled flow the two
    readings differ only below 4 samples per oscillation."""
    n = len(x)
    spec = np.fft.rfft(x - x.mean(), 2 * n)
    acf = np.fft.irfft(spec * np.conj(spec))[:max_lag + 1]
    below = np.nonzero(acf / acf[0] < 1.0 / np.e)[0]
    return int(below[0]) if len(below) else max_lag


def first_minimum_delay(x: np.ndarray, max_lag: int) -> tuple[int, np.ndarray]:
    """(delay [samples], I(tau)): the first minimum of the mutual information (lowest within
    +-2 lags, so rank-binning jitter is no minimum), but no later than the lag where the
    autocorrelation has decayed to 1/e -- for maps and noise, whose mutual information only
    sinks to its bias level, that gives the delay of 1 the literature uses."""
    max_lag = int(max(3, min(max_lag, len(x) // 4)))
    ami = mutual_information(x, max_lag)
    limit = max(1, autocorrelation_time(x, max_lag))
    for lag in range(1, min(limit, max_lag - 2) + 1):
        if ami[lag] <= ami[max(0, lag - 2):lag + 3].min():
            return lag, ami
    return limit, ami


def embed(x: np.ndarray, delays: tuple[int, ...], m: int) -> np.ndarray:
    """Delay vectors (n - (m-1) max(delays), m * channels) of a (n, channels) series."""
    span = (m - 1) * max(delays)
    n = x.shape[0] - span
    if n < 2:
        raise ValueError(f"series: too short ({x.shape[0]} samples) for dimension {m} and delay {max(delays)}")
    cols = [x[j * d: j * d + n, c] for c, d in enumerate(delays) for j in range(m)]
    return np.column_stack(cols)


def neighbours_outside(points: np.ndarray, refs: np.ndarray, theiler: int, k: int = 1,
                       p: float = 2.0, tree: cKDTree | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest neighbours of ``points[refs]`` with |i - j| > ``theiler`` (Theiler window):
    (indices, distances), each (n_ref, k), nearest first.

    Among the k + 2 theiler + 1 nearest points at most 2 theiler + 1 lie inside the window, so
    a query of that many always holds k valid neighbours.  Most references have them among far
    fewer, so a cheap query of 2k + 8 comes first and only the rest are asked again: memory
    O(n_ref (k + theiler)), no n x n matrix."""
    tree = cKDTree(points) if tree is None else tree
    idx = np.full((len(refs), k), -1)
    dist = np.full((len(refs), k), np.inf)
    todo = np.arange(len(refs))
    for kq in (min(2 * k + 8, k + 2 * theiler + 1), k + 2 * theiler + 1):
        kq = min(kq, len(points))
        d, j = tree.query(points[refs[todo]], k=kq, p=p)
        d, j = d.reshape(len(todo), kq), j.reshape(len(todo), kq)
        valid = np.abs(j - refs[todo, None]) > theiler
        order = np.argsort(~valid, axis=1, kind="stable")[:, :k]        # valid ones first, by distance
        rows = np.arange(len(todo))[:, None]
        ok = valid[rows, order]
        idx[todo] = np.where(ok, j[rows, order], -1)
        dist[todo] = np.where(ok, d[rows, order], np.inf)
        todo = todo[~ok.all(axis=1)]
        if not len(todo):
            break
    return idx, dist


@dataclass
class CaoResult:
    dimensions: np.ndarray      # d = 1 .. d_max - 1 (delay coordinates per channel)
    e1: np.ndarray
    e2: np.ndarray
    dimension: int              # chosen m (per channel)
    stochastic: bool            # E2 within E2_STOCHASTIC_TOL of 1 for every d

    @property
    def e2_deviation(self) -> float:
        return float(np.max(np.abs(self.e2 - 1.0)))


def cao(x: np.ndarray, delays: tuple[int, ...], max_dim: int = 10, theiler: int = 0,
        n_ref: int = 1000) -> CaoResult:
    """Cao's (1997) E1(d), E2(d) with max-norm nearest neighbours (Theiler window applied) on up
    to ``n_ref`` reference points; the dimension is the first d with E1(d) >= E1_SATURATION
    (or where E1 stops growing), max_dim - 1 if it never saturates."""
    e, estar = [], []
    for d in range(1, max_dim + 1):
        y_next = embed(x, delays, d + 1)
        y = embed(x, delays, d)[:len(y_next)]
        refs = np.unique(np.linspace(0, len(y) - 1, min(n_ref, len(y))).astype(int))
        j, dist = neighbours_outside(y, refs, theiler, p=np.inf)
        j, dist = j[:, 0], dist[:, 0]
        keep = (j >= 0) & (dist > ROUND_OFF)
        i, j, dist = refs[keep], j[keep], dist[keep]
        if len(i) < 10:                   # an exactly repeating signal: no informative neighbours
            e.append(np.nan)
            estar.append(np.nan)
            continue
        e.append(np.mean(np.max(np.abs(y_next[i] - y_next[j]), axis=1) / dist))
        new = [c * (d + 1) + d for c in range(x.shape[1])]      # the coordinates added at d + 1
        estar.append(np.mean(np.max(np.abs(y_next[i][:, new] - y_next[j][:, new]), axis=1)))
    e, estar = np.array(e), np.array(estar)
    e1, e2 = e[1:] / e[:-1], estar[1:] / estar[:-1]
    dims = np.arange(1, max_dim)
    sat = np.nonzero((e1 >= E1_SATURATION) | (np.r_[np.diff(e1), 0.0] < 0.02))[0]
    m = int(dims[sat[0]]) if len(sat) else int(dims[-1])
    return CaoResult(dims, e1, e2, m, bool(np.all(np.abs(e2 - 1.0) < E2_STOCHASTIC_TOL)))
