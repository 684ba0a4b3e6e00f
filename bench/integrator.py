"""Benchmark of the compiled modal integrator (not a test; prints a table and a verdict).

    python bench/stepper.py                  # the full benchmark (~1-2 min)
    python bench/stepper.py --revolutions 200 --scipy-revolutions 5   # quick

Measured in one run:

(a) the compiled adaptive Dormand-Prince kernel (default 10-mode model, contact events) at
    55 rpm (chaotic) over ``--revolutions``: simulated seconds per wall second, after a
    warm-up call so that compilation/cache loading is excluded;
(b) the plain fixed-step ``rk4_kernel`` (``--rk4-steps`` per revolution) over the same span;
(c) scipy ``solve_ivp`` RK45 (``--scipy-rtol``) with a pure-numpy modal right-hand side
    (same physics, contact read off the state), over ``--scipy-revolutions`` and scaled to
    the same span;
(d) matched accuracy: chaotic 55 rpm runs cannot be compared pointwise, so each method's
    error is measured at 40 rpm (steady synchronous whirl): starting from the same steady
    state, each runs ``--accuracy-revolutions`` and its midspan and stabilizer displacements
    are compared with a tight reference (the compiled kernel at rtol 1e-11), pointwise and as
    steady amplitudes (the stabilizers' penetration r - s0 is the sensitive part).  Two more
    rows match the accuracies both ways: the kernel at the loosest rtol as accurate as
    solve_ivp at ``--scipy-rtol``, and solve_ivp at the loosest rtol as accurate as the
    default kernel; the speed-up target is judged on the worse of the two.

Then where the time of (a) goes: microseconds per right-hand-side evaluation (the numba
``modal_rhs`` timed in a compiled loop), steps per revolution, right-hand-side evaluations
per step, and the share of the wall time spent in the right-hand side.

Targets: (a) >= 1000x real time; (a) >= 100x faster than (c) per simulated second.

Torsion (issue 20; ``--torsion-only`` runs just this section): the compiled torsional kernel
(``drillstring_sim.integration.torsional_kernel``) on the field preset
(``drillstring_sim.model.presets.field_string``: 3 torsional modes, kinematic top drive at
60 rpm, 150 kN on the bit, started from an untwisted string with the bit at rest) over ``--torsion-seconds`` simulated, state and 3
tangent vectors; and, as the baseline in the same process, the Python event-driven integrator
(``torsion.hybrid``, scipy DOP853 with events) against the kernel on the NL&C 2007 chain over
``--hybrid-seconds``.  Target: >= 200x real time at the preset.

Coupled (issue 20; ``--coupled-only`` runs just this section): the compiled coupled
lateral-torsional kernel (``drillstring_sim.integration.coupled_kernel``) on the field preset
with slip-velocity wall friction, 10 lateral + 3 torsional modes, kinematic top at 60 rpm,
150 kN, from start-up, over ``--coupled-seconds`` simulated (state only; and a tenth of it with 3
tangent vectors); the baseline in the same process is the thesis kernel on the same lateral
modes at the imposed 60 rpm.  Target: >= 200x real time (state only).
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np
import scipy.integrate
from numba import njit

import _common  # noqa: F401,E402  (puts this checkout on sys.path)

from drillstring_sim.dynamics import forces
from drillstring_sim.integration import stepper  # noqa: E402
from drillstring_sim.model.config import ModelConfig  # noqa: E402
from drillstring_sim.dynamics.modal_system import ModalSystem, modal_rhs, rhs_row  # noqa: E402
from rk4 import rk4_run  # noqa: E402

TARGET_REAL_TIME_FACTOR = 1000.0
TARGET_SPEEDUP_OVER_SCIPY = 100.0
REFERENCE_RTOL = 1e-11
REFERENCE_ATOL = 1e-14
#: Revolutions from rest to the steady 40 rpm whirl before the accuracy runs start.
SETTLE_REVOLUTIONS = 30
#: Samples per revolution in the accuracy comparison (RK4 at 1000 steps/rev lands on them).
ACCURACY_SAMPLES_PER_REVOLUTION = 1000
WARM_UP_REVOLUTIONS = 2
#: Tolerance ladders (loose to tight) searched for matched accuracy; atol = rtol * ATOL_PER_RTOL
#: (the ratio of the defaults).
KERNEL_LADDER = (1e-6, 5e-7, 2e-7, 1e-7, 5e-8, 2e-8, 1e-8, 5e-9, 2e-9, 1e-9, 1e-10)
SCIPY_LADDER = (1e-3, 1e-4, 1e-5, 1e-6)
ATOL_PER_RTOL = 1e-3
POINT_NAMES = ("midspan_displacement", "upper_stabilizer_displacement", "lower_stabilizer_displacement")


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rpm", type=float, default=55.0, help="spindle speed of the timing runs [rev/min]")
    parser.add_argument("--revolutions", type=float, default=2000.0, help="span of the timing runs")
    parser.add_argument("--rk4-steps", type=int, default=1000, help="RK4 steps per revolution")
    parser.add_argument("--scipy-revolutions", type=float, default=20.0,
                        help="span actually run with solve_ivp (then scaled)")
    parser.add_argument("--scipy-rtol", type=float, default=1e-6, help="solve_ivp RK45 rtol")
    parser.add_argument("--accuracy-rpm", type=float, default=40.0, help="spindle speed of the accuracy runs")
    parser.add_argument("--accuracy-revolutions", type=int, default=5, help="span of the accuracy runs")
    parser.add_argument("--torsion-seconds", type=float, default=3600.0,
                        help="simulated span of the torsional kernel at the field preset [s]")
    parser.add_argument("--coupled-seconds", type=float, default=300.0,
                        help="simulated span of the coupled lateral-torsional kernel at the field preset [s]")
    parser.add_argument("--coupled-only", action="store_true", help="run only the coupled section")
    parser.add_argument("--hybrid-seconds", type=float, default=200.0,
                        help="simulated span of the Python event-driven baseline on the NL&C chain [s]")
    parser.add_argument("--torsion-only", action="store_true", help="run only the torsional section")
    parser.add_argument("--rhs-calls", type=int, default=1_000_000, help="calls in the RHS timing loop")
    return parser.parse_args(argv)


# --- the pure-numpy right-hand side (for solve_ivp) -------------------------------------------------
class NumpyModalRhs:
    """dz/dt of the modal model in plain numpy: the same force laws as drillstring_sim.dynamics.forces,
    contact read off the displacement (r > s0)."""

    def __init__(self, system: ModalSystem, omega: float):
        cfg = system.cfg
        self.n, self.omega = system.n_modes, omega
        self.omega2, self.damping = system.omega2, system.damping
        self.mid, self.stab = system.midspan_map, system.stabilizer_maps
        p = system.params
        self.imbalance = p[forces.P_IMBALANCE] * omega ** 2          # N
        self.drag, self.drag_printed = p[forces.P_DRAG], p[forces.P_DRAG_PRINTED] != 0.0
        self.c_d, self.k_b, self.s0 = p[forces.P_STAB_DAMPING], p[forces.P_WELL_STIFFNESS], cfg.clearance
        self.mu, self.slip = p[forces.P_FRICTION], p[forces.P_FRICTION_SLIP] != 0.0
        self.friction_scale, self.radius = p[forces.P_FRICTION_SCALE], p[forces.P_STAB_RADIUS]

    def midspan_force(self, u, v, theta):
        force = self.imbalance * np.array([math.cos(theta), math.sin(theta)])
        if self.drag:
            force -= self.drag * (np.hypot(*u) if self.drag_printed else np.hypot(*v)) * v
        return force

    def stabilizer_force(self, u, v):
        force = -self.c_d * v
        r = math.hypot(u[0], u[1])
        if self.k_b == 0.0 or r <= self.s0:
            return force
        spring = self.k_b * (1.0 - self.s0 / r)                       # F_normal / r
        force -= spring * u
        if self.mu:
            cross = u[0] * v[1] - u[1] * v[0]
            speed = cross / r + self.radius * self.omega if self.slip else cross / r ** 2
            force += self.mu * spring * math.tanh(speed / self.friction_scale) * np.array([u[1], -u[0]])
        return force

    def __call__(self, t, z):
        n = self.n
        y, v = z[:n], z[n:2 * n]
        acc = -self.damping * v - self.omega2 * y
        acc += self.mid.T @ self.midspan_force(self.mid @ y, self.mid @ v, z[2 * n])
        for phi in self.stab:
            acc += phi.T @ self.stabilizer_force(phi @ y, phi @ v)
        return np.concatenate([v, acc, [self.omega]])


def numpy_rhs_agreement(system: ModalSystem, omega: float, samples: int = 20) -> float:
    """Largest relative difference between the numpy and the numba right-hand sides."""
    rhs, rng = NumpyModalRhs(system, omega), np.random.default_rng(1)
    flags, worst = np.array([-1, -1], dtype=np.int64), 0.0
    for _ in range(samples):
        z = np.concatenate([rng.normal(scale=0.5, size=2 * system.n_modes), [rng.uniform(0, 6.3)]])
        ref = np.zeros_like(z)
        modal_rhs(z, omega, flags, system.arrays, ref)
        worst = max(worst, float(np.abs(rhs(0.0, z) - ref).max() / np.abs(ref).max()))
    return worst


# --- timing -------------------------------------------------------------------------------------
@njit(cache=False)
def _rhs_loop(z, omega, flags, system, out, calls):
    """The kernel's own form of the right-hand side (rhs_row on the unpacked arrays)."""
    omega2, damping, maps, p = system
    out2 = out.reshape((1, out.size))
    total = 0.0
    for k in range(calls):
        z[0] += 1e-12                       # defeat hoisting of the call
        rhs_row(z, omega, flags, omega2, damping, maps, p, out2, 0)
        total += out2[0, 0]
    return total


def rhs_microseconds(system: ModalSystem, omega: float, calls: int) -> float:
    """Wall time of one compiled modal_rhs evaluation [us], in contact (the costly branch)."""
    state = stepper.new_state(system)
    stepper.simulate(system, 40.0, revolutions=SETTLE_REVOLUTIONS, state=state, sampling="none")
    z, out = state.z.copy(), np.zeros(system.state_size)
    args = (omega, state.flags.copy(), system.arrays, out)
    _rhs_loop(z, *args, 10)                 # compile
    start = time.perf_counter()
    _rhs_loop(z, *args, calls)
    return (time.perf_counter() - start) / calls * 1e6


def time_adaptive(system: ModalSystem, rpm: float, revolutions: float) -> dict:
    stepper.simulate(system, rpm, revolutions=WARM_UP_REVOLUTIONS, sampling="none")     # warm-up
    start = time.perf_counter()
    result = stepper.simulate(system, rpm, revolutions=revolutions, sampling="none")
    wall = time.perf_counter() - start
    return {"wall_s": wall, "sim_s": result.sim_time_s, **result.stats}


def time_rk4(system: ModalSystem, rpm: float, revolutions: float, steps_per_revolution: int) -> dict:
    omega = stepper.rpm_to_rad_s(rpm)
    h = 2.0 * math.pi / omega / steps_per_revolution
    rk4_run(system, system.initial_state(), 0.0, 10, h, omega)                            # warm-up
    steps = int(round(revolutions * steps_per_revolution))
    start = time.perf_counter()
    rk4_run(system, system.initial_state(), 0.0, steps, h, omega)
    wall = time.perf_counter() - start
    return {"wall_s": wall, "sim_s": steps * h}


def tolerances(cfg: ModelConfig, rtol: float) -> ModelConfig:
    return cfg.replace(rtol=rtol, atol=rtol * ATOL_PER_RTOL)


def time_scipy(system: ModalSystem, rpm: float, revolutions: float, rtol: float) -> dict:
    omega = stepper.rpm_to_rad_s(rpm)
    span = revolutions * 2.0 * math.pi / omega
    rhs = NumpyModalRhs(system, omega)
    start = time.perf_counter()
    sol = scipy.integrate.solve_ivp(rhs, (0.0, span), system.initial_state(), method="RK45", rtol=rtol,
                                    atol=rtol * ATOL_PER_RTOL)
    wall = time.perf_counter() - start
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return {"wall_s": wall, "sim_s": span, "steps": len(sol.t) - 1, "rhs_evaluations": sol.nfev}


# --- accuracy at 40 rpm -------------------------------------------------------------------------
def accuracy_errors(system, reference_points, points) -> tuple[float, float]:
    """(pointwise, amplitude) relative errors, worst over midspan and both stabilizers; the
    stabilizer amplitude error is that of the penetration r - s0."""
    pointwise = amplitude = 0.0
    for name in POINT_NAMES:
        ref, got = reference_points[name], points[name]
        pointwise = max(pointwise, float(np.abs(got - ref).max() / np.abs(ref).max()))
        offset = 0.0 if name.startswith("midspan") else system.cfg.clearance
        a_ref, a_got = (float(np.hypot(*x.T).max()) - offset for x in (ref, got))
        amplitude = max(amplitude, abs(a_got / a_ref - 1.0))
    return pointwise, amplitude


class AccuracyStudy:
    """Every method from the same steady 40 rpm state, compared on a common time grid with the
    compiled kernel at REFERENCE_RTOL."""

    def __init__(self, cfg: ModelConfig, rpm: float, revolutions: int):
        self.cfg, self.rpm, self.revolutions = cfg, rpm, revolutions
        self.omega = stepper.rpm_to_rad_s(rpm)
        self.period = 2.0 * math.pi / self.omega
        self.system = ModalSystem.from_config(cfg)
        reference_system = ModalSystem.from_config(cfg.replace(rtol=REFERENCE_RTOL, atol=REFERENCE_ATOL))
        self.settled = stepper.new_state(reference_system)
        stepper.simulate(reference_system, rpm, revolutions=SETTLE_REVOLUTIONS, state=self.settled,
                            sampling="none")
        reference = self._adaptive_points(reference_system)
        self.count = len(reference["midspan_displacement"])
        self.reference = reference
        self.grid = self.settled.t + np.arange(self.count) * self.period / ACCURACY_SAMPLES_PER_REVOLUTION

    def _adaptive_points(self, system):
        state = self.settled.copy()
        state.h, state.stats = 0.0, np.zeros_like(self.settled.stats)
        rate = ACCURACY_SAMPLES_PER_REVOLUTION / self.period
        result = stepper.simulate(system, self.rpm, revolutions=self.revolutions, state=state,
                                     sampling="rate", sample_rate_hz=rate)
        return result.points

    def _errors(self, points, stride=1):
        ref = {k: v[:self.count:stride] for k, v in self.reference.items()}
        count = len(ref["midspan_displacement"])
        return accuracy_errors(self.system, ref, {k: v[:count] for k, v in points.items()})

    def adaptive(self, cfg: ModelConfig) -> tuple[float, float]:
        return self._errors(self._adaptive_points(ModalSystem.from_config(cfg)))

    def rk4(self, steps_per_revolution: int) -> tuple[float, float]:
        """One sample per step; compared on the grid points the steps land on."""
        if ACCURACY_SAMPLES_PER_REVOLUTION % steps_per_revolution:
            return float("nan"), float("nan")
        z, t, h = self.settled.z.copy(), self.settled.t, self.period / steps_per_revolution
        samples = [z.copy()]
        for _ in range(self.revolutions * steps_per_revolution):
            t = rk4_run(self.system, z, t, 1, h, self.omega)
            samples.append(z.copy())
        return self._errors(self.system.points(np.array(samples)),
                            ACCURACY_SAMPLES_PER_REVOLUTION // steps_per_revolution)

    def scipy(self, rtol: float) -> tuple[float, float]:
        sol = scipy.integrate.solve_ivp(NumpyModalRhs(self.system, self.omega), (self.grid[0], self.grid[-1]),
                                        self.settled.z, method="RK45", rtol=rtol, atol=rtol * ATOL_PER_RTOL,
                                        t_eval=self.grid)
        return self._errors(self.system.points(sol.y.T))


def loosest_matching(ladder, error_of, target):
    """The loosest tolerance of ``ladder`` (loose to tight) whose pointwise error <= target."""
    for rtol in ladder:
        if error_of(rtol)[0] <= target:
            return rtol
    return ladder[-1]


# --- report -------------------------------------------------------------------------------------
class Row:
    """One benchmarked method: its settings, timing at the timing rpm and 40 rpm errors."""

    def __init__(self, name: str, settings: str, errors: tuple[float, float], timing: dict):
        self.name, self.settings, self.errors, self.timing = name, settings, errors, timing

    def wall_for(self, span: float) -> float:
        """Wall time [s] scaled to ``span`` simulated seconds."""
        return self.timing["wall_s"] * span / self.timing["sim_s"]


def measure(args, cfg: ModelConfig, system: ModalSystem) -> list[Row]:
    """Rows: kernel default, kernel at scipy's accuracy, RK4, scipy, scipy at the kernel's accuracy."""
    study = AccuracyStudy(cfg, args.accuracy_rpm, args.accuracy_revolutions)
    scipy_error, default_error = study.scipy(args.scipy_rtol), study.adaptive(cfg)
    kernel_rtol = loosest_matching(KERNEL_LADDER, lambda r: study.adaptive(tolerances(cfg, r)), scipy_error[0])
    scipy_rtol = loosest_matching(SCIPY_LADDER, study.scipy, default_error[0])
    kernel_cfg = tolerances(cfg, kernel_rtol)
    rpm, revolutions = args.rpm, args.revolutions

    def scipy_timing(rtol):
        return time_scipy(system, rpm, args.scipy_revolutions, rtol)

    return [
        Row("compiled DP5 adaptive", f"rtol {cfg.rtol:g}", default_error, time_adaptive(system, rpm, revolutions)),
        Row("compiled DP5 adaptive", f"rtol {kernel_rtol:g}", study.adaptive(kernel_cfg),
            time_adaptive(ModalSystem.from_config(kernel_cfg), rpm, revolutions)),
        Row("rk4_kernel fixed", f"{args.rk4_steps} steps/rev", study.rk4(args.rk4_steps),
            time_rk4(system, rpm, revolutions, args.rk4_steps)),
        Row("solve_ivp RK45 numpy*", f"rtol {args.scipy_rtol:g}", scipy_error, scipy_timing(args.scipy_rtol)),
        Row("solve_ivp RK45 numpy*", f"rtol {scipy_rtol:g}", study.scipy(scipy_rtol), scipy_timing(scipy_rtol)),
    ]


def print_table(rows: list[Row], args) -> None:
    span = rows[0].timing["sim_s"]
    scipy_wall = rows[3].wall_for(span)
    print(f"{'method':<24}{'settings':<17}{'wall [s]':>10}{'sim s/wall s':>14}"
          f"{'vs RK45 ' + format(args.scipy_rtol, 'g'):>16}{'err pointwise':>15}{'err amplitude':>15}")
    for row in rows:
        wall = row.wall_for(span)
        print(f"{row.name:<24}{row.settings:<17}{wall:>10.3f}{span / wall:>14.0f}{scipy_wall / wall:>15.1f}x"
              f"{row.errors[0]:>15.1e}{row.errors[1]:>15.1e}")
    scipy = rows[3].timing
    print(f"* solve_ivp ran {args.scipy_revolutions:g} revolutions ({scipy['sim_s']:.1f} s simulated, "
          f"{scipy['wall_s']:.2f} s wall, {scipy['steps']} steps, {scipy['rhs_evaluations']} RHS evaluations "
          f"at rtol {args.scipy_rtol:g}); all wall times are scaled to {span:.0f} s simulated.")
    print(f"  errors: {args.accuracy_revolutions} revolutions at {args.accuracy_rpm:g} rpm from the same steady "
          f"state vs the compiled kernel at rtol {REFERENCE_RTOL:g}; pointwise = max |u - u_ref| / max |u_ref|,")
    print("  amplitude = steady midspan amplitude and stabilizer penetration (r - s0); worst of the three points.")


def print_breakdown(timing: dict, us_per_rhs: float, omega: float, rpm: float) -> None:
    revolutions = timing["sim_s"] * omega / (2.0 * math.pi)
    rhs_share = timing["rhs_evaluations"] * us_per_rhs * 1e-6 / timing["wall_s"]
    print(f"where the time of the default compiled run goes ({rpm:g} rpm):")
    print(f"  {us_per_rhs:.3f} us per modal_rhs evaluation (compiled loop, in contact)")
    print(f"  {timing['steps'] / revolutions:.0f} accepted steps per revolution "
          f"({timing['rejected_steps']:.0f} rejected in all), {timing['contact_events']:.0f} contact events")
    print(f"  {timing['rhs_evaluations'] / timing['steps']:.2f} RHS evaluations per accepted step")
    print(f"  {timing['wall_s'] / timing['steps'] * 1e6:.2f} us per accepted step; RHS {rhs_share:.0%} of the "
          f"wall time, the rest {1 - rhs_share:.0%} (stage sums, error norm, event checks, dense output)")


def print_verdict(rows: list[Row], args) -> bool:
    span = rows[0].timing["sim_s"]
    real_time = span / rows[0].wall_for(span)
    # Matched accuracy both ways: kernel tightened to scipy's error, scipy loosened to the kernel's.
    matched = min(rows[3].wall_for(span) / rows[1].wall_for(span), rows[4].wall_for(span) / rows[0].wall_for(span))
    face_value = rows[3].wall_for(span) / rows[0].wall_for(span)
    ok = real_time >= TARGET_REAL_TIME_FACTOR and matched >= TARGET_SPEEDUP_OVER_SCIPY
    print(f"verdict: {'PASS' if ok else 'FAIL'} -- {real_time:.0f}x real time (target >= "
          f"{TARGET_REAL_TIME_FACTOR:.0f}x); at matched accuracy {matched:.0f}x faster than solve_ivp RK45 "
          f"(target >= {TARGET_SPEEDUP_OVER_SCIPY:.0f}x; default vs rtol {args.scipy_rtol:g} at face value: "
          f"{face_value:.0f}x)")
    return ok


TARGET_TORSION_REAL_TIME_FACTOR = 200.0


def _timed(run, *args, **kwargs):
    start = time.perf_counter()
    out = run(*args, **kwargs)
    return out, time.perf_counter() - start


def torsion_section(args) -> bool:
    """Real-time factor of the torsional kernel at the field preset, and its speed-up over
    the Python event-driven integrator on the NL&C chain (same process)."""
    from drillstring_sim.integration.torsional_kernel import TorsionalKernel
    from drillstring_sim.model.presets import field_string
    from drillstring_sim.torsion import hybrid
    from drillstring_sim.torsion.chain import nlc_2007_chain
    from drillstring_sim.torsion.system import from_chain, from_config

    cfg = field_string()
    system = from_config(cfg, 60.0)
    kernel = TorsionalKernel(system)
    # start-up: the string untwisted, the top turning at 60 rpm, the bit at rest
    x0 = -system.h * system.h0 / float(system.h @ system.h)
    Q0 = np.eye(system.dim)[:, :3]
    kernel.run(x0, 1.0, Q0)  # compile / load the cache
    run, wall = _timed(kernel.run, x0, args.torsion_seconds, Q0, sample_every=100)
    real_time = args.torsion_seconds / wall
    print(f"torsion: field preset ({cfg.torsional_modes} torsional modes, {cfg.top_drive} top, 60 rpm, "
          f"wob {cfg.wob_n / 1e3:g} kN), {args.torsion_seconds:g} s simulated with 3 tangent vectors: "
          f"{wall:.3f} s wall, {real_time:.0f}x real time, {run.n_events} stick/slip switches, "
          f"step {kernel.grid(args.torsion_seconds)[1] * 1e3:.2f} ms")
    chain = nlc_2007_chain()
    chain_kernel = TorsionalKernel(from_chain(chain))
    chain_kernel.run(np.zeros(chain.dim), 1.0)
    k_run, k_wall = _timed(chain_kernel.run, np.zeros(chain.dim), args.hybrid_seconds, sample_every=100)
    (_, _, _, switches), h_wall = _timed(hybrid.integrate, chain, 0.0, np.zeros(chain.dim), args.hybrid_seconds)
    print(f"torsion: NL&C 2007 chain over {args.hybrid_seconds:g} s: kernel {k_wall * 1e3:.1f} ms "
          f"({k_run.n_events} switches), Python event-driven (hybrid, DOP853 rtol {hybrid.DEFAULT_RTOL:g}) "
          f"{h_wall:.2f} s ({len(switches)} switches): {h_wall / k_wall:.0f}x faster")
    ok = real_time >= TARGET_TORSION_REAL_TIME_FACTOR
    print(f"torsion verdict: {'PASS' if ok else 'FAIL'} -- {real_time:.0f}x real time at the field preset "
          f"(target >= {TARGET_TORSION_REAL_TIME_FACTOR:.0f}x)")
    return ok


#: Timing repetitions of the coupled section (the best is reported).
COUPLED_REPEATS = 3


def coupled_section(args) -> bool:
    """Real-time factor of the coupled lateral-torsional kernel at the field preset (slip-velocity
    friction, 10 lateral + 3 torsional modes, kinematic top at 60 rpm, 150 kN, from start-up:
    string untwisted, bit at rest, collar on the axis), state only and with 3 tangent vectors;
    the baseline in the same process is the thesis kernel on the same lateral modes at 60 rpm
    (imposed spin) over the same span.  Each timing is the best of COUPLED_REPEATS runs."""
    from drillstring_sim.dynamics.coupled_system import CoupledSystem
    from drillstring_sim.integration.coupled_kernel import CoupledKernel
    from drillstring_sim.model.presets import field_string

    cfg = field_string(friction_velocity="slip")
    system = CoupledSystem.from_config(cfg, 60.0)
    kernel = CoupledKernel(system)
    z0, Q0 = system.initial_state(), np.eye(system.tangent_size)[:, :3]
    kernel.run(z0, 1.0, Q0)  # compile / load the cache
    span, tan_span = args.coupled_seconds, args.coupled_seconds / 10.0
    stepper.simulate(system.lateral, 60.0, duration_s=1.0, sampling="none")
    # Best of COUPLED_REPEATS, interleaved: on a shared machine a single run's wall time can
    # double when another process takes the core.
    wall = tan_wall = base_wall = math.inf
    for _ in range(COUPLED_REPEATS):
        run, w = _timed(kernel.run, z0, span)
        wall = min(wall, w)
        tan_wall = min(tan_wall, _timed(kernel.run, z0, tan_span, Q0)[1])
        base_wall = min(base_wall, _timed(stepper.simulate, system.lateral, 60.0, duration_s=span,
                                          sampling="none")[1])
    real_time = span / wall
    print(f"coupled: field preset ({cfg.modes} lateral + {cfg.torsional_modes} torsional modes, 60 rpm, "
          f"wob {cfg.wob_n / 1e3:g} kN), {span:g} s simulated: {wall:.2f} s wall, {real_time:.0f}x real time "
          f"({run.stats['steps']:.0f} steps, {run.stats['contact_events']:.0f} contact and "
          f"{run.stats['bit_events']:.0f} stick/slip switches)")
    print(f"coupled: with 3 tangent vectors over {tan_span:g} s: {tan_span / tan_wall:.0f}x real time")
    print(f"coupled: baseline thesis kernel, same lateral modes at 60 rpm imposed: {span / base_wall:.0f}x real "
          f"time; coupled / thesis wall time {wall / base_wall:.2f}")
    ok = real_time >= TARGET_TORSION_REAL_TIME_FACTOR
    print(f"coupled verdict: {'PASS' if ok else 'FAIL'} -- {real_time:.0f}x real time (state only) at the "
          f"field preset (target >= {TARGET_TORSION_REAL_TIME_FACTOR:.0f}x)")
    return ok


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.coupled_only:
        coupled_section(args)
        return 0
    if args.torsion_only:
        torsion_section(args)
        return 0
    cfg = ModelConfig()
    system = ModalSystem.from_config(cfg)
    omega = stepper.rpm_to_rad_s(args.rpm)
    print(f"benchmark: default {cfg.modes}-mode model, timing at {args.rpm:g} rpm over {args.revolutions:g} "
          f"revolutions, accuracy at {args.accuracy_rpm:g} rpm")
    print(f"numpy RHS vs numba modal_rhs: max relative difference {numpy_rhs_agreement(system, omega):.1e}")
    rows = measure(args, cfg, system)
    print()
    print_table(rows, args)
    print()
    print_breakdown(rows[0].timing, rhs_microseconds(system, omega, args.rhs_calls), omega, args.rpm)
    print()
    print_verdict(rows, args)
    print()
    torsion_section(args)
    print()
    coupled_section(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
