"""Compiled integration of a torsional stick/slip system and its tangent vectors (issue 20).

The system is :class:`drillstring_sim.torsion.system.TorsionalSystem` (the NL&C chain or the FE
string's retained torsional modes with its top drive): ``x' = A x + c + g T_f`` slipping,
``x' = P (A x + c)`` stuck (``P`` the stuck projector), bit speed ``w_b = h . x + h0``.

Method
------
Classical 4th-order Runge-Kutta on a fixed grid (``duration / n`` with the least ``n`` that keeps
the step within ``max_dt``; the field is linear in each mode but
the friction's weakening, and the modes are few and known, so a fixed step sized to the
fastest eigenvalue, ``step_fraction`` of its period, gives a known accuracy without step
control), compiled with numba (``nogil=True``; the step loop allocates nothing: the caller's
workspace holds every array).  Events, as the lateral kernel locates contact changes: each
step is checked for a crossing of the current mode's switching function --

* slipping in direction ``s``: ``s w_b`` falls through 0 (stick if ``|T_r| <= T_s``, else reverse);
* stuck: ``|T_r| - T_s`` rises through 0 (break away in the direction of ``T_r``) --

the crossing is found by Illinois regula falsi on re-taken partial steps (to 1e-13 s), the
step lands on its far side, the mode switches and the rest of the grid step is integrated in
the new mode, so samples stay on the grid.  At each switch the tangent vectors jump by the
saltation matrix ``S = I + (f+ - f-) n^T / (n . f-)`` (Mueller 1995; Leine & Nijmeijer 2004),
as :mod:`drillstring_sim.torsion.hybrid` does in Python; entering stick the state is
projected onto ``w_b = 0``.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from drillstring_sim.dynamics.forces import JIT

__all__ = ["TorsionalKernel", "KernelRun", "STUCK", "DEFAULT_STEP_FRACTION"]

STUCK = 0
#: Fixed step as a fraction of the period 2 pi / |lambda|_max of the fastest eigenvalue.
DEFAULT_STEP_FRACTION = 0.01
#: Width [s] to which a switch is located.
EVENT_TIME_TOL_S = 1e-13
_MAX_ILLINOIS = 100
#: Switches within one grid step beyond which the run stops (a Zeno cascade would not end).
MAX_SWITCHES_PER_STEP = 64

# Indices into the packed parameter vector.
P_H0, P_R0, P_SCALE, P_MU_CB, P_MU_SB, P_GAMMA, P_VF, P_TS = range(8)

#: One run's results: samples (times [s], states, modes), located switches (times [s], mode
#: before and after; the buffers hold the first ``capacity`` of ``n_events``), final state,
#: tangent vectors and mode.
KernelRun = namedtuple("KernelRun", "t x mode event_t event_before event_after n_events x_end Q_end mode_end")


@njit(**JIT)
def _dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(**JIT)
def _field(x, mode, A, As, c, cs, g, h, p, out):
    """x' in ``mode`` into ``out``; returns the friction slope dT_f/dw (0 when stuck)."""
    n = x.shape[0]
    if mode == STUCK:
        for i in range(n):
            s = cs[i]
            for j in range(n):
                s += As[i, j] * x[j]
            out[i] = s
        return 0.0
    w = _dot(h, x) + p[P_H0]
    e = math.exp(-p[P_GAMMA] * abs(w) / p[P_VF])
    torque = p[P_SCALE] * (p[P_MU_CB] + (p[P_MU_SB] - p[P_MU_CB]) * e) * mode
    for i in range(n):
        s = c[i] + g[i] * torque
        for j in range(n):
            s += A[i, j] * x[j]
        out[i] = s
    return -p[P_SCALE] * (p[P_MU_SB] - p[P_MU_CB]) * p[P_GAMMA] / p[P_VF] * e


@njit(**JIT)
def _tangent(Q, mode, slope, A, As, g, h, out):
    """Q' = J Q into ``out``: J = As stuck, A + slope g h^T slipping."""
    n, k = Q.shape
    M = As if mode == STUCK else A
    for col in range(k):
        hq = 0.0
        for j in range(n):
            hq += h[j] * Q[j, col]
        for i in range(n):
            s = 0.0 if mode == STUCK else slope * g[i] * hq
            for j in range(n):
                s += M[i, j] * Q[j, col]
            out[i, col] = s


@njit(**JIT)
def _rk4(x, Q, mode, dt, tangent, sys, p, xo, Qo, kx, kq, xs, qs):
    """One RK4 step of size ``dt`` from (x, Q) into (xo, Qo); Q only if ``tangent``."""
    A, As, c, cs, g, h, r = sys
    n, k = Q.shape
    weights = (1.0, 2.0, 2.0, 1.0)
    for i in range(n):
        xo[i] = x[i]
        xs[i] = x[i]
    if tangent:
        for i in range(n):
            for j in range(k):
                Qo[i, j] = Q[i, j]
                qs[i, j] = Q[i, j]
    for stage in range(4):
        slope = _field(xs, mode, A, As, c, cs, g, h, p, kx)
        if tangent:
            _tangent(qs, mode, slope, A, As, g, h, kq)
        advance = dt if stage == 2 else 0.5 * dt
        wgt = weights[stage] * dt / 6.0
        for i in range(n):
            xo[i] += wgt * kx[i]
            if stage < 3:
                xs[i] = x[i] + advance * kx[i]
        if tangent:
            for i in range(n):
                for j in range(k):
                    Qo[i, j] += wgt * kq[i, j]
                    if stage < 3:
                        qs[i, j] = Q[i, j] + advance * kq[i, j]


@njit(**JIT)
def _switching_value(x, mode, h, r, p):
    """The current mode's switching function; a switch is its rise through 0."""
    if mode == STUCK:
        return abs(_dot(r, x) + p[P_R0]) - p[P_TS]
    return -mode * (_dot(h, x) + p[P_H0])


@njit(**JIT)
def _crossed(e0, e1, mode):
    if mode == STUCK:
        return e0 <= 0.0 and e1 > 0.0
    return e0 < 0.0 and e1 >= 0.0


@njit(**JIT)
def _locate(x, Q, mode, dt, e0, e1, sys, p, xo, Qo, kx, kq, xs, qs):
    """Partial step (0, dt] that lands just past the switch (Illinois regula falsi)."""
    h, r = sys[5], sys[6]
    a, b, ea, eb = 0.0, dt, e0, e1
    side = 0
    for _ in range(_MAX_ILLINOIS):
        if b - a <= EVENT_TIME_TOL_S:
            break
        tau = b - eb * (b - a) / (eb - ea)
        if not (a < tau < b):
            tau = 0.5 * (a + b)
        _rk4(x, Q, mode, tau, False, sys, p, xo, Qo, kx, kq, xs, qs)
        et = _switching_value(xo, mode, h, r, p)
        if _crossed(e0, et, mode):
            b, eb = tau, et
            if side == 1:
                ea *= 0.5
            side = 1
        else:
            a, ea = tau, et
            if side == -1:
                eb *= 0.5
            side = -1
    return b


@njit(**JIT)
def _switch(x, Q, before, sys, p, fm, fp):
    """Mode after the located switch; projects x onto w_b = 0 on stick entry and applies the
    saltation matrix to Q in place."""
    A, As, c, cs, g, h, r = sys
    n, k = Q.shape
    t_r = _dot(r, x) + p[P_R0]
    if before != STUCK:
        after = STUCK if abs(t_r) <= p[P_TS] else -before
    else:
        after = 1 if t_r > 0.0 else -1
    _field(x, before, A, As, c, cs, g, h, p, fm)
    if after == STUCK:
        w, hh = _dot(h, x) + p[P_H0], _dot(h, h)
        for i in range(n):
            x[i] -= h[i] * w / hh
    _field(x, after, A, As, c, cs, g, h, p, fp)
    normal_sign = float(before) if before != STUCK else float(after)
    normal = h if before != STUCK else r
    denom = normal_sign * _dot(normal, fm)
    for col in range(k):
        s = 0.0
        for j in range(n):
            s += normal_sign * normal[j] * Q[j, col]
        for i in range(n):
            Q[i, col] += (fp[i] - fm[i]) * s / denom
    return after


@njit(**JIT)
def _copy(src_x, src_q, dst_x, dst_q, tangent):
    for i in range(src_x.shape[0]):
        dst_x[i] = src_x[i]
    if tangent:
        for i in range(src_q.shape[0]):
            for j in range(src_q.shape[1]):
                dst_q[i, j] = src_q[i, j]


@njit(**JIT)
def integrate_grid(sys, p, x, Q, mode, t0, dt, n_steps, stride, out_t, out_x, out_mode,
                   ev_t, ev_before, ev_after, work):
    """Integrate ``n_steps`` grid steps of ``dt`` [s] from ``t0``; x, Q updated in place; a sample
    every ``stride`` steps.  Returns (mode at the end, number of switches)."""
    xo, Qo, kx, kq, xs, qs, fm, fp = work
    h, r = sys[5], sys[6]
    tangent = Q.shape[1] > 0
    n_events, n_samples = 0, 0
    for step in range(n_steps):
        t = t0 + step * dt
        remaining = dt
        in_step = 0
        while remaining > 0.0:
            _rk4(x, Q, mode, remaining, tangent, sys, p, xo, Qo, kx, kq, xs, qs)
            e0 = _switching_value(x, mode, h, r, p)
            e1 = _switching_value(xo, mode, h, r, p)
            if not _crossed(e0, e1, mode):
                _copy(xo, Qo, x, Q, tangent)
                break
            tau = _locate(x, Q, mode, remaining, e0, e1, sys, p, xo, Qo, kx, kq, xs, qs)
            _rk4(x, Q, mode, tau, tangent, sys, p, xo, Qo, kx, kq, xs, qs)
            _copy(xo, Qo, x, Q, tangent)
            t += tau
            remaining -= tau
            after = _switch(x, Q, mode, sys, p, fm, fp)
            if n_events < ev_t.shape[0]:
                ev_t[n_events], ev_before[n_events], ev_after[n_events] = t, mode, after
            n_events += 1
            mode = after
            in_step += 1
            if in_step > MAX_SWITCHES_PER_STEP:
                raise RuntimeError("torsional kernel: more than MAX_SWITCHES_PER_STEP switches in one step")
        if (step + 1) % stride == 0 and n_samples < out_t.shape[0]:
            out_t[n_samples] = t0 + (step + 1) * dt
            for i in range(x.shape[0]):
                out_x[n_samples, i] = x[i]
            out_mode[n_samples] = mode
            n_samples += 1
    return mode, n_events


class TorsionalKernel:
    """The compiled integrator bound to one :class:`~drillstring_sim.torsion.system.TorsionalSystem`."""

    def __init__(self, system, step_fraction: float = DEFAULT_STEP_FRACTION):
        self.system = system
        P = system.stuck_projector
        self._sys = tuple(np.ascontiguousarray(a, dtype=np.float64) for a in (
            system.A, P @ system.A, system.c, P @ system.c, system.g, system.h, system.reaction_gradient))
        bit = system.bit
        self._p = np.array([system.h0, system.reaction_offset, bit.torque_scale_nm, bit.mu_cb, bit.mu_sb,
                            bit.gamma_b, bit.v_f_rad_s, bit.static_limit_nm])
        fastest = float(np.abs(np.linalg.eigvals(system.A)).max())
        #: Largest grid step [s].
        self.max_dt = step_fraction * 2.0 * math.pi / fastest

    def grid(self, duration_s: float) -> tuple[int, float]:
        """Steps and step [s] of a run of ``duration_s`` [s]."""
        n_steps = max(1, math.ceil(duration_s / self.max_dt * (1.0 - 1e-12)))
        return n_steps, duration_s / n_steps

    def initial_mode(self, x: np.ndarray) -> int:
        """Karnopp: a bit slower than the stick band under a net torque within the static limit
        is stuck; otherwise it slips in the direction of its speed or, from rest, of the torque."""
        s = self.system
        w = s.bit_speed(x)
        if abs(w) >= s.bit.stick_band_rad_s:
            return 1 if w > 0.0 else -1
        t_r = float(s.reaction_gradient @ x) + s.reaction_offset
        if abs(t_r) <= s.bit.static_limit_nm:
            return STUCK
        return 1 if t_r > 0.0 else -1

    def workspace(self, k: int) -> tuple:
        n = self.system.dim
        return (np.zeros(n), np.zeros((n, k)), np.zeros(n), np.zeros((n, k)), np.zeros(n), np.zeros((n, k)),
                np.zeros(n), np.zeros(n))

    def run(self, x0: np.ndarray, duration_s: float, Q0: np.ndarray | None = None, t0: float = 0.0,
            mode: int | None = None, sample_every: int = 1, max_events: int = 100_000,
            work: tuple | None = None) -> KernelRun:
        """Integrate ``duration_s`` [s] on :meth:`grid` from ``x0`` (and tangent vectors
        ``Q0``, n x k) at ``t0``; a sample every ``sample_every`` steps."""
        x = np.array(x0, dtype=np.float64)
        Q = np.zeros((len(x), 0)) if Q0 is None else np.array(Q0, dtype=np.float64)
        mode = self.initial_mode(x) if mode is None else int(mode)
        if mode == STUCK:
            x -= self.system.h * self.system.bit_speed(x) / float(self.system.h @ self.system.h)
        n_steps, dt = self.grid(duration_s)
        n_samples = n_steps // sample_every
        out_t, out_x = np.zeros(n_samples), np.zeros((n_samples, len(x)))
        out_mode = np.zeros(n_samples, dtype=np.int64)
        ev_t, ev_b, ev_a = np.zeros(max_events), np.zeros(max_events, np.int64), np.zeros(max_events, np.int64)
        work = self.workspace(Q.shape[1]) if work is None else work
        mode_end, n_events = integrate_grid(self._sys, self._p, x, Q, mode, float(t0), dt, n_steps,
                                            sample_every, out_t, out_x, out_mode, ev_t, ev_b, ev_a, work)
        k = min(n_events, max_events)
        return KernelRun(out_t, out_x, out_mode, ev_t[:k], ev_b[:k], ev_a[:k], n_events, x, Q, int(mode_end))
