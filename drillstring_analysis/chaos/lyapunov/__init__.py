"""Tangent-space Lyapunov exponents, generic over dynamical systems (thesis section 2.5.1).

The state ``x`` and ``k`` tangent vectors (the columns of ``Q``, shape ``(n, k)``) are
integrated together, the tangent vectors by the linearised equation ``eta' = J(x, t) eta``
(thesis Eq. 2.53).  Every interval ``dt`` the tangent vectors are re-orthonormalised by a QR
factorisation -- the numerically stable equivalent of the Gram-Schmidt procedure of Eqs.
2.55-2.56 -- and the exponents are the running averages (Eq. 2.58)

    lambda_i = sum_m ln |R_ii^(m)| / (t - t0)        [1/s].

**Uncertainty.**  The cumulative log stretch ``S(t) = sum ln R_11`` of a chaotic flow is
``lambda t`` plus a diffusive part (variance ``D t``) plus a bounded part ``B`` (how the
tangent vector's length happens to stand relative to its typical value at the current point
of the attractor): ``lambda_hat = S(T) / T`` has variance ``D / T + c / T^2`` with
``c = 2 Var(B)``.  The per-interval growth rates are strongly anti-correlated by ``B`` (their
autocovariance oscillates and nearly cancels), so naive, batch-means and kernel estimates of
the error are far off at the run lengths used here (batch means overstate it 2.5-4x on Lorenz
and the drill string).  :func:`growth_variance` instead fits the variogram of ``S`` -- the
mean square of ``S(t + tau) - S(t) - lambda_hat tau`` over all windows -- with
``D tau + c`` (corrected for the centering) over lags from 1/20 to 1/5 of the run, and reports ``sqrt(D T + c) / T`` as
the standard error, with a Student t interval at the stated level (degrees of freedom: the
independent windows at the fit's central lag, :func:`variogram_dof`, about 10).
``bench/lyapunov_coverage.py`` measures its coverage; a regime verdict is "chaotic" or
"periodic" only when the interval excludes zero (:func:`..regimes.interval_regime`).

**Stopping.**  :class:`StoppingRule` lets :func:`lyapunov_spectrum` continue past
``n_intervals`` in chunks until the interval on lambda_1 is narrow enough (absolute
``target_ci`` [1/s] or relative ``rel_ci``), or an interval / wall-time limit is reached;
``LyapunovResult.stopped_by`` says which.

Two front ends share one :class:`LyapunovAccumulator`:

* :func:`lyapunov_spectrum` -- batch: settle, then integrate ``n_intervals`` intervals.
* :class:`StreamingLyapunov` -- online: fed timestamped states of a running simulation at any
  rate; it *shadows* the received trajectory (see the class docstring).

A system is described by a :class:`TangentFlow`.  :class:`OdeTangentFlow` wraps any ODE
``x' = f(t, x)`` with a Jacobian callable and integrates it with fixed-step classical RK4, so
results are deterministic and bit-reproducible.

Modules: ``flow`` (:class:`TangentFlow`, :class:`OdeTangentFlow`), ``result``
(:class:`LyapunovResult`, :func:`lyapunov_verdict`), ``uncertainty`` (:func:`growth_variance`,
the variogram fit), ``accumulator`` (:class:`LyapunovAccumulator`, the QR step), ``batch``
(:func:`lyapunov_spectrum`, :class:`StoppingRule`), ``streaming`` (:class:`StreamingLyapunov`).
May import: numpy, scipy and ``chaos/`` only.  Public names: those in ``__all__``.
"""
from .accumulator import (DEFAULT_CONVERGENCE_TOL, DEFAULT_SCALE_FLOOR_PER_S, DEFAULT_WINDOW_FRACTION,
                          LyapunovAccumulator, initial_tangent_vectors, max_off_diagonal_of_gram,
                          orthonormalise)
from .batch import DEFAULT_INTERVAL_S, DEFAULT_N_INTERVALS, StoppingRule, lyapunov_spectrum
from .flow import DEFAULT_MAX_STEP_S, OdeTangentFlow, TangentFlow, substep_count
from .result import STOP_REASONS, LyapunovResult, lyapunov_verdict
from .streaming import DEFAULT_STREAM_HISTORY_CAPACITY, StreamingLyapunov
from .uncertainty import DEFAULT_CI_LEVEL, MIN_CI_INTERVALS, growth_variance, variogram_dof, variogram_lags

__all__ = ["TangentFlow", "OdeTangentFlow", "substep_count", "LyapunovResult", "lyapunov_verdict",
           "STOP_REASONS", "growth_variance", "variogram_dof", "variogram_lags", "LyapunovAccumulator",
           "orthonormalise", "max_off_diagonal_of_gram", "initial_tangent_vectors", "StoppingRule",
           "lyapunov_spectrum", "StreamingLyapunov", "DEFAULT_INTERVAL_S", "DEFAULT_N_INTERVALS",
           "DEFAULT_MAX_STEP_S", "DEFAULT_CI_LEVEL", "MIN_CI_INTERVALS", "DEFAULT_CONVERGENCE_TOL",
           "DEFAULT_WINDOW_FRACTION", "DEFAULT_SCALE_FLOOR_PER_S", "DEFAULT_STREAM_HISTORY_CAPACITY"]
