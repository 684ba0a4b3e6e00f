"""Plain fixed-step RK4 of the modal state: the baseline the adaptive kernel is measured against.

Contact is read off the state in every stage (flags -1), so the contact kink falls inside steps
and costs the method its order on every impact; no events, no tangent vectors.
"""
from __future__ import annotations

import numpy as np
from numba import njit

import _common  # noqa: F401

from drillstring_sim.dynamics.modal_system import N_STABILIZERS, ModalSystem, modal_rhs  # noqa: E402
from drillstring_sim.dynamics.forces import JIT  # noqa: E402


@njit(**JIT)
def rk4_kernel(z, t, n_steps, h, omega, system, work):
    """n_steps classical RK4 steps of size h [s] from modal state z at t [s] (in place); returns t.

    ``system`` is ``ModalSystem.arrays``; ``work`` a (5, 2N+1) array.
    """
    flags = np.full(N_STABILIZERS, -1, dtype=np.int64)
    k1, k2, k3, k4, zt = work[0], work[1], work[2], work[3], work[4]
    for _ in range(n_steps):
        modal_rhs(z, omega, flags, system, k1)
        for i in range(z.size):
            zt[i] = z[i] + 0.5 * h * k1[i]
        modal_rhs(zt, omega, flags, system, k2)
        for i in range(z.size):
            zt[i] = z[i] + 0.5 * h * k2[i]
        modal_rhs(zt, omega, flags, system, k3)
        for i in range(z.size):
            zt[i] = z[i] + h * k3[i]
        modal_rhs(zt, omega, flags, system, k4)
        for i in range(z.size):
            z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        t += h
    return t


def rk4_run(system: ModalSystem, z: np.ndarray, t: float, steps: int, h: float, omega: float) -> float:
    """``steps`` RK4 steps of h [s] at omega [rad/s] from z (in place); returns the end time [s]."""
    work = np.zeros((5, z.size))
    return rk4_kernel(z=z, t=t, n_steps=steps, h=h, omega=omega, system=system.arrays, work=work)
