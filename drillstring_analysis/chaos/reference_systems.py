"""Reference chaotic systems with known Lyapunov exponents, as compiled :class:`TangentFlow`\\ s,
for tests and benchmarks of the generic estimator.

* Lorenz (sigma = 10, rho = 28, beta = 8/3): lambda = 0.9056, 0, -14.5723 1/s (Sprott 2003);
  the exponents sum to the constant divergence -(sigma + 1 + beta).  Its right-hand side
  (:func:`lorenz_rhs`) is written once, here, and compiled; the data path's labelled series,
  the test data and the benches integrate it with scipy through :func:`lorenz_rhs`.
"""
from __future__ import annotations

import numba
import numpy as np

from .lyapunov import TangentFlow, substep_count

__all__ = ["LORENZ_PARAMETERS", "LORENZ_EXPONENTS", "LorenzFlow", "lorenz_rhs", "lorenz_jacobian"]

#: sigma, rho, beta of the classical Lorenz attractor.
LORENZ_PARAMETERS = (10.0, 28.0, 8.0 / 3.0)
#: Its published Lyapunov spectrum [1/s] (Sprott, "Chaos and Time-Series Analysis", 2003).
LORENZ_EXPONENTS = (0.9056, 0.0, -14.5723)


@numba.njit(cache=True)
def _lorenz(x, p, out):
    out[0] = p[0] * (x[1] - x[0])
    out[1] = x[0] * (p[1] - x[2]) - x[1]
    out[2] = x[0] * x[1] - p[2] * x[2]


def lorenz_rhs(t: float, x, parameters: tuple[float, float, float] = LORENZ_PARAMETERS) -> np.ndarray:
    """``dx/dt`` of the Lorenz system at state ``x`` (autonomous: ``t`` is unused), in the
    ``f(t, x)`` form of scipy's ``solve_ivp`` and :class:`~.lyapunov.OdeTangentFlow`."""
    out = np.empty(3)
    _lorenz(np.asarray(x, dtype=float), np.asarray(parameters, dtype=float), out)
    return out


def lorenz_jacobian(t: float, x, parameters: tuple[float, float, float] = LORENZ_PARAMETERS) -> np.ndarray:
    """``d(dx/dt)/dx`` (3 x 3) [1/s] at state ``x``: the matrix the compiled tangent step applies."""
    sigma, rho, beta = parameters
    return np.array([[-sigma, sigma, 0.0],
                     [rho - x[2], -1.0, -x[0]],
                     [x[1], x[0], -beta]])


@numba.njit(cache=True)
def _lorenz_tangent(x, q, p, out):
    for j in range(q.shape[1]):
        out[0, j] = p[0] * (q[1, j] - q[0, j])
        out[1, j] = (p[1] - x[2]) * q[0, j] - q[1, j] - x[0] * q[2, j]
        out[2, j] = x[1] * q[0, j] + x[0] * q[1, j] - p[2] * q[2, j]


@numba.njit(cache=True)
def _lorenz_rk4(x, q, h, n_steps, p):
    """Classical RK4 on (x, Q): the tangent stages use the state stages' points."""
    kx = np.empty((4, 3))
    kq = np.empty((4, 3, q.shape[1]))
    xs = np.empty(3)
    qs = np.empty_like(q)
    weights = (0.0, 0.5, 0.5, 1.0)
    for _ in range(n_steps):
        for s in range(4):
            if s == 0:
                xs[:] = x
                qs[:] = q
            else:
                xs[:] = x + weights[s] * h * kx[s - 1]
                qs[:] = q + weights[s] * h * kq[s - 1]
            _lorenz(xs, p, kx[s])
            _lorenz_tangent(xs, qs, p, kq[s])
        x = x + h / 6.0 * (kx[0] + 2.0 * kx[1] + 2.0 * kx[2] + kx[3])
        q = q + h / 6.0 * (kq[0] + 2.0 * kq[1] + 2.0 * kq[2] + kq[3])
    return x, q


class LorenzFlow(TangentFlow):
    """The Lorenz system and its variational equation, fixed-step RK4 compiled by numba.

    Parameters
    ----------
    max_step : float
        Largest RK4 step [s] (0.01 s: the exponents to about 1e-4).
    parameters : tuple of float
        (sigma, rho, beta).
    """

    dim = 3

    def __init__(self, max_step: float = 0.01, parameters: tuple[float, float, float] = LORENZ_PARAMETERS):
        if not max_step > 0.0:
            raise ValueError(f"max_step must be > 0 s, got {max_step}")
        self.max_step = float(max_step)
        self.parameters = np.array(parameters, dtype=float)

    def advance(self, t: float, x: np.ndarray, Q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Integrate ``(x, Q)`` over ``[t, t + dt]`` [s] (autonomous: ``t`` is unused)."""
        n = substep_count(dt, self.max_step)
        q = np.ascontiguousarray(np.asarray(Q, dtype=float).reshape(3, -1))
        return _lorenz_rk4(np.asarray(x, dtype=float), q, dt / n, n, self.parameters)
