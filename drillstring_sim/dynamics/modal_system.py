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

The force points are numbered midspan (0), upper (1) and lower stabilizer (2); ``maps[p]`` is
the 2 x N matrix from modal (or physical) coordinates to the lateral (u2, u3) [m] of point p.
The compiled functions take the system's arrays bundled in a :data:`KernelSystem`.
"""
from __future__ import annotations

import dataclasses
import threading
from collections import namedtuple
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit
from threadpoolctl import ThreadpoolController

from drillstring_sim.model.config import ModelConfig, basis_changes
from drillstring_sim.model.modal import ModalModel

from . import forces
from .forces import JIT, JIT_INLINE

#: The process's BLAS libraries, found once at import: the search walks every loaded library
#: through a ctypes callback, which swallows a Ctrl-C that arrives meanwhile.
BLAS = ThreadpoolController()
#: The BLAS thread limit is process-wide: two threads building systems at once would each
#: restore the other's limit mid-solve, so the limited sections take turns.
_BLAS_LIMIT_LOCK = threading.Lock()

N_STABILIZERS = 2
#: Force points: midspan, upper stabilizer, lower stabilizer (index into ``maps``).
POINT_NAMES = ("midspan", "upper_stabilizer", "lower_stabilizer")
N_POINTS = len(POINT_NAMES)
#: Columns of :func:`point_motion`'s output, per point.
POINT_COLUMNS = ("ux_m", "uy_m", "vx_m_s", "vy_m_s", "contact_fx_n", "contact_fy_n")

#: What the compiled kernels read: omega^2 [1/s^2] and 2 zeta omega [1/s] per mode (N,), the
#: point maps (3, 2, N) and the packed force parameters (:func:`forces.force_parameters`) as a
#: tuple of floats: indexed alike, but a tuple is passed by value, so no call in the step loop
#: counts references to it (an array is reference-counted atomically at every call).
KernelSystem = namedtuple("KernelSystem", "omega2 damping maps p")


def point_motion_dict(states: np.ndarray, n: int, maps: np.ndarray) -> dict[str, np.ndarray]:
    """Displacement [m] and velocity [m/s] of each force point from states laid out as
    [coordinates (n), velocities (n), theta]: ``"<point>_displacement"``, ``"<point>_velocity"``."""
    q, v = states[..., :n], states[..., n:2 * n]
    out = {}
    for pt, name in enumerate(POINT_NAMES):
        out[f"{name}_displacement"] = q @ maps[pt].T
        out[f"{name}_velocity"] = v @ maps[pt].T
    return out


@dataclass(frozen=True)
class ModalSystem:
    """The reduced model the compiled kernels integrate, built once from a configuration.

    The modal basis (frequencies and shapes) comes from the configuration's basis fields
    (:data:`drillstring_sim.model.config.BASIS_FIELDS`); :meth:`with_config` changes the force and
    numerics fields without solving the eigenproblem again.
    """

    cfg: ModelConfig
    omega2: np.ndarray          # (N,) omega^2 [1/s^2]
    damping: np.ndarray         # (N,) 2 zeta omega [1/s]
    midspan_map: np.ndarray     # (2, N) u_mid = midspan_map @ y
    stabilizer_maps: np.ndarray  # (2, 2, N) u_stab[s] = stabilizer_maps[s] @ y
    params: np.ndarray          # packed force parameters (forces.force_parameters)
    model: ModalModel           # the FE/modal model of the basis

    @classmethod
    def from_config(cls, cfg: ModelConfig) -> "ModalSystem":
        _require_kinematic_spin(cfg)
        # One BLAS thread: a threaded LAPACK (OpenBLAS under numpy 1.26, as Ubuntu 24.04 ships)
        # splits the eigen-solution's sums by thread count, so the modes' last bits, and a
        # chaotic orbit after them, would depend on the threads a process has (a dask worker has 1).
        with _BLAS_LIMIT_LOCK, BLAS.limit(limits=1, user_api="blas"):
            model = ModalModel(cfg)
            return cls(cfg=cfg, omega2=np.ascontiguousarray(model.omega ** 2),
                       damping=np.ascontiguousarray(model.modal_damping),
                       midspan_map=np.ascontiguousarray(model.midspan_map),
                       stabilizer_maps=np.ascontiguousarray(model.stabilizer_maps),
                       params=forces.force_parameters(cfg), model=model)

    def with_config(self, cfg: ModelConfig) -> "ModalSystem":
        """This system with the force and numerics fields of ``cfg``, reusing the modes.

        Raises ValueError naming the fields when ``cfg`` changes the modal basis (build a new
        system with :meth:`from_config` and carry a state over with :meth:`project_state`).
        The Rayleigh damping is a basis field only through the mode shapes it does not
        change, so it is recomputed here from the retained frequencies.
        """
        changed = basis_changes(self.model.cfg, cfg)
        if changed:
            raise ValueError(f"with_config: {', '.join(changed)} change the modal basis; "
                             "build a new ModalSystem.from_config and project the state")
        damping = cfg.rayleigh_alpha + cfg.rayleigh_beta * self.omega2
        return dataclasses.replace(self, cfg=cfg, params=forces.force_parameters(cfg),
                                   damping=np.ascontiguousarray(damping))

    def same_basis(self, other: "ModalSystem") -> bool:
        """True when ``other`` has these modes (built from the same basis fields)."""
        return self.model is other.model or not basis_changes(self.model.cfg, other.model.cfg)

    @property
    def n_modes(self) -> int:
        return self.omega2.size

    @property
    def state_size(self) -> int:
        return 2 * self.n_modes + 1

    @property
    def tangent_size(self) -> int:
        return 2 * self.n_modes

    @cached_property
    def maps(self) -> np.ndarray:
        """(3, 2, N) point maps: midspan, upper and lower stabilizer."""
        return np.ascontiguousarray(np.concatenate([self.midspan_map[None], self.stabilizer_maps]))

    @cached_property
    def arrays(self) -> KernelSystem:
        """The arrays (and force parameters) of the compiled kernels."""
        return KernelSystem(omega2=self.omega2, damping=self.damping, maps=self.maps,
                            p=tuple(self.params.tolist()))

    def initial_state(self, theta: float = 0.0) -> np.ndarray:
        """The collar at rest on the axis, spindle at ``theta`` [rad]."""
        z = np.zeros(self.state_size)
        z[-1] = theta
        return z

    @cached_property
    def max_modal_frequency(self) -> float:
        """The stiffest retained mode's omega [rad/s]."""
        return float(np.sqrt(self.omega2.max()))

    @cached_property
    def contact_stiffness_frequency(self) -> float:
        """sqrt(k_b |Phi_s|^2) of the stiffer stabilizer [rad/s]: the contact's modal frequency."""
        kb = self.params[forces.P_WELL_STIFFNESS]
        phi2 = max(float(np.sum(self.stabilizer_maps[s] ** 2)) for s in range(N_STABILIZERS))
        return float(np.sqrt(kb * phi2))

    def points(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """Midspan and stabilizer displacement/velocity [m, m/s] for states (..., 2N+1)."""
        return point_motion_dict(states, self.n_modes, self.maps)

    def contact_flags(self, z: np.ndarray) -> np.ndarray:
        """Contact flags (1 in contact) consistent with the displacement in the modal state z."""
        flags = np.zeros(N_STABILIZERS, dtype=np.int64)
        n = self.n_modes
        for s in range(N_STABILIZERS):
            ux, uy = self.stabilizer_maps[s] @ z[:n]
            flags[s] = 1 if forces.is_in_contact(-1, ux, uy, self.params) else 0
        return flags

    def rhs(self, z: np.ndarray, omega: float, flags=None) -> np.ndarray:
        """dz/dt [per s] of the modal state z at spindle speed omega [rad/s] (a new array);
        contact per ``flags`` (default: read off the displacement)."""
        out = np.zeros(self.state_size)
        modal_rhs(np.asarray(z, dtype=float), omega, _flags(flags), self.arrays, out)
        return out

    def energy(self, z: np.ndarray, contact_flags: np.ndarray | None = None) -> float:
        """Mechanical energy [J]: modal kinetic + modal potential + contact springs."""
        n = self.n_modes
        y, v = z[:n], z[n:2 * n]
        total = 0.5 * float(v @ v) + 0.5 * float(self.omega2 @ (y * y))
        flags = _flags(contact_flags)
        for s in range(N_STABILIZERS):
            ux, uy = self.stabilizer_maps[s] @ y
            total += forces.contact_energy(ux, uy, forces.is_in_contact(flags[s], ux, uy, self.params),
                                           self.params)
        return total

    def project_state(self, z: np.ndarray, source: "ModalSystem") -> np.ndarray:
        """The modal state of this system closest to state ``z`` of system ``source``.

        Displacement and velocity fields are matched through the physical coordinates, by
        least squares in this system's mass metric: with the same mesh, y = Phi^T M q (exact
        for the mass-normalised modes); with another mesh or length, the lateral field is
        compared at PROJECTION_POINTS_PER_ELEMENT points per element of this system, weighted
        by the mass per length (rotary inertia neglected), over the common length measured
        from the top.  The spindle angle is carried over.
        """
        n_src = source.n_modes
        z = np.asarray(z, dtype=float)
        if z.shape != (source.state_size,):
            raise ValueError(f"state: expected {source.state_size} values, got shape {z.shape}")
        mine, theirs = self.model.fe, source.model.fe
        out = np.zeros(self.state_size)
        if mine.node_x.shape == theirs.node_x.shape and np.allclose(mine.node_x, theirs.node_x):
            metric = self.model.shapes.T @ mine.free_mass          # Phi^T M
            operator = metric @ source.model.shapes
        else:
            operator = _field_projection(self.model, source.model)
        out[:self.n_modes] = operator @ z[:n_src]
        out[self.n_modes:2 * self.n_modes] = operator @ z[n_src:2 * n_src]
        out[-1] = z[-1]
        return out


#: Sample points per element of the target mesh in :meth:`ModalSystem.project_state`.
PROJECTION_POINTS_PER_ELEMENT = 8


def _field_projection(target: ModalModel, source: ModalModel) -> np.ndarray:
    """(N_target, N_source) least-squares map between the lateral fields of two meshes."""
    fe = target.fe
    length = min(fe.total_length, source.fe.total_length)
    rows_t, rows_s, weights = [], [], []
    for i, element in enumerate(fe.elements):
        x0, x1 = fe.node_x[i], fe.node_x[i + 1]
        if x0 >= length:
            break
        x1 = min(x1, length)
        dx = (x1 - x0) / PROJECTION_POINTS_PER_ELEMENT
        mass_per_length = element.density * element.area
        for k in range(PROJECTION_POINTS_PER_ELEMENT):
            x = x0 + (k + 0.5) * dx
            rows_t.append(target.point_modal_matrix(x))
            rows_s.append(source.point_modal_matrix(x))
            weights += [mass_per_length * dx] * 2
    w = np.sqrt(np.array(weights))[:, None]
    a_t, a_s = np.vstack(rows_t) * w, np.vstack(rows_s) * w
    return np.linalg.lstsq(a_t, a_s, rcond=None)[0]


def _flags(flags) -> np.ndarray:
    return np.full(N_STABILIZERS, -1, dtype=np.int64) if flags is None else np.asarray(flags, np.int64)


# ---------------------------------------------------------------------------------------------
# Compiled equations of motion.  Arrays are indexed, never sliced, in these loops: a slice is
# a new array view whose reference count numba updates atomically, and in the step loop that
# bookkeeping cost more than the arithmetic.
# ---------------------------------------------------------------------------------------------
@njit(**JIT_INLINE)
def _point_state(phi, z, n):
    """(u, v) of one point from its 2 x n map ``phi`` and z = [q, q', ...]."""
    ux = uy = vx = vy = 0.0
    for i in range(n):
        ux += phi[0, i] * z[i]
        uy += phi[1, i] * z[i]
        vx += phi[0, i] * z[n + i]
        vy += phi[1, i] * z[n + i]
    return ux, uy, vx, vy


@njit(**JIT_INLINE)
def _map_point(maps, pt, z, n):
    """(u, v) of force point ``pt`` from z = [q, q', ...]."""
    ux = uy = vx = vy = 0.0
    for i in range(n):
        ux += maps[pt, 0, i] * z[i]
        uy += maps[pt, 1, i] * z[i]
        vx += maps[pt, 0, i] * z[n + i]
        vy += maps[pt, 1, i] * z[n + i]
    return ux, uy, vx, vy


@njit(**JIT_INLINE)
def point_states(z, n, maps):
    """(ux, uy, vx, vy) of the three force points (12 values), one pass over the coordinates."""
    u0x = u0y = v0x = v0y = u1x = u1y = v1x = v1y = u2x = u2y = v2x = v2y = 0.0
    for i in range(n):
        q, v = z[i], z[n + i]
        a, b = maps[0, 0, i], maps[0, 1, i]
        u0x += a * q
        u0y += b * q
        v0x += a * v
        v0y += b * v
        a, b = maps[1, 0, i], maps[1, 1, i]
        u1x += a * q
        u1y += b * q
        v1x += a * v
        v1y += b * v
        a, b = maps[2, 0, i], maps[2, 1, i]
        u2x += a * q
        u2y += b * q
        v2x += a * v
        v2y += b * v
    return u0x, u0y, v0x, v0y, u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y


@njit(**JIT_INLINE)
def _point_forces(z, n, omega, flags, maps, p):
    """Forces [N] at midspan (imbalance, drag) and at both stabilizers (damper and, in contact,
    wellbore spring and friction): (f0x, f0y, f1x, f1y, f2x, f2y).  One pass over the
    coordinates for the three point states."""
    u0x, u0y, v0x, v0y, u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y = point_states(z, n, maps)
    f0x, f0y = forces.midspan_force(u0x, u0y, v0x, v0y, z[2 * n], omega, p)
    f1x, f1y = forces.stabilizer_force(u1x, u1y, v1x, v1y, omega,
                                       forces.is_in_contact(flags[0], u1x, u1y, p), p)
    f2x, f2y = forces.stabilizer_force(u2x, u2y, v2x, v2y, omega,
                                       forces.is_in_contact(flags[1], u2x, u2y, p), p)
    return f0x, f0y, f1x, f1y, f2x, f2y


@njit(**JIT_INLINE)
def _load(maps, i, f0x, f0y, f1x, f1y, f2x, f2y):
    """Work-equivalent load on coordinate i of the three point forces."""
    return (maps[0, 0, i] * f0x + maps[0, 1, i] * f0y + maps[1, 0, i] * f1x + maps[1, 1, i] * f1y
            + maps[2, 0, i] * f2x + maps[2, 1, i] * f2y)


@njit(**JIT)
def point_loads(z, omega, flags, maps, p, out):
    """Work-equivalent loads sum_p P_p^T F_p [N, N m] of the point forces, written into ``out``
    (n,), on the n = maps.shape[2] coordinates of z = [q, q', theta]; contact per ``flags``."""
    n = maps.shape[2]
    f0x, f0y, f1x, f1y, f2x, f2y = _point_forces(z, n, omega, flags, maps, p)
    for i in range(n):
        out[i] = _load(maps, i, f0x, f0y, f1x, f1y, f2x, f2y)


@njit(**JIT)
def modal_rhs(z, omega, flags, system, out):
    """dz/dt [per s] of the modal state z written into ``out`` (the first 2N+1 entries).

    Parameters
    ----------
    z : (2N+1,) modal state [y, y', theta]; omega : spindle speed [rad/s];
    flags : (2,) int64 contact flags (1/0 located, -1 read off the displacement);
    system : KernelSystem (``ModalSystem.arrays``).
    """
    rhs_row(z, omega, flags, system.omega2, system.damping, system.maps, system.p, out.reshape((1, out.size)), 0)


@njit(**JIT)
def rhs_row(z, omega, flags, omega2, damping, maps, p, out, row):
    """:func:`modal_rhs` into row ``row`` of a 2-D ``out``, from the system's arrays one by one.

    The integration kernel's form: reading a field of a named tuple, or slicing a row, makes
    numba count a reference atomically, which in the step loop cost more than the arithmetic;
    plain arrays indexed in place cost nothing.
    """
    n = omega2.size
    f0x, f0y, f1x, f1y, f2x, f2y = _point_forces(z, n, omega, flags, maps, p)
    for i in range(n):
        out[row, i] = z[n + i]
        out[row, n + i] = (-damping[i] * z[n + i] - omega2[i] * z[i]
                           + _load(maps, i, f0x, f0y, f1x, f1y, f2x, f2y))
    out[row, 2 * n] = omega


@njit(**JIT)
def point_jacobians(z, omega, flags, maps, p, du, dv):
    """dF/du, dF/dv (2x2) of each force point's force into du, dv (3, 2, 2)."""
    n = maps.shape[2]
    ux, uy, vx, vy = _map_point(maps, 0, z, n)
    forces.midspan_jacobian(ux, uy, vx, vy, p, du[0], dv[0])
    for pt in range(1, maps.shape[0]):
        ux, uy, vx, vy = _map_point(maps, pt, z, n)
        in_contact = forces.is_in_contact(flags[pt - 1], ux, uy, p)
        forces.stabilizer_jacobian(ux, uy, vx, vy, omega, in_contact, p, du[pt], dv[pt])


@njit(**JIT)
def tangent_rhs_into(eta, k, omega2, damping, maps, du, dv, out, row, offset):
    """d(eta)/dt = J eta for k tangent vectors stored flat from ``offset`` (eta[offset + i k + j]
    is entry i of vector j), written into out[row, offset:], given the point Jacobians du, dv."""
    n = omega2.size
    for j in range(k):
        for i in range(n):
            out[row, offset + i * k + j] = eta[offset + (n + i) * k + j]
            out[row, offset + (n + i) * k + j] = (-damping[i] * eta[offset + (n + i) * k + j]
                                                  - omega2[i] * eta[offset + i * k + j])
        for pt in range(maps.shape[0]):
            dux = duy = dvx = dvy = 0.0
            for i in range(n):
                dux += maps[pt, 0, i] * eta[offset + i * k + j]
                duy += maps[pt, 1, i] * eta[offset + i * k + j]
                dvx += maps[pt, 0, i] * eta[offset + (n + i) * k + j]
                dvy += maps[pt, 1, i] * eta[offset + (n + i) * k + j]
            fx = du[pt, 0, 0] * dux + du[pt, 0, 1] * duy + dv[pt, 0, 0] * dvx + dv[pt, 0, 1] * dvy
            fy = du[pt, 1, 0] * dux + du[pt, 1, 1] * duy + dv[pt, 1, 0] * dvx + dv[pt, 1, 1] * dvy
            for i in range(n):
                out[row, offset + (n + i) * k + j] += maps[pt, 0, i] * fx + maps[pt, 1, i] * fy


@njit(**JIT)
def _jacobian_columns(z, omega, flags, system, eye, out):
    du, dv = np.zeros((3, 2, 2)), np.zeros((3, 2, 2))
    point_jacobians(z, omega, flags, system.maps, system.p, du, dv)
    k = eye.shape[1]
    tangent_rhs_into(eye.ravel(), k, system.omega2, system.damping, system.maps, du, dv,
                     out.reshape((1, out.size)), 0, 0)


def modal_jacobian(system: ModalSystem, z: np.ndarray, omega: float, flags=None) -> np.ndarray:
    """The full 2N x 2N Jacobian d(z')/dz of the modal equations at spindle speed omega [rad/s]."""
    eye = np.eye(system.tangent_size)
    out = np.zeros_like(eye)
    _jacobian_columns(np.asarray(z, dtype=float), omega, _flags(flags), system.arrays, eye, out)
    return out


@njit(**JIT)
def point_motion(z, omega, flags, system, out):
    """Displacement [m], velocity [m/s] and wellbore contact force [N] of each force point.

    Writes ``out`` (3, 6): rows midspan, upper, lower stabilizer; columns
    :data:`POINT_COLUMNS` (ux, uy, vx, vy, contact fx, contact fy).  The contact force
    (normal spring plus friction, without the damper) is zero at midspan and out of contact.
    """
    maps, p = system.maps, system.p
    n = maps.shape[2]
    for pt in range(maps.shape[0]):
        ux, uy, vx, vy = _map_point(maps, pt, z, n)
        fx = fy = 0.0
        if pt > 0 and forces.is_in_contact(flags[pt - 1], ux, uy, p):
            fx, fy = forces.contact_force(ux, uy, vx, vy, omega, p)
        out[pt, 0], out[pt, 1], out[pt, 2], out[pt, 3], out[pt, 4], out[pt, 5] = ux, uy, vx, vy, fx, fy


class PhysicalSystem:
    """The same model in full physical coordinates: every free DOF of the FE model.

    M q'' + C q' + K q = P_mid^T F_mid + sum_s P_s^T F_s with C = alpha M + beta K and the
    same compiled force laws as the modal model.  Stiff (Timoshenko shear modes, heavy
    stiffness-proportional damping), so it is meant for an implicit integrator
    (see :func:`drillstring_sim.integration.stepper.simulate_physical`).
    """

    def __init__(self, cfg: ModelConfig):
        self.cfg = cfg
        self.model = ModalModel(cfg)
        fe = self.model.fe
        self.mass = fe.free_mass
        self.stiffness = fe.free_stiffness
        self.damping = cfg.rayleigh_alpha * self.mass + cfg.rayleigh_beta * self.stiffness
        self.mass_inv = np.linalg.inv(self.mass)
        self.maps = np.ascontiguousarray(np.stack([fe.lateral_point_matrix(x)
                                                   for x in (fe.midspan_x, *fe.stabilizer_x)]))
        self.params = forces.force_parameters(cfg)
        self.n = self.mass.shape[0]
        self._stiffness_per_mass = self.mass_inv @ self.stiffness     # M^-1 K [1/s^2]
        self._damping_per_mass = self.mass_inv @ self.damping         # M^-1 C [1/s]
        self._flags = np.full(N_STABILIZERS, -1, dtype=np.int64)      # contact read off q
        self._loads = np.zeros(self.n)

    def rhs(self, t, state, omega):
        """d/dt [q, q', theta] with theta' = omega."""
        n = self.n
        v = state[n:2 * n]
        point_loads(state, omega, self._flags, self.maps, self.params, self._loads)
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
        point_jacobians(state, omega, self._flags, self.maps, self.params, du, dv)
        jac = self.linear_jacobian()
        for k, phi in enumerate(self.maps):
            jac[n:2 * n, :n] += self.mass_inv @ (phi.T @ du[k] @ phi)
            jac[n:2 * n, n:2 * n] += self.mass_inv @ (phi.T @ dv[k] @ phi)
        ex, ey = forces.imbalance_force(state[2 * n], omega, self.params)
        jac[n:2 * n, 2 * n] = self.mass_inv @ (self.maps[0].T @ np.array([-ey, ex]))
        return jac

    def points(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """Midspan and stabilizer displacement/velocity [m, m/s] for states (..., 2n+1)."""
        return point_motion_dict(states, self.n, self.maps)


def _require_kinematic_spin(cfg: ModelConfig) -> None:
    """The lateral model spins at the imposed rpm: torsional modes and a top-drive inertia belong
    to the coupled model (drillstring_sim.dynamics.coupled_system.CoupledSystem), so asking this
    one for them is an error naming the field and pointing there, not a silent no-op."""
    if cfg.coupled:
        raise ValueError(f"torsional_modes: the lateral model spins kinematically (0 torsional modes); "
                         f"got {cfg.torsional_modes} -- use the coupled lateral-torsional model, "
                         f"drillstring_sim.dynamics.coupled_system.CoupledSystem.from_config(cfg, rpm)")
    if cfg.top_drive != "kinematic":
        raise ValueError(f"top_drive: the lateral model spins kinematically; got {cfg.top_drive!r} -- "
                         f"a top-drive inertia needs the coupled model, "
                         f"drillstring_sim.dynamics.coupled_system.CoupledSystem.from_config(cfg, rpm)")
