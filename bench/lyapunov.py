"""Benchmark of the Lyapunov-exponent pipeline of the drill-collar model.

    python bench/lyapunov.py                     # everything (~1-2 min on 2 cores)
    python bench/lyapunov.py --skip-sweep        # (a) and (c) only
    python bench/lyapunov.py --sweep-values 9    # a 9-value subset of the sweep

Measured in one run, after a warm-up that loads (or compiles, ~20 s the first time) the
numba kernels:

(a) lambda_max at one operating point with the thesis defaults (N_s = 2000 settling
    revolutions, N_t = 500 intervals of 0.1 revolution) at 55 rpm.  Target: <= 4 s.
(b) the Fig. 4.9d sweep: 51 rpm values 40..60 step 0.4, default model (drag and friction on),
    independent starts from rest, 2000 settling revolutions and lambda_max at each value,
    one worker process per core.  Target: <= 60 s.  ``--sweep-values N`` runs N values spread
    over the range and extrapolates the full sweep's time linearly (reported as such).
(c) the compiled tangent integration (Dormand-Prince with contact event location) against a
    scipy ``solve_ivp`` reference of the same variational system -- state and one tangent
    vector, right-hand side from ``dynamics.modal_rhs``/``dynamics.modal_jacobian`` called from
    Python, contact read off the displacement -- over a few revolutions from a state on the
    55-rpm attractor: wall-time ratio and agreement of the growth exponent ln|eta(T)|/T.

Prints one summary table at the end and a verdict line per target.  Timings are wall-clock
and depend on the machine's load.
"""
from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

import _common  # noqa: F401,E402  (puts this checkout on sys.path)

from drillstring_analysis.studies.bifurcation import SweepSpec, default_workers, parse_range, run_sweep  # noqa: E402
from drillstring_analysis.drillstring.tangent_flow import DrillstringTangentFlow  # noqa: E402
from drillstring_analysis.drillstring.operating_point import AnalysisSettings, analyse_point  # noqa: E402
from drillstring_sim.integration import stepper  # noqa: E402
from drillstring_sim.model.config import ModelConfig  # noqa: E402
from drillstring_sim.dynamics.modal_system import ModalSystem, modal_jacobian, modal_rhs  # noqa: E402

TARGET_POINT_S = 4.0
TARGET_SWEEP_S = 60.0
#: Tolerance of the compiled run compared at equal accuracy with the scipy reference.
FINE_RTOL = 1e-8
FIG_4_9D_RANGE = "40:60:0.4"


def warm_up() -> float:
    """Load/compile every kernel the benchmark uses (state-only, tangent, sampled runs)."""
    t0 = time.perf_counter()
    analyse_point(ModelConfig(), 55.0, AnalysisSettings(settle_revolutions=5, intervals=5,
                                                        poincare_revolutions=0, exponents=2,
                                                        spectrum_revolutions=2))
    return time.perf_counter() - t0


# --- (a) one point -----------------------------------------------------------------------------
def bench_point(rpm: float) -> dict:
    cfg = ModelConfig()
    system = ModalSystem.from_config(cfg)
    settings = AnalysisSettings()                      # thesis defaults, no spectrum
    t0 = time.perf_counter()
    result = analyse_point(cfg, rpm, settings, system=system)
    total = time.perf_counter() - t0
    # Breakdown: the settling run alone, then the tangent integration alone.
    t1 = time.perf_counter()
    settle = stepper.simulate(system, rpm, revolutions=settings.settle_revolutions, sampling="revolution")
    t_settle = time.perf_counter() - t1
    from drillstring_analysis.chaos.lyapunov import lyapunov_spectrum
    flow = DrillstringTangentFlow(system, rpm)
    t2 = time.perf_counter()
    lyapunov_spectrum(flow, flow.pack(settle.final), t0=settle.final.t, n_intervals=settings.intervals,
                      interval=settings.interval_revolutions * 60.0 / rpm, k=1)
    t_tangent = time.perf_counter() - t2
    return {"rpm": rpm, "wall_s": total, "settle_s": t_settle, "tangent_s": t_tangent,
            "max_lyapunov": result.max_lyapunov, "regime": result.regime,
            "steps_per_rev": settle.stats["steps"] / settings.settle_revolutions}


# --- (b) the Fig. 4.9d sweep ---------------------------------------------------------------------
def bench_sweep(n_values: int | None, workers: int) -> dict:
    values = parse_range(FIG_4_9D_RANGE)
    full = len(values)
    if n_values is not None and n_values < full:
        idx = np.unique(np.round(np.linspace(0, full - 1, max(1, n_values))).astype(int))
        values = [values[i] for i in idx]
    spec = SweepSpec(ModelConfig(), "rpm", tuple(values), settings=AnalysisSettings())
    load_before = os.getloadavg()[0]
    t0 = time.perf_counter()
    result = run_sweep(spec, workers=workers)
    wall = time.perf_counter() - t0
    onset, confirmed = result.onset()
    return {"values": len(values), "full_values": full, "workers": workers, "wall_s": wall,
            "full_wall_s": wall * full / len(values), "extrapolated": len(values) < full,
            "onset_rpm": onset, "onset_confirmed": confirmed,
            "per_point_s": float(np.mean([p.wall_time_s for p in result.points])),
            "load_average_before": load_before, "cores": os.cpu_count()}


# --- (c) against scipy ---------------------------------------------------------------------------
class ScipyVariational:
    """z' = f(z), eta' = J(z) eta with f and J from the compiled model, called from Python.

    Contact is read off the displacement in every evaluation (flags -1): no event location,
    the solver's step control meets the contact kink as it comes.
    """

    def __init__(self, system: ModalSystem, rpm: float):
        self.system = system
        self.omega = stepper.rpm_to_rad_s(rpm)
        self.flags = np.full(2, -1, dtype=np.int64)
        self.out = np.zeros(system.state_size)
        self.n_state = system.state_size
        self.evaluations = 0

    def __call__(self, t, y):
        s = self.system
        z, eta = y[:self.n_state], y[self.n_state:]
        modal_rhs(z, self.omega, self.flags, s.arrays, self.out)
        self.evaluations += 1
        return np.concatenate([self.out, modal_jacobian(s, z, self.omega, self.flags) @ eta])


def bench_reference(rpm: float, revolutions: float, method: str, rtol: float, atol: float) -> dict:
    import scipy.integrate

    system = ModalSystem.from_config(ModelConfig())
    start = stepper.simulate(system, rpm, revolutions=300, sampling="none").final
    span = revolutions * 60.0 / rpm
    eta0 = np.zeros((system.tangent_size, 1))
    eta0[:, 0] = 1.0 / math.sqrt(system.tangent_size)       # all directions, unit length

    def compiled(cfg: ModelConfig) -> tuple[float, float, np.ndarray, int]:
        sysm = ModalSystem.from_config(cfg)
        flow = DrillstringTangentFlow(sysm, rpm)
        x = flow.pack(start)
        flow.advance(start.t, x, eta0, 0.01 * span)       # warm (workspace of this k)
        reps, t0 = 0, time.perf_counter()
        while True:
            x1, eta = DrillstringTangentFlow(sysm, rpm).advance(start.t, x, eta0, span)
            reps += 1
            if time.perf_counter() - t0 > 0.5:
                break
        wall = (time.perf_counter() - t0) / reps
        return math.log(np.linalg.norm(eta)) / span, wall, x1[:sysm.state_size], reps

    growth_ours, wall_ours, z_ours, reps = compiled(ModelConfig())
    growth_fine, wall_fine, z_fine, _ = compiled(ModelConfig(rtol=FINE_RTOL, atol=1e-11))
    growth_tight, _, z_tight, _ = compiled(ModelConfig(rtol=1e-10, atol=1e-13))
    rhs = ScipyVariational(system, rpm)
    y0 = np.concatenate([start.z, eta0[:, 0]])
    t0 = time.perf_counter()
    # The model is autonomous (the spindle angle is part of the state): start the reference
    # at t = 0, where the solver's smallest admissible step is not limited by the spacing of
    # floats near t ~ 300 s (it fails there at contact kinks).
    sol = scipy.integrate.solve_ivp(rhs, (0.0, span), y0, method=method, rtol=rtol, atol=atol)
    wall_ref = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    y1 = sol.y[:, -1]
    growth_ref = math.log(np.linalg.norm(y1[system.state_size:])) / span
    n = system.n_modes

    def state_diff(a, b):
        return float(np.max(np.abs(a[:2 * n] - b[:2 * n])) / np.max(np.abs(b[:2 * n])))

    def rel(a, b):
        return abs(a - b) / abs(b)

    return {"rpm": rpm, "revolutions": revolutions, "method": method, "rtol": rtol, "atol": atol,
            "growth_ours": growth_ours, "growth_fine": growth_fine, "growth_ref": growth_ref,
            "growth_tight": growth_tight,
            "growth_rel_diff": rel(growth_ours, growth_ref), "growth_fine_rel_diff": rel(growth_fine, growth_ref),
            "growth_ref_vs_tight": rel(growth_ref, growth_tight),
            "growth_ours_vs_tight": rel(growth_ours, growth_tight),
            "state_diff_ref": state_diff(z_ours, y1), "state_diff_fine_ref": state_diff(z_fine, y1),
            "state_diff_ref_tight": state_diff(y1, z_tight),
            "wall_ours_s": wall_ours, "wall_fine_s": wall_fine, "wall_ref_s": wall_ref,
            "speedup": wall_ref / wall_ours, "speedup_fine": wall_ref / wall_fine,
            "ref_evaluations": rhs.evaluations, "ours_repetitions": reps}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rpm", type=float, default=55.0, help="operating point of (a) and (c)")
    parser.add_argument("--skip-sweep", action="store_true", help="skip (b)")
    parser.add_argument("--sweep-values", type=int, default=None,
                        help="run only N of the 51 sweep values (time extrapolated to 51)")
    parser.add_argument("--workers", type=int, default=None, help="processes for (b) (default: cores)")
    parser.add_argument("--skip-reference", action="store_true", help="skip (c)")
    parser.add_argument("--reference-revolutions", type=float, default=5.0, help="span of (c)")
    parser.add_argument("--reference-method", default="DOP853", choices=("DOP853", "RK45"))
    parser.add_argument("--reference-rtol", type=float, default=1e-6)
    parser.add_argument("--reference-atol", type=float, default=1e-9)
    args = parser.parse_args(argv)
    workers = default_workers() if args.workers is None else args.workers

    print(f"warm-up (kernel load/compile): {warm_up():.1f} s", flush=True)
    rows, verdicts = [], []

    point = bench_point(args.rpm)
    print(f"(a) {point}", flush=True)
    rows.append(("(a) lambda_max, thesis defaults", f"{point['wall_s']:.2f} s",
                 f"<= {TARGET_POINT_S:g} s",
                 f"settle {point['settle_s']:.2f} s + tangent {point['tangent_s']:.2f} s; "
                 f"lambda {point['max_lyapunov']:+.3f} 1/s ({point['regime']}) at {args.rpm:g} rpm"))
    verdicts.append(("(a) one point", point["wall_s"] <= TARGET_POINT_S,
                     f"{point['wall_s']:.2f} s vs {TARGET_POINT_S:g} s"))

    if args.skip_sweep:
        verdicts.append(("(b) Fig. 4.9d sweep", None, "skipped (--skip-sweep)"))
    else:
        sweep = bench_sweep(args.sweep_values, workers)
        print(f"(b) {sweep}", flush=True)
        label = (f"{sweep['full_wall_s']:.1f} s (extrapolated from {sweep['values']} values, "
                 f"{sweep['wall_s']:.1f} s)" if sweep["extrapolated"] else f"{sweep['wall_s']:.1f} s")
        rows.append(("(b) Fig. 4.9d sweep, 51 values", label, f"<= {TARGET_SWEEP_S:g} s",
                     f"{workers} workers, {sweep['per_point_s']:.2f} s per point (1-min load "
                     f"{sweep['load_average_before']:.2f} on {sweep['cores']} cores before); onset "
                     f"{sweep['onset_rpm']} rpm (thesis 49.6)"))
        verdicts.append(("(b) Fig. 4.9d sweep", sweep["full_wall_s"] <= TARGET_SWEEP_S,
                         f"{sweep['full_wall_s']:.1f} s vs {TARGET_SWEEP_S:g} s"
                         + (" (extrapolated)" if sweep["extrapolated"] else "")))

    if args.skip_reference:
        verdicts.append(("(c) vs scipy", None, "skipped (--skip-reference)"))
    else:
        ref = bench_reference(args.rpm, args.reference_revolutions, args.reference_method, args.reference_rtol,
                              args.reference_atol)
        print(f"(c) {ref}", flush=True)
        rows.append((f"(c) tangent vs scipy {ref['method']} rtol {ref['rtol']:g}",
                     f"{ref['speedup']:.0f}x / {ref['speedup_fine']:.0f}x faster", "report",
                     f"compiled at default rtol / rtol {FINE_RTOL:g}: {ref['wall_ours_s'] * 1e3:.1f} / "
                     f"{ref['wall_fine_s'] * 1e3:.1f} ms vs {ref['wall_ref_s']:.2f} s, {ref['revolutions']:g} rev, k=1"))
        rows.append(("(c) growth ln|eta(T)|/T [1/s]",
                     f"{ref['growth_fine']:.5f} vs {ref['growth_ref']:.5f}", "agree",
                     f"rtol {FINE_RTOL:g} vs scipy: rel {ref['growth_fine_rel_diff']:.1e} (state {ref['state_diff_fine_ref']:.1e}); "
                     f"default rtol: {ref['growth_ours']:.5f} (rel {ref['growth_rel_diff']:.1e}, state {ref['state_diff_ref']:.1e}); "
                     f"scipy vs rtol-1e-10 run: {ref['growth_ref_vs_tight']:.1e}"))
        verdicts.append(("(c) vs scipy", ref["growth_fine_rel_diff"] < 1e-3 and ref["speedup_fine"] > 1.0,
                         f"at rtol {FINE_RTOL:g} {ref['speedup_fine']:.0f}x faster, growth agrees to "
                         f"{ref['growth_fine_rel_diff']:.1e}; at the default rtol 1e-5 {ref['speedup']:.0f}x faster, "
                         f"growth differs by {ref['growth_rel_diff']:.1e} (finite-time growth over a few "
                         f"revolutions of an impacting chaotic orbit is tolerance-sensitive)"))

    print("\nSummary")
    widths = [max(len(str(r[i])) for r in rows + [("item", "measured", "target", "notes")]) for i in range(3)]
    header = ("item", "measured", "target", "notes")
    print("  ".join(str(h).ljust(w) for h, w in zip(header[:3], widths)) + "  " + header[3])
    for row in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(row[:3], widths)) + "  " + row[3])
    print()
    for name, ok, detail in verdicts:
        word = "SKIP" if ok is None else ("PASS" if ok else "MISS")
        print(f"verdict {name}: {word} -- {detail}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
