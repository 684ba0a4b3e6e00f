"""Coupled lateral-torsional equations of motion (issue 20): the thesis's lateral modes beside the
FE string's torsional modes, the spin seen by the forces being the local rotation rate.

State (length 2 N + n_t + 1)::

    z = [y_1 .. y_N, y'_1 .. y'_N, x_t (n_t), theta]

``y`` the lateral modal coordinates of :class:`~drillstring_sim.dynamics.modal_system.ModalSystem`,
``x_t`` the torsional state of :func:`drillstring_sim.torsion.system.from_config` (elastic modal
angles, modal speeds -- the top drive's rigid mode first with an inertia top --, and the PI
integral), ``theta`` the reference angle: ``Omega t`` with a kinematic top (the torsional modes
live in the frame turning at ``Omega``), the rigid rotation with an inertia top.  The tangent
space is the first 2 N + n_t entries (theta is driven by x_t and enters only through cos/sin of the
imbalance, so like the thesis model it carries no perturbation).

Local kinematics at point p (midspan, upper, lower stabilizer, bit), with psi_p the torsional
mode shapes there:

    phi_dot_p  = Omega_0 + psi_p . v_t          (Omega_0 = Omega kinematic, 0 inertia)
    phi_p      = theta + psi_p,el . q_t         (midspan only: the imbalance's angle)
    phi_ddot_p = psi_p . v_t'

Forces:

* imbalance at midspan: m e (phi_dot^2 (cos phi, sin phi) + phi_ddot (-sin phi, cos phi)); its
  reaction moment on the torsion, of order m e^2 phi_ddot, is neglected (m e^2 / J ~ 1e-6);
* stabilizer friction with the slip velocity r omega_whirl + R phi_dot_p (``friction_velocity
  = "slip"``; the whirl-speed law is not a sliding velocity, so its moment would not dissipate,
  and the coupled model refuses it by name);
* wall-friction moment on the torsional rows: M_s = R F_t = -R mu F_n tanh(slip / scale) at each
  stabilizer in contact, entering the speeds' rows as psi_s M_s (mass-normalised modes);
* bit torque: the NL&C law of :mod:`drillstring_sim.torsion.bit_friction` with the Karnopp stick
  as a discrete mode (0 stuck, +/-1 slipping), as in :mod:`drillstring_sim.integration.torsional_kernel`;
  stuck, the friction is the reaction that holds phi_dot_bit' = 0, now including the wall moments.

With ``spin_coupling`` off the lateral forces (and a wall moment) see the imposed spin
(phi_dot = Omega, phi = theta) and with ``moment_coupling`` off the torsion sees no wall moment: the two halves are then
the thesis model and the torsional model side by side (the tests' reference).
"""
from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numba import njit

from drillstring_sim.model.config import FORCE_AND_NUMERICS_FIELDS, ModelConfig, bit_friction
from drillstring_sim.torsion.system import from_config as torsion_from_config
from drillstring_sim.torsion.system import rpm_to_rad_s, speed_slice, torsional_basis, torsional_matrices

from . import forces
from .forces import JIT, JIT_INLINE
from .modal_system import N_STABILIZERS, ModalSystem, _load, point_states

__all__ = ["CoupledSystem", "CoupledArrays", "coupled_rhs_row", "field_row", "reaction_torque", "STUCK", "BIT"]

STUCK = 0
#: Row of the bit in ``CoupledArrays.speed`` (rows 0..2 are the lateral force points).
BIT = 3

# Indices into the packed torsional parameters CoupledArrays.pt (a tuple of floats).
(PT_SPEED0, PT_RATE0, PT_SCALE, PT_MU_CB, PT_MU_SB, PT_GAMMA, PT_VF, PT_TS, PT_SPIN, PT_MOMENT,
 PT_OMEGA_REF, PT_HG) = range(12)

#: What the compiled coupled field reads: the lateral arrays (as ``ModalSystem.arrays``), the
#: torsional ``A`` (n_t, n_t) and ``c`` (n_t,), ``speed`` (4, n_t) rows giving the local spin at
#: midspan, upper and lower stabilizer and bit, ``angle`` (n_t,) the midspan's elastic angle row,
#: ``rate`` (n_t,) theta's rate row, and the packed parameters ``pt``.
CoupledArrays = namedtuple("CoupledArrays", "omega2 damping maps p A c speed angle rate pt")


def _rows_at(basis, node_x: np.ndarray, x: float) -> np.ndarray:
    """The torsional mode shapes (all columns) at position x [m], linear between nodes (the
    torsion element's interpolation)."""
    return np.array([np.interp(x, node_x, basis.shapes[:, j]) for j in range(basis.shapes.shape[1])])


def _require_slip_friction(cfg: ModelConfig) -> None:
    if cfg.friction and cfg.contact and cfg.friction_velocity != "slip":
        raise ValueError(f"friction_velocity: the coupled model's wall-friction moment needs the slip "
                         f"velocity r w + R phi_dot ('slip'), got {cfg.friction_velocity!r}")


def _bit_entries(pt: tuple, cfg: ModelConfig) -> tuple:
    """``pt`` with the bit law's entries from ``cfg`` (raises ValueError naming a bad field)."""
    bit = bit_friction(cfg)
    out = list(pt)
    out[PT_SCALE], out[PT_MU_CB], out[PT_MU_SB], out[PT_GAMMA] = bit.torque_scale_nm, bit.mu_cb, bit.mu_sb, bit.gamma_b
    out[PT_VF], out[PT_TS] = bit.v_f_rad_s, bit.static_limit_nm
    return tuple(float(x) for x in out)


@dataclass(frozen=True, eq=False)
class CoupledSystem:
    """The coupled model of ``cfg`` at set speed ``rpm``, built once (see the module docstring)."""

    cfg: ModelConfig
    rpm: float
    lateral: ModalSystem
    arrays: CoupledArrays
    #: Rows over the torsional state for the drive torque (:meth:`torques`): the top drive's
    #: speed (its shape's entries at the modal speeds; inertia top) and the string's angular
    #: momentum 1^T M phi (at the elastic modal speeds; kinematic top).
    top_speed_row: np.ndarray = None
    momentum_row: np.ndarray = None

    @classmethod
    def from_config(cls, cfg: ModelConfig, rpm: float, spin_coupling: bool = True,
                    moment_coupling: bool = True) -> "CoupledSystem":
        _require_slip_friction(cfg)
        lateral = ModalSystem.from_config(cfg.replace(torsional_modes=0, top_drive="kinematic"))
        torsion = torsion_from_config(cfg, rpm)
        basis = torsional_basis(cfg)
        fe = lateral.model.fe
        n_t, v = torsion.dim, speed_slice(basis)
        speed = np.zeros((4, n_t))
        for row, x in enumerate((fe.midspan_x, *fe.stabilizer_x)):
            speed[row, v] = _rows_at(basis, fe.node_x, x)
        speed[BIT] = torsion.h
        angle = np.zeros(n_t)
        n_el = len(basis.omega)
        angle[:n_el] = _rows_at(basis, fe.node_x, fe.midspan_x)[basis.n_rigid:]
        rate = np.zeros(n_t)
        inertia = basis.n_rigid == 1
        if inertia:
            rate[v.start] = basis.shapes[0, 0]       # the rigid mode's (uniform) rotation
        omega = rpm_to_rad_s(rpm)
        pt = _bit_entries((torsion.h0, 0.0 if inertia else omega, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(spin_coupling),
                           float(moment_coupling), omega, float(torsion.h @ torsion.g)), cfg)
        la = lateral.arrays
        arrays = CoupledArrays(la.omega2, la.damping, la.maps, la.p, np.ascontiguousarray(torsion.A),
                               np.ascontiguousarray(torsion.c), speed, angle, rate, pt)
        top_speed = np.zeros(n_t)
        top_speed[v] = basis.shapes[0]
        momentum = np.zeros(n_t)
        if not inertia:
            M = torsional_matrices(cfg)[1]
            momentum[v] = np.ones(len(M)) @ M @ basis.shapes
        return cls(cfg, rpm, lateral, arrays, top_speed, momentum)

    @property
    def inertia_top(self) -> bool:
        """The top drive is an inertia with a PI speed loop (else the rpm is imposed)."""
        return self.cfg.top_drive == "inertia"

    def with_rpm(self, rpm: float) -> "CoupledSystem":
        """The same model at set speed ``rpm``: only the set-speed entries of ``pt`` and ``c``
        change (``c``, the PI loop's drive, is proportional to the set speed; no FE rebuild)."""
        omega, old = rpm_to_rad_s(rpm), self.arrays.pt[PT_OMEGA_REF]
        pt = list(self.arrays.pt)
        pt[PT_OMEGA_REF] = omega
        if not self.inertia_top:
            pt[PT_SPEED0] = pt[PT_RATE0] = omega
        arrays = self.arrays._replace(c=self.arrays.c * (omega / old), pt=tuple(pt))
        return replace(self, rpm=float(rpm), arrays=arrays)

    def with_config(self, cfg: ModelConfig) -> "CoupledSystem":
        """The same bases with new force, bit-law or top-drive-gain fields of ``cfg`` (the
        lateral basis kept, :meth:`ModalSystem.with_config`; the torsional matrices rebuilt only
        when a gain changed)."""
        _require_slip_friction(cfg)
        lateral = self.lateral.with_config(
            self.lateral.cfg.replace(**{name: getattr(cfg, name) for name in FORCE_AND_NUMERICS_FIELDS}))
        A, c = self.arrays.A, self.arrays.c
        if (cfg.top_drive_kp, cfg.top_drive_ki) != (self.cfg.top_drive_kp, self.cfg.top_drive_ki):
            torsion = torsion_from_config(cfg, self.rpm)
            A, c = np.ascontiguousarray(torsion.A), np.ascontiguousarray(torsion.c)
        la = lateral.arrays
        arrays = self.arrays._replace(omega2=la.omega2, damping=la.damping, maps=la.maps, p=la.p, A=A, c=c,
                                      pt=_bit_entries(self.arrays.pt, cfg))
        return replace(self, cfg=cfg, lateral=lateral, arrays=arrays)

    def keep_bit_speed(self, z: np.ndarray, before: "CoupledSystem") -> np.ndarray:
        """State z of ``before`` (a copy) on this system with the bit's speed unchanged.  With a
        kinematic top a set-speed change moves the frame the torsional modes live in: the
        torsional state is corrected along the bit's shape row (the least change, as
        :meth:`initial_state`), so a stuck bit stays stuck and a slipping one keeps its speed
        while the top takes the new speed at once.  With an inertia top the rpm is the PI
        loop's set point and the state carries over unchanged."""
        z = np.array(z, dtype=float)
        jump = self.arrays.pt[PT_SPEED0] - before.arrays.pt[PT_SPEED0]
        if jump != 0.0:
            h = self.arrays.speed[BIT]
            z[self.torsion_slice] -= h * jump / float(h @ h)
        return z

    def torsional_points(self, zs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(angles [rad], speeds [rad/s]), each (k, 4), of states ``zs`` (k, size) at the top
        drive, the upper and lower stabilizer and the bit (``interface.TORSIONAL_NAMES``): the
        reference angle theta plus the elastic modes' angles there, and phi_dot = Omega_0 + psi . v."""
        zs = np.atleast_2d(np.asarray(zs, dtype=float))
        x = zs[:, self.torsion_slice]
        rows = np.vstack([self.top_speed_row, self.arrays.speed[1:3], self.arrays.speed[BIT]])
        n_el, n_rigid = self.cfg.torsional_modes, int(self.inertia_top)
        elastic = np.zeros_like(rows)
        elastic[:, :n_el] = rows[:, n_el + n_rigid:2 * n_el + n_rigid]      # speed shapes -> angle shapes
        return zs[:, -1:] + x @ elastic.T, x @ rows.T + self.arrays.pt[PT_SPEED0]

    def torques(self, zs: np.ndarray, flags: np.ndarray) -> np.ndarray:
        """(k, 4) torques [N m] of states ``zs`` (k, size) with contact and bit-mode ``flags``
        (k, 3): the drive torque at the top drive, the wall-friction moment on the string at each
        stabilizer (0 out of contact) and the torque on bit T_b (the friction law's while
        slipping, the stuck reaction otherwise; positive against forward rotation).

        The drive torque is the PI output k_p (Omega - w_top) + k_i e with an inertia top.  With a
        kinematic top it is the torque that imposes the speed, from the string's angular momentum
        balance T_top = T_b - M_1 - M_2 + d/dt (1^T M phi_dot) (the internal damping C = beta K
        does no net work on a rigid rotation), which in the reduced model is exact in the steady
        state and consistent with its modal accelerations."""
        zs = np.ascontiguousarray(np.atleast_2d(zs), dtype=float)
        flags = np.ascontiguousarray(np.atleast_2d(flags), dtype=np.int64)
        out = np.zeros((len(zs), 4))
        _torque_rows(zs, flags, self.arrays, self.momentum_row, out)
        if self.inertia_top:
            x = zs[:, self.torsion_slice]
            w_top = x @ self.top_speed_row
            out[:, 0] = (self.cfg.top_drive_kp * (self.arrays.pt[PT_OMEGA_REF] - w_top)
                         + self.cfg.top_drive_ki * x[:, -1])
        return out

    @property
    def n_modes(self) -> int:
        """Lateral modes N."""
        return self.lateral.n_modes

    @property
    def n_torsion(self) -> int:
        """Torsional state size n_t."""
        return self.arrays.c.size

    @property
    def state_size(self) -> int:
        return 2 * self.n_modes + self.n_torsion + 1

    @property
    def tangent_size(self) -> int:
        return 2 * self.n_modes + self.n_torsion

    @property
    def torsion_slice(self) -> slice:
        return slice(2 * self.n_modes, 2 * self.n_modes + self.n_torsion)

    @cached_property
    def torsion(self):
        """The torsional part alone (:class:`~drillstring_sim.torsion.system.TorsionalSystem`)."""
        return torsion_from_config(self.cfg, self.rpm)

    def initial_state(self) -> np.ndarray:
        """Collar on the axis at rest, string untwisted, bit at rest (the torsional kernel's
        start-up: the bit's modal speed cancels the set speed)."""
        z = np.zeros(self.state_size)
        tor = self.torsion
        z[self.torsion_slice] = -tor.h * tor.h0 / float(tor.h @ tor.h)
        return z

    def local_speeds(self, z: np.ndarray) -> np.ndarray:
        """phi_dot [rad/s] at midspan, upper and lower stabilizer and bit for states (..., size)."""
        return np.asarray(z)[..., self.torsion_slice] @ self.arrays.speed.T + self.arrays.pt[PT_SPEED0]

    def bit_speed(self, z: np.ndarray) -> np.ndarray:
        return self.local_speeds(z)[..., BIT]

    def rhs(self, z: np.ndarray, flags, mode: int) -> np.ndarray:
        """dz/dt of state z with contact ``flags`` (2,) and bit ``mode`` (a new array)."""
        out = np.zeros((1, self.state_size))
        coupled_rhs_row(np.asarray(z, dtype=float), np.asarray(flags, np.int64), int(mode), self.arrays, out, 0)
        return out[0]

    def wall_moments(self, z: np.ndarray, flags) -> np.ndarray:
        """Wall-friction moment [N m] at each stabilizer (0 out of contact)."""
        n, a = self.n_modes, self.arrays
        speeds = self.local_speeds(z)
        out = np.zeros(N_STABILIZERS)
        for s in range(N_STABILIZERS):
            ux, uy = a.maps[s + 1] @ z[:n]
            vx, vy = a.maps[s + 1] @ z[n:2 * n]
            in_contact = forces.is_in_contact(int(flags[s]), ux, uy, a.p)
            out[s] = stabilizer_force_and_moment(ux, uy, vx, vy, speeds[s + 1], in_contact, a.p)[2]
        return out


def build_system(cfg: ModelConfig, rpm: float) -> ModalSystem | CoupledSystem:
    """The model ``cfg`` describes: the coupled one (:attr:`ModelConfig.coupled`) at the set
    speed ``rpm`` (another set speed is :meth:`CoupledSystem.with_rpm`, no FE rebuild), else the
    thesis lateral one, which spins at whatever rpm it is driven at."""
    return CoupledSystem.from_config(cfg, rpm) if cfg.coupled else ModalSystem.from_config(cfg)


# ---------------------------------------------------------------------------------------------
# Compiled field.  Arrays are indexed, never sliced, and the helpers of coupled_rhs_row are
# inlined: a call to a compiled function counts a reference to each array it is passed
# (atomically), which in the step loop cost more than the arithmetic (see modal_system, kernel).
# ---------------------------------------------------------------------------------------------
@njit(**JIT_INLINE)
def stabilizer_force_and_moment(ux, uy, vx, vy, spin, in_contact, p):
    """forces.stabilizer_force [N] (the same operations) and the wall friction's moment [N m]
    about the collar axis, R F_t with F_t = -mu F_n tanh(slip / scale) the contact force's
    tangential part, sharing its tanh: (fx, fy, moment)."""
    c = p[forces.P_STAB_DAMPING]
    fx, fy = -c * vx, -c * vy
    moment = 0.0
    kb = p[forces.P_WELL_STIFFNESS]
    if in_contact and kb != 0.0:
        r = forces.norm2(ux, uy)
        spring = kb * (1.0 - p[forces.P_CLEARANCE] / r)          # F_normal / r
        cx, cy = -spring * ux, -spring * uy
        mu = p[forces.P_FRICTION]
        if mu != 0.0:
            a = mu * spring * math.tanh(forces.friction_argument(ux, uy, vx, vy, spin, p))
            cx += a * uy
            cy -= a * ux
            moment = -p[forces.P_STAB_RADIUS] * a * r
        fx += cx
        fy += cy
    return fx, fy, moment


@njit(**JIT_INLINE)
def _row_dot(a, r, z, off, m):
    """a[r] . z[off:off+m]."""
    s = 0.0
    for i in range(m):
        s += a[r, i] * z[off + i]
    return s


@njit(**JIT_INLINE)
def _stabilizers(z, flags, speed, p, pt, off, m, u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y):
    """Both stabilizers' forces and wall moments (f1x, f1y, f2x, f2y, M1, M2), with the local
    spin (or the imposed one if the spin is uncoupled); the moments 0 if uncoupled.  Contact
    states outside any branch (an inlined helper called in a branch makes numba count
    references there)."""
    spin1 = spin2 = pt[PT_SPEED0]
    for i in range(m):
        spin1 += speed[1, i] * z[off + i]
        spin2 += speed[2, i] * z[off + i]
    if pt[PT_SPIN] == 0.0:
        spin1 = spin2 = pt[PT_OMEGA_REF]
    in1 = forces.is_in_contact(flags[0], u1x, u1y, p)
    in2 = forces.is_in_contact(flags[1], u2x, u2y, p)
    f1x, f1y, moment1 = stabilizer_force_and_moment(u1x, u1y, v1x, v1y, spin1, in1, p)
    f2x, f2y, moment2 = stabilizer_force_and_moment(u2x, u2y, v2x, v2y, spin2, in2, p)
    if pt[PT_MOMENT] == 0.0:
        moment1 = moment2 = 0.0
    return f1x, f1y, f2x, f2y, moment1, moment2


@njit(**JIT_INLINE)
def _torsion_rows(z, A, c, speed, out, row, off, m, moment1, moment2):
    """out[row, off:off+m] = A x_t + c + sum_s psi_s M_s."""
    for i in range(m):
        acc = c[i]
        for j in range(m):
            acc += A[i, j] * z[off + j]
        out[row, off + i] = acc + speed[1, i] * moment1 + speed[2, i] * moment2


@njit(**JIT_INLINE)
def _bit_torque(z, mode, speed, pt, out, row, off, m):
    """The bit friction torque [N m] (slipping law or, stuck, the reaction h . f / -(h . g))
    given the torsional rows of ``out[row]`` without it."""
    w = pt[PT_SPEED0]
    hf = 0.0
    for i in range(m):
        w += speed[BIT, i] * z[off + i]
        hf += speed[BIT, i] * out[row, off + i]
    # One exit: an inlined helper that returns from a branch makes numba count references to
    # its array arguments there.
    torque = -hf / pt[PT_HG]
    if mode != STUCK:
        e = math.exp(-pt[PT_GAMMA] * abs(w) / pt[PT_VF])
        torque = pt[PT_SCALE] * (pt[PT_MU_CB] + (pt[PT_MU_SB] - pt[PT_MU_CB]) * e) * mode
    return torque


@njit(**JIT)
def reaction_torque(z, flags, arrays, scratch):
    """The stuck bit's reaction T_r [N m]: the friction that holds phi_dot_bit' = 0 (``scratch``
    a (1, size) work row)."""
    n, m = arrays.omega2.size, arrays.c.size
    off = 2 * n
    _, _, _, _, u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y = point_states(z, n, arrays.maps)
    _, _, _, _, moment1, moment2 = _stabilizers(z, flags, arrays.speed, arrays.p, arrays.pt, off, m,
                                                u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y)
    _torsion_rows(z, arrays.A, arrays.c, arrays.speed, scratch, 0, off, m, moment1, moment2)
    return _bit_torque(z, STUCK, arrays.speed, arrays.pt, scratch, 0, off, m)


@njit(**JIT)
def coupled_rhs_row(z, flags, mode, arrays, out, row):
    """dz/dt of the coupled state z into out[row, :2N+n_t+1]: contact ``flags`` (2,) (1/0
    located, -1 read off the state), bit ``mode`` (0 stuck, +/-1 slipping); ``arrays`` a
    :data:`CoupledArrays`."""
    field_row(z, flags, mode, arrays.omega2, arrays.damping, arrays.maps, arrays.p, arrays.A, arrays.c,
              arrays.speed, arrays.angle, arrays.rate, arrays.pt, out, row)


@njit(**JIT)
def field_row(z, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, out, row):
    """:func:`coupled_rhs_row` from the arrays one by one: a call-free leaf, so numba counts no
    reference in it (the integration kernel's form, as modal_system.rhs_row)."""
    n = omega2.size
    m = c.size
    off = 2 * n
    u0x, u0y, v0x, v0y, u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y = point_states(z, n, maps)
    f1x, f1y, f2x, f2y, moment1, moment2 = _stabilizers(z, flags, speed, p, pt, off, m,
                                                        u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y)
    # Torsion before the imbalance, which needs the midspan's angular acceleration.
    _torsion_rows(z, A, c, speed, out, row, off, m, moment1, moment2)
    torque = _bit_torque(z, mode, speed, pt, out, row, off, m)
    spin0 = pt[PT_SPEED0]
    accel0 = 0.0
    phi0 = z[off + m]
    for i in range(m):
        out[row, off + i] -= speed[BIT, i] * torque
        spin0 += speed[0, i] * z[off + i]
        accel0 += speed[0, i] * out[row, off + i]
        phi0 += angle[i] * z[off + i]
    if pt[PT_SPIN] == 0.0:
        spin0 = pt[PT_OMEGA_REF]
        accel0 = 0.0
        phi0 = z[off + m]
    # The imbalance m e (phi_dot^2 e_r + phi_ddot e_t) at the local angle; with the spin
    # uncoupled (phi_ddot = 0) the same operations as forces.midspan_force.
    cos0, sin0 = math.cos(phi0), math.sin(phi0)
    radial, tangential = p[forces.P_IMBALANCE] * spin0 * spin0, p[forces.P_IMBALANCE] * accel0
    dx, dy = forces.drag_force(u0x, u0y, v0x, v0y, p)
    f0x = (radial * cos0 - tangential * sin0) + dx
    f0y = (radial * sin0 + tangential * cos0) + dy
    rate_t = pt[PT_RATE0]
    for i in range(m):
        rate_t += rate[i] * z[off + i]
    for i in range(n):
        out[row, i] = z[n + i]
        out[row, n + i] = (-damping[i] * z[n + i] - omega2[i] * z[i]
                           + _load(maps, i, f0x, f0y, f1x, f1y, f2x, f2y))
    out[row, off + m] = rate_t


@njit(**JIT)
def switching_value(z, flags, mode, arrays, scratch):
    """The bit mode's switching function (a switch is its rise through 0): slipping in direction
    s, -s phi_dot_bit; stuck, |T_r| - T_s with T_r the reaction (``scratch`` (1, size) work row)."""
    pt, speed = arrays.pt, arrays.speed
    n = arrays.omega2.size
    m = arrays.c.size
    if mode != STUCK:
        return -mode * (pt[PT_SPEED0] + _row_dot(speed, BIT, z, 2 * n, m))
    return abs(reaction_torque(z, flags, arrays, scratch)) - pt[PT_TS]


@njit(**JIT)
def mode_after(z, flags, before, arrays, scratch):
    """The bit mode after a located switch out of ``before``: a slipping bit sticks if the
    reaction is within the static limit, else reverses; a stuck bit breaks free along T_r."""
    t_r = reaction_torque(z, flags, arrays, scratch)
    if before != STUCK:
        return STUCK if abs(t_r) <= arrays.pt[PT_TS] else -before
    return 1 if t_r > 0.0 else -1


@njit(**JIT)
def project_stuck(z, arrays):
    """Project the torsional state onto phi_dot_bit = 0 (along the bit's shape row)."""
    speed = arrays.speed
    n = arrays.omega2.size
    m = arrays.c.size
    w = arrays.pt[PT_SPEED0] + _row_dot(speed, BIT, z, 2 * n, m)
    hh = 0.0
    for i in range(m):
        hh += speed[BIT, i] * speed[BIT, i]
    for i in range(m):
        z[2 * n + i] -= speed[BIT, i] * w / hh


@njit(**JIT)
def _torque_rows(zs, flags, arrays, momentum, out):
    """out[k] = (T_b - M_1 - M_2 + momentum . x_t', M_1, M_2, T_b) of state zs[k] (see
    :meth:`CoupledSystem.torques`; column 0 is the kinematic top's drive torque)."""
    n, m = arrays.omega2.size, arrays.c.size
    off = 2 * n
    row = np.zeros((1, zs.shape[1]))
    for k in range(zs.shape[0]):
        z = zs[k]
        mode = flags[k, 2]
        _, _, _, _, u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y = point_states(z, n, arrays.maps)
        _, _, _, _, moment1, moment2 = _stabilizers(z, flags[k], arrays.speed, arrays.p, arrays.pt, off, m,
                                                    u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y)
        _torsion_rows(z, arrays.A, arrays.c, arrays.speed, row, 0, off, m, moment1, moment2)
        torque = _bit_torque(z, mode, arrays.speed, arrays.pt, row, 0, off, m)
        coupled_rhs_row(z, flags[k], mode, arrays, row, 0)
        rate = 0.0
        for i in range(m):
            rate += momentum[i] * row[0, off + i]
        out[k, 0] = torque - moment1 - moment2 + rate
        out[k, 1] = moment1
        out[k, 2] = moment2
        out[k, 3] = torque
