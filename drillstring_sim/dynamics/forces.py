"""Nodal forces of the drill-collar model (thesis §2.2, §3.1) and their Jacobians.

One implementation, compiled with numba, serves the modal and the full physical equations of
motion, the tangent (variational) equations and plain Python callers.  Every function takes
the lateral displacement (ux, uy) [m] and velocity (vx, vy) [m/s] of one point and returns a
force [N]; the switches and coefficients arrive packed in a float64 vector built by
:func:`force_parameters` (index constants below), so compiled code never sees Python objects.

Force laws
----------
* imbalance at midspan: m_e e0 Omega^2 (cos theta, sin theta), theta the spindle angle.
* mud drag at midspan: the text's "velocity squared, opposite to the velocity",
  F = -c_f |v| v (default, ``drag_law="velocity_squared"``); Eq. 2.6 as printed,
  F = -c_f |x| v, is kept as ``drag_law="printed"``.  c_f = rho_f C_d D_c L / 2.
* stabilizer dampers: F = -c_d v at both stabilizers.
* wellbore contact at both stabilizers: radial spring -k_b (r - s0) e_r while in contact.
  The integrator decides contact by event location (``in_contact`` flag) and evaluates the
  spring's smooth extension inside a step, so each step integrates a smooth field.
* Coulomb friction: tangential, opposing the whirl, magnitude mu_b F_normal, with the sign
  regularised as tanh(q / q_s).  ``friction_velocity="whirl"`` (thesis Eq. 2.10) uses the
  whirl speed q = (x vy - y vx) / r^2 [rad/s]; ``"slip"`` uses the contact point's slip
  velocity q = r * whirl + R_stabilizer * Omega [m/s], which includes the spin and drives
  backward whirl.  The stabilizer always slips (no stick phase), as in the thesis.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from drillstring_sim.model.config import ModelConfig

#: Options of every compiled function: cached, GIL released (a sim node and a forecast worker
#: integrate in two threads of one process), numpy's division semantics (no ZeroDivisionError
#: branch per division: a division by zero gives inf/nan, which the integrator rejects), and
#: strict IEEE arithmetic.  Fast-math (reassociation, fused multiply-add) was 13 % faster per
#: step, but let the compiler round a sum differently in a process that compiled a kernel
#: itself than in one that loaded the cached build; a chaotic orbit grows that last bit, so
#: the same point gave lambda_max -0.037 in one process and +0.589 in another.  Strict
#: arithmetic gives the same bits however and wherever a kernel was compiled.
JIT = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}
#: The same, inlined into the caller at numba-IR level (small hot helpers).
JIT_INLINE = {**JIT, "inline": "always"}

# Indices into the packed parameter vector.
P_IMBALANCE = 0        # m_e e0 [kg m]; 0 when the imbalance is off
P_DRAG = 1             # c_f [kg/m]; 0 when drag is off
P_DRAG_PRINTED = 2     # 1.0 for Eq. 2.6 as printed (-c_f |x| v), 0.0 for -c_f |v| v
P_STAB_DAMPING = 3     # c_d [N s/m]
P_WELL_STIFFNESS = 4   # k_b [N/m]; 0 when contact is off
P_CLEARANCE = 5        # s0 [m]
P_FRICTION = 6         # mu_b [-]; 0 when friction (or contact) is off
P_FRICTION_SLIP = 7    # 1.0: slip velocity, 0.0: whirl speed
P_FRICTION_SCALE = 8   # tanh scale [rad/s] (whirl) or [m/s] (slip)
P_STAB_RADIUS = 9      # R_stabilizer [m]
N_PARAMS = 10


def force_parameters(cfg: ModelConfig) -> np.ndarray:
    """Pack the force coefficients of ``cfg`` (switches applied) for the compiled kernels."""
    p = np.zeros(N_PARAMS)
    p[P_IMBALANCE] = cfg.imbalance_mass * cfg.eccentricity if cfg.imbalance else 0.0
    p[P_DRAG] = cfg.fluid_damping_coefficient if cfg.drag else 0.0
    p[P_DRAG_PRINTED] = 1.0 if cfg.drag_law == "printed" else 0.0
    p[P_STAB_DAMPING] = cfg.stabilizer_damping
    p[P_WELL_STIFFNESS] = cfg.wellbore_stiffness if cfg.contact else 0.0
    p[P_CLEARANCE] = cfg.clearance
    p[P_FRICTION] = cfg.friction_coefficient if (cfg.friction and cfg.contact) else 0.0
    slip = cfg.friction_velocity == "slip"
    p[P_FRICTION_SLIP] = 1.0 if slip else 0.0
    p[P_FRICTION_SCALE] = cfg.friction_slip_scale if slip else cfg.friction_whirl_scale
    p[P_STAB_RADIUS] = cfg.stabilizer_radius
    return p


@njit(**JIT_INLINE)
def norm2(x, y):
    """sqrt(x^2 + y^2): displacements and velocities here are far from overflow, so the plain
    square root replaces math.hypot, which is several times slower in the hot loop."""
    return math.sqrt(x * x + y * y)


@njit(**JIT_INLINE)
def imbalance_force(theta, omega, p):
    """m_e e0 Omega^2 (cos theta, sin theta) [N]."""
    amp = p[P_IMBALANCE] * omega * omega
    return amp * math.cos(theta), amp * math.sin(theta)


@njit(**JIT_INLINE)
def drag_force(ux, uy, vx, vy, p):
    """Quadratic mud drag at midspan [N]."""
    c = p[P_DRAG]
    if c == 0.0:
        return 0.0, 0.0
    scale = norm2(ux, uy) if p[P_DRAG_PRINTED] != 0.0 else norm2(vx, vy)
    return -c * scale * vx, -c * scale * vy


@njit(**JIT_INLINE)
def midspan_force(ux, uy, vx, vy, theta, omega, p):
    """Imbalance plus drag at the midspan node [N]."""
    ex, ey = imbalance_force(theta, omega, p)
    dx, dy = drag_force(ux, uy, vx, vy, p)
    return ex + dx, ey + dy


@njit(**JIT_INLINE)
def friction_argument(ux, uy, vx, vy, omega, p):
    """(q / q_s) whose tanh signs the friction: whirl speed or slip velocity over its scale."""
    r2 = ux * ux + uy * uy
    cross = ux * vy - uy * vx
    if p[P_FRICTION_SLIP] != 0.0:
        return (cross / math.sqrt(r2) + p[P_STAB_RADIUS] * omega) / p[P_FRICTION_SCALE]
    return cross / r2 / p[P_FRICTION_SCALE]


@njit(**JIT_INLINE)
def contact_force(ux, uy, vx, vy, omega, p):
    """Wellbore contact force [N] at one stabilizer in contact: radial spring plus friction.

    The spring is evaluated on its smooth extension (it may be marginally negative at a
    located crossing, where r is a rounding error below s0).
    """
    kb = p[P_WELL_STIFFNESS]
    if kb == 0.0:
        return 0.0, 0.0
    r = norm2(ux, uy)
    spring = kb * (1.0 - p[P_CLEARANCE] / r)          # F_normal / r
    fx, fy = -spring * ux, -spring * uy
    mu = p[P_FRICTION]
    if mu != 0.0:
        # F_t = -mu F_n sign(q) e_t with e_t = (-uy, ux) / r.
        a = mu * spring * math.tanh(friction_argument(ux, uy, vx, vy, omega, p))
        fx += a * uy
        fy -= a * ux
    return fx, fy


@njit(**JIT_INLINE)
def stabilizer_force(ux, uy, vx, vy, omega, in_contact, p):
    """Damper, and while ``in_contact`` the wellbore contact force, at one stabilizer [N].

    ``in_contact`` is the integrator's located contact state (see :func:`is_in_contact`).
    """
    c = p[P_STAB_DAMPING]
    fx, fy = -c * vx, -c * vy
    if in_contact:
        cx, cy = contact_force(ux, uy, vx, vy, omega, p)
        fx += cx
        fy += cy
    return fx, fy


@njit(**JIT)
def midspan_jacobian(ux, uy, vx, vy, p, du, dv):
    """dF/du and dF/dv (2x2, written into ``du``, ``dv``) of the midspan force."""
    du[:] = 0.0
    dv[:] = 0.0
    c = p[P_DRAG]
    if c == 0.0:
        return
    if p[P_DRAG_PRINTED] != 0.0:
        r = norm2(ux, uy)
        dv[0, 0] = dv[1, 1] = -c * r
        if r > 0.0:
            du[0, 0], du[0, 1] = -c * vx * ux / r, -c * vx * uy / r
            du[1, 0], du[1, 1] = -c * vy * ux / r, -c * vy * uy / r
        return
    speed = norm2(vx, vy)
    if speed > 0.0:
        dv[0, 0] = -c * (speed + vx * vx / speed)
        dv[0, 1] = -c * vx * vy / speed
        dv[1, 0] = dv[0, 1]
        dv[1, 1] = -c * (speed + vy * vy / speed)


@njit(**JIT)
def stabilizer_jacobian(ux, uy, vx, vy, omega, in_contact, p, du, dv):
    """dF/du and dF/dv (2x2) of the stabilizer force."""
    du[:] = 0.0
    dv[:] = 0.0
    c = p[P_STAB_DAMPING]
    dv[0, 0] = dv[1, 1] = -c
    kb = p[P_WELL_STIFFNESS]
    if not in_contact or kb == 0.0:
        return
    s0 = p[P_CLEARANCE]
    r2 = ux * ux + uy * uy
    r = math.sqrt(r2)
    spring = kb * (1.0 - s0 / r)
    k_rr = kb * s0 / (r2 * r)
    du[0, 0] -= spring + k_rr * ux * ux
    du[0, 1] -= k_rr * ux * uy
    du[1, 0] -= k_rr * uy * ux
    du[1, 1] -= spring + k_rr * uy * uy
    mu = p[P_FRICTION]
    if mu == 0.0:
        return
    q = friction_argument(ux, uy, vx, vy, omega, p)
    s = math.tanh(q)
    ds = (1.0 - s * s) / p[P_FRICTION_SCALE]          # d tanh(q)/d(velocity measure)
    cross = ux * vy - uy * vx
    # Gradient of the velocity measure (whirl speed or slip velocity) w.r.t. u and v.
    if p[P_FRICTION_SLIP] != 0.0:
        gux, guy = vy / r - cross * ux / (r2 * r), -vx / r - cross * uy / (r2 * r)
        gvx, gvy = -uy / r, ux / r
    else:
        gux, guy = vy / r2 - 2.0 * cross * ux / (r2 * r2), -vx / r2 - 2.0 * cross * uy / (r2 * r2)
        gvx, gvy = -uy / r2, ux / r2
    # F = a (uy, -ux), a = mu * spring * s.
    a = mu * spring * s
    dspring_x, dspring_y = kb * s0 * ux / (r2 * r), kb * s0 * uy / (r2 * r)
    da_x = mu * (dspring_x * s + spring * ds * gux)
    da_y = mu * (dspring_y * s + spring * ds * guy)
    da_vx, da_vy = mu * spring * ds * gvx, mu * spring * ds * gvy
    du[0, 0] += uy * da_x
    du[0, 1] += uy * da_y + a
    du[1, 0] += -ux * da_x - a
    du[1, 1] += -ux * da_y
    dv[0, 0] += uy * da_vx
    dv[0, 1] += uy * da_vy
    dv[1, 0] += -ux * da_vx
    dv[1, 1] += -ux * da_vy


@njit(**JIT_INLINE)
def contact_gap(ux, uy, p):
    """r - s0 [m]: positive while the stabilizer presses into the wellbore (scalars or arrays)."""
    return np.sqrt(ux * ux + uy * uy) - p[P_CLEARANCE]


@njit(**JIT_INLINE)
def is_in_contact(flag, ux, uy, p):
    """The contact state of a stabilizer: its located flag (1/0), or, for flag -1, r > s0
    with contact switched on (plain fixed-step integrators read contact off the state)."""
    if flag >= 0:
        return flag == 1
    return p[P_WELL_STIFFNESS] > 0.0 and contact_gap(ux, uy, p) > 0.0


def contact_energy(ux: float, uy: float, in_contact: bool, p: np.ndarray) -> float:
    """Potential energy in one stabilizer's contact spring [J]."""
    if not in_contact or p[P_WELL_STIFFNESS] == 0.0:
        return 0.0
    gap = contact_gap(ux, uy, p)
    return 0.5 * p[P_WELL_STIFFNESS] * gap * gap
