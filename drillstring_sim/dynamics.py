"""Equations of motion: modal (compiled, with tangent equations) and full physical.

Modal state layout (length 2 N_r + 1)::

    z = [y_1 .. y_N, y'_1 .. y'_N, theta]

with y the mass-normalised modal coordinates [sqrt(kg) m], theta the spindle angle [rad]
(theta' = Omega).  The modal equations are

    y'' = Phi_p^T F_p(u_p, v_p, theta, Omega) - diag(alpha + beta omega^2) y' - diag(omega^2) y

summed over the force points p (midspan, upper and lower stabilizer), u_p = Phi_p y,
v_p = Phi_p y'.  The tangent space is the 2 N_r modal coordinates and velocities: the
spindle angle is driven, not a degree of freedom, so it carries no perturbation.

``contact_flags[s]`` is 1/0 when the integrator located contact on/off at stabilizer s, and
-1 when the contact state is to be read off the displacement (plain fixed-step kernels).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit

from . import forces
from .forces import FASTMATH
from .config import ModelConfig
from .modal import ModalModel

N_STABILIZERS = 2


def point_motion(states: np.ndarray, n: int, midspan_map: np.ndarray,
                 stabilizer_maps: np.ndarray) -> dict[str, np.ndarray]:
    """Displacement [m] and velocity [m/s] at midspan and both stabilizers from states laid out
    as [coordinates (n), velocities (n), theta]; the maps are (2, n) and (2, 2, n)."""
    q, v = states[..., :n], states[..., n:2 * n]
    out = {"midspan_displacement": q @ midspan_map.T, "midspan_velocity": v @ midspan_map.T}
    for s, name in enumerate(("upper", "lower")):
        out[f"{name}_stabilizer_displacement"] = q @ stabilizer_maps[s].T
        out[f"{name}_stabilizer_velocity"] = v @ stabilizer_maps[s].T
    return out


@dataclass(frozen=True)
class ModalSystem:
    """The arrays the compiled kernels need, built once from a configuration."""

    cfg: ModelConfig
    omega2: np.ndarray          # (N,) omega^2 [1/s^2]
    damping: np.ndarray         # (N,) 2 zeta omega [1/s]
    midspan_map: np.ndarray     # (2, N) u_mid = midspan_map @ y
    stabilizer_maps: np.ndarray  # (2, 2, N) u_stab[s] = stabilizer_maps[s] @ y
    params: np.ndarray          # packed force parameters (forces.force_parameters)
    model: ModalModel

    @classmethod
    def from_config(cls, cfg: ModelConfig) -> "ModalSystem":
        model = ModalModel(cfg)
        return cls(cfg=cfg, omega2=np.ascontiguousarray(model.omega ** 2),
                   damping=np.ascontiguousarray(model.modal_damping),
                   midspan_map=np.ascontiguousarray(model.midspan_map),
                   stabilizer_maps=np.ascontiguousarray(model.stabilizer_maps),
                   params=forces.force_parameters(cfg), model=model)

    @property
    def n_modes(self) -> int:
        return self.omega2.size

    @property
    def state_size(self) -> int:
        return 2 * self.n_modes + 1

    @property
    def tangent_size(self) -> int:
        return 2 * self.n_modes

    def initial_state(self, theta: float = 0.0) -> np.ndarray:
        """The collar at rest on the axis, spindle at ``theta`` [rad]."""
        z = np.zeros(self.state_size)
        z[-1] = theta
        return z

    @cached_property
    def max_modal_frequency(self) -> float:
        """The stiffest retained mode's omega [rad/s] (computed once: read on every advance)."""
        return float(np.sqrt(self.omega2.max()))

    @cached_property
    def contact_stiffness_frequency(self) -> float:
        """sqrt(k_b |Phi_s|^2) of the stiffer stabilizer [rad/s]: the contact's modal frequency."""
        kb = self.params[forces.P_WELL_STIFFNESS]
        phi2 = max(float(np.sum(self.stabilizer_maps[s] ** 2)) for s in range(N_STABILIZERS))
        return float(np.sqrt(kb * phi2))

    def points(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """Midspan and stabilizer displacement/velocity [m, m/s] for states (..., 2N+1)."""
        return point_motion(states, self.n_modes, self.midspan_map, self.stabilizer_maps)

    def energy(self, z: np.ndarray, contact_flags: np.ndarray | None = None) -> float:
        """Mechanical energy [J]: modal kinetic + modal potential + contact springs."""
        n = self.n_modes
        y, v = z[:n], z[n:2 * n]
        total = 0.5 * float(v @ v) + 0.5 * float(self.omega2 @ (y * y))
        for s in range(N_STABILIZERS):
            ux, uy = self.stabilizer_maps[s] @ y
            in_contact = (contact_flags[s] == 1) if contact_flags is not None and contact_flags[s] >= 0 \
                else np.hypot(ux, uy) > self.cfg.clearance
            total += forces.contact_energy(ux, uy, bool(in_contact), self.params)
        return total


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _point_state(phi, z, n):
    ux = uy = vx = vy = 0.0
    for i in range(n):
        ux += phi[0, i] * z[i]
        uy += phi[1, i] * z[i]
        vx += phi[0, i] * z[n + i]
        vy += phi[1, i] * z[n + i]
    return ux, uy, vx, vy


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _in_contact(flag, ux, uy, p):
    if flag >= 0:
        return flag == 1
    return forces.contact_gap(ux, uy, p) > 0.0


@njit(cache=True, fastmath=FASTMATH)
def modal_rhs(z, omega, flags, omega2, damping, mid, stab, p, out):
    """dz/dt of the modal state z (see module docstring), written into ``out``."""
    n = omega2.size
    for i in range(n):
        out[i] = z[n + i]
        out[n + i] = -damping[i] * z[n + i] - omega2[i] * z[i]
    ux, uy, vx, vy = _point_state(mid, z, n)
    fx, fy = forces.midspan_force(ux, uy, vx, vy, z[2 * n], omega, p)
    for i in range(n):
        out[n + i] += mid[0, i] * fx + mid[1, i] * fy
    for s in range(stab.shape[0]):
        phi = stab[s]
        ux, uy, vx, vy = _point_state(phi, z, n)
        fx, fy = forces.stabilizer_force(ux, uy, vx, vy, omega, _in_contact(flags[s], ux, uy, p), p)
        for i in range(n):
            out[n + i] += phi[0, i] * fx + phi[1, i] * fy
    out[2 * n] = omega


@njit(cache=True, fastmath=FASTMATH)
def point_jacobians(z, omega, flags, mid, stab, p, du, dv):
    """dF/du, dF/dv (2x2) at midspan (index 0) and each stabilizer (1, 2) into du, dv (3,2,2)."""
    n = mid.shape[1]
    ux, uy, vx, vy = _point_state(mid, z, n)
    forces.midspan_jacobian(ux, uy, vx, vy, p, du[0], dv[0])
    for s in range(stab.shape[0]):
        ux, uy, vx, vy = _point_state(stab[s], z, n)
        forces.stabilizer_jacobian(ux, uy, vx, vy, omega, _in_contact(flags[s], ux, uy, p), p,
                                   du[s + 1], dv[s + 1])


@njit(cache=True, fastmath=FASTMATH)
def tangent_rhs(eta, omega2, damping, mid, stab, du, dv, out):
    """d(eta)/dt = J eta for each column of eta (2N x k), given the point Jacobians."""
    n = omega2.size
    for j in range(eta.shape[1]):
        for i in range(n):
            out[i, j] = eta[n + i, j]
            out[n + i, j] = -damping[i] * eta[n + i, j] - omega2[i] * eta[i, j]
        for pt in range(1 + stab.shape[0]):
            phi = mid if pt == 0 else stab[pt - 1]
            dux = duy = dvx = dvy = 0.0
            for i in range(n):
                dux += phi[0, i] * eta[i, j]
                duy += phi[1, i] * eta[i, j]
                dvx += phi[0, i] * eta[n + i, j]
                dvy += phi[1, i] * eta[n + i, j]
            fx = du[pt, 0, 0] * dux + du[pt, 0, 1] * duy + dv[pt, 0, 0] * dvx + dv[pt, 0, 1] * dvy
            fy = du[pt, 1, 0] * dux + du[pt, 1, 1] * duy + dv[pt, 1, 0] * dvx + dv[pt, 1, 1] * dvy
            for i in range(n):
                out[n + i, j] += phi[0, i] * fx + phi[1, i] * fy


@njit(cache=True, fastmath=FASTMATH)
def point_loads(z, omega, flags, mid, stab, p, out):
    """Work-equivalent loads sum_p P_p^T F_p [N, N m] of the point forces, written into ``out``.

    ``z = [q, q', theta]`` over the n = mid.shape[1] coordinates the maps act on (physical
    DOFs or modal coordinates); contact per ``flags`` as in :func:`modal_rhs`.
    """
    n = mid.shape[1]
    ux, uy, vx, vy = _point_state(mid, z, n)
    fx, fy = forces.midspan_force(ux, uy, vx, vy, z[2 * n], omega, p)
    for i in range(n):
        out[i] = mid[0, i] * fx + mid[1, i] * fy
    for s in range(stab.shape[0]):
        phi = stab[s]
        ux, uy, vx, vy = _point_state(phi, z, n)
        fx, fy = forces.stabilizer_force(ux, uy, vx, vy, omega, _in_contact(flags[s], ux, uy, p), p)
        for i in range(n):
            out[i] += phi[0, i] * fx + phi[1, i] * fy


def modal_jacobian(system: ModalSystem, z: np.ndarray, omega: float, flags=None) -> np.ndarray:
    """The full 2N x 2N Jacobian d(z')/dz of the modal equations (tests, small studies)."""
    flags = np.full(N_STABILIZERS, -1, dtype=np.int64) if flags is None else np.asarray(flags, np.int64)
    du, dv = np.zeros((3, 2, 2)), np.zeros((3, 2, 2))
    point_jacobians(z, omega, flags, system.midspan_map, system.stabilizer_maps, system.params, du, dv)
    eye = np.eye(system.tangent_size)
    out = np.zeros_like(eye)
    tangent_rhs(eye, system.omega2, system.damping, system.midspan_map, system.stabilizer_maps, du, dv, out)
    return out


class PhysicalSystem:
    """The same model in full physical coordinates: every free DOF of the FE model.

    M q'' + C q' + K q = P_mid^T F_mid + sum_s P_s^T F_s with C = alpha M + beta K and the
    same compiled force laws as the modal model.  Stiff (Timoshenko shear modes, heavy
    stiffness-proportional damping), so it is meant for an implicit integrator
    (see :func:`drillstring_sim.integrator.simulate_physical`).
    """

    def __init__(self, cfg: ModelConfig):
        self.cfg = cfg
        self.model = ModalModel(cfg)
        fe = self.model.fe
        self.mass = fe.free_mass
        self.stiffness = fe.free_stiffness
        self.damping = cfg.rayleigh_alpha * self.mass + cfg.rayleigh_beta * self.stiffness
        self.mass_inv = np.linalg.inv(self.mass)
        self.midspan_map = np.ascontiguousarray(fe.lateral_point_matrix(fe.midspan_x))
        self.stabilizer_maps = np.ascontiguousarray(np.stack([fe.lateral_point_matrix(x) for x in fe.stabilizer_x]))
        self.params = forces.force_parameters(cfg)
        self.n = self.mass.shape[0]
        self._stiffness_per_mass = self.mass_inv @ self.stiffness     # M^-1 K [1/s^2]
        self._damping_per_mass = self.mass_inv @ self.damping         # M^-1 C [1/s]
        self._flags = np.full(N_STABILIZERS, -1, dtype=np.int64)      # contact read off q
        self._loads = np.zeros(self.n)

    def nodal_force(self, q, v, theta, omega):
        """Work-equivalent nodal loads of the point forces [N, N m]."""
        point_loads(np.concatenate([q, v, [theta]]), omega, self._flags, self.midspan_map,
                    self.stabilizer_maps, self.params, self._loads)
        return self._loads.copy()

    def rhs(self, t, state, omega):
        """d/dt [q, q', theta] with theta' = omega."""
        n = self.n
        v = state[n:2 * n]
        point_loads(state, omega, self._flags, self.midspan_map, self.stabilizer_maps, self.params,
                    self._loads)
        acc = self.mass_inv @ self._loads - self._damping_per_mass @ v - self._stiffness_per_mass @ state[:n]
        return np.concatenate([v, acc, [omega]])

    def linear_jacobian(self) -> np.ndarray:
        """Jacobian of the linear part (the nonlinear point forces are left to the solver)."""
        n = self.n
        jac = np.zeros((2 * n + 1, 2 * n + 1))
        jac[:n, n:2 * n] = np.eye(n)
        jac[n:2 * n, :n] = -self._stiffness_per_mass
        jac[n:2 * n, n:2 * n] = -self._damping_per_mass
        return jac

    def jacobian(self, t, state, omega) -> np.ndarray:
        """Full Jacobian d(state')/d(state): the linear part, M^-1 P^T (dF/du, dF/dv) P of the
        point forces and the imbalance's dependence on the spindle angle."""
        n = self.n
        du, dv = np.zeros((3, 2, 2)), np.zeros((3, 2, 2))
        point_jacobians(state, omega, self._flags, self.midspan_map, self.stabilizer_maps, self.params,
                        du, dv)
        jac = self.linear_jacobian()
        for k, phi in enumerate((self.midspan_map, *self.stabilizer_maps)):
            jac[n:2 * n, :n] += self.mass_inv @ (phi.T @ du[k] @ phi)
            jac[n:2 * n, n:2 * n] += self.mass_inv @ (phi.T @ dv[k] @ phi)
        ex, ey = forces.imbalance_force(state[2 * n], omega, self.params)
        jac[n:2 * n, 2 * n] = self.mass_inv @ (self.midspan_map.T @ np.array([-ey, ex]))
        return jac

    def points(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """Midspan and stabilizer displacement/velocity [m, m/s] for states (..., 2n+1)."""
        return point_motion(states, self.n, self.midspan_map, self.stabilizer_maps)
