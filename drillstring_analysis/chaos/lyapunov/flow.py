"""Tangent flows: a dynamical system that advances its state together with tangent vectors,
and :class:`OdeTangentFlow`, any ODE with a Jacobian integrated by fixed-step classical RK4."""
from __future__ import annotations

import abc
import math
from typing import Callable

import numpy as np

#: Default maximum RK4 step of :class:`OdeTangentFlow` [s].
DEFAULT_MAX_STEP_S = 0.01
#: Relative slack when splitting a step into RK4 substeps: a step that exceeds ``max_step``
#: only by round-off (e.g. ``t1 - t0`` of two sample times) must not become two substeps.
STEP_COUNT_REL_SLACK = 1e-9


class TangentFlow(abc.ABC):
    """A dynamical system that can advance its state together with tangent vectors.

    Attributes
    ----------
    dim : int
        Dimension ``n`` of the tangent space.  The state may carry extra entries that are
        not perturbed (e.g. the spindle angle, a known function of time); the flow knows
        which entries form the tangent space.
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

    Parameters
    ----------
    f : callable
        Right-hand side, ``f(t [s], x) -> dx/dt``.
    jac : callable
        Jacobian of the first ``dim`` components of ``f`` with respect to the first ``dim``
        components of ``x``, ``jac(t, x) -> (dim, dim)`` array [1/s].
    dim : int
        Tangent dimension ``n``.
    max_step : float
        Largest RK4 substep [s].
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
