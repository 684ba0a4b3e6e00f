"""Tangent-space Lyapunov exponents, generic over dynamical systems (thesis section 2.5.1).

The state ``x`` and ``k`` tangent vectors (the columns of ``Q``, shape ``(n, k)``) are
integrated together, the tangent vectors by the linearised equation ``eta' = J(x, t) eta``
(thesis Eq. 2.53).  Every interval ``dt`` the tangent vectors are re-orthonormalised by a QR
factorisation -- the numerically stable equivalent of the Gram-Schmidt procedure of Eqs.
2.55-2.56 -- and the exponents are the running averages (Eq. 2.58)

    lambda_i = sum_m ln |R_ii^(m)| / (t - t0)        [1/s].

Two front ends share one :class:`LyapunovAccumulator`:

* :func:`lyapunov_spectrum` -- batch: settle, then integrate ``n_intervals`` intervals.
* :class:`StreamingLyapunov` -- online: fed timestamped states of a running simulation at any
  rate; it *shadows* the received trajectory (see the class docstring).

A system is described by a :class:`TangentFlow`.  :class:`OdeTangentFlow` wraps any ODE
``x' = f(t, x)`` with a Jacobian callable and integrates it with fixed-step classical RK4, so
results are deterministic and bit-reproducible.
"""
from __future__ import annotations

import abc
import math
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

#: Default re-orthonormalisation interval Delta t [s].
DEFAULT_INTERVAL_S = 1.0
#: Default number of renormalisation intervals of a batch run.
DEFAULT_N_INTERVALS = 500
#: Default maximum RK4 step of :class:`OdeTangentFlow` [s].
DEFAULT_MAX_STEP_S = 0.01
#: Default fraction of the run (last intervals) over which convergence is judged.
DEFAULT_WINDOW_FRACTION = 0.2
#: Default floor of the exponent scale in the relative convergence measure [1/s]; keeps the
#: measure finite when the largest exponent is (close to) zero, e.g. a quasi-periodic orbit.
DEFAULT_SCALE_FLOOR_PER_S = 1e-2
#: Default tolerance of :meth:`LyapunovAccumulator.converged` (relative spread of lambda_1).
DEFAULT_CONVERGENCE_TOL = 0.05
#: Fewest intervals in the convergence window for the measure to be defined.
MIN_WINDOW_INTERVALS = 5
#: Relative slack when splitting a step into RK4 substeps: a step that exceeds ``max_step``
#: only by round-off (e.g. ``t1 - t0`` of two sample times) must not become two substeps.
STEP_COUNT_REL_SLACK = 1e-9
#: Relative tolerance, in units of the interval, for "a sample lies on a renormalisation
#: boundary" (sample times and boundaries are both sums of floats).
BOUNDARY_REL_TOL = 1e-9
#: Default number of intervals the streaming estimator keeps in its history (bounded memory
#: for long-running nodes).
DEFAULT_STREAM_HISTORY_CAPACITY = 100_000


class TangentFlow(abc.ABC):
    """A dynamical system that can advance its state together with tangent vectors.

    Attributes:
        dim: dimension ``n`` of the tangent space.  The state may carry extra entries that
            are not perturbed (e.g. the spindle angle, a known function of time); the flow
            knows which entries form the tangent space.
    """

    dim: int

    @abc.abstractmethod
    def advance(self, t: float, x: np.ndarray, Q: np.ndarray, dt: float
                ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate state ``x`` and tangent vectors ``Q`` (``(dim, k)``, ``k >= 0``) over
        ``[t, t + dt]`` [s]; return ``(x_new, Q_new)``.  ``k == 0`` advances the state only.
        """

    def advance_state(self, t: float, x: np.ndarray, dt: float) -> np.ndarray:
        """Integrate the state only over ``[t, t + dt]`` [s] (used for settling)."""
        x_new, _ = self.advance(t, x, np.zeros((self.dim, 0)), dt)
        return x_new


def substep_count(dt: float, max_step: float) -> int:
    """Number of equal substeps of at most ``max_step`` [s] covering ``dt`` [s]."""
    return max(1, math.ceil(dt / max_step * (1.0 - STEP_COUNT_REL_SLACK)))


class OdeTangentFlow(TangentFlow):
    """ODE ``x' = f(t, x)`` with Jacobian ``jac(t, x)`` (``dim x dim``), fixed-step RK4.

    The tangent space is the first ``dim`` entries of the state; further entries (if ``f``
    returns them) are integrated but not perturbed.  ``advance`` splits ``dt`` into
    ``ceil(dt / max_step)`` equal substeps of classical RK4 on the augmented system
    ``(x, Q)``; the state part of the scheme does not depend on ``Q``, so a state advanced
    with or without tangent vectors is bit-identical.

    Args:
        f: right-hand side, ``f(t [s], x) -> dx/dt``.
        jac: Jacobian of the first ``dim`` components of ``f`` with respect to the first
            ``dim`` components of ``x``, ``jac(t, x) -> (dim, dim)`` array [1/s].
        dim: tangent dimension ``n``.
        max_step: largest RK4 substep [s].
    """

    def __init__(self, f: Callable[[float, np.ndarray], np.ndarray],
                 jac: Callable[[float, np.ndarray], np.ndarray],
                 dim: int, max_step: float = DEFAULT_MAX_STEP_S):
        if dim < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        if not max_step > 0.0:
            raise ValueError(f"max_step must be > 0 s, got {max_step}")
        self.f = f
        self.jac = jac
        self.dim = int(dim)
        self.max_step = float(max_step)

    def _tangent_rate(self, t: float, x: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """``J(x, t) Q`` [1/s times Q's units]."""
        return np.asarray(self.jac(t, x), dtype=float) @ Q

    def _rk4_step(self, t: float, x: np.ndarray, Q: np.ndarray, h: float
                  ) -> tuple[np.ndarray, np.ndarray]:
        """One classical RK4 step of size ``h`` [s] on the augmented system."""
        with_tangent = Q.shape[1] > 0
        f = self.f
        k1 = np.asarray(f(t, x), dtype=float)
        x2 = x + 0.5 * h * k1
        k2 = np.asarray(f(t + 0.5 * h, x2), dtype=float)
        x3 = x + 0.5 * h * k2
        k3 = np.asarray(f(t + 0.5 * h, x3), dtype=float)
        x4 = x + h * k3
        k4 = np.asarray(f(t + h, x4), dtype=float)
        x_new = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not with_tangent:
            return x_new, Q
        l1 = self._tangent_rate(t, x, Q)
        l2 = self._tangent_rate(t + 0.5 * h, x2, Q + 0.5 * h * l1)
        l3 = self._tangent_rate(t + 0.5 * h, x3, Q + 0.5 * h * l2)
        l4 = self._tangent_rate(t + h, x4, Q + h * l3)
        Q_new = Q + (h / 6.0) * (l1 + 2.0 * l2 + 2.0 * l3 + l4)
        return x_new, Q_new

    def advance(self, t: float, x: np.ndarray, Q: np.ndarray, dt: float
                ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate ``(x, Q)`` over ``[t, t + dt]`` [s] with equal RK4 substeps."""
        x = np.array(x, dtype=float)
        Q = np.array(Q, dtype=float).reshape(self.dim, -1)
        n_sub = substep_count(dt, self.max_step)
        h = dt / n_sub
        for i in range(n_sub):
            x, Q = self._rk4_step(t + i * h, x, Q, h)
        return x, Q


def orthonormalise(Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """QR factorisation ``Y = Q R`` with a positive diagonal of ``R`` (unique for full rank).

    Fixing the signs makes ``Q`` the Gram-Schmidt result of Eqs. 2.55-2.56 and keeps the
    tangent vectors continuous from one interval to the next.
    """
    Q, R = np.linalg.qr(Y, mode="reduced")
    signs = np.sign(np.diag(R))
    signs[signs == 0.0] = 1.0
    return Q * signs, R * signs[:, None]


def max_off_diagonal_of_gram(Q: np.ndarray) -> float:
    """Largest ``|(Q^T Q)_ij|``, ``i != j`` -- the thesis's orthonormality check (Eq. 2.57)."""
    gram = Q.T @ Q
    if gram.shape[0] < 2:
        return 0.0
    return float(np.max(np.abs(gram - np.diag(np.diag(gram)))))


@dataclass
class LyapunovResult:
    """Outcome of a Lyapunov-exponent estimate.

    Attributes:
        exponents: ``(k,)`` estimated exponents [1/s], in QR column order (largest first once
            the tangent vectors have aligned).
        history_t: ``(n_intervals,)`` time at the end of each interval [s].
        history: ``(n_intervals, k)`` running estimates after each interval [1/s].
        orthonormality_error: ``(n_intervals,)`` largest |off-diagonal| of ``Q^T Q`` after each
            re-orthonormalisation (dimensionless; thesis Fig. 4.8).
        converged: whether :meth:`LyapunovAccumulator.convergence` met the tolerance.
        convergence: the relative convergence measure (dimensionless; ``inf`` if undefined).
        final_state: state at ``final_time``.
        final_time: time of the last state [s].
    """

    exponents: np.ndarray
    history_t: np.ndarray
    history: np.ndarray
    orthonormality_error: np.ndarray
    converged: bool
    convergence: float
    final_state: np.ndarray
    final_time: float


class LyapunovAccumulator:
    """Running sums of ``ln |R_ii|`` and the per-interval history (thesis Eq. 2.58).

    Args:
        k: number of exponents (tangent vectors).
        t0: time the accumulation starts [s] (denominator ``t - t0`` of Eq. 2.58).
        history_capacity: keep only the last this-many intervals of history (``None``:
            unbounded).  The exponents themselves always use the full sums.
    """

    def __init__(self, k: int, t0: float, history_capacity: int | None = None):
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        self.k = int(k)
        self.t0 = float(t0)
        self.t_last = float(t0)
        self.log_sums = np.zeros(self.k)
        self.intervals_done = 0
        self._history_t: deque = deque(maxlen=history_capacity)
        self._history: deque = deque(maxlen=history_capacity)
        self._ortho: deque = deque(maxlen=history_capacity)

    def renormalise(self, t: float, Y: np.ndarray) -> np.ndarray:
        """Re-orthonormalise the evolved tangent vectors ``Y`` (``(n, k)``) at time ``t`` [s].

        Adds ``ln |R_ii|`` to the sums, records the history, returns the new orthonormal ``Q``.
        """
        Q, R = orthonormalise(Y)
        # A vanished tangent direction would give ln 0; clamp to the smallest normal float
        # so the sums stay finite (its exponent then reads as "very negative").
        stretch = np.maximum(np.abs(np.diag(R)), np.finfo(float).tiny)
        self.log_sums += np.log(stretch)
        self.t_last = float(t)
        self.intervals_done += 1
        self._history_t.append(self.t_last)
        self._history.append(self.exponents.copy())
        self._ortho.append(max_off_diagonal_of_gram(Q))
        return Q

    @property
    def exponents(self) -> np.ndarray:
        """Current estimates ``sum ln|R_ii| / (t - t0)`` [1/s]; NaN before the first interval."""
        elapsed = self.t_last - self.t0
        if self.intervals_done == 0 or elapsed <= 0.0:
            return np.full(self.k, np.nan)
        return self.log_sums / elapsed

    @property
    def history_t(self) -> np.ndarray:
        """End time of each recorded interval [s]."""
        return np.array(self._history_t, dtype=float)

    @property
    def history(self) -> np.ndarray:
        """``(n_recorded, k)`` running estimates after each interval [1/s]."""
        return np.array(self._history, dtype=float).reshape(-1, self.k)

    @property
    def orthonormality_error(self) -> np.ndarray:
        """Largest |off-diagonal| of ``Q^T Q`` after each re-orthonormalisation."""
        return np.array(self._ortho, dtype=float)

    def convergence(self, window_fraction: float = DEFAULT_WINDOW_FRACTION,
                    scale_floor: float = DEFAULT_SCALE_FLOOR_PER_S) -> float:
        """Relative spread of the running largest exponent over the end of the run.

        Defined as ``(max - min) / max(|lambda_1|, scale_floor)`` of the running estimate of
        ``lambda_1`` over the last ``window_fraction`` of the recorded intervals (at least
        :data:`MIN_WINDOW_INTERVALS`).  A converged estimate barely moves over the last part
        of the run, so the measure tends to 0; ``scale_floor`` [1/s] keeps it meaningful
        when ``lambda_1`` is near 0 (quasi-periodic motion).  ``inf`` if too few intervals.
        """
        hist = self.history
        n_window = max(MIN_WINDOW_INTERVALS, math.ceil(window_fraction * len(hist)))
        if len(hist) < n_window:
            return math.inf
        tail = hist[-n_window:, 0]
        scale = max(abs(float(tail[-1])), scale_floor)
        return float((tail.max() - tail.min()) / scale)

    def converged(self, tol: float = DEFAULT_CONVERGENCE_TOL,
                  window_fraction: float = DEFAULT_WINDOW_FRACTION,
                  scale_floor: float = DEFAULT_SCALE_FLOOR_PER_S) -> bool:
        """``convergence(window_fraction, scale_floor) <= tol``."""
        return self.convergence(window_fraction, scale_floor) <= tol

    def result(self, final_state: np.ndarray, final_time: float,
               tol: float = DEFAULT_CONVERGENCE_TOL,
               window_fraction: float = DEFAULT_WINDOW_FRACTION,
               scale_floor: float = DEFAULT_SCALE_FLOOR_PER_S) -> LyapunovResult:
        """Snapshot of the estimate as a :class:`LyapunovResult`."""
        measure = self.convergence(window_fraction, scale_floor)
        return LyapunovResult(
            exponents=self.exponents.copy(), history_t=self.history_t,
            history=self.history, orthonormality_error=self.orthonormality_error,
            converged=bool(measure <= tol), convergence=measure,
            final_state=np.array(final_state, dtype=float), final_time=float(final_time))


def initial_tangent_vectors(dim: int, k: int, Q0: np.ndarray | None = None) -> np.ndarray:
    """First ``k`` columns of the identity (thesis Eq. 2.54), or ``Q0`` orthonormalised."""
    if not 1 <= k <= dim:
        raise ValueError(f"k must be in [1, {dim}], got {k}")
    if Q0 is None:
        return np.eye(dim)[:, :k]
    Q0 = np.asarray(Q0, dtype=float)
    if Q0.shape != (dim, k):
        raise ValueError(f"Q0 must have shape {(dim, k)}, got {Q0.shape}")
    # Orthonormalising the user's vectors is not a renormalisation: nothing is accumulated.
    return orthonormalise(Q0)[0]


def lyapunov_spectrum(flow: TangentFlow, x0: np.ndarray, t0: float = 0.0,
                      settle_time: float = 0.0, n_intervals: int = DEFAULT_N_INTERVALS,
                      interval: float = DEFAULT_INTERVAL_S, k: int = 1,
                      Q0: np.ndarray | None = None,
                      convergence_tol: float = DEFAULT_CONVERGENCE_TOL,
                      window_fraction: float = DEFAULT_WINDOW_FRACTION,
                      scale_floor: float = DEFAULT_SCALE_FLOOR_PER_S) -> LyapunovResult:
    """Batch estimate of the ``k`` largest Lyapunov exponents [1/s].

    The state is first integrated alone for ``settle_time`` [s] (``flow.advance_state``) so
    it reaches the attractor, then state and tangent vectors are integrated for
    ``n_intervals`` intervals of ``interval`` [s], re-orthonormalising after each.  Interval
    ``m`` ends at ``t_start + m * interval`` (computed, not accumulated, so the boundaries
    match :class:`StreamingLyapunov`'s).
    """
    if n_intervals < 1 or not interval > 0.0 or settle_time < 0.0:
        raise ValueError("need n_intervals >= 1, interval > 0 s and settle_time >= 0 s")
    Q = initial_tangent_vectors(flow.dim, k, Q0)
    x = np.array(x0, dtype=float)
    t_start = float(t0)
    if settle_time > 0.0:
        x = flow.advance_state(t_start, x, settle_time)
        t_start += settle_time
    acc = LyapunovAccumulator(k, t_start)
    t = t_start
    for m in range(1, n_intervals + 1):
        t_end = t_start + m * interval
        x, Y = flow.advance(t, x, Q, t_end - t)
        Q = acc.renormalise(t_end, Y)
        t = t_end
    return acc.result(x, t, convergence_tol, window_fraction, scale_floor)


class StreamingLyapunov:
    """Online Lyapunov exponents from timestamped states of a running simulation.

    **Shadowing.**  Between two consecutive received samples ``(t_a, x_a)`` and
    ``(t_b, x_b)`` the tangent vectors are integrated with the model (``flow.advance``)
    starting from the last *received* state ``x_a``; the state the model produces at ``t_b``
    is discarded and replaced by the received ``x_b``.  The estimate therefore follows the
    real trajectory while the tangent dynamics use the model's exact Jacobian.  Interpolating
    the states between samples instead would evaluate the Jacobian along a fake (chordal)
    trajectory and bias lambda; shadowing only uses exact model dynamics over short spans,
    so the sole error is the sample-to-sample mismatch between model and received state,
    which vanishes when the stream is fed every integrator step (it then reproduces
    :func:`lyapunov_spectrum` exactly, up to round-off).

    Renormalisation boundaries lie at ``t_start + m * interval``.  When one falls between
    two samples, the tangent vectors (and the model state) are advanced exactly to the
    boundary, renormalised, and then advanced on to the next sample.

    Samples with non-finite values, a wrong state shape or a time not after the previous
    sample are rejected (counted in ``rejected_count``, ``feed`` returns ``False``); bad
    data never raises.  A gap between samples longer than ``max_gap`` [s] resets the
    estimator (sums, interval count and history; ``reset_count`` increments) and the
    settling period starts again -- a gap usually means the simulation was restarted or
    reconfigured, so the old tangent vectors and sums no longer describe its trajectory.

    Args:
        flow: the model's tangent flow.
        interval: re-orthonormalisation interval [s].
        k: number of exponents.
        settle_time: time after the first sample during which samples only update the state
            (transient) [s].
        max_gap: largest accepted time between samples before a reset [s].
        Q0: initial tangent vectors (default: identity columns, Eq. 2.54).
        history_capacity: intervals of history kept (bounded memory).
        convergence_tol: tolerance of ``converged`` (see
            :meth:`LyapunovAccumulator.convergence`).
    """

    def __init__(self, flow: TangentFlow, interval: float, k: int = 1,
                 settle_time: float = 0.0, max_gap: float = math.inf,
                 Q0: np.ndarray | None = None,
                 history_capacity: int | None = DEFAULT_STREAM_HISTORY_CAPACITY,
                 convergence_tol: float = DEFAULT_CONVERGENCE_TOL):
        if not interval > 0.0 or settle_time < 0.0 or not max_gap > 0.0:
            raise ValueError("need interval > 0 s, settle_time >= 0 s and max_gap > 0 s")
        self.flow = flow
        self.interval = float(interval)
        self.k = int(k)
        self.settle_time = float(settle_time)
        self.max_gap = float(max_gap)
        self.history_capacity = history_capacity
        self.convergence_tol = float(convergence_tol)
        self._Q_initial = initial_tangent_vectors(flow.dim, self.k, Q0)
        self.rejected_count = 0
        self.reset_count = 0
        self._state_shape: tuple[int, ...] | None = None
        self._restart()

    # --- bookkeeping -----------------------------------------------------------------
    def _restart(self) -> None:
        """Forget the trajectory: next accepted sample starts a new settling period."""
        self._t_last: float | None = None
        self._x_last: np.ndarray | None = None
        self._t_first: float | None = None
        self._t_start: float | None = None   # start of accumulation (after settling)
        self._Q: np.ndarray | None = None
        self._next_boundary_index = 1
        self._acc: LyapunovAccumulator | None = None

    def _is_valid(self, t: float, x: np.ndarray) -> bool:
        """Finite time and state of the expected shape, strictly after the last sample."""
        if not np.isfinite(t) or x.ndim != 1 or not np.all(np.isfinite(x)):
            return False
        if self._state_shape is not None and x.shape != self._state_shape:
            return False
        return self._t_last is None or t > self._t_last

    def _begin_accumulation(self, t: float) -> None:
        """Start integrating tangent vectors from the sample at ``t`` [s]."""
        self._t_start = t
        self._Q = self._Q_initial.copy()
        self._next_boundary_index = 1
        self._acc = LyapunovAccumulator(self.k, t, self.history_capacity)

    def _next_boundary(self) -> float:
        return self._t_start + self._next_boundary_index * self.interval

    def _integrate_tangent(self, t_a: float, x_a: np.ndarray, t_b: float) -> None:
        """Shadowing step: advance Q along the model from received ``x_a`` at ``t_a`` to
        ``t_b`` [s], renormalising at every boundary passed (model state is then dropped)."""
        tol = BOUNDARY_REL_TOL * self.interval
        t, x = t_a, x_a
        while self._next_boundary() <= t_b + tol:
            t_boundary = self._next_boundary()
            if t_boundary - t > tol:
                x, Y = self.flow.advance(t, x, self._Q, t_boundary - t)
            else:
                Y = self._Q
            self._Q = self._acc.renormalise(t_boundary, Y)
            self._next_boundary_index += 1
            t = t_boundary
        if t_b - t > tol:
            _, self._Q = self.flow.advance(t, x, self._Q, t_b - t)

    # --- public API --------------------------------------------------------------------
    def feed(self, t: float, x: np.ndarray) -> bool:
        """Accept the state ``x`` at time ``t`` [s]; ``False`` if the sample was rejected."""
        try:
            t = float(t)
            x = np.array(x, dtype=float)
        except (TypeError, ValueError):
            self.rejected_count += 1
            return False
        if not self._is_valid(t, x):
            self.rejected_count += 1
            return False
        if self._t_last is not None and t - self._t_last > self.max_gap:
            self.reset_count += 1
            self._restart()
        self._state_shape = x.shape
        if self._t_first is None:
            self._t_first = t
        if self._acc is None:
            if t - self._t_first >= self.settle_time:
                self._begin_accumulation(t)
        else:
            self._integrate_tangent(self._t_last, self._x_last, t)
        self._t_last, self._x_last = t, x
        return True

    @property
    def exponents(self) -> np.ndarray:
        """Current estimates [1/s] (as of the last renormalisation); NaN before the first."""
        if self._acc is None:
            return np.full(self.k, np.nan)
        return self._acc.exponents

    @property
    def intervals_done(self) -> int:
        """Renormalisation intervals completed since the (last) start."""
        return 0 if self._acc is None else self._acc.intervals_done

    @property
    def history(self) -> np.ndarray:
        """``(n_recorded, k)`` running estimates after each interval [1/s]."""
        if self._acc is None:
            return np.zeros((0, self.k))
        return self._acc.history

    @property
    def history_t(self) -> np.ndarray:
        """End time of each recorded interval [s]."""
        return np.zeros(0) if self._acc is None else self._acc.history_t

    def convergence(self, window_fraction: float = DEFAULT_WINDOW_FRACTION,
                    scale_floor: float = DEFAULT_SCALE_FLOOR_PER_S) -> float:
        """See :meth:`LyapunovAccumulator.convergence`; ``inf`` before accumulation."""
        if self._acc is None:
            return math.inf
        return self._acc.convergence(window_fraction, scale_floor)

    @property
    def converged(self) -> bool:
        """Convergence measure within ``convergence_tol``."""
        return self.convergence() <= self.convergence_tol

    def result(self) -> LyapunovResult:
        """Snapshot of the estimate; ``final_state``/``final_time`` are the last sample."""
        x_last = np.zeros(0) if self._x_last is None else self._x_last
        t_last = math.nan if self._t_last is None else self._t_last
        if self._acc is None:
            return LyapunovResult(np.full(self.k, np.nan), np.zeros(0),
                                  np.zeros((0, self.k)), np.zeros(0), False, math.inf,
                                  np.array(x_last, dtype=float), t_last)
        return self._acc.result(x_last, t_last, self.convergence_tol)
