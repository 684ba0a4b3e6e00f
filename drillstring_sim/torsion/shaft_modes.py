"""Torsional modes of a uniform shaft with end inertias: finite elements against the closed form.

The FE side assembles only the torsion blocks (``TORSION_DOFS``) of the project's
:class:`~drillstring_sim.model.elements.TimoshenkoBeamElement` (linear shape functions, consistent
mass rho J l / 6 [[2, 1], [1, 2]], stiffness G J / l [[1, -1], [-1, 1]]), so it checks the
torsional matrices the lateral model assembles too.

Closed forms (theta = A cos(beta x) + B sin(beta x), omega = beta sqrt(G / rho), zeta = beta L,
mu_t = J_top / J_shaft, mu_b = J_bit / J_shaft, J_shaft = rho J L):

* top fixed, bit inertia:        zeta tan zeta = 1 / mu_b;
* two sections of one material, top fixed, bottom free (pipe of length L_1 and polar moment
  J_1 over collars L_2, J_2; theta_1 = a sin(k x), theta_2 = b cos(k (L - x)), k = omega / c,
  continuity of angle and torque at the joint): J_1 / J_2 = tan(k L_1) tan(k L_2);
* top inertia (free), bit inertia: sin zeta (mu_t mu_b zeta^2 - 1) = (mu_t + mu_b) zeta cos zeta
  (zeta = 0 is the rigid rotation).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import brentq

from drillstring_sim.model.elements import TORSION_DOFS, TimoshenkoBeamElement

__all__ = ["fe_torsional_frequencies", "closed_form_torsional_frequencies", "two_section_frequencies",
           "TORSION_BLOCK"]

#: Rows and columns of the torsion DOFs in a beam element matrix.
TORSION_BLOCK = np.ix_(TORSION_DOFS, TORSION_DOFS)


def fe_torsional_frequencies(element: TimoshenkoBeamElement, n_elements: int, bit_inertia_kg_m2: float,
                             top_inertia_kg_m2: float | None = None) -> np.ndarray:
    """Natural frequencies [rad/s] of ``n_elements`` copies of ``element`` in a row, with the
    bit inertia at the bottom node and the top node fixed (``top_inertia_kg_m2`` None) or
    carrying that inertia and free (the rigid rotation, 0 rad/s, is dropped)."""
    n = n_elements + 1
    K, M = np.zeros((n, n)), np.zeros((n, n))
    k_e, m_e = element.torsional_stiffness()[TORSION_BLOCK], element.torsional_mass()[TORSION_BLOCK]
    for i in range(n_elements):
        K[i:i + 2, i:i + 2] += k_e
        M[i:i + 2, i:i + 2] += m_e
    M[-1, -1] += bit_inertia_kg_m2
    if top_inertia_kg_m2 is None:
        K, M = K[1:, 1:], M[1:, 1:]
    else:
        M[0, 0] += top_inertia_kg_m2
    omega2 = eigh(K, M, eigvals_only=True)
    if top_inertia_kg_m2 is not None:
        omega2 = omega2[1:]
    return np.sqrt(np.maximum(omega2, 0.0))


def _frequency_function(mu_b: float, mu_t: float | None):
    if mu_t is None:
        return lambda z: z * math.sin(z) - math.cos(z) / mu_b
    return lambda z: math.sin(z) * (mu_t * mu_b * z * z - 1.0) - (mu_t + mu_b) * z * math.cos(z)


def closed_form_torsional_frequencies(element: TimoshenkoBeamElement, length_m: float, bit_inertia_kg_m2: float,
                                      top_inertia_kg_m2: float | None = None, n_modes: int = 3) -> np.ndarray:
    """The first ``n_modes`` nonzero natural frequencies [rad/s] of the continuous shaft of
    ``element``'s section and material over ``length_m`` [m] (roots of the closed forms)."""
    j_shaft = element.density * element.polar_moment * length_m
    mu_t = None if top_inertia_kg_m2 is None else top_inertia_kg_m2 / j_shaft
    g = _frequency_function(bit_inertia_kg_m2 / j_shaft, mu_t)
    grid = np.linspace(1e-6, (n_modes + 2) * math.pi, 20_000)
    values = np.array([g(z) for z in grid])
    roots = [brentq(g, grid[i], grid[i + 1], xtol=1e-15)
             for i in np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]]
    wave_speed = math.sqrt(element.shear_modulus / element.density)
    return np.array(roots[:n_modes]) / length_m * wave_speed


def two_section_frequencies(wave_speed_m_s: float, lengths_m: tuple, polar_moments_m4: tuple,
                            n_modes: int = 3) -> np.ndarray:
    """The first ``n_modes`` natural frequencies [rad/s] of two uniform sections of one material
    (wave speed sqrt(G / rho) [m/s]), the upper fixed at the top, the lower free at the bottom:
    roots of ``J_1 cos(k L_1) cos(k L_2) - J_2 sin(k L_1) sin(k L_2) = 0`` (the tangent form
    without its poles)."""
    (l1, l2), (j1, j2) = lengths_m, polar_moments_m4
    g = lambda k: j1 * math.cos(k * l1) * math.cos(k * l2) - j2 * math.sin(k * l1) * math.sin(k * l2)
    # the n-th root lies below (n + 1) pi / (L_1 + L_2) times a factor of order 1; 4 is ample
    grid = np.linspace(1e-9, 4.0 * (n_modes + 1) * math.pi / (l1 + l2), 200_000)
    values = j1 * np.cos(grid * l1) * np.cos(grid * l2) - j2 * np.sin(grid * l1) * np.sin(grid * l2)
    roots = [brentq(g, grid[i], grid[i + 1], xtol=1e-15)
             for i in np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]]
    return np.array(roots[:n_modes]) * wave_speed_m_s
