"""Compiled integration of the coupled lateral-torsional model (issue 20), with tangent vectors
through the contact and stick/slip switches.

The field is :func:`drillstring_sim.dynamics.coupled_system.coupled_rhs_row`.  Method, as the
thesis kernel (:mod:`.kernel`, whose tableau, dense output and contact location this module
imports unchanged): Dormand-Prince 5(4) with FSAL, PI step-size control and its dense output;
the error norm adds the torsional block (scaled by its largest entry, as the lateral blocks are).
Two kinds of event, located on the dense output of each accepted step (end and interior points,
then Illinois regula falsi), the step re-taken to land on the earliest:

* a stabilizer's contact change (:func:`kernel._first_crossing`, unchanged): the field is
  continuous there, so the tangent vectors do not jump;
* a bit stick<->slip switch (the switching function of
  :func:`~drillstring_sim.dynamics.coupled_system.switching_value`): entering stick the state is
  projected onto phi_dot_bit = 0, and the tangent vectors jump by the saltation matrix
  ``S = I + (f+ - f-) n^T / (n . f-)`` (Mueller 1995; Leine & Nijmeijer 2004), as in
  :mod:`.torsional_kernel`.

Tangent dynamics: ``eta' = J eta`` with ``J eta`` the central difference of the compiled field
along ``eta``, ``(f(z + d eta) - f(z - d eta)) / 2d`` at fixed contact flags and bit mode (each
step's field is smooth), ``d`` a fraction :data:`FD_RELATIVE` of the state's size over the
vector's.  Second order in ``d``: with d |eta| ~ 1e-6 of the state the directional derivative
is exact to ~1e-9 relative (rounding over truncation), far inside the integrator's tolerance,
and it carries every cross block (local spin in the imbalance and the friction, the wall
moment on the torsion, the stuck reaction) without a second hand-written Jacobian.  The
saltation's ``n . eta`` is the same difference of the switching function.

Layout: y = [z (2N + n_t + 1), then k tangent vectors of 2N + n_t stored flat, entry i of vector
j at nz + i k + j].  Compiled with ``nogil=True``; the step loop allocates nothing (the caller's
:data:`CoupledWork` holds every array).
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from drillstring_sim.dynamics.coupled_system import (BIT, PT_SPEED0, PT_TS, STUCK, coupled_rhs_row, field_row,
                                                     mode_after, project_stuck, reaction_torque, switching_value)
from drillstring_sim.torsion.system import rpm_to_rad_s
from drillstring_sim.dynamics.forces import JIT, JIT_INLINE

from .kernel import (A2, A3, A4, A5, A6, B, ERR_OLD_START, EVENT_REFINEMENTS, FAC_MAX, FAC_MIN, GRAZE_CHECKS,
                     MIN_STEP_RELATIVE, PI_BETA, ROOT_ITERATIONS, SAFETY, STATUS_BUFFER_FULL, STATUS_DONE,
                     STATUS_NON_FINITE, STATUS_STEP_TOO_SMALL, _all_finite, _dense, _dense_coefficients,
                     _dense_value, _first_crossing, _local_error, _stage)

__all__ = ["CoupledKernel", "CoupledRun", "CoupledControl", "CoupledWork", "make_work", "integrate_coupled",
           "FD_RELATIVE", "EVENT_BIT", "STATUS_DONE", "STATUS_BUFFER_FULL", "STATUS_NON_FINITE", "STATUS_STEP_TOO_SMALL"]

#: Relative size of the central-difference perturbation of the tangent field.
FD_RELATIVE = 1e-7
#: ``Events.kind`` of a bit switch (0 and 1 are the stabilizers' contact changes).
EVENT_BIT = 2
#: Events within one step beyond which the run stops (a Zeno cascade would not end).
MAX_EVENTS_PER_STEP = 64

#: rtol, atol [modal units], h_max [s], h_contact [s], gap_tol [m], sample_dt [s] (<= 0: none).
CoupledControl = namedtuple("CoupledControl", "rtol atol h_max h_contact gap_tol sample_dt")
#: Work arrays: stages (7, size), yt, ynew (size,), zd, zp, zm (nz,), rows (3, nz), dense (5, 2).
CoupledWork = namedtuple("CoupledWork", "stages yt ynew zd zp zm rows dense")


def make_work(nz: int, size: int) -> CoupledWork:
    return CoupledWork(np.zeros((7, size)), np.zeros(size), np.zeros(size), np.zeros(nz), np.zeros(nz),
                       np.zeros(nz), np.zeros((3, nz)), np.zeros((5, 2)))


# ---------------------------------------------------------------------------------------------
# Field of the state and tangent vectors
# ---------------------------------------------------------------------------------------------
@njit(**JIT_INLINE)
def _fd_step(y, nz, m, k, j):
    """The central-difference step d for tangent vector j (0 for a zero vector)."""
    zs = 1.0
    for i in range(m):
        zs = max(zs, abs(y[i]))
    es = 0.0
    for i in range(m):
        es = max(es, abs(y[nz + i * k + j]))
    return FD_RELATIVE * zs / es if es > 0.0 else 0.0


@njit(**JIT)
def _rhs(y, ntan, flags, mode, arrays, out, row, zp, zm, rows):
    """out[row] = d/dt of y (state and ntan tangent vectors)."""
    omega2, damping, maps, p, A, c, speed, angle, rate, pt = arrays
    field_row(y, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, out, row)
    if ntan == 0:
        return
    nz = zp.size
    m = nz - 1
    for j in range(ntan):
        d = _fd_step(y, nz, m, ntan, j)
        if d == 0.0:
            for i in range(m):
                out[row, nz + i * ntan + j] = 0.0
            continue
        for i in range(nz):
            zp[i] = y[i]
            zm[i] = y[i]
        for i in range(m):
            zp[i] += d * y[nz + i * ntan + j]
            zm[i] -= d * y[nz + i * ntan + j]
        field_row(zp, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, rows, 0)
        field_row(zm, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, rows, 1)
        for i in range(m):
            out[row, nz + i * ntan + j] = (rows[0, i] - rows[1, i]) / (2.0 * d)


@njit(**JIT)
def _step(y, h, ntan, flags, mode, arrays, tol, nz, w):
    """One DP5 step of size h from y with stages[0] = f(y); returns the error norm.  On return
    ynew holds the 5th-order solution and stages[6] = f(ynew) (FSAL)."""
    st, yt, ynew, zp, zm, rows = w.stages, w.yt, w.ynew, w.zp, w.zm, w.rows
    if ntan == 0:
        omega2, damping, maps, p, A, c, speed, angle, rate, pt = arrays
        _state_stages(y, h, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, st, yt, ynew)
    else:
        _tangent_stages(y, h, ntan, flags, mode, arrays, st, yt, ynew, zp, zm, rows)
    return _error_norm(y, ynew, st, h, arrays.omega2.size, nz, ntan, tol[0], tol[1])


# The stages twice, as in kernel.py: without tangent vectors each stage calls the call-free
# field_row directly (no reference counting per stage); with them, _rhs.
@njit(**JIT)
def _state_stages(y, h, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, st, yt, ynew):
    """stages[1..6] and ynew of a step of the state alone."""
    _stage(y, st, h, A2, yt)
    field_row(yt, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, st, 1)
    _stage(y, st, h, A3, yt)
    field_row(yt, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, st, 2)
    _stage(y, st, h, A4, yt)
    field_row(yt, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, st, 3)
    _stage(y, st, h, A5, yt)
    field_row(yt, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, st, 4)
    _stage(y, st, h, A6, yt)
    field_row(yt, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, st, 5)
    _stage(y, st, h, B, ynew)
    field_row(ynew, flags, mode, omega2, damping, maps, p, A, c, speed, angle, rate, pt, st, 6)


@njit(**JIT)
def _tangent_stages(y, h, ntan, flags, mode, arrays, st, yt, ynew, zp, zm, rows):
    """stages[1..6] and ynew of a step of the state and ntan tangent vectors."""
    _stage(y, st, h, A2, yt)
    _rhs(yt, ntan, flags, mode, arrays, st, 1, zp, zm, rows)
    _stage(y, st, h, A3, yt)
    _rhs(yt, ntan, flags, mode, arrays, st, 2, zp, zm, rows)
    _stage(y, st, h, A4, yt)
    _rhs(yt, ntan, flags, mode, arrays, st, 3, zp, zm, rows)
    _stage(y, st, h, A5, yt)
    _rhs(yt, ntan, flags, mode, arrays, st, 4, zp, zm, rows)
    _stage(y, st, h, A6, yt)
    _rhs(yt, ntan, flags, mode, arrays, st, 5, zp, zm, rows)
    _stage(y, st, h, B, ynew)
    _rhs(ynew, ntan, flags, mode, arrays, st, 6, zp, zm, rows)


@njit(**JIT_INLINE)
def _block_error(y, ynew, st, h, start, stop, stride, base, atol, rtol):
    """Max scaled local error of entries base + i * stride, i in [start, stop), scaled by
    atol + rtol * the block's largest entry."""
    scale = 0.0
    for i in range(start, stop):
        scale = max(scale, abs(y[base + i * stride]), abs(ynew[base + i * stride]))
    scale = atol + rtol * scale
    err = 0.0
    for i in range(start, stop):
        err = max(err, abs(_local_error(st, h, base + i * stride)) / scale)
    return err


@njit(**JIT)
def _error_norm(y, ynew, st, h, n, nz, ntan, atol, rtol):
    """Scaled max-norm of the local error: the lateral displacements, velocities and the torsional
    state each relative to their block's largest entry, each tangent vector relative to its own."""
    err = max(_block_error(y, ynew, st, h, 0, n, 1, 0, atol, rtol),
              _block_error(y, ynew, st, h, n, 2 * n, 1, 0, atol, rtol),
              _block_error(y, ynew, st, h, 2 * n, nz - 1, 1, 0, atol, rtol))
    for j in range(ntan):
        err = max(err, _block_error(y, ynew, st, h, 0, nz - 1, ntan, nz + j, 1e-300, rtol))
    return err


# ---------------------------------------------------------------------------------------------
# Bit switches
# ---------------------------------------------------------------------------------------------
@njit(**JIT)
def _stuck_value_at(y, ynew, st, h, theta, flags, arrays, w):
    """The stuck bit's switching value |T_r| - T_s at fraction theta of the last step."""
    _dense(y, ynew, st, h, theta, w.zd)
    return switching_value(w.zd, flags, STUCK, arrays, w.rows)


@njit(**JIT_INLINE)
def _illinois_point(lo, hi, elo, ehi):
    """The regula falsi point of the bracket [lo, hi] (values elo < 0 <= ehi), bisection if it
    falls outside."""
    mid = (lo * ehi - hi * elo) / (ehi - elo) if ehi != elo else 0.5 * (lo + hi)
    return mid if lo < mid < hi else 0.5 * (lo + hi)


@njit(**JIT_INLINE)
def _illinois_update(lo, hi, elo, ehi, side, mid, e):
    """The bracket after the value e at mid (Illinois: the end kept twice is halved)."""
    if e >= 0.0:
        return lo, mid, elo * 0.5 if side == 1 else elo, e, 1
    return mid, hi, e, ehi * 0.5 if side == -1 else ehi, -1


@njit(**JIT)
def _slip_crossing(y, ynew, st, h, mode, speed, speed0, off, m, c):
    """Earliest fraction of the last step (its far side, to ~1e-15) where a slipping bit's
    switching value rises through 0, or 2.0 if it does not.  The value, -mode * phi_dot_bit, is
    linear in the torsional state, so it is the polynomial of the bit speed's projected dense coefficients
    (into c[:, 0]).  A leaf: no call (so no reference counting) in the per-step search."""
    for k in range(5):
        c[k, 0] = 0.0
    for i in range(m):
        wgt = speed[BIT, i]
        if wgt != 0.0:
            r0, r1, r2, r3, r4 = _dense_coefficients(y, ynew, st, h, off + i)
            c[0, 0] += wgt * r0
            c[1, 0] += wgt * r1
            c[2, 0] += wgt * r2
            c[3, 0] += wgt * r3
            c[4, 0] += wgt * r4
    c0, c1, c2, c3, c4 = c[0, 0], c[1, 0], c[2, 0], c[3, 0], c[4, 0]
    sign = -float(mode)
    prev = sign * (speed0 + c0)
    lo, hi, elo, ehi = 0.0, -1.0, prev, 0.0
    for k in range(1, GRAZE_CHECKS + 2):
        th = k / (GRAZE_CHECKS + 1.0)
        e = sign * (speed0 + _dense_value(c0, c1, c2, c3, c4, th))
        if prev < 0.0 and e >= 0.0:
            hi, ehi = th, e
            break
        lo, elo, prev = th, e, e
    if hi < 0.0:
        return 2.0
    side = 0
    for _ in range(ROOT_ITERATIONS):
        if hi - lo <= 1e-15:
            break
        mid = _illinois_point(lo, hi, elo, ehi)
        e = sign * (speed0 + _dense_value(c0, c1, c2, c3, c4, mid))
        lo, hi, elo, ehi, side = _illinois_update(lo, hi, elo, ehi, side, mid, e)
    return hi


@njit(**JIT)
def _stuck_crossing(y, ynew, st, h, flags, arrays, w):
    """The same for a stuck bit, whose value |T_r| - T_s comes from the dense state (T_r depends on the
    lateral motion through the wall moments)."""
    prev = switching_value(y, flags, STUCK, arrays, w.rows)
    lo, hi, elo, ehi = 0.0, -1.0, prev, 0.0
    for k in range(1, GRAZE_CHECKS + 2):
        th = k / (GRAZE_CHECKS + 1.0)
        e = _stuck_value_at(y, ynew, st, h, th, flags, arrays, w)
        if prev < 0.0 and e >= 0.0:
            hi, ehi = th, e
            break
        lo, elo, prev = th, e, e
    if hi < 0.0:
        return 2.0
    side = 0
    for _ in range(ROOT_ITERATIONS):
        if hi - lo <= 1e-15:
            break
        mid = _illinois_point(lo, hi, elo, ehi)
        e = _stuck_value_at(y, ynew, st, h, mid, flags, arrays, w)
        lo, hi, elo, ehi, side = _illinois_update(lo, hi, elo, ehi, side, mid, e)
    return hi


@njit(**JIT)
def _directional(y, nz, vec_base, stride, scale_d, flags, mode, arrays, w):
    """d/ds of the switching value of ``mode`` along the vector at y[vec_base + i * stride]."""
    m = nz - 1
    zs = 1.0
    es = 0.0
    for i in range(m):
        zs = max(zs, abs(y[i]))
        es = max(es, abs(scale_d * y[vec_base + i * stride]))
    if es == 0.0:
        return 0.0
    d = FD_RELATIVE * zs / es
    for i in range(nz):
        w.zp[i] = y[i]
        w.zm[i] = y[i]
    for i in range(m):
        w.zp[i] += d * scale_d * y[vec_base + i * stride]
        w.zm[i] -= d * scale_d * y[vec_base + i * stride]
    return (switching_value(w.zp, flags, mode, arrays, w.rows)
            - switching_value(w.zm, flags, mode, arrays, w.rows)) / (2.0 * d)


@njit(**JIT)
def _bit_switch(y, ntan, flags, mode, arrays, st, w):
    """Switch the bit out of ``mode`` at state y (its tangent vectors jump by the saltation
    matrix); returns the new mode.  Uses st[5] and st[6] as f- and f+ (recomputed after)."""
    nz = w.zp.size
    m = nz - 1
    after = mode_after(y, flags, mode, arrays, w.rows)
    n_f = 1.0
    coupled_rhs_row(y, flags, mode, arrays, st, 5)             # f-
    if ntan > 0:
        # n . f- (f- stored like a tangent vector with stride 1 in row 5 of st).
        for i in range(nz):
            w.yt[i] = y[i]
        for i in range(m):
            w.yt[nz + i] = st[5, i]
        n_f = _directional(w.yt, nz, nz, 1, 1.0, flags, mode, arrays, w)
    if after == STUCK:
        project_stuck(y, arrays)
    coupled_rhs_row(y, flags, after, arrays, st, 6)            # f+
    if ntan > 0:
        for j in range(ntan):
            n_eta = _directional(y, nz, nz + j, ntan, 1.0, flags, mode, arrays, w)
            for i in range(m):
                y[nz + i * ntan + j] += (st[6, i] - st[5, i]) * n_eta / n_f
    return after


# ---------------------------------------------------------------------------------------------
# The integration loop
# ---------------------------------------------------------------------------------------------
@njit(**JIT)
def integrate_coupled(arrays, control, y, flags, clock, stats, t_end, samples, events, w):
    """Advance y (state and tangent vectors) from clock[0] to t_end [s] in place.

    ``flags`` (3,) int64: the stabilizers' contact flags and the bit mode (0 stuck, +/-1).
    ``clock`` (4,): t [s], next trial step [s] (0 = choose), controller memory, next sample
    index.  ``stats`` (5,): steps, rejected, contact events, bit events, rhs evaluations.
    ``samples`` = (t (cap,), z (cap, nz), flags (cap, 3), count (1,)): the dense output every
    control.sample_dt [s] from t = 0 on.  ``events`` = (t, kind, after, count): each switch's
    time, kind (stabilizer 0/1 or EVENT_BIT) and new flag.  Returns a kernel STATUS_*.
    """
    rtol, atol, h_max, h_contact, gap_tol, sample_dt = control
    tol = (atol, rtol)
    st, ynew = w.stages, w.ynew
    out_t, out_z, out_f, count = samples
    ev_t, ev_kind, ev_after, ev_count = events
    nz = w.zp.size
    ntan = (y.size - nz) // (nz - 1)
    maps, p, speed = arrays.maps, arrays.p, arrays.speed
    speed0, off, n_t = arrays.pt[PT_SPEED0], 2 * arrays.omega2.size, arrays.c.size
    t = clock[0]
    h = clock[1] if clock[1] > 0.0 else h_contact
    err_old = clock[2]
    index = clock[3]
    capacity = out_t.size
    mode = flags[2]
    status = STATUS_DONE
    _rhs(y, ntan, flags, mode, arrays, st, 0, w.zp, w.zm, w.rows)
    in_step = 0
    while t < t_end:
        if sample_dt > 0.0 and count[0] >= capacity:
            status = STATUS_BUFFER_FULL
            break
        tiny = MIN_STEP_RELATIVE * max(1.0, abs(t))
        if t_end - t <= tiny:
            t = t_end
            break
        h = min(h, h_max, t_end - t)
        if h <= tiny:
            status = STATUS_STEP_TOO_SMALL
            break
        err = _step(y, h, ntan, flags, mode, arrays, tol, nz, w)
        stats[4] += 6
        if not (math.isfinite(err) and _all_finite(ynew)):
            if not _all_finite(y):
                status = STATUS_NON_FINITE
                break
            h *= FAC_MIN
            stats[1] += 1
            continue
        if err > 1.0:
            h *= max(FAC_MIN, SAFETY * err ** -0.2)
            stats[1] += 1
            continue
        theta, which = _first_crossing(y, ynew, st, h, flags, maps, p, w.dense, gap_tol)
        # The bit after the contacts (the search overwrites w.dense).
        if mode != STUCK:
            theta_b = _slip_crossing(y, ynew, st, h, mode, speed, speed0, off, n_t, w.dense)
        else:
            theta_b = _stuck_crossing(y, ynew, st, h, flags, arrays, w)
        if theta_b < theta:
            theta, which = theta_b, EVENT_BIT
        event = which >= 0
        if event:
            h_event = theta * h
            if h_event <= tiny and which != EVENT_BIT:
                # The step start already lies across a contact boundary: switch, redo the step.
                flags[which] = 1 - flags[which]
                stats[2] += 1
                _record(events, t, which, flags[which])
                _rhs(y, ntan, flags, mode, arrays, st, 0, w.zp, w.zm, w.rows)
                h = min(h, h_contact)
                in_step += 1
                if in_step > MAX_EVENTS_PER_STEP:
                    raise RuntimeError("coupled kernel: more than MAX_EVENTS_PER_STEP switches at one time")
                continue
            for _ in range(EVENT_REFINEMENTS):
                err = _step(y, h_event, ntan, flags, mode, arrays, tol, nz, w)
                stats[4] += 6
                h = h_event
                th2, wh2 = _first_crossing(y, ynew, st, h, flags, maps, p, w.dense, gap_tol)
                if mode != STUCK:
                    thb = _slip_crossing(y, ynew, st, h, mode, speed, speed0, off, n_t, w.dense)
                else:
                    thb = _stuck_crossing(y, ynew, st, h, flags, arrays, w)
                if thb < th2:
                    th2, wh2 = thb, EVENT_BIT
                if wh2 < 0 or th2 * h <= tiny or th2 >= 1.0:
                    break
                which, h_event = wh2, th2 * h
        h_step = h
        t_new = t_end if h_step >= t_end - t else t + h_step
        if sample_dt > 0.0:
            t_next = index * sample_dt
            while t_next <= t_new and count[0] < capacity:
                _dense(y, ynew, st, h_step, (t_next - t) / h_step, w.zd)
                _store(samples, t_next, w.zd, flags)
                index += 1.0
                t_next = index * sample_dt
        t = t_new
        for i in range(y.size):
            y[i] = ynew[i]
        stats[0] += 1
        if event:
            if which == EVENT_BIT:
                mode = _bit_switch(y, ntan, flags, mode, arrays, st, w)
                flags[2] = mode
                stats[3] += 1
            else:
                flags[which] = 1 - flags[which]
                stats[2] += 1
            _record(events, t, which, flags[which])
            _rhs(y, ntan, flags, mode, arrays, st, 0, w.zp, w.zm, w.rows)
            err_old = ERR_OLD_START
            # A bit switch located at the step's start leaves a step below the time resolution:
            # continuing from it would stop the run (h <= tiny), so restart from h_contact.
            h = min(h_step, h_contact) if h_step > tiny else h_contact
            in_step += 1
            if in_step > MAX_EVENTS_PER_STEP:
                raise RuntimeError("coupled kernel: more than MAX_EVENTS_PER_STEP switches at one time")
            continue
        in_step = 0
        for i in range(y.size):
            st[0, i] = st[6, i]
        err_c = max(err, 1e-10)
        fac = SAFETY * err_c ** (-0.2 + 0.75 * PI_BETA) * err_old ** PI_BETA
        h = h_step * min(FAC_MAX, max(FAC_MIN, fac))
        err_old = max(err, 1e-4)
    clock[0], clock[1], clock[2], clock[3] = t, h, err_old, index
    return status


@njit(**JIT_INLINE)
def _store(samples, t, z, flags):
    out_t, out_z, out_f, count = samples
    k = count[0]
    out_t[k] = t
    for i in range(out_z.shape[1]):
        out_z[k, i] = z[i]
    for s in range(3):
        out_f[k, s] = flags[s]
    count[0] = k + 1


@njit(**JIT_INLINE)
def _record(events, t, kind, after):
    ev_t, ev_kind, ev_after, ev_count = events
    k = ev_count[0]
    if k < ev_t.size:
        ev_t[k], ev_kind[k], ev_after[k] = t, kind, after
    ev_count[0] = k + 1


# ---------------------------------------------------------------------------------------------
# Python front end
# ---------------------------------------------------------------------------------------------
#: One run: samples (times [s], states, flags = contact, contact, bit mode), the located switches
#: (times [s], kind, new flag; the first ``capacity`` of ``n_events``), the final state, tangent
#: vectors (tangent_size, k) and flags, the statistics and the kernel status.
CoupledRun = namedtuple("CoupledRun", "t z flags event_t event_kind event_after n_events z_end Q_end "
                                      "flags_end stats status")
#: Statistics names (CoupledRun.stats).
STATS = ("steps", "rejected", "contact_events", "bit_events", "rhs_evaluations")


class CoupledKernel:
    """The compiled coupled integrator bound to one
    :class:`~drillstring_sim.dynamics.coupled_system.CoupledSystem`.

    Step control: the thesis kernel's (:func:`stepper.step_control`: tolerances, the revolution
    and stiffest lateral mode, the contact period after a switch), the largest step also at most
    ``max_step_fraction`` of the period of the fastest torsional eigenvalue.  The contact
    hysteresis is the thesis kernel's, ``gap_tol = rtol s0``: a contact change is located up to
    gap_tol past the surface, where the field's smooth extension differs by k_b gap_tol, so the
    tangent vectors carry an error of order k_b gap_tol / (gap rate) per change (5e-3 of them
    over 5 changes at the field preset); pass ``control`` with a smaller gap_tol when the
    tangent vectors must follow the flow's derivative closely (test_coupled_kernel).
    """

    def __init__(self, system):
        from .stepper import step_control
        self.system = system
        base = step_control(system.lateral, rpm_to_rad_s(system.rpm))
        fastest = float(np.abs(np.linalg.eigvals(system.arrays.A)).max())
        h_max = min(base.h_max, system.cfg.max_step_fraction * 2.0 * math.pi / fastest)
        self.control = CoupledControl(base.rtol, base.atol, h_max, min(base.h_contact, h_max), base.gap_tol, 0.0)

    def initial_flags(self, z: np.ndarray) -> np.ndarray:
        """Contact read off the displacement; the bit mode by Karnopp (as
        :meth:`TorsionalKernel.initial_mode`, with the coupled reaction)."""
        s = self.system
        flags = np.zeros(3, dtype=np.int64)
        flags[:2] = s.lateral.contact_flags(z)
        w = float(s.bit_speed(z))
        band = s.cfg.stick_band_rad_s
        if abs(w) >= band:
            flags[2] = 1 if w > 0.0 else -1
            return flags
        t_r = reaction_torque(np.asarray(z, float), flags, s.arrays, np.zeros((1, s.state_size)))
        ts = s.arrays.pt[PT_TS]
        flags[2] = STUCK if abs(t_r) <= ts else (1 if t_r > 0.0 else -1)
        return flags

    def run(self, z0: np.ndarray, duration_s: float, Q0: np.ndarray | None = None, t0: float = 0.0,
            flags: np.ndarray | None = None, sample_dt_s: float = 0.0, max_events: int = 100_000,
            control: CoupledControl | None = None) -> CoupledRun:
        """Integrate ``duration_s`` [s] from state ``z0`` (and tangent vectors ``Q0``,
        tangent_size x k) at ``t0``; samples every ``sample_dt_s`` [s] on the grid k dt (none if 0)."""
        s = self.system
        z = np.array(z0, dtype=np.float64)
        if z.shape != (s.state_size,):
            raise ValueError(f"z0: expected {s.state_size} values, got shape {z.shape}")
        flags = self.initial_flags(z) if flags is None else np.array(flags, dtype=np.int64)
        if flags[2] == STUCK:
            project_stuck(z, s.arrays)
        nz, m = s.state_size, s.tangent_size
        k = 0 if Q0 is None else np.asarray(Q0).shape[1]
        y = np.zeros(nz + m * k)
        y[:nz] = z
        if k:
            y[nz:] = np.asarray(Q0, dtype=np.float64).reshape(m * k)
        control = (self.control if control is None else control)._replace(sample_dt=float(sample_dt_s))
        cap = (int(math.floor((t0 + duration_s) / sample_dt_s) - math.ceil(t0 / sample_dt_s) + 2)
               if sample_dt_s > 0 else 0)
        samples = (np.zeros(cap), np.zeros((cap, nz)), np.zeros((cap, 3), np.int64), np.zeros(1, np.int64))
        events = (np.zeros(max_events), np.zeros(max_events, np.int64), np.zeros(max_events, np.int64),
                  np.zeros(1, np.int64))
        index = math.ceil(t0 / sample_dt_s - 1e-9) if sample_dt_s > 0 else 0.0
        clock = np.array([float(t0), 0.0, ERR_OLD_START, float(index)])
        stats = np.zeros(len(STATS))
        status = integrate_coupled(s.arrays, control, y, flags, clock, stats, float(t0 + duration_s), samples,
                                   events, make_work(nz, y.size))
        if status not in (STATUS_DONE,):
            raise RuntimeError(f"coupled kernel stopped with status {status} at t = {clock[0]:.6g} s")
        c, e = int(samples[3][0]), int(events[3][0])
        ke = min(e, max_events)
        return CoupledRun(samples[0][:c], samples[1][:c], samples[2][:c], events[0][:ke], events[1][:ke],
                          events[2][:ke], e, y[:nz].copy(), y[nz:].reshape(m, k).copy(), flags.copy(),
                          dict(zip(STATS, stats)), status)
