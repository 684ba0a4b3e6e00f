"""Event-driven integration of the stick/slip chain and of its tangent vectors (saltation matrices).

Between switches the chain is smooth in its mode (:mod:`.chain`); ``scipy.integrate.solve_ivp``
integrates the state (and, for exponents, the tangent vectors ``Q``) and locates each switch
as a terminal event:

* slipping in direction ``s``: ``s w_b`` falls through 0 -- the bit sticks if
  ``|T_net| <= T_s``, otherwise it reverses;
* stuck: ``s T_net - T_s`` rises through 0 (``s = +-1``) -- the bit breaks free in direction ``s``.

At a switch from vector field ``f-`` to ``f+`` across the surface ``h(x) = 0`` the tangent
vectors jump by the saltation matrix (Mueller 1995; Leine & Nijmeijer 2004, Eq. 3.83)

    S = I + (f+ - f-) n^T / (n^T f-),   n = grad h,

so the exponents are those of the non-smooth flow.  Entering stick gives ``S = I - e_b e_b^T``
(the bit-speed perturbation is annihilated: one Floquet multiplier of a stick-slip cycle is
0); breaking free gives ``S = I`` because ``mu_b(0) = mu_sb`` makes the field continuous there.

The :data:`~.chain.SMOOTH` (regularised) mode has no events; it is stiff while the bit
creeps, so it is integrated with Radau.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .chain import SLIP_BACKWARD, SLIP_FORWARD, SMOOTH, STUCK, TorsionalChain

__all__ = ["Switch", "Trajectory", "Cycle", "integrate", "simulate", "saltation_matrix",
           "stick_slip_cycle", "smooth_cycle", "smooth_cycle_from", "flow_map_jacobian"]

#: Default relative / absolute tolerances of the segments (state units: rad/s and rad).
DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-12
#: First time step [s] past a located break-away at which the slip field must point away
#: from stick (a root located a hair early gives a slip acceleration of the wrong sign).
BREAKAWAY_NUDGE_S = 1e-10
#: Most switches in one call (a Zeno cascade would otherwise never end).
MAX_SWITCHES = 1_000_000


@dataclass(frozen=True)
class Switch:
    """A located stick/slip transition: time [s], mode before and after."""
    t: float
    before: int
    after: int


@dataclass
class Trajectory:
    """Sampled solution: times [s], states (rows), mode at each sample, located switches."""
    t: np.ndarray
    x: np.ndarray
    mode: np.ndarray
    switches: list = field(default_factory=list)


def _segment_events(chain: TorsionalChain, mode: int):
    """Terminal events that end a segment in ``mode`` (none for the smooth law)."""
    b, grad, ts = chain.bit_index, chain.net_torque_gradient, chain.bit.static_limit_nm
    if mode in (SLIP_FORWARD, SLIP_BACKWARD):
        def stop(t, y):
            return mode * y[b]
        stop.terminal, stop.direction = True, -1.0
        return [stop]
    if mode == STUCK:
        events = []
        for s in (1.0, -1.0):
            def release(t, y, s=s):
                return s * float(grad @ y[:chain.dim]) - ts
            release.terminal, release.direction = True, 1.0
            events.append(release)
        return events
    return []


def _switch_surface_normal(chain: TorsionalChain, before: int, after: int) -> np.ndarray:
    """grad h of the surface crossed when leaving ``before``."""
    if before == STUCK:
        return float(after) * chain.net_torque_gradient
    n = np.zeros(chain.dim)
    n[chain.bit_index] = float(before)
    return n


def saltation_matrix(chain: TorsionalChain, x: np.ndarray, before: int, after: int) -> np.ndarray:
    """``S = I + (f+ - f-) n^T / (n^T f-)`` at the switch state ``x``."""
    f_minus, f_plus = chain.rhs(x, before), chain.rhs(x, after)
    n = _switch_surface_normal(chain, before, after)
    return np.eye(chain.dim) + np.outer(f_plus - f_minus, n) / float(n @ f_minus)


def _mode_after(chain: TorsionalChain, x: np.ndarray, before: int) -> int:
    """Mode entered at a located event of a segment in ``before``."""
    if before != STUCK:
        return STUCK if abs(chain.net_bit_torque(x)) <= chain.bit.static_limit_nm else -before
    return SLIP_FORWARD if chain.net_bit_torque(x) > 0.0 else SLIP_BACKWARD


def _nudge_breakaway(chain: TorsionalChain, t: float, x: np.ndarray, after: int):
    """Advance a stuck state a hair (Euler, error O(dt^2)) until the slip field accelerates the
    bit in the break-away direction ``after``."""
    dt = BREAKAWAY_NUDGE_S
    for _ in range(60):
        if after * chain.rhs(x, after)[chain.bit_index] > 0.0:
            break
        x = x + dt * chain.rhs(x, STUCK)
        t, dt = t + dt, 2.0 * dt
    return t, x


class _Augmented:
    """Right-hand side of ``(x, Q)`` in one mode, and Radau's (approximate) Jacobian."""

    def __init__(self, chain: TorsionalChain, mode: int, k: int):
        self.chain, self.mode, self.k, self.n = chain, mode, k, chain.dim

    def __call__(self, t, y):
        x = y[:self.n]
        dx = self.chain.rhs(x, self.mode)
        if self.k == 0:
            return dx
        Q = y[self.n:].reshape(self.n, self.k)
        return np.concatenate([dx, (self.chain.jacobian(x, self.mode) @ Q).ravel()])

    def jac(self, t, y):
        """Jacobian of ``(x', (J Q)')``, with the one Hessian term (the bit row's slope
        depends on the bit speed) that dominates while the regularised bit creeps."""
        x = y[:self.n]
        full = np.kron(np.eye(self.k + 1), self.chain.jacobian(x, self.mode))
        if self.k and self.mode == SMOOTH:
            b, Q = self.chain.bit_index, y[self.n:].reshape(self.n, self.k)
            curvature = self.chain.bit_slope_curvature(x[b])
            full[self.n + b * self.k + np.arange(self.k), b] += curvature * Q[b]
        return full


def _segment(chain, mode, t0, x, Q, t1, rtol, atol, dense=False):
    """Integrate one mode from ``t0`` until ``t1`` or its first event."""
    k = Q.shape[1]
    rhs = _Augmented(chain, mode, k)
    y0 = np.concatenate([x, Q.ravel()])
    method = "Radau" if mode == SMOOTH else "DOP853"
    kwargs = {"jac": rhs.jac} if mode == SMOOTH else {}
    sol = solve_ivp(rhs, (t0, t1), y0, method=method, rtol=rtol, atol=atol,
                    events=_segment_events(chain, mode), dense_output=dense, **kwargs)
    if sol.status < 0:
        raise RuntimeError(f"torsional chain integration failed at t = {sol.t[-1]:.6g} s: {sol.message}")
    if sol.status == 1:
        ev = next(i for i, te in enumerate(sol.t_events) if len(te))
        t_end, y_end, hit = float(sol.t_events[ev][0]), sol.y_events[ev][0], True
    else:
        t_end, y_end, hit = float(sol.t[-1]), sol.y[:, -1], False
    return t_end, y_end[:chain.dim].copy(), y_end[chain.dim:].reshape(chain.dim, k).copy(), hit, sol


def _switch(chain, t, x, Q, mode):
    """Apply the switch at a located event: new mode, state (bit speed pinned to 0), tangents."""
    after = _mode_after(chain, x, mode)
    b = chain.bit_index
    x[b] = 0.0
    if mode == STUCK:
        t, x = _nudge_breakaway(chain, t, x, after)
    Q = saltation_matrix(chain, x, mode, after) @ Q
    return t, x, Q, after


def integrate(chain: TorsionalChain, t0: float, x0: np.ndarray, t1: float, Q: np.ndarray | None = None,
              smooth: bool = False, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
              on_segment=None, until_mode: int | None = None):
    """Integrate state and tangent vectors from ``t0`` to ``t1`` [s] through every switch
    (or only until the first switch into ``until_mode``).

    The starting mode is :meth:`TorsionalChain.mode_of` ``x0`` (``SMOOTH`` if ``smooth``); a
    state that starts stuck has its bit speed and the bit-speed row of ``Q`` set to 0 (the
    stick-entry saltation, so the tangent vectors are those of the stuck flow).
    ``on_segment(mode, sol)`` sees each segment's solve_ivp result.  Returns
    ``(t, x, Q, switches)``.
    """
    x = np.array(x0, dtype=float)
    Q = np.zeros((chain.dim, 0)) if Q is None else np.array(Q, dtype=float)
    mode = SMOOTH if smooth else chain.mode_of(x)
    if mode == STUCK:
        x[chain.bit_index] = 0.0
        Q[chain.bit_index] = 0.0
    t, switches = float(t0), []
    while t < t1:
        t, x, Q, hit, sol = _segment(chain, mode, t, x, Q, t1, rtol, atol, dense=on_segment is not None)
        if on_segment is not None:
            on_segment(mode, sol)
        if not hit:
            break
        t, x, Q, after = _switch(chain, t, x, Q, mode)
        switches.append(Switch(t, mode, after))
        mode = after
        if mode == until_mode:
            break
        if len(switches) > MAX_SWITCHES:
            raise RuntimeError(f"more than {MAX_SWITCHES} stick/slip switches before t = {t:.6g} s")
    return t, x, Q, switches


def simulate(chain: TorsionalChain, x0: np.ndarray, t_end_s: float, sample_dt_s: float = 0.01,
             smooth: bool = False, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> Trajectory:
    """States sampled every ``sample_dt_s`` [s] from t = 0 to ``t_end_s`` [s], each sample
    from the dense output of the segment (mode) it lies in."""
    grid = np.arange(0.0, t_end_s + 0.5 * sample_dt_s, sample_dt_s)
    taken = np.zeros(len(grid), dtype=bool)
    xs, modes = np.zeros((len(grid), chain.dim)), np.zeros(len(grid), dtype=int)

    def keep(mode, sol):
        sel = (grid >= sol.t[0]) & (grid <= sol.t[-1]) & ~taken
        if sel.any():
            xs[sel] = sol.sol(grid[sel])[:chain.dim].T
            modes[sel] = mode
            taken[sel] = True

    _, _, _, switches = integrate(chain, 0.0, x0, t_end_s, smooth=smooth, rtol=rtol, atol=atol, on_segment=keep)
    return Trajectory(grid[taken], xs[taken], modes[taken], switches)


@dataclass(frozen=True)
class Cycle:
    """A periodic stick-slip cycle, sectioned at stick entry.

    Attributes
    ----------
    period_s : float
        Period [s].
    x0 : ndarray
        State at stick entry (bit speed 0).
    multipliers : ndarray
        Floquet multipliers (eigenvalues of the monodromy matrix through the saltations),
        by decreasing modulus.
    switches : list of Switch
        The switches of one period.
    """
    period_s: float
    x0: np.ndarray
    multipliers: np.ndarray
    switches: list

    @property
    def floquet_exponents(self) -> np.ndarray:
        """``ln |mu| / T`` [1/s] (``-inf`` for the multiplier 0 of the stick phase)."""
        with np.errstate(divide="ignore"):
            return np.log(np.abs(self.multipliers)) / self.period_s


def stick_slip_cycle(chain: TorsionalChain, x0: np.ndarray, settle_s: float, max_period_s: float = 1e3,
                     rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> Cycle:
    """Settle from ``x0`` for ``settle_s`` [s], then integrate from a stick entry to the next
    with ``Q = I``: the monodromy matrix of the cycle (exact only once the orbit has converged
    to the cycle; the returned period and multipliers are those of the last period)."""
    t, x, _, _ = integrate(chain, 0.0, x0, settle_s, rtol=rtol, atol=atol)
    t, x, _, sw = integrate(chain, t, x, t + max_period_s, rtol=rtol, atol=atol, until_mode=STUCK)
    if not sw or sw[-1].after != STUCK:
        raise RuntimeError(f"no stick entry within {max_period_s} s after settling: not stick-slip")
    t_start = t
    t, x1, M, sw = integrate(chain, t, x, t + max_period_s, np.eye(chain.dim), rtol=rtol, atol=atol,
                             until_mode=STUCK)
    if not sw or sw[-1].after != STUCK:
        raise RuntimeError(f"the bit did not stick again within {max_period_s} s")
    mu = np.linalg.eigvals(M)
    return Cycle(t - t_start, x1, mu[np.argsort(-np.abs(mu))], sw)


def _rising_through(b: int, level: float):
    """Terminal event: the bit speed rises through ``level`` + 1 % [rad/s]."""
    def rising(t, y):
        return y[b] - 1.01 * level
    rising.terminal, rising.direction = True, 1.0
    return rising


def _smooth_to_section(chain, t, x, Q, max_time_s, section_speed, rtol, atol):
    """Integrate the regularised law until the bit speed next falls through ``section_speed``."""
    rhs = _Augmented(chain, SMOOTH, Q.shape[1])
    b = chain.bit_index

    def section(t, y):
        return y[b] - section_speed
    section.terminal, section.direction = True, -1.0
    y0 = np.concatenate([x, Q.ravel()])
    if section(t, y0) <= 1e-6 * max(1.0, abs(section_speed)):
        # on or below the section (e.g. at the last crossing): leave it before watching for it
        lift = solve_ivp(rhs, (t, t + max_time_s), y0, method="Radau", jac=rhs.jac, rtol=rtol,
                         atol=atol, events=[_rising_through(b, section_speed)])
        t, y0 = float(lift.t[-1]), lift.y[:, -1]
    sol = solve_ivp(rhs, (t, t + max_time_s), y0, method="Radau",
                    jac=rhs.jac, rtol=rtol, atol=atol, events=[section])
    if sol.status != 1:
        raise RuntimeError(f"bit speed did not fall through {section_speed} rad/s within {max_time_s} s")
    y = sol.y_events[0][0]
    return float(sol.t_events[0][0]), y[:chain.dim], y[chain.dim:].reshape(chain.dim, -1)


def smooth_cycle(chain: TorsionalChain, x0: np.ndarray, settle_s: float, section_speed_rad_s: float = 1.0,
                 max_period_s: float = 1e3, rtol: float = 1e-10, atol: float = 1e-12) -> Cycle:
    """The stick-slip cycle of the regularised law: settle for ``settle_s`` [s], then the
    monodromy matrix between two falls of the bit speed through ``section_speed_rad_s``."""
    t, x, _, _ = integrate(chain, 0.0, x0, settle_s, smooth=True, rtol=rtol, atol=atol)
    return smooth_cycle_from(chain, t, x, section_speed_rad_s, max_period_s, rtol, atol)


def smooth_cycle_from(chain: TorsionalChain, t: float, x: np.ndarray, section_speed_rad_s: float = 1.0,
                      max_period_s: float = 1e3, rtol: float = 1e-10, atol: float = 1e-12) -> Cycle:
    """:func:`smooth_cycle` from a state ``x`` at time ``t`` [s] already on the cycle; the
    monodromy matrix is :func:`flow_map_jacobian` over one period."""
    t, x, _ = _smooth_to_section(chain, t, x, np.zeros((chain.dim, 0)), max_period_s,
                                 section_speed_rad_s, rtol, atol)
    t1, x1, _ = _smooth_to_section(chain, t, x, np.zeros((chain.dim, 0)), max_period_s,
                                   section_speed_rad_s, rtol, atol)
    # Radau on the 56-dimensional variational system is ~100x slower than 14 state-only runs
    M = flow_map_jacobian(chain, t, x, t1 - t, smooth=True, rtol=rtol, atol=atol)
    mu = np.linalg.eigvals(M)
    return Cycle(t1 - t, x1, mu[np.argsort(-np.abs(mu))], [])


def flow_map_jacobian(chain: TorsionalChain, t: float, x: np.ndarray, duration_s: float, smooth: bool = False,
                      step: float = 1e-5, rtol: float = 1e-11, atol: float = 1e-13) -> np.ndarray:
    """``d x(t + duration) / d x(t)`` by central differences of the state-only flow map: an
    independent check of the tangent integration and its saltation matrices (no tangent code
    involved).  ``step`` is the perturbation of each state entry [its units]."""
    cols = []
    for j in range(chain.dim):
        ends = []
        for sign in (1.0, -1.0):
            xp = np.array(x, dtype=float)
            xp[j] += sign * step
            ends.append(integrate(chain, t, xp, t + duration_s, smooth=smooth, rtol=rtol, atol=atol)[1])
        cols.append((ends[0] - ends[1]) / (2.0 * step))
    return np.column_stack(cols)
