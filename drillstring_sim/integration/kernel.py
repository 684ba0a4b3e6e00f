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
  short graze inside a long step is not missed), the crossing is found by Illinois regula
  falsi on the dense output, and the step is re-taken to land on it.  Since the contact force
  is zero at the crossing the vector field is continuous there, so the tangent vectors need
  no saltation jump.
* Deterministic: no randomness, fixed operation order; the same inputs give the same bits.

The integrated vector is the modal state z = [y, y', theta] (2N+1) followed by the k tangent
vectors (2N each) stored flat, entry i of vector j at 2N+1 + i k + j.  Tangent vectors enter the
error norm relative to their own size, so their accuracy is controlled like the state's.

Data passed to the kernel (named tuples, so nothing is passed by position):

* :data:`dynamics.KernelSystem` -- the system arrays;
* :data:`StepControl` -- spindle speed and step-size settings;
* :data:`Trajectory` -- the integrated vector, contact flags, clock and statistics (updated in place);
* :data:`SamplePlan` and :data:`Samples` -- what to sample and the caller's buffers;
* :data:`Workspace` -- work arrays (allocated once by the caller; nothing allocates per step).

All functions are compiled with ``nogil=True``: two threads integrate two systems in parallel.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from drillstring_sim.dynamics import forces
from drillstring_sim.dynamics.forces import JIT, JIT_INLINE
from drillstring_sim.dynamics.modal_system import (N_POINTS, N_STABILIZERS, point_jacobians, rhs_row,
                                                   tangent_rhs_into)

# Sampling modes (SamplePlan.mode).
SAMPLE_NONE = 0
SAMPLE_STEPS = 1
SAMPLE_RATE = 2
SAMPLE_REVOLUTION = 3

# Kernel exit status.
STATUS_DONE = 0
STATUS_BUFFER_FULL = 1
STATUS_NON_FINITE = 2
STATUS_STEP_TOO_SMALL = 3

# Statistics vector (Trajectory.stats) indices: counts, and seconds in contact per stabilizer.
ST_STEPS, ST_REJECTED, ST_EVENTS, ST_RHS, ST_CONTACT_UPPER, ST_CONTACT_LOWER = range(6)
N_STATS = 6
# Clock vector (Trajectory.clock): time [s], next trial step [s] (0 = choose), the previous
# accepted step's error norm (step-size controller memory), and the sample grid: next sample
# time [s] = origin [s] + index * SamplePlan.dt (computed, not accumulated: exact sample times).
CLOCK_T, CLOCK_H, CLOCK_ERR_OLD, CLOCK_T_NEXT, CLOCK_ORIGIN, CLOCK_INDEX = range(6)
N_CLOCK = 6
#: Controller memory after a (re)start.
ERR_OLD_START = 1e-4

#: omega [rad/s], rtol [-], atol [modal units], h_max [s], h_contact [s] (first step after a
#: contact change), gap_tol [m] (hysteresis of the contact boundary).
StepControl = namedtuple("StepControl", "omega rtol atol h_max h_contact gap_tol")
#: y (2N+1 + 2N k,), flags (2,) int64, clock (N_CLOCK,), stats (N_STATS,).
Trajectory = namedtuple("Trajectory", "y flags clock stats")
#: mode (SAMPLE_*), dt [s] between rate/revolution samples.
SamplePlan = namedtuple("SamplePlan", "mode dt")
#: Caller-owned buffers: t (cap,), z (cap, 2N+1), flags (cap, 2) int64, count (1,) int64 filled.
Samples = namedtuple("Samples", "t z flags count")
#: stages (7, size), yt, ynew (size,), zd (2N+1,), du, dv (3, 2, 2), dense (5, 2).
Workspace = namedtuple("Workspace", "stages yt ynew zd du dv dense")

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

# Dormand-Prince 5(4) tableau: stage rows, the 5th-order weights, the error weights
# (5th minus 4th order, over all 7 stages) and the dense-output weights.
A2 = (1 / 5,)
A3 = (3 / 40, 9 / 40)
A4 = (44 / 45, -56 / 15, 32 / 9)
A5 = (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729)
A6 = (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656)
B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)
D = (-12715105075 / 11282082432, 0.0, 87487479700 / 32700410799, -10690763975 / 1880347072,
     701980252875 / 199316789632, -1453857185 / 822651844, 69997945 / 29380423)


def make_workspace(state_size: int, size: int) -> Workspace:
    """Work arrays for a modal state of ``state_size`` entries and an integrated vector of ``size``."""
    return Workspace(stages=np.zeros((7, size)), yt=np.zeros(size), ynew=np.zeros(size),
                     zd=np.zeros(state_size), du=np.zeros((N_POINTS, 2, 2)), dv=np.zeros((N_POINTS, 2, 2)),
                     dense=np.zeros((5, 2)))


# ---------------------------------------------------------------------------------------------
# One step
# ---------------------------------------------------------------------------------------------
# Reference counting (perf: 2/3 of the step time went to numba's atomic NRT_incref/decref).
# A compiled function increments and decrements each array argument on entry and exit unless
# it calls no other non-inlined compiled function (then the pairs are pruned away), and a
# numba-inlined helper adds a pair for each array it is passed inside a branch.  Hence: the
# force parameters reach the kernels as a tuple of floats (no count at all), rhs_row is a
# call-free leaf that the stages of a state-only step call directly, and _rhs (state and
# tangent vectors) is a real call: inlined, its arrays would be counted twice per stage.
@njit(**JIT)
def _rhs(y, ntan, omega, flags, omega2, damping, maps, p, out, row, du, dv):
    """out[row] = d/dt of the integrated vector y (state and ntan tangent vectors)."""
    rhs_row(y, omega, flags, omega2, damping, maps, p, out, row)
    if ntan > 0:
        point_jacobians(y, omega, flags, maps, p, du, dv)
        tangent_rhs_into(y, ntan, omega2, damping, maps, du, dv, out, row, 2 * omega2.size + 1)


@njit(**JIT_INLINE)
def _stage(y, stages, h, a, out):
    """out = y + h sum_s a[s] stages[s]."""
    for i in range(y.size):
        acc = 0.0
        for s in range(len(a)):
            acc += a[s] * stages[s, i]
        out[i] = y[i] + h * acc


@njit(**JIT_INLINE)
def _local_error(stages, h, i):
    """Local error estimate of component i of the last step."""
    acc = 0.0
    for s in range(7):
        acc += E[s] * stages[s, i]
    return h * acc


@njit(**JIT)
def _error_norm(y, ynew, stages, h, n, ntan, atol, rtol):
    """Scaled max-norm of the local error (<= 1: accept).

    Each component is scaled block-wise: relative to the largest modal displacement, the
    largest modal velocity and each tangent vector's largest entry, so the tiny high modes
    are held to the accuracy of the response, not to their own size.  The max norm (not RMS)
    keeps the tangent vectors on the finite-difference flow derivative through impacts.
    """
    y_scale = v_scale = 0.0
    for i in range(n):
        y_scale = max(y_scale, abs(y[i]), abs(ynew[i]))
        v_scale = max(v_scale, abs(y[n + i]), abs(ynew[n + i]))
    y_scale = atol + rtol * y_scale
    v_scale = atol + rtol * v_scale
    err = 0.0
    for i in range(n):
        err = max(err, abs(_local_error(stages, h, i)) / y_scale,
                  abs(_local_error(stages, h, n + i)) / v_scale)
    base = 2 * n + 1
    for j in range(ntan):
        e_scale = 0.0
        for i in range(2 * n):
            e_scale = max(e_scale, abs(y[base + i * ntan + j]), abs(ynew[base + i * ntan + j]))
        e_scale = rtol * e_scale + 1e-300
        for i in range(2 * n):
            err = max(err, abs(_local_error(stages, h, base + i * ntan + j)) / e_scale)
    return err


@njit(**JIT)
def _dopri_step(y, h, ntan, omega, flags, omega2, damping, maps, p, tol, stages, yt, ynew, du, dv):
    """One DP5 step of size h from y with stages[0] = f(y) given; returns the error norm.

    ``tol`` = (atol, rtol).  On return ynew holds the 5th-order solution and stages[6] =
    f(ynew) (FSAL).
    """
    if ntan == 0:
        _state_stages(y, h, omega, flags, omega2, damping, maps, p, stages, yt, ynew)
    else:
        _tangent_stages(y, h, ntan, omega, flags, omega2, damping, maps, p, stages, yt, ynew, du, dv)
    return _error_norm(y, ynew, stages, h, omega2.size, ntan, tol[0], tol[1])


# The stages twice: without tangent vectors each stage calls the call-free rhs_row directly (no
# reference counting per stage); with them, _rhs (which counts its arrays once per call).
@njit(**JIT)
def _state_stages(y, h, omega, flags, omega2, damping, maps, p, stages, yt, ynew):
    """stages[1..6] and ynew of a step of the modal state alone."""
    _stage(y, stages, h, A2, yt)
    rhs_row(yt, omega, flags, omega2, damping, maps, p, stages, 1)
    _stage(y, stages, h, A3, yt)
    rhs_row(yt, omega, flags, omega2, damping, maps, p, stages, 2)
    _stage(y, stages, h, A4, yt)
    rhs_row(yt, omega, flags, omega2, damping, maps, p, stages, 3)
    _stage(y, stages, h, A5, yt)
    rhs_row(yt, omega, flags, omega2, damping, maps, p, stages, 4)
    _stage(y, stages, h, A6, yt)
    rhs_row(yt, omega, flags, omega2, damping, maps, p, stages, 5)
    _stage(y, stages, h, B, ynew)
    rhs_row(ynew, omega, flags, omega2, damping, maps, p, stages, 6)


@njit(**JIT)
def _tangent_stages(y, h, ntan, omega, flags, omega2, damping, maps, p, stages, yt, ynew, du, dv):
    """stages[1..6] and ynew of a step of the state and ntan tangent vectors."""
    _stage(y, stages, h, A2, yt)
    _rhs(yt, ntan, omega, flags, omega2, damping, maps, p, stages, 1, du, dv)
    _stage(y, stages, h, A3, yt)
    _rhs(yt, ntan, omega, flags, omega2, damping, maps, p, stages, 2, du, dv)
    _stage(y, stages, h, A4, yt)
    _rhs(yt, ntan, omega, flags, omega2, damping, maps, p, stages, 3, du, dv)
    _stage(y, stages, h, A5, yt)
    _rhs(yt, ntan, omega, flags, omega2, damping, maps, p, stages, 4, du, dv)
    _stage(y, stages, h, A6, yt)
    _rhs(yt, ntan, omega, flags, omega2, damping, maps, p, stages, 5, du, dv)
    _stage(y, stages, h, B, ynew)
    _rhs(ynew, ntan, omega, flags, omega2, damping, maps, p, stages, 6, du, dv)


@njit(**JIT_INLINE)
def _all_finite(y):
    for i in range(y.size):
        if not math.isfinite(y[i]):
            return False
    return True


# ---------------------------------------------------------------------------------------------
# Dense output and contact events
# ---------------------------------------------------------------------------------------------
@njit(**JIT_INLINE)
def _dense_coefficients(y, ynew, stages, h, i):
    """The five coefficients of component i's 4th-order dense output over the last step."""
    r2 = ynew[i] - y[i]
    r3 = h * stages[0, i] - r2
    r4 = r2 - h * stages[6, i] - r3
    acc = 0.0
    for s in range(7):
        acc += D[s] * stages[s, i]
    return y[i], r2, r3, r4, h * acc


@njit(**JIT_INLINE)
def _dense_value(c0, c1, c2, c3, c4, theta):
    th1 = 1.0 - theta
    return c0 + theta * (c1 + th1 * (c2 + theta * (c3 + th1 * c4)))


@njit(**JIT)
def _dense(y, ynew, stages, h, theta, out):
    """The modal state at fraction theta of the last step into out (2N+1,)."""
    for i in range(out.size):
        c0, c1, c2, c3, c4 = _dense_coefficients(y, ynew, stages, h, i)
        out[i] = _dense_value(c0, c1, c2, c3, c4, theta)


@njit(**JIT)
def _project_dense(y, ynew, stages, h, maps, pt, c):
    """Dense-output coefficients of point pt's (ux, uy): c[k, a] = maps[pt, a] . r_k."""
    c[:, :] = 0.0
    for i in range(maps.shape[2]):
        r = _dense_coefficients(y, ynew, stages, h, i)
        for a in range(2):
            w = maps[pt, a, i]
            for m in range(5):
                c[m, a] += w * r[m]


@njit(**JIT_INLINE)
def _gap_at(c, theta, p):
    """r - s0 of a stabilizer at fraction theta of the step, from projected coefficients."""
    ux = _dense_value(c[0, 0], c[1, 0], c[2, 0], c[3, 0], c[4, 0], theta)
    uy = _dense_value(c[0, 1], c[1, 1], c[2, 1], c[3, 1], c[4, 1], theta)
    return forces.contact_gap(ux, uy, p)


@njit(**JIT)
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


@njit(**JIT)
def _first_crossing(y, ynew, stages, h, flags, maps, p, c, tol):
    """Earliest fraction of the step at which a stabilizer's contact state changes.

    Returns (theta, stabilizer) or (2.0, -1) when none changes.  A stabilizer whose gap at
    the step start already lies on the new side (a crossing landed on in the previous step)
    is reported at theta = 0.  Interior points of the dense output are checked too, so a
    graze that enters and leaves within one step is caught.  ``tol`` [m] is the hysteresis of
    the boundary: a state within tol of r = s0 keeps its flag, so a step that lands on a
    crossing (with its own local error) does not flip straight back.
    """
    best, which = 2.0, -1
    for s in range(N_STABILIZERS):
        if flags[s] < 0:
            continue
        _project_dense(y, ynew, stages, h, maps, s + 1, c)
        sign_in = 1.0 if flags[s] == 1 else -1.0      # inside the current state: sign_in * gap >= 0
        if sign_in * _gap_at(c, 0.0, p) < -tol:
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


# ---------------------------------------------------------------------------------------------
# Sampling
# ---------------------------------------------------------------------------------------------
@njit(**JIT_INLINE)
def _store(out_t, out_z, out_f, count, t, z, flags):
    """Append (t, z[:2N+1], flags) to the sample buffers."""
    k = count[0]
    out_t[k] = t
    for i in range(out_z.shape[1]):
        out_z[k, i] = z[i]
    for s in range(N_STABILIZERS):
        out_f[k, s] = flags[s]
    count[0] = k + 1


# ---------------------------------------------------------------------------------------------
# The integration loop
# ---------------------------------------------------------------------------------------------
@njit(**JIT)
def integrate_kernel(system, control, trajectory, t_end, plan, samples, work):
    """Advance the trajectory from its clock time to t_end [s] in place; returns a STATUS_*.

    Sampling (plan.mode): SAMPLE_STEPS stores every accepted step; SAMPLE_RATE stores the
    dense output at clock[ORIGIN] + k plan.dt from k = clock[INDEX] on; SAMPLE_REVOLUTION the same
    with plan.dt one revolution, the origin being when the spindle angle next passes the section
    phase (the caller computes it for the current, constant omega).  Returns STATUS_BUFFER_FULL when the
    samples buffer is full before t_end (call again with room to continue).
    """
    y, flags, clock, stats = trajectory
    omega2, damping, maps, p = system
    st, yt, ynew, zd, du, dv, dense = work
    out_t, out_z, out_f, count = samples
    omega, rtol, atol, h_max, h_contact, gap_tol = control
    tol = (atol, rtol)
    mode, sample_dt = plan
    n = omega2.size
    nz = 2 * n + 1
    ntan = (y.size - nz) // (2 * n)
    capacity = out_t.size
    t, t_next, index = clock[CLOCK_T], clock[CLOCK_T_NEXT], clock[CLOCK_INDEX]
    h = clock[CLOCK_H] if clock[CLOCK_H] > 0.0 else h_contact
    err_old = clock[CLOCK_ERR_OLD]
    status = STATUS_DONE
    _rhs(y, ntan, omega, flags, omega2, damping, maps, p, st, 0, du, dv)
    while t < t_end:
        if mode != SAMPLE_NONE and count[0] >= capacity:
            status = STATUS_BUFFER_FULL
            break
        tiny = MIN_STEP_RELATIVE * max(1.0, abs(t))
        if t_end - t <= tiny:
            # A remainder below the time resolution (e.g. a sample a rounding error before a
            # boundary): the state cannot change measurably; finish without a step.
            t = t_end
            break
        h = min(h, h_max, t_end - t)
        if h <= tiny:
            status = STATUS_STEP_TOO_SMALL
            break
        err = _dopri_step(y, h, ntan, omega, flags, omega2, damping, maps, p, tol, st, yt, ynew, du, dv)
        stats[ST_RHS] += 6
        if not (math.isfinite(err) and _all_finite(ynew)):
            # A non-finite trial: shrink and retry; if the state itself is bad, stop.
            # (The max-norm alone would miss a NaN: max(x, nan) keeps x.)
            if not _all_finite(y):
                status = STATUS_NON_FINITE
                break
            h *= FAC_MIN
            stats[ST_REJECTED] += 1
            continue
        if err > 1.0:
            h *= max(FAC_MIN, SAFETY * err ** -0.2)
            stats[ST_REJECTED] += 1
            continue
        # Accepted by the error test: look for a contact change inside the step.
        theta, which = _first_crossing(y, ynew, st, h, flags, maps, p, dense, gap_tol)
        event = which >= 0
        if event:
            h_event = theta * h
            if h_event <= tiny:
                # The step start already lies across the boundary (the previous step landed
                # on the crossing): switch the flag and redo the step with the new field.
                flags[which] = 1 - flags[which]
                stats[ST_EVENTS] += 1
                k = count[0]
                if mode == SAMPLE_STEPS and k > 0 and out_t[k - 1] == t:
                    # The sample at this time must carry the contact state the next step
                    # uses (a replay from it, e.g. a shadowing estimator, takes that step).
                    out_f[k - 1, which] = flags[which]
                _rhs(y, ntan, omega, flags, omega2, damping, maps, p, st, 0, du, dv)
                h = min(h, h_contact)
                continue
            # Re-take the step to the crossing; check the re-taken step itself too (its own
            # trajectory may reach another crossing first), so an accepted step never hides
            # a contact change.
            for _ in range(EVENT_REFINEMENTS):
                err = _dopri_step(y, h_event, ntan, omega, flags, omega2, damping, maps, p, tol, st, yt, ynew, du, dv)
                stats[ST_RHS] += 6
                h = h_event
                theta2, which2 = _first_crossing(y, ynew, st, h, flags, maps, p, dense, gap_tol)
                if which2 < 0 or theta2 * h <= tiny:
                    break
                which, h_event = which2, theta2 * h
        h_step = h
        t_new = t_end if h_step >= t_end - t else t + h_step    # land exactly on t_end
        if mode == SAMPLE_RATE or mode == SAMPLE_REVOLUTION:
            # Samples inside (t, t_new] come from the dense output of this step.
            while t_next <= t_new and count[0] < capacity:
                _dense(y, ynew, st, h_step, (t_next - t) / h_step, zd)
                _store(out_t, out_z, out_f, count, t_next, zd, flags)
                index += 1.0
                t_next = clock[CLOCK_ORIGIN] + index * sample_dt
        for s in range(N_STABILIZERS):
            if flags[s] == 1:
                stats[ST_CONTACT_UPPER + s] += h_step
        t = t_new
        for i in range(y.size):
            y[i] = ynew[i]
        stats[ST_STEPS] += 1
        if event:
            flags[which] = 1 - flags[which]
            stats[ST_EVENTS] += 1
            _rhs(y, ntan, omega, flags, omega2, damping, maps, p, st, 0, du, dv)
            err_old = ERR_OLD_START
            h = min(h_step, h_contact) if h_step > 0.0 else h_contact
        if mode == SAMPLE_STEPS:
            # After the flag switch: the sample carries the contact state the next step uses.
            _store(out_t, out_z, out_f, count, t, y, flags)
        if event:
            continue
        for i in range(y.size):
            st[0, i] = st[6, i]
        # PI step-size control (Lund stabilisation).
        err_c = max(err, 1e-10)
        fac = SAFETY * err_c ** (-0.2 + 0.75 * PI_BETA) * err_old ** PI_BETA
        h = h_step * min(FAC_MAX, max(FAC_MIN, fac))
        err_old = max(err, 1e-4)
    clock[CLOCK_T], clock[CLOCK_H], clock[CLOCK_ERR_OLD] = t, h, err_old
    clock[CLOCK_T_NEXT], clock[CLOCK_INDEX] = t_next, index
    return status
