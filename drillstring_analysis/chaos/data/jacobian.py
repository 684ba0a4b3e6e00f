"""Largest Lyapunov exponent from local Jacobians of the delay map (Sano & Sawada 1985;
Eckmann, Kamphorst, Ruelle & Ciliberto 1986).

With delay vectors y_i = (x_i, x_{i+tau}, ..., x_{i+(m-1) tau}) the map y_i -> y_{i+tau} shifts
the coordinates by one and adds x_{i+m tau} = F(y_i): its Jacobian is a companion matrix, whose
last row, grad F, is the only thing to fit.  Along the trajectory i_0, i_0 + tau, ... grad F is
the slope of an affine least-squares fit of x_{j+m tau} on y_j over the reference's k nearest
neighbours (outside a Theiler window); a tangent vector pushed through the companion matrices
grows at lambda_max.

Why it is here beside the divergence curves: on flows sampled 10-400 times per period the
divergence slopes are biased low by 10-35 % (Rossler, Ueda, Chua in bench/data_chaos.py: the
average of log separations mixes the unstable direction with the flow's neutral one), the
Jacobian estimate is not.  Its own failure is the opposite sign: in more delay coordinates than
the dynamics needs, spurious exponents from the fit can exceed lambda_max (maps embedded in more
than their dimension: +20 .. +70 %).  The analysis therefore uses it only where the two
estimators agree to within their known biases (:data:`analysis.JACOBIAN_AGREEMENT`).

Two fits of the same tangent dynamics are offered.  :func:`local_jacobian_growth` fits the
companion form of the map over one delay (Sano & Sawada): one row, but the map spans a delay,
over which the neighbourhood's curvature biases the slope (the forced Ueda oscillator: -10 %
on average over seeds, bench/data_chaos.py).  :func:`full_jacobian_growth` fits the whole m x m
Jacobian of the map over half a delay (Eckmann et al.): m rows, nearly linear over a
neighbourhood, but every row's noise enters the product (Lorenz: -5 % on average, -17 % at worst).
Their errors differ in source and sign often enough that the analysis averages them.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .embedding import as_channels, embed, neighbours_outside

#: Neighbours per fitted coefficient (k = NEIGHBOURS_PER_DIMENSION m + 2): fewer make the
#: slope noisy, more make it average over the curvature of F.
NEIGHBOURS_PER_DIMENSION = 4
#: Steps of the tangent vector discarded while it aligns with the unstable direction.
ALIGNMENT_STEPS = 20
#: Largest number of steps along the trajectory (the estimate's spread is ~1 % by then).
MAX_STEPS = 4000
#: Batches of the log growth for its standard error (>= 10 steps each on the shortest records).
BATCHES = 16


def local_jacobian_lambda(x: np.ndarray, delay: int, m: int, dt: float, theiler: int) -> float:
    """lambda_max [1 / time unit of ``dt``] of a scalar series ``x`` (unit variance) embedded with
    ``delay`` samples in ``m`` coordinates; NaN when the series is too short for the fit, or
    when a fitted map is flat there (the tangent vector is annihilated: no growth rate exists)."""
    return local_jacobian_growth(x, delay, m, dt, theiler)[0]


def local_jacobian_growth(x: np.ndarray, delay: int, m: int, dt: float, theiler: int) -> tuple[float, float]:
    """(lambda_max, its standard error) [1 / time unit of ``dt``] from the companion form of the
    delay map over one delay, see :func:`local_jacobian_lambda`.

    The error is that of the time average of the tangent vector's log growth, from batch means
    (BATCHES batches along the trajectory, each much longer than the growth's correlation time).
    It holds the fit's noise and the spread a finite record's own lambda has around the
    asymptotic one, which no estimator removes: from the equations, one standard deviation of
    the finite-time lambda is 16 % on the forced Ueda oscillator at 50 mean periods, 8.5 % at 200,
    14 % / 6 % on Rossler, 2.4 % / 0.9 % on Lorenz (``python bench/data_chaos.py --spread``)."""
    y = embed(x[:, None], (delay,), m)
    new = x[m * delay:]                      # x_{i + m delay}: the coordinate the map adds
    n = len(new)
    n_steps = min(MAX_STEPS + ALIGNMENT_STEPS, (n - 1) // delay)
    k = NEIGHBOURS_PER_DIMENSION * m + 2
    if n_steps <= 2 * ALIGNMENT_STEPS or n - 2 * theiler - 1 < k:
        return float("nan"), float("nan")
    refs = np.arange(n_steps) * delay
    gradients = _fitted_maps(y[:n], new[:, None], refs, theiler, k)[..., 0]
    return _tangent_growth(lambda v, g: np.append(v[1:], g @ v), gradients, m, delay * dt)


def full_jacobian_growth(x: np.ndarray, delays, m: int, dt: float, theiler: int) -> tuple[float, float]:
    """(lambda_max, its standard error) [1 / time unit of ``dt``] from the full Jacobian of the
    delay vectors' map over half the longest delay (at least one sample), fitted over the same
    neighbourhoods as :func:`local_jacobian_growth` and along as much of the record (MAX_STEPS
    delays).  ``x`` (n,) or (n, channels), ``delays``: one per channel [samples], ``m``
    coordinates per channel: the embedding the divergence curves use, so several channels need
    no scalar stand-in.  Why half a delay: the map over one sample is nearly the identity, and on
    weak chaos its fit's errors, not the dynamics, grow the product (Rossler, 0.01 nats per
    sample: +13 .. +33 % over one sample on some records, within 10 % over half a delay)."""
    delays = tuple(np.atleast_1d(delays).astype(int))
    step = max(1, max(delays) // 2)
    y = embed(as_channels(x), delays, m)
    n, dim = len(y) - step, y.shape[1]
    n_steps = min((MAX_STEPS + ALIGNMENT_STEPS) * max(delays) // step, (n - 1) // step)
    k = NEIGHBOURS_PER_DIMENSION * dim + 2
    if n_steps <= 2 * ALIGNMENT_STEPS or n - 2 * theiler - 1 < k:
        return float("nan"), float("nan")
    jacobians = _fitted_maps(y[:n], y[step:n + step], np.arange(n_steps) * step, theiler, k)
    return _tangent_growth(lambda v, jac: v @ jac, jacobians, dim, step * dt, ALIGNMENT_STEPS * max(delays) // step)


def _tangent_growth(push, maps, m: int, dt_step: float, alignment: int = ALIGNMENT_STEPS) -> tuple[float, float]:
    """(mean, standard error) of a tangent vector's log growth per time unit under ``push(v,
    map)`` along ``maps`` (one per step of ``dt_step``), the first ``alignment`` steps discarded;
    NaN when a map annihilates it (a flat neighbourhood: a stuck phase held exactly)."""
    v = np.full(m, 1.0 / np.sqrt(m))
    logs = np.empty(len(maps))
    for step, a in enumerate(maps):
        v = push(v, a)
        norm = np.linalg.norm(v)
        if not norm > 0.0:
            return float("nan"), float("nan")
        logs[step] = np.log(norm)
        v /= norm
    growth = logs[alignment:] / dt_step
    batches = np.array_split(growth, BATCHES)
    error = np.std([b.mean() for b in batches], ddof=1) / np.sqrt(BATCHES)
    return float(np.mean(growth)), float(error)


def _fitted_maps(y: np.ndarray, out: np.ndarray, refs: np.ndarray, theiler: int, k: int) -> np.ndarray:
    """The local linear maps at each reference (n_ref, m, outputs): affine least squares of
    out[j] - out[i] on y[j] - y[i] over the k nearest neighbours j of y[i] (a tiny ridge keeps
    a degenerate neighbourhood solvable); ``out`` (n, outputs)."""
    j, _ = neighbours_outside(y, refs, theiler, k=k, tree=cKDTree(y))
    j = np.where(j >= 0, j, refs[:, None])
    dy = y[j] - y[refs][:, None, :]
    design = np.concatenate([dy, np.ones(dy.shape[:2] + (1,))], axis=2)
    gram = np.einsum("nki,nkj->nij", design, design)
    m1 = gram.shape[1]
    gram += 1e-10 * (np.einsum("nii->n", gram) / m1)[:, None, None] * np.eye(m1)
    rhs = np.einsum("nki,nkl->nil", design, out[j] - out[refs][:, None, :])
    return np.linalg.solve(gram, rhs)[:, :m1 - 1, :]
