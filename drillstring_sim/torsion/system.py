"""A linear torsional system with bit friction: one form for the lumped chain and the FE string.

    x' = A x + c + g T_f,      bit speed  w_b = h . x + h0   [rad/s]

``T_f`` [N m] is the bit friction torque (:mod:`.bit_friction`); ``g`` is its input vector
(the friction decelerates the bit, so ``h . g < 0``).  While the bit is **stuck** the friction
is the reaction that keeps ``w_b' = 0``,

    T_r(x) = -h . (A x + c) / (h . g) = r . x + r0,

so the stuck field is ``P (A x + c)`` with the projector ``P = I - g h^T / (h . g)`` (for the
chain, whose bit speed is a state, ``T_r`` is the net torque ``T_net`` and ``P`` zeroes the bit
row, as in :mod:`.chain`).  The bit stays stuck while ``|T_r| <= T_s``.

* :func:`from_chain` -- the NL&C chain (state as in :mod:`.chain`).
* :func:`from_config` -- the FE torsional string of a :class:`~drillstring_sim.model.config.ModelConfig`
  (its sections, the project's beam element's torsion blocks), reduced to its first
  ``torsional_modes`` modes; state ``x = (q_1..q_N, [v_0], v_1..v_N, [e])`` (modal angles and
  speeds, mass-normalised; ``v_0`` the rigid rotation and ``e`` the PI controller's integrated
  speed error with an "inertia" top drive).  Kinematic top: the top turns at the set speed
  ``Omega`` and the modes are those of the string fixed at the top (in the frame turning at
  ``Omega``; a rigid rotation at constant speed loads neither stiffness nor modal damping),
  so ``w_b = Omega + psi_b . v``.  Damping: ``C = beta K`` (:func:`stiffness_damping_s`).  Inertia top: the modes of the free string with ``J_td`` at the
  top node, driven by ``T_td = k_p (Omega - w_top) + k_i e``, ``e' = Omega - w_top`` (the PI speed
  loop of Jansen & van den Steen 1995).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import brentq

from .bit_friction import BitFriction
from .chain import TorsionalChain

__all__ = ["TorsionalSystem", "TorsionalBasis", "from_chain", "from_config", "torsional_basis", "speed_slice",
           "torsional_matrices", "rpm_to_rad_s"]


def rpm_to_rad_s(rpm: float) -> float:
    return rpm * 2.0 * math.pi / 60.0


@dataclass(frozen=True, eq=False)
class TorsionalSystem:
    """``x' = A x + c + g T_f``, ``w_b = h . x + h0`` (see the module docstring)."""
    A: np.ndarray
    c: np.ndarray
    g: np.ndarray
    h: np.ndarray
    h0: float
    bit: BitFriction

    @property
    def dim(self) -> int:
        return len(self.c)

    @property
    def reaction_gradient(self) -> np.ndarray:
        """``r`` [N m per state unit] of the stuck reaction ``T_r = r . x + r0``."""
        return -(self.h @ self.A) / float(self.h @ self.g)

    @property
    def reaction_offset(self) -> float:
        """``r0`` [N m]."""
        return -float(self.h @ self.c) / float(self.h @ self.g)

    @property
    def stuck_projector(self) -> np.ndarray:
        return np.eye(self.dim) - np.outer(self.g, self.h) / float(self.h @ self.g)

    def bit_speed(self, x: np.ndarray) -> float:
        return float(self.h @ x) + self.h0

    def with_wob(self, wob_n: float) -> "TorsionalSystem":
        return replace(self, bit=replace(self.bit, wob_n=wob_n))

    def steady_state(self, omega_rad_s: float) -> np.ndarray:
        """The state slipping steadily at bit speed ``omega`` [rad/s] (the FE string's set speed)."""
        return -np.linalg.solve(self.A, self.c + self.g * self.bit.slip_torque(omega_rad_s, 1.0))

    def steady_eigenvalues(self, omega_rad_s: float) -> np.ndarray:
        """Eigenvalues [1/s] of the slipping Jacobian ``A + dT_b/dw g h^T`` at ``omega``, by
        decreasing real part."""
        J = self.A + self.bit.slip_torque_slope(omega_rad_s) * np.outer(self.g, self.h)
        ev = np.linalg.eigvals(J)
        return ev[np.argsort(-ev.real)]

    def hopf_wob(self, omega_rad_s: float, wob_low_n: float, wob_high_n: float) -> float:
        """Weight on bit [N] in ``[low, high]`` at which steady rotation at ``omega`` loses
        stability (the leading real part crosses 0: velocity weakening beats the damping)."""
        def growth(wob: float) -> float:
            return float(self.with_wob(wob).steady_eigenvalues(omega_rad_s)[0].real)
        return brentq(growth, wob_low_n, wob_high_n, xtol=1e-9 * wob_high_n)


def from_chain(chain: TorsionalChain) -> TorsionalSystem:
    """The chain of :mod:`.chain` in this form (same state)."""
    b, n = chain.bit_index, chain.dim
    g, h = np.zeros(n), np.zeros(n)
    g[b], h[b] = -1.0 / chain.inertias_kg_m2[-1], 1.0
    return TorsionalSystem(chain.linear_matrix.copy(), chain.drive_vector.copy(), g, h, 0.0, chain.bit)


def torsional_matrices(cfg) -> tuple[np.ndarray, np.ndarray]:
    """Torsional stiffness [N m/rad] and mass [kg m^2] over every node of ``cfg``'s FE mesh
    (top node first, nothing fixed), from the beam element's torsion blocks."""
    from drillstring_sim.model.assembly import FiniteElementModel
    from .shaft_modes import TORSION_BLOCK
    elements = FiniteElementModel(cfg).elements
    n = len(elements) + 1
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for i, el in enumerate(elements):
        K[i:i + 2, i:i + 2] += el.torsional_stiffness()[TORSION_BLOCK]
        M[i:i + 2, i:i + 2] += el.torsional_mass()[TORSION_BLOCK]
    return K, M


def stiffness_damping_s(cfg, K: np.ndarray, M: np.ndarray) -> float:
    """beta [s] of the torsional damping ``C = beta K``: ``torsional_damping_ratio`` in the first
    mode of the string fixed at the top (``K``, ``M`` over every node).  Proportional to the
    stiffness, the damping is the same physical matrix whatever the top boundary (it damps no
    rigid rotation), so a stiff speed loop tends to the kinematic top."""
    omega1 = math.sqrt(eigh(K[1:, 1:], M[1:, 1:], eigvals_only=True, subset_by_index=[0, 0])[0])
    return 2.0 * cfg.torsional_damping_ratio / omega1


@dataclass(frozen=True)
class TorsionalBasis:
    """The retained torsional modes of ``cfg``'s FE string (see the module docstring).

    ``shapes`` (n_nodes, n_rigid + n_el) holds each mode's rotation [rad per modal unit] at every
    node of the mesh, top node first (its row is zero with a kinematic top, which is fixed in
    the frame turning at the set speed); mass-normalised, the rigid mode (inertia top) first.
    """
    omega: np.ndarray       # (n_el,) elastic frequencies [rad/s]
    shapes: np.ndarray      # (n_nodes, n_rigid + n_el)
    beta_s: float           # C = beta K [s]
    n_rigid: int            # 1 with an inertia top (its rigid rotation), else 0


def torsional_basis(cfg) -> TorsionalBasis:
    """The first ``cfg.torsional_modes`` elastic torsional modes (and the rigid one with an
    inertia top) of ``cfg``'s FE string."""
    if cfg.torsional_modes < 1:
        raise ValueError("torsional_modes: must be >= 1 for a torsional model, got 0")
    K, M = torsional_matrices(cfg)
    inertia = cfg.top_drive == "inertia"
    beta = stiffness_damping_s(cfg, K, M)
    if inertia:
        M[0, 0] += cfg.top_drive_inertia_kg_m2
    else:
        K, M = K[1:, 1:], M[1:, 1:]
    omega2, phi = eigh(K, M)
    n_el, n_rigid = cfg.torsional_modes, int(inertia)
    if n_el + n_rigid > len(omega2):
        raise ValueError(f"torsional_modes: at most {len(omega2) - n_rigid} with this mesh, got {n_el}")
    omega = np.sqrt(np.maximum(omega2[n_rigid:n_rigid + n_el], 0.0))
    shapes = phi[:, :n_rigid + n_el]          # rigid (if any) then elastic, mass-normalised
    if not inertia:
        shapes = np.vstack([np.zeros((1, n_el)), shapes])
    return TorsionalBasis(omega, shapes, beta, n_rigid)


def speed_slice(basis: TorsionalBasis) -> slice:
    """The modal speeds' entries (rigid, then elastic) in the state of :func:`from_config`."""
    n_el = len(basis.omega)
    return slice(n_el, n_el + basis.n_rigid + n_el)


def from_config(cfg, rpm: float) -> TorsionalSystem:
    """The FE torsional string of ``cfg`` at set speed ``rpm``, reduced to
    ``cfg.torsional_modes`` elastic modes (see the module docstring)."""
    from drillstring_sim.model.config import bit_friction
    basis = torsional_basis(cfg)
    omega, shapes, beta = basis.omega, basis.shapes, basis.beta_s
    inertia = basis.n_rigid == 1
    n_el, n_rigid = len(omega), basis.n_rigid
    nv = n_rigid + n_el
    dim = n_el + nv + n_rigid
    A, c, g, h = np.zeros((dim, dim)), np.zeros(dim), np.zeros(dim), np.zeros(dim)
    q, v = slice(0, n_el), speed_slice(basis)
    v_el = slice(n_el + n_rigid, n_el + nv)
    A[q, v_el] = np.eye(n_el)
    A[v_el, q] = -np.diag(omega ** 2)
    A[v_el, v_el] = -np.diag(beta * omega ** 2)
    psi_b = shapes[-1]
    g[v], h[v] = -psi_b, psi_b
    omega_set = rpm_to_rad_s(rpm)
    if inertia:
        psi_t, e = shapes[0], dim - 1
        A[v, v] -= cfg.top_drive_kp * np.outer(psi_t, psi_t)
        A[v, e] = cfg.top_drive_ki * psi_t
        A[e, v] = -psi_t
        c[v], c[e] = cfg.top_drive_kp * omega_set * psi_t, omega_set
        h0 = 0.0
    else:
        h0 = omega_set
    return TorsionalSystem(A, c, g, h, h0, bit_friction(cfg))
