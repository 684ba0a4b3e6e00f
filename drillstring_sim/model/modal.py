"""Eigen-solution of the undamped model and the reduced modal model (thesis §2.4).

Axial, torsional and the two lateral motions decouple exactly in a straight beam of circular
section, so each group is solved on its own with ``scipy.linalg.eigh``: every mode is then
pure (one plane, one kind), and a lateral pair is exactly degenerate, because the x1-x3 plane's
modes are the x1-x2 plane's mapped through theta2 = -du3/dx1.

Rigid modes (translation, and rotation when gravity is off) lie exactly in the null space of
K; they are taken out analytically before the eigen-solution ("deflation") so their frequency
is exactly 0 instead of round-off noise of order sqrt(eps * lambda_max).

The reduced model keeps the ``modes`` lowest lateral modes, sorted by frequency across both
planes (x2 before x3 at a tie), so any count is valid, odd ones included.  Modal damping is
Rayleigh: 2 zeta omega = alpha + beta omega^2 (Eq. 2.50).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg

from .assembly import THETA1, THETA2, THETA3, U1, U2, U3, FiniteElementModel
from .config import ModelConfig

#: A candidate rigid vector is in the null space of K when ||K r|| <= this * ||K|| ||r||.
RIGID_NULL_TOLERANCE = 1e-10
#: A lateral mode is rigid-like (translation/pendulum) when its displacement deviates from a
#: straight line by at most this fraction of its norm.
STRAIGHT_MODE_TOLERANCE = 0.05
#: Two frequencies are one (a degenerate pair) when they agree to this relative tolerance.
DISTINCT_FREQUENCY_RTOL = 1e-9

KINDS = ("translation", "rotation", "pendulum", "flexible", "axial", "torsional")


@dataclass(frozen=True)
class Mode:
    """One mode of the undamped model."""

    omega: float          # rad/s
    kind: str             # one of KINDS
    plane: str            # "x2", "x3" (lateral) or "" (axial/torsional)
    shape: np.ndarray     # mass-normalised shape over the free DOFs

    @property
    def frequency_hz(self) -> float:
        return self.omega / (2.0 * np.pi)


def rayleigh_damping_ratio(omega: float, alpha: float, beta: float) -> float:
    """zeta from 2 zeta omega = alpha + beta omega^2; NaN for a rigid mode (omega = 0)."""
    if omega == 0.0:
        return float("nan")
    return (alpha + beta * omega ** 2) / (2.0 * omega)


class ModalAnalysis:
    """All modes of the finite-element model, solved per decoupled DOF group."""

    def __init__(self, fe: FiniteElementModel):
        self.fe = fe
        self.cfg = fe.cfg

    @cached_property
    def modes(self) -> list[Mode]:
        """Every mode, sorted by frequency (lateral pairs x2 then x3)."""
        out = self._group_modes((U1,), "axial") + self._group_modes((THETA1,), "torsional")
        out += self._lateral_modes()
        return sorted(out, key=lambda m: (m.omega, m.plane))

    @cached_property
    def lateral_modes(self) -> list[Mode]:
        return [m for m in self.modes if m.plane]

    def distinct_frequencies_hz(self, count: int | None = None) -> list[float]:
        """The lowest distinct natural frequencies [Hz], a lateral pair listed once (Table 4.1)."""
        out: list[float] = []
        for f in (m.frequency_hz for m in self.modes):
            if out and abs(f - out[-1]) <= DISTINCT_FREQUENCY_RTOL * max(abs(f), 1e-12):
                continue
            out.append(f)
        return out[:count] if count else out

    # --- per-group eigen-solutions ------------------------------------------------------------
    def _group_modes(self, components: tuple[int, ...], kind: str, plane: str = "",
                     rigid: np.ndarray | None = None) -> list[Mode]:
        idx = self.fe.free_dofs_of(components)
        m = self.fe.free_mass[np.ix_(idx, idx)]
        k = self.fe.free_stiffness[np.ix_(idx, idx)]
        omegas, shapes, rigid_count = deflated_eigh(k, m, rigid)
        out = []
        for j in range(len(omegas)):
            full = np.zeros(len(self.fe.free_dofs))
            full[idx] = shapes[:, j]
            mode_kind = kind if kind != "lateral" else self._lateral_kind(full, j < rigid_count, plane)
            out.append(Mode(float(omegas[j]), mode_kind, plane, full))
        return out

    def _lateral_modes(self) -> list[Mode]:
        x2 = self._group_modes((U2, THETA3), "lateral", "x2", self._rigid_candidates())
        # The x1-x3 plane is the same block seen through theta2 = -du3/dx1: map, don't re-solve,
        # so each pair is exactly degenerate and orientation-consistent.
        x3 = []
        for mode in x2:
            shape = np.zeros_like(mode.shape)
            for src, dst, sign in ((U2, U3, 1.0), (THETA3, THETA2, -1.0)):
                shape[self.fe.free_dofs_of((dst,))] = sign * mode.shape[self.fe.free_dofs_of((src,))]
            x3.append(Mode(mode.omega, mode.kind, "x3", shape))
        return x2 + x3

    def _rigid_candidates(self) -> np.ndarray:
        """Rigid translation and rotation of the x1-x2 plane, in that group's coordinates."""
        idx = self.fe.free_dofs_of((U2, THETA3))
        comps = self.fe.free_dofs[idx] % 6
        nodes = self.fe.free_dofs[idx] // 6
        x = self.fe.node_x[nodes]
        translation = np.where(comps == U2, 1.0, 0.0)
        rotation = np.where(comps == U2, x - x.mean(), 1.0)
        return np.column_stack([translation, rotation])

    def _lateral_kind(self, shape: np.ndarray, rigid: bool, plane: str) -> str:
        u_idx = self.fe.free_dofs_of((U2,) if plane == "x2" else (U3,))
        nodes = self.fe.free_dofs[u_idx] // 6
        x, u = self.fe.node_x[nodes], shape[u_idx]
        if np.ptp(u) <= 1e-9 * max(np.abs(u).max(), 1e-300):
            return "translation"
        coef = np.polyfit(x, u, 1)
        straight = np.linalg.norm(u - np.polyval(coef, x)) <= STRAIGHT_MODE_TOLERANCE * np.linalg.norm(u)
        if not straight:
            return "flexible"
        return "rotation" if rigid else "pendulum"


def deflated_eigh(k: np.ndarray, m: np.ndarray, rigid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, int]:
    """Solve K phi = omega^2 M phi with exact rigid modes.

    Candidate rigid vectors (columns of ``rigid``) that K annihilates are M-orthonormalised and
    given omega = 0 exactly; the rest is solved in their M-orthogonal complement.  Returns
    (omega [rad/s], mass-normalised shapes as columns, number of rigid modes first).
    """
    n = k.shape[0]
    basis = np.zeros((n, 0))
    if rigid is not None:
        scale = np.linalg.norm(k, 2)
        null = [r for r in rigid.T if np.linalg.norm(k @ r) <= RIGID_NULL_TOLERANCE * scale * np.linalg.norm(r)]
        if null:
            basis = m_orthonormalise(np.column_stack(null), m)
    if basis.shape[1] == 0:
        lam, phi = scipy.linalg.eigh(k, m)
        return np.sqrt(np.clip(lam, 0.0, None)), phi, 0
    complement = scipy.linalg.null_space((m @ basis).T)
    lam, psi = scipy.linalg.eigh(complement.T @ k @ complement, complement.T @ m @ complement)
    phi = np.column_stack([basis, complement @ psi])
    omegas = np.concatenate([np.zeros(basis.shape[1]), np.sqrt(np.clip(lam, 0.0, None))])
    return omegas, phi, basis.shape[1]


def m_orthonormalise(vectors: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Gram-Schmidt of the columns in the M inner product."""
    out = []
    for v in vectors.T:
        w = v.astype(float).copy()
        for q in out:
            w -= (q @ m @ w) * q
        out.append(w / np.sqrt(w @ m @ w))
    return np.column_stack(out)


class ModalModel:
    """The reduced model: N_r retained lateral modes and the physical<->modal point maps.

    The equations of motion are  y'' + diag(2 zeta omega) y' + diag(omega^2) y = Phi^T F,
    with q = Phi y over the free DOFs (thesis Eq. 2.45-2.51).
    """

    def __init__(self, cfg: ModelConfig):
        self.cfg = cfg
        self.fe = FiniteElementModel(cfg)
        self.analysis = ModalAnalysis(self.fe)
        lateral = self.analysis.lateral_modes
        if cfg.modes > len(lateral):
            raise ValueError(f"modes: only {len(lateral)} lateral modes exist, got {cfg.modes}")
        self.retained: list[Mode] = lateral[:cfg.modes]

    @property
    def n_modes(self) -> int:
        return len(self.retained)

    @cached_property
    def omega(self) -> np.ndarray:
        """Natural frequencies of the retained modes [rad/s]."""
        return np.array([m.omega for m in self.retained])

    @cached_property
    def modal_damping(self) -> np.ndarray:
        """2 zeta omega = alpha + beta omega^2 of each retained mode [1/s]."""
        return self.cfg.rayleigh_alpha + self.cfg.rayleigh_beta * self.omega ** 2

    @cached_property
    def damping_ratio(self) -> np.ndarray:
        return np.array([rayleigh_damping_ratio(w, self.cfg.rayleigh_alpha, self.cfg.rayleigh_beta)
                         for w in self.omega])

    @cached_property
    def shapes(self) -> np.ndarray:
        """Phi: free DOFs x retained modes, mass-normalised."""
        return np.column_stack([m.shape for m in self.retained])

    def point_modal_matrix(self, x: float) -> np.ndarray:
        """2 x N_r map from modal coordinates to the lateral (u2, u3) [m] at position x [m]."""
        return self.fe.lateral_point_matrix(x) @ self.shapes

    @cached_property
    def midspan_map(self) -> np.ndarray:
        return self.point_modal_matrix(self.fe.midspan_x)

    @cached_property
    def stabilizer_maps(self) -> np.ndarray:
        """2 (upper, lower) x 2 (u2, u3) x N_r."""
        return np.stack([self.point_modal_matrix(x) for x in self.fe.stabilizer_x])

    def summary(self) -> list[dict]:
        """One JSON-friendly record per retained mode."""
        return [{"index": i, "frequency_hz": m.frequency_hz, "omega_rad_s": m.omega,
                 "damping_ratio": None if m.omega == 0.0 else float(z), "kind": m.kind, "plane": m.plane}
                for i, (m, z) in enumerate(zip(self.retained, self.damping_ratio))]
