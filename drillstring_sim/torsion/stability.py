"""Linear stability of steady rotation of the slipping chain, and the predicted onset of
stick-slip in drive torque.

At steady rotation every inertia turns at ``Omega`` [rad/s]; every spring carries the drive
torque less the table damping, ``k_i z_i = u - c_t Omega``; the bit balances
``u = (c_t + c_b) Omega + T_b(Omega)``.  Because ``T_b`` falls with speed (velocity weakening),
the bit sees the damping ``c_b + dT_b/dw`` < ``c_b``; steady rotation is stable while every
eigenvalue of the slipping Jacobian there has a negative real part.  Below the drive torque at
which a pair crosses the imaginary axis (a Hopf point) steady drilling is lost.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import brentq

from .chain import SLIP_FORWARD, TorsionalChain

__all__ = ["steady_speeds", "steady_state", "steady_eigenvalues", "with_drive_torque", "with_wob",
           "stability_onset", "stability_onset_torque"]


def _torque_balance(chain: TorsionalChain, omega: float) -> float:
    """Drive torque [N m] that holds steady rotation at ``omega`` [rad/s]."""
    c = chain.table_damping_nms_per_rad + chain.bit_damping_nms_per_rad
    return c * omega + chain.bit.slip_torque(omega, direction=1.0)


def steady_speeds(chain: TorsionalChain, omega_max_rad_s: float = 1e3) -> np.ndarray:
    """All steady forward speeds [rad/s] at the chain's drive torque, ascending (the balance
    ``u(Omega)`` falls then rises, so there are 0, 1 or 2)."""
    u = chain.drive_torque_nm
    grid = np.concatenate([[0.0], np.geomspace(1e-6, omega_max_rad_s, 4000)])
    g = np.array([_torque_balance(chain, w) - u for w in grid])
    roots = [brentq(lambda w: _torque_balance(chain, w) - u, grid[i], grid[i + 1], xtol=1e-14)
             for i in np.nonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)[0]]
    return np.array(roots)


def steady_state(chain: TorsionalChain, omega_rad_s: float) -> np.ndarray:
    """State of steady rotation at ``omega`` [rad/s] (consistent with the chain's drive torque
    only if ``omega`` is one of :func:`steady_speeds`)."""
    n = chain.n_inertias
    x = np.empty(chain.dim)
    x[:n] = omega_rad_s
    spring_torque = chain.drive_torque_nm - chain.table_damping_nms_per_rad * omega_rad_s
    x[n:] = spring_torque / np.array(chain.stiffnesses_nm_per_rad)
    return x


def steady_eigenvalues(chain: TorsionalChain) -> np.ndarray:
    """Eigenvalues [1/s] of the slipping Jacobian at the fastest steady speed, by decreasing
    real part (empty if there is no steady rotation)."""
    speeds = steady_speeds(chain)
    if not len(speeds):
        return np.zeros(0, dtype=complex)
    ev = np.linalg.eigvals(chain.jacobian(steady_state(chain, speeds[-1]), SLIP_FORWARD))
    return ev[np.argsort(-ev.real)]


def with_drive_torque(chain: TorsionalChain, u_nm: float) -> TorsionalChain:
    """The chain with drive torque ``u_nm`` [N m]."""
    return dataclasses.replace(chain, drive_torque_nm=u_nm)


def with_wob(chain: TorsionalChain, wob_n: float) -> TorsionalChain:
    """The chain with weight on bit ``wob_n`` [N]."""
    return dataclasses.replace(chain, bit=dataclasses.replace(chain.bit, wob_n=wob_n))


def stability_onset(chain: TorsionalChain, vary, low: float, high: float) -> float:
    """Value in ``[low, high]`` of the parameter that ``vary(chain, value)`` sets (e.g.
    :func:`with_drive_torque`, :func:`with_wob`) at which the fastest steady rotation loses
    stability (largest real part of :func:`steady_eigenvalues` crosses 0)."""
    def growth(value: float) -> float:
        ev = steady_eigenvalues(vary(chain, value))
        if not len(ev):
            raise ValueError(f"no steady rotation at {value} (outside the branch)")
        return float(ev[0].real)
    return brentq(growth, low, high, xtol=1e-9 * max(abs(low), abs(high)))


def stability_onset_torque(chain: TorsionalChain, u_low_nm: float, u_high_nm: float) -> float:
    """Drive torque [N m] in ``[u_low, u_high]`` at which steady rotation loses stability."""
    return stability_onset(chain, with_drive_torque, u_low_nm, u_high_nm)
