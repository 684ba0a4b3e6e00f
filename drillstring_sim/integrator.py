"""Compiled time integration of the modal model: state, tangent vectors, contact events.

Method
------
Dormand-Prince 5(4) with FSAL, PI step-size control and its 4th-order dense output
(Hairer, Norsett & Wanner, *Solving ODEs I*, §II.4-II.6), compiled with numba.  Why this:

* Adaptive steps: between impacts the stiffest dynamics are the highest retained mode
  (11.4 Hz for the default 10 modes), during an impact the contact spring (k_b |Phi_s|^2,
  about 80 Hz); a fixed step must be sized for the contact all the time, an adaptive one
  only while in contact.  The maximum step is a fraction (``max_step_fraction``) of the
  period of the stiffest retained mode and at most 1/``steps_per_revolution`` of a
  revolution; the first step after a contact change is a fraction of the contact period.
* Event location for contact: the contact force has a kink at r = s0, which would cost any
  Runge-Kutta method its order on every impact.  The contact state of each stabilizer is a
  discrete flag; each step integrates the smooth field of the current flags, the dense
  output is checked for a sign change of r - s0 (at the step end and at interior points, so a
  short graze inside a long step is not missed), the crossing is found by Illinois-bisection
  on the dense output, and the step is re-taken to land on it.  Since the contact force is
  zero at the crossing the vector field is continuous there, so the tangent vectors need no
  saltation jump.
* Deterministic: no randomness, fixed operation order; the same inputs give the same bits.

Tangent vectors (the variational equations, for Lyapunov exponents) ride along in the same
steps; they enter the error norm relative to their own size, so their accuracy is
controlled like the state's.

Nothing in the step loop allocates: work arrays are allocated once per call by the caller
(:class:`Workspace`) and reused.

Python API
----------
* :func:`simulate` -- a span (seconds or revolutions) sampled every step, at a fixed rate,
  or once per revolution at a fixed spindle phase.
* :class:`Stepper` -- advances by any dt; the spindle speed may change between calls
  without a jump in the imbalance phase, because the spindle angle is part of the state.
* :func:`simulate_physical` -- the full physical-coordinate model with scipy's implicit
  solver, for validation of the modal reduction.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from . import forces
from .forces import FASTMATH
from .config import ModelConfig
from .dynamics import (N_STABILIZERS, ModalSystem, PhysicalSystem, modal_rhs, point_jacobians,
                       tangent_rhs)

TWO_PI = 2.0 * math.pi

# Sampling modes of the kernel.
SAMPLE_NONE = 0
SAMPLE_STEPS = 1
SAMPLE_RATE = 2
SAMPLE_REVOLUTION = 3

# Kernel exit status.
STATUS_DONE = 0
STATUS_BUFFER_FULL = 1
STATUS_NON_FINITE = 2
STATUS_STEP_TOO_SMALL = 3
STATUS_MAX_STEPS = 4

# Stats vector indices.
ST_STEPS, ST_REJECTED, ST_EVENTS, ST_RHS, ST_CONTACT_UPPER, ST_CONTACT_LOWER = range(6)
N_STATS = 6

# Step-size controller (Hairer's dopri5 defaults).
SAFETY = 0.9
FAC_MIN = 0.2
FAC_MAX = 10.0
PI_BETA = 0.04
# Interior dense-output points checked for a graze within a step.
GRAZE_CHECKS = 3
# Illinois iterations locating a contact crossing (to ~1e-14 of the step).
ROOT_ITERATIONS = 60
# Re-takes of a step that ends on a contact crossing (each re-checks the shorter step).
EVENT_REFINEMENTS = 4
# Smallest step relative to the time scale before giving up (1e-14 s at t ~ 1 s).
MIN_STEP_RELATIVE = 1e-13
# First step after a contact change: this fraction of the contact spring's period.
CONTACT_STEP_FRACTION = 0.02

# Dormand-Prince 5(4) tableau.
C2, C3, C4, C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40
D1, D3, D4 = -12715105075 / 11282082432, 87487479700 / 32700410799, -10690763975 / 1880347072
D5, D6, D7 = 701980252875 / 199316789632, -1453857185 / 822651844, 69997945 / 29380423


class IntegrationError(RuntimeError):
    """The integration could not continue (non-finite state, step underflow)."""


# ---------------------------------------------------------------------------------------------
# Compiled kernel
# ---------------------------------------------------------------------------------------------
@njit(cache=True, inline="always", fastmath=FASTMATH)
def _augmented_rhs(z, eta, omega, flags, omega2, damping, mid, stab, p, dz, deta, du, dv):
    modal_rhs(z, omega, flags, omega2, damping, mid, stab, p, dz)
    if eta.shape[1] > 0:
        point_jacobians(z, omega, flags, mid, stab, p, du, dv)
        tangent_rhs(eta, omega2, damping, mid, stab, du, dv, deta)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _combine(z, eta, h, kz, keta, a1, a2, a3, a4, a5, a6, zt, etat):
    """zt = z + h (a1 k1 + ... + a6 k6); the same for the tangent vectors."""
    for i in range(z.size):
        zt[i] = z[i] + h * (a1 * kz[0, i] + a2 * kz[1, i] + a3 * kz[2, i]
                            + a4 * kz[3, i] + a5 * kz[4, i] + a6 * kz[5, i])
    for i in range(eta.shape[0]):
        for j in range(eta.shape[1]):
            etat[i, j] = eta[i, j] + h * (a1 * keta[0, i, j] + a2 * keta[1, i, j] + a3 * keta[2, i, j]
                                          + a4 * keta[3, i, j] + a5 * keta[4, i, j] + a6 * keta[5, i, j])


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _all_finite(z, eta):
    """True when every entry of the state and of the tangent vectors is finite."""
    for i in range(z.size):
        if not math.isfinite(z[i]):
            return False
    for i in range(eta.shape[0]):
        for j in range(eta.shape[1]):
            if not math.isfinite(eta[i, j]):
                return False
    return True


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _error_term(k, i, h):
    return h * (E1 * k[0, i] + E3 * k[2, i] + E4 * k[3, i] + E5 * k[4, i] + E6 * k[5, i] + E7 * k[6, i])


@njit(cache=True, fastmath=FASTMATH)
def _dopri_step(z, eta, h, omega, flags, omega2, damping, mid, stab, p, kz, keta, zt, etat,
                znew, etanew, du, dv, atol, rtol):
    """One DP5 step from (z, eta) with k1 = kz[0] given. Returns the scaled error norm.

    On return kz[6]/keta[6] hold f(znew) (FSAL) and znew/etanew the 5th-order solution.
    The error is the largest component's local error (a max norm: an RMS norm took 16 % fewer
    steps but let the tangent vectors drift from the finite-difference flow derivative by
    3e-6 through impacts even at rtol 1e-10, against 1e-8 here), each component scaled
    norm-wise: relative to the largest modal displacement, the largest modal velocity and each
    tangent vector's largest entry, so the tiny high modes are held to the accuracy of the
    response, not to their own size.
    """
    n = omega2.size
    _combine(z, eta, h, kz, keta, A21, 0.0, 0.0, 0.0, 0.0, 0.0, zt, etat)
    _augmented_rhs(zt, etat, omega, flags, omega2, damping, mid, stab, p, kz[1], keta[1], du, dv)
    _combine(z, eta, h, kz, keta, A31, A32, 0.0, 0.0, 0.0, 0.0, zt, etat)
    _augmented_rhs(zt, etat, omega, flags, omega2, damping, mid, stab, p, kz[2], keta[2], du, dv)
    _combine(z, eta, h, kz, keta, A41, A42, A43, 0.0, 0.0, 0.0, zt, etat)
    _augmented_rhs(zt, etat, omega, flags, omega2, damping, mid, stab, p, kz[3], keta[3], du, dv)
    _combine(z, eta, h, kz, keta, A51, A52, A53, A54, 0.0, 0.0, zt, etat)
    _augmented_rhs(zt, etat, omega, flags, omega2, damping, mid, stab, p, kz[4], keta[4], du, dv)
    _combine(z, eta, h, kz, keta, A61, A62, A63, A64, A65, 0.0, zt, etat)
    _augmented_rhs(zt, etat, omega, flags, omega2, damping, mid, stab, p, kz[5], keta[5], du, dv)
    _combine(z, eta, h, kz, keta, B1, 0.0, B3, B4, B5, B6, znew, etanew)
    _augmented_rhs(znew, etanew, omega, flags, omega2, damping, mid, stab, p, kz[6], keta[6], du, dv)
    y_scale = v_scale = 0.0
    for i in range(n):
        y_scale = max(y_scale, abs(z[i]), abs(znew[i]))
        v_scale = max(v_scale, abs(z[n + i]), abs(znew[n + i]))
    y_scale = atol + rtol * y_scale
    v_scale = atol + rtol * v_scale
    sq = 0.0
    for i in range(n):
        ey = _error_term(kz, i, h) / y_scale
        ev = _error_term(kz, n + i, h) / v_scale
        sq = max(sq, ey * ey, ev * ev)
    err = math.sqrt(sq)
    # Each tangent vector is held to the tolerance relative to its own size.
    for j in range(eta.shape[1]):
        e_scale = 0.0
        for i in range(eta.shape[0]):
            e_scale = max(e_scale, abs(eta[i, j]), abs(etanew[i, j]))
        e_scale = rtol * e_scale + 1e-300
        sq = 0.0
        for i in range(eta.shape[0]):
            e = h * (E1 * keta[0, i, j] + E3 * keta[2, i, j] + E4 * keta[3, i, j] + E5 * keta[4, i, j]
                     + E6 * keta[5, i, j] + E7 * keta[6, i, j])
            sq = max(sq, (e / e_scale) ** 2)
        err = max(err, math.sqrt(sq))
    return err


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _copy_step(z_src, eta_src, z_dst, eta_dst):
    """z_dst, eta_dst = z_src, eta_src by explicit loops (cheaper than slice assignment)."""
    for i in range(z_src.size):
        z_dst[i] = z_src[i]
    for i in range(eta_src.shape[0]):
        for j in range(eta_src.shape[1]):
            eta_dst[i, j] = eta_src[i, j]


@njit(cache=True, fastmath=FASTMATH)
def _dense(z, znew, h, kz, theta, out):
    """4th-order dense output of the state at fraction theta of the last step."""
    th1 = 1.0 - theta
    for i in range(z.size):
        r2 = znew[i] - z[i]
        r3 = h * kz[0, i] - r2
        r4 = r2 - h * kz[6, i] - r3
        r5 = h * (D1 * kz[0, i] + D3 * kz[2, i] + D4 * kz[3, i] + D5 * kz[4, i] + D6 * kz[5, i] + D7 * kz[6, i])
        out[i] = z[i] + theta * (r2 + th1 * (r3 + theta * (r4 + th1 * r5)))


@njit(cache=True, fastmath=FASTMATH)
def _project_dense(z, znew, h, kz, phi, c):
    """Dense-output coefficients of one stabilizer's (ux, uy): c[k, 0:2] = Phi_s r_k."""
    n = phi.shape[1]
    c[:, :] = 0.0
    for i in range(n):
        r2 = znew[i] - z[i]
        r3 = h * kz[0, i] - r2
        r4 = r2 - h * kz[6, i] - r3
        r5 = h * (D1 * kz[0, i] + D3 * kz[2, i] + D4 * kz[3, i] + D5 * kz[4, i] + D6 * kz[5, i] + D7 * kz[6, i])
        for a in range(2):
            w = phi[a, i]
            c[0, a] += w * z[i]
            c[1, a] += w * r2
            c[2, a] += w * r3
            c[3, a] += w * r4
            c[4, a] += w * r5


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _gap_at(c, theta, p):
    """r - s0 of a stabilizer at fraction theta of the step, from projected coefficients."""
    th1 = 1.0 - theta
    ux = c[0, 0] + theta * (c[1, 0] + th1 * (c[2, 0] + theta * (c[3, 0] + th1 * c[4, 0])))
    uy = c[0, 1] + theta * (c[1, 1] + th1 * (c[2, 1] + theta * (c[3, 1] + th1 * c[4, 1])))
    return forces.contact_gap(ux, uy, p)


@njit(cache=True, fastmath=FASTMATH)
def _first_crossing(z, znew, h, kz, flags, stab, p, c, tol):
    """Earliest fraction of the step at which a stabilizer's contact state changes.

    Returns (theta, stabilizer) or (2.0, -1) when none changes.  A stabilizer whose gap at
    the step start already lies on the new side (a crossing landed on in the previous step)
    is reported at theta = 0.  Interior points of the dense output are checked too, so a
    graze that enters and leaves within one step is caught.  ``tol`` [m] is the hysteresis of
    the boundary: a state within tol of r = s0 keeps its flag, so a step that lands on a
    crossing (with its own local error) does not flip straight back.
    """
    best, which = 2.0, -1
    for s in range(stab.shape[0]):
        if flags[s] < 0:
            continue
        _project_dense(z, znew, h, kz, stab[s], c)
        sign_in = 1.0 if flags[s] == 1 else -1.0      # inside the current state: sign_in * gap >= 0
        g0 = sign_in * _gap_at(c, 0.0, p)
        if g0 < -tol:
            return 0.0, s
        lo, hi = 0.0, -1.0
        for m in range(1, GRAZE_CHECKS + 2):
            th = m / (GRAZE_CHECKS + 1.0)
            if sign_in * _gap_at(c, th, p) < -tol:
                hi = th
                break
            lo = th
        if hi < 0.0 or lo >= best:
            continue
        theta = lo if sign_in * _gap_at(c, lo, p) <= 0.0 else _locate(c, p, sign_in, lo, hi)
        if theta < best:
            best, which = theta, s
    return best, which


@njit(cache=True, fastmath=FASTMATH)
def _locate(c, p, sign_in, lo, hi):
    """Illinois regula falsi for sign_in * gap(theta) = 0 in [lo, hi]; returns the far end."""
    glo = sign_in * _gap_at(c, lo, p)
    ghi = sign_in * _gap_at(c, hi, p)
    side = 0
    for _ in range(ROOT_ITERATIONS):
        if hi - lo <= 1e-15:
            break
        mid = (lo * ghi - hi * glo) / (ghi - glo) if ghi != glo else 0.5 * (lo + hi)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        g = sign_in * _gap_at(c, mid, p)
        if g >= 0.0:
            lo, glo = mid, g
            if side == -1:
                ghi *= 0.5
            side = -1
        else:
            hi, ghi = mid, g
            if side == 1:
                glo *= 0.5
            side = 1
    return hi


@njit(cache=True, fastmath=FASTMATH)
def integrate_kernel(z, eta, t, t_end, h, flags, omega, omega2, damping, mid, stab, p,
                     rtol, atol, h_max, h_contact, gap_tol, max_steps,
                     sample_mode, sample_dt, t_next,
                     out_t, out_z, out_f, n_out, stats,
                     kz, keta, zt, etat, znew, etanew, zd, du, dv, cproj):
    """Advance (z, eta) from t to t_end in place.  Returns (t, h, t_next, n_out, status).

    Sampling: SAMPLE_STEPS stores every accepted step; SAMPLE_RATE stores the dense output at
    t_next, t_next + sample_dt, ...; SAMPLE_REVOLUTION stores it each time the spindle angle
    passes the section phase (mod 2 pi), t_next being the next such time (the caller
    computes it; the angle advances at the constant Omega).  Stops early with
    STATUS_BUFFER_FULL when out_t is full (call again to continue).
    """
    capacity = out_t.size
    _augmented_rhs(z, eta, omega, flags, omega2, damping, mid, stab, p, kz[0], keta[0], du, dv)
    err_old = 1e-4
    steps = 0
    while t < t_end:
        if steps >= max_steps:
            return t, h, t_next, n_out, STATUS_MAX_STEPS
        if sample_mode != SAMPLE_NONE and n_out >= capacity:
            return t, h, t_next, n_out, STATUS_BUFFER_FULL
        tiny = MIN_STEP_RELATIVE * max(1.0, abs(t))
        if t_end - t <= tiny:
            # A remainder below the time resolution (e.g. a sample a rounding error before a
            # boundary): the state cannot change measurably; finish without a step.
            t = t_end
            break
        h = min(h, h_max, t_end - t)
        if h <= tiny:
            return t, h, t_next, n_out, STATUS_STEP_TOO_SMALL
        err = _dopri_step(z, eta, h, omega, flags, omega2, damping, mid, stab, p, kz, keta, zt, etat,
                          znew, etanew, du, dv, atol, rtol)
        stats[ST_RHS] += 6
        if not (math.isfinite(err) and _all_finite(znew, etanew)):
            # A non-finite trial: shrink and retry; if the state itself is bad, stop.
            # (The max-norm alone would miss a NaN: max(x, nan) keeps x.)
            for i in range(z.size):
                if not math.isfinite(z[i]):
                    return t, h, t_next, n_out, STATUS_NON_FINITE
            h *= FAC_MIN
            stats[ST_REJECTED] += 1
            continue
        if err > 1.0:
            h *= max(FAC_MIN, SAFETY * err ** -0.2)
            stats[ST_REJECTED] += 1
            continue
        # Accepted by the error test: look for a contact change inside the step.
        theta, which = _first_crossing(z, znew, h, kz, flags, stab, p, cproj, gap_tol)
        event = which >= 0
        if event:
            h_event = theta * h
            if h_event <= MIN_STEP_RELATIVE * max(1.0, abs(t)):
                # The step start already lies across the boundary (the previous step landed
                # on the crossing): switch the flag and redo the step with the new field.
                flags[which] = 1 - flags[which]
                stats[ST_EVENTS] += 1
                if sample_mode == SAMPLE_STEPS and n_out > 0 and out_t[n_out - 1] == t:
                    # The sample at this time must carry the contact state the next step
                    # uses (a replay from it, e.g. a shadowing estimator, takes that step).
                    out_f[n_out - 1, which] = flags[which]
                _augmented_rhs(z, eta, omega, flags, omega2, damping, mid, stab, p, kz[0], keta[0], du, dv)
                h = min(h, h_contact)
                continue
            # Re-take the step to the crossing; check the re-taken step itself too (its own
            # trajectory may reach another crossing first), so an accepted step never hides
            # a contact change.
            for _ in range(EVENT_REFINEMENTS):
                err = _dopri_step(z, eta, h_event, omega, flags, omega2, damping, mid, stab, p, kz, keta,
                                  zt, etat, znew, etanew, du, dv, atol, rtol)
                stats[ST_RHS] += 6
                h = h_event
                theta2, which2 = _first_crossing(z, znew, h, kz, flags, stab, p, cproj, gap_tol)
                if which2 < 0 or theta2 * h <= MIN_STEP_RELATIVE * max(1.0, abs(t)):
                    break
                which, h_event = which2, theta2 * h
        h_step = h
        t_new = t_end if h_step >= t_end - t else t + h_step    # land exactly on t_end
        # Samples inside (t, t_new] come from the dense output of this step.
        if sample_mode == SAMPLE_RATE or sample_mode == SAMPLE_REVOLUTION:
            while t_next <= t_new and n_out < capacity:
                _dense(z, znew, h_step, kz, (t_next - t) / h_step, zd)
                out_t[n_out] = t_next
                out_z[n_out, :] = zd
                out_f[n_out, :] = flags
                n_out += 1
                t_next += sample_dt
        for s in range(flags.size):
            if flags[s] == 1:
                stats[ST_CONTACT_UPPER + s] += h_step
        t = t_new
        _copy_step(znew, etanew, z, eta)
        steps += 1
        stats[ST_STEPS] += 1
        if event:
            flags[which] = 1 - flags[which]
            stats[ST_EVENTS] += 1
            _augmented_rhs(z, eta, omega, flags, omega2, damping, mid, stab, p, kz[0], keta[0], du, dv)
            err_old = 1e-4
            h = min(h_step, h_contact) if h_step > 0.0 else h_contact
        if sample_mode == SAMPLE_STEPS:
            # After the flag switch: the sample carries the contact state the next step uses.
            out_t[n_out] = t
            out_z[n_out, :] = z
            out_f[n_out, :] = flags
            n_out += 1
        if event:
            continue
        _copy_step(kz[6], keta[6], kz[0], keta[0])
        # PI step-size control (Lund stabilisation).
        err_c = max(err, 1e-10)
        fac = SAFETY * err_c ** (-0.2 + 0.75 * PI_BETA) * err_old ** PI_BETA
        h = h_step * min(FAC_MAX, max(FAC_MIN, fac))
        err_old = max(err, 1e-4)
    return t, h, t_next, n_out, STATUS_DONE


# ---------------------------------------------------------------------------------------------
# Plain fixed-step RK4 (reference / baseline: contact read off the state in every stage)
# ---------------------------------------------------------------------------------------------
@njit(cache=True, fastmath=FASTMATH)
def rk4_kernel(z, t, n_steps, h, omega, omega2, damping, mid, stab, p, k1, k2, k3, k4, zt):
    """n_steps classical RK4 steps of the modal state (no events, contact kinks inside steps)."""
    flags = np.full(stab.shape[0], -1, dtype=np.int64)
    for _ in range(n_steps):
        modal_rhs(z, omega, flags, omega2, damping, mid, stab, p, k1)
        for i in range(z.size):
            zt[i] = z[i] + 0.5 * h * k1[i]
        modal_rhs(zt, omega, flags, omega2, damping, mid, stab, p, k2)
        for i in range(z.size):
            zt[i] = z[i] + 0.5 * h * k2[i]
        modal_rhs(zt, omega, flags, omega2, damping, mid, stab, p, k3)
        for i in range(z.size):
            zt[i] = z[i] + h * k3[i]
        modal_rhs(zt, omega, flags, omega2, damping, mid, stab, p, k4)
        for i in range(z.size):
            z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        t += h
    return t


# ---------------------------------------------------------------------------------------------
# Python API
# ---------------------------------------------------------------------------------------------
def rpm_to_rad_s(rpm: float) -> float:
    """Spindle speed [rad/s] from revolutions per minute."""
    return rpm * TWO_PI / 60.0


def check_rpm(rpm: float) -> float:
    rpm = float(rpm)
    if not math.isfinite(rpm) or rpm <= 0.0:
        raise ValueError(f"rpm: must be a finite positive number, got {rpm!r}")
    return rpm


class Workspace:
    """Work arrays of the kernel for a system and a number of tangent vectors (no allocation
    in the step loop)."""

    def __init__(self, system: ModalSystem, k: int = 0):
        n, m = system.state_size, system.tangent_size
        self.kz = np.zeros((7, n))
        self.keta = np.zeros((7, m, k))
        self.zt, self.znew, self.zd = np.zeros(n), np.zeros(n), np.zeros(n)
        self.etat, self.etanew = np.zeros((m, k)), np.zeros((m, k))
        self.du, self.dv = np.zeros((3, 2, 2)), np.zeros((3, 2, 2))
        self.cproj = np.zeros((5, 2))
        # Empty stand-ins for "no tangent vectors" / "no samples", so a real-time caller
        # (Stepper.advance every few ms) allocates nothing per call.
        self.no_tangent = np.zeros((m, 0))
        self.no_samples_t, self.no_samples_z = np.zeros(0), np.zeros((0, n))
        self.no_samples_f = np.zeros((0, N_STABILIZERS), dtype=np.int64)
        self.k = k


def step_limits(system: ModalSystem, omega: float) -> tuple[float, float]:
    """(h_max, h_contact) [s] from the stiffest retained mode, the revolution and the contact."""
    cfg = system.cfg
    omega_max = system.max_modal_frequency
    h_max = TWO_PI / omega / cfg.steps_per_revolution
    if omega_max > 0.0:
        h_max = min(h_max, cfg.max_step_fraction * TWO_PI / omega_max)
    omega_contact = system.contact_stiffness_frequency
    h_contact = CONTACT_STEP_FRACTION * TWO_PI / omega_contact if omega_contact > 0 else h_max
    return h_max, min(h_contact, h_max)


@dataclass
class IntegratorState:
    """Everything that carries over between integration calls."""

    t: float                        # s
    z: np.ndarray                   # modal state [y, y', theta]
    flags: np.ndarray               # contact flags per stabilizer (1 in contact)
    h: float = 0.0                  # next trial step [s]; 0 = choose
    stats: np.ndarray = field(default_factory=lambda: np.zeros(N_STATS))

    def copy(self) -> "IntegratorState":
        return IntegratorState(self.t, self.z.copy(), self.flags.copy(), self.h, self.stats.copy())


def initial_flags(system: ModalSystem, z: np.ndarray) -> np.ndarray:
    """Contact flags consistent with the displacement in z."""
    n = system.n_modes
    gaps = [np.hypot(*(system.stabilizer_maps[s] @ z[:n])) - system.cfg.clearance
            for s in range(N_STABILIZERS)]
    contact_on = system.params[forces.P_WELL_STIFFNESS] > 0.0
    return np.array([1 if (contact_on and g > 0.0) else 0 for g in gaps], dtype=np.int64)


def new_state(system: ModalSystem, z0: np.ndarray | None = None, t0: float = 0.0) -> IntegratorState:
    z = system.initial_state() if z0 is None else np.array(z0, dtype=float)
    if z.shape != (system.state_size,):
        raise ValueError(f"state: expected {system.state_size} values, got shape {z.shape}")
    if not np.all(np.isfinite(z)):
        raise ValueError("state: contains non-finite values")
    return IntegratorState(float(t0), z, initial_flags(system, z))


def advance(system: ModalSystem, state: IntegratorState, omega: float, t_end: float,
            eta: np.ndarray | None = None, work: Workspace | None = None,
            sample_mode: int = SAMPLE_NONE, sample_dt: float = 0.0, t_next: float = 0.0,
            out_t: np.ndarray | None = None, out_z: np.ndarray | None = None,
            out_f: np.ndarray | None = None, max_steps: int = 2 ** 62,
            n_out: int = 0) -> tuple[int, float, int]:
    """Run the kernel from state.t to t_end (in place). Returns (n_out, t_next, status).

    ``n_out``: samples already in the output buffers; new ones are written after them (with
    SAMPLE_STEPS, a sample at state.t there gets its flags corrected if they switch before the
    first step).
    """
    k = 0 if eta is None else eta.shape[1]
    work = work if (work is not None and work.k == k) else Workspace(system, k)
    eta = work.no_tangent if eta is None else eta
    if out_t is None:
        out_t, out_z = work.no_samples_t, work.no_samples_z
    if out_f is None:
        out_f = work.no_samples_f if len(out_t) == 0 else np.zeros((len(out_t), N_STABILIZERS), dtype=np.int64)
    h_max, h_contact = step_limits(system, omega)
    h = state.h if state.h > 0.0 else h_contact
    cfg = system.cfg
    t, h, t_next, n_out, status = integrate_kernel(
        state.z, eta, state.t, float(t_end), h, state.flags, omega, system.omega2, system.damping,
        system.midspan_map, system.stabilizer_maps, system.params, cfg.rtol, cfg.atol, h_max, h_contact,
        cfg.rtol * cfg.clearance,
        max_steps, sample_mode, sample_dt, t_next, out_t, out_z, out_f, n_out, state.stats,
        work.kz, work.keta, work.zt, work.etat, work.znew, work.etanew, work.zd, work.du, work.dv, work.cproj)
    state.t, state.h = t, h
    if status == STATUS_NON_FINITE or not np.all(np.isfinite(state.z)):
        raise IntegrationError(f"integration diverged at t = {t:.6g} s: the state is no longer finite")
    if status == STATUS_STEP_TOO_SMALL:
        raise IntegrationError(f"step size underflow at t = {t:.6g} s (h = {h:.3g} s)")
    return n_out, t_next, status


@dataclass
class SimulationResult:
    """Samples of a run: times [s], modal states (2N+1 each) and the physical point motion."""

    t: np.ndarray
    states: np.ndarray
    points: dict[str, np.ndarray]
    final: IntegratorState
    rpm: float
    wall_time_s: float
    stats: dict[str, float]
    contact_flags: np.ndarray       # (n, 2) contact state of each stabilizer at each sample

    @property
    def sim_time_s(self) -> float:
        return float(self.stats["sim_time_s"])

    def amplitude(self, name: str = "midspan_displacement", last_fraction: float = 1.0) -> float:
        """Largest radial displacement [m] over the last fraction of the samples."""
        xy = self.points[name]
        start = int(len(xy) * (1.0 - last_fraction))
        return float(np.max(np.hypot(xy[start:, 0], xy[start:, 1]))) if len(xy) else float("nan")


def simulate(system: ModalSystem, rpm: float, duration_s: float | None = None,
             revolutions: float | None = None, state: IntegratorState | None = None,
             sampling: str = "rate", sample_rate_hz: float = 100.0, phase_rad: float = 0.0,
             max_samples: int = 50_000_000) -> SimulationResult:
    """Integrate the modal model at constant ``rpm`` for a span and return the samples.

    sampling: ``"steps"`` (every accepted step), ``"rate"`` (``sample_rate_hz``, dense output),
    ``"revolution"`` (once per revolution, when the spindle angle passes ``phase_rad`` mod 2pi)
    or ``"none"`` (final state only).  The span is ``duration_s`` or ``revolutions``.
    """
    rpm = check_rpm(rpm)
    omega = rpm_to_rad_s(rpm)
    if (duration_s is None) == (revolutions is None):
        raise ValueError("simulate: give exactly one of duration_s and revolutions")
    span = float(duration_s) if duration_s is not None else float(revolutions) * TWO_PI / omega
    if not (math.isfinite(span) and span >= 0.0):
        raise ValueError(f"duration_s: must be finite and >= 0, got {span!r}")
    state = new_state(system) if state is None else state
    t0, t_end = state.t, state.t + span
    mode, dt, t_next, capacity = _sampling_plan(sampling, state, omega, span, sample_rate_hz, phase_rad)
    capacity = min(capacity, max_samples)
    wall0 = time.perf_counter()
    stats0 = state.stats.copy()
    times, states, contact = [], [], []
    work = Workspace(system)
    while True:
        out_t, out_z = np.zeros(capacity), np.zeros((capacity, system.state_size))
        out_f = np.zeros((capacity, N_STABILIZERS), dtype=np.int64)
        n, t_next, status = advance(system, state, omega, t_end, work=work, sample_mode=mode,
                                    sample_dt=dt, t_next=t_next, out_t=out_t, out_z=out_z, out_f=out_f)
        times.append(out_t[:n])
        states.append(out_z[:n])
        contact.append(out_f[:n])
        if status != STATUS_BUFFER_FULL or sum(len(a) for a in times) >= max_samples:
            break
    t = np.concatenate(times) if times else np.zeros(0)
    zs = np.concatenate(states) if states else np.zeros((0, system.state_size))
    wall = time.perf_counter() - wall0
    delta = state.stats - stats0
    sim_time = state.t - t0
    stats = {"sim_time_s": sim_time, "steps": delta[ST_STEPS], "rejected_steps": delta[ST_REJECTED],
             "contact_events": delta[ST_EVENTS], "rhs_evaluations": delta[ST_RHS],
             "contact_fraction_upper": delta[ST_CONTACT_UPPER] / sim_time if sim_time > 0 else 0.0,
             "contact_fraction_lower": delta[ST_CONTACT_LOWER] / sim_time if sim_time > 0 else 0.0}
    flags = np.concatenate(contact) if contact else np.zeros((0, N_STABILIZERS), dtype=np.int64)
    return SimulationResult(t, zs, system.points(zs), state, rpm, wall, stats, flags)


def _sampling_plan(sampling: str, state: IntegratorState, omega: float, span: float,
                   rate_hz: float, phase_rad: float) -> tuple[int, float, float, int]:
    """(kernel mode, sample interval [s], first sample time [s], buffer capacity)."""
    if sampling == "none":
        return SAMPLE_NONE, 0.0, 0.0, 0
    if sampling == "steps":
        return SAMPLE_STEPS, 0.0, 0.0, 1 << 16
    if sampling == "rate":
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"sample_rate_hz: must be > 0, got {rate_hz!r}")
        dt = 1.0 / rate_hz
        return SAMPLE_RATE, dt, state.t, int(span / dt) + 2
    if sampling == "revolution":
        theta = state.z[-1]
        ahead = (phase_rad - theta) % TWO_PI
        dt = TWO_PI / omega
        return SAMPLE_REVOLUTION, dt, state.t + ahead / omega, int(span / dt) + 2
    raise ValueError(f"sampling: must be one of none, steps, rate, revolution, got {sampling!r}")


class Stepper:
    """Advance the modal model by arbitrary dt, with the spindle speed changeable between calls.

    The spindle angle is integrated as part of the state, so a new rpm takes effect without a
    jump in the imbalance phase.  Used by the real-time simulator node.
    """

    def __init__(self, system: ModalSystem, rpm: float, state: IntegratorState | None = None):
        self.system = system
        self.rpm = check_rpm(rpm)
        self.state = new_state(system) if state is None else state
        self._work = Workspace(system)

    @property
    def t(self) -> float:
        return self.state.t

    @property
    def omega(self) -> float:
        return rpm_to_rad_s(self.rpm)

    def set_rpm(self, rpm: float) -> None:
        self.rpm = check_rpm(rpm)

    def advance(self, dt: float) -> np.ndarray:
        """Advance by dt [s]; returns the new modal state (a copy)."""
        dt = float(dt)
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt: must be finite and >= 0, got {dt!r}")
        advance(self.system, self.state, self.omega, self.state.t + dt, work=self._work)
        return self.state.z.copy()

    def points(self) -> dict[str, np.ndarray]:
        return self.system.points(self.state.z)


def simulate_physical(cfg: ModelConfig, rpm: float, duration_s: float, sample_rate_hz: float = 100.0,
                      rtol: float = 1e-6, atol: float = 1e-9, method: str = "BDF"):
    """The full physical-coordinate model (all free DOFs) with one of scipy's implicit solvers.

    Returns (t, states, points).  The contact state is read off the displacement in every
    evaluation (the solver's step control handles the kink).  The solver gets the full
    analytic Jacobian (linear part plus the point-force Jacobians), so its Newton iterations
    converge through impacts.  BDF is the default: it factors real matrices only, whereas
    Radau's complex LU is far slower with a multi-threaded BLAS; ``method="Radau"`` is kept.
    """
    import scipy.integrate

    rpm = check_rpm(rpm)
    omega = rpm_to_rad_s(rpm)
    phys = PhysicalSystem(cfg)
    y0 = np.zeros(2 * phys.n + 1)
    t_eval = np.arange(0.0, duration_s, 1.0 / sample_rate_hz)
    sol = scipy.integrate.solve_ivp(lambda t, y: phys.rhs(t, y, omega), (0.0, duration_s), y0,
                                    method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                                    jac=lambda t, y: phys.jacobian(t, y, omega))
    if not sol.success:
        raise IntegrationError(f"physical model integration failed: {sol.message}")
    states = sol.y.T
    return sol.t, states, phys.points(states)
