"""Benchmarks and the drill-string agreement check of the data path (drillstring_analysis.chaos.data).

    python bench/data_chaos.py                 # labelled benchmark: confusion matrix and lambda table
    python bench/data_chaos.py --speed         # speed: 50,000 samples, ratios against baselines
    python bench/data_chaos.py --sweep         # Fig. 4.9d sweep: data verdict vs model lambda
    python bench/data_chaos.py --spread        # a record's own lambda: spread over trajectories
    python bench/data_chaos.py --own [--seed]  # the benchmark records' own lambda (flows)

Labelled benchmark: every series of data_chaos.reference_series (the literature source of each
lambda is given there) at several lengths (10 to 1000 mean periods at 40 samples per period) and
sampling rates (10 to 400 samples per period at 200 periods); maps at 100 to 10,000 iterations.
Printed: the confusion matrix (label x verdict), the lambda error of every chaotic series called
chaotic, the "limit cycle" detail of the regular ones, the verdicts by length and rate, and the
issue's three cases (an 18 s stick-slip record at 1 kHz, its 4 s window, Rossler at 60 samples
per period).

The lambda table marks "rough" the chaotic calls whose lambda the analysis reports as rough (the
record shorter than analysis.TRUSTED_PERIODS, a map's shorter than TRUSTED_MAP_SAMPLES, a flow
sampled below TRUSTED_SAMPLES_PER_PERIOD, an expanded uncertainty U (95 %) above 15 %, a single
curve with a scaling region); they count as misses of the 15 % target, which is printed as
written, over the lambdas reported sound, and restricted to the records long and fine enough to
be trusted.  ``--spread`` shows why no estimator meets that target on every short record: from
the equations (tangent vector, RK4, ``--trajectories`` trajectories on the attractor) the
finite-time lambda of a record of 50, 100, 150 and 200 median periods, against the asymptotic
value.  ``--own`` measures the benchmark's flow records' own lambda along their orbits: what an
exact estimator would report, so a miss splits into the record's spread and the estimator's bias.

Speed: the full analysis (Cao, Rosenstein, Kantz, 0-1 test, 19 IAAFT surrogates) of a 50,000
sample Lorenz x series (dt 0.01 s) and of white noise (the worst case for KD-trees), timed
against a baseline in the same process: the O(N^2) brute-force nearest-neighbour search with
a Theiler window (the nolds-style distance matrix) on a subset, scaled to N by N^2, and the
KD-tree search on the same subset.  Peak memory of the analysis is measured with tracemalloc.

Sweep: at every rpm of the Fig. 4.9d sweep (40-60 rpm step 0.4, drag and friction on) the
model lambda_max comes from drillstring_analysis.studies.bifurcation (tangent space, thesis defaults);
the data verdict from the midspan displacement (x, y) of a run from rest settled 2000
revolutions, then sampled at 200 Hz for ``--revolutions`` with white sensor noise at ``--snr-db``.
Agreement: data "chaotic" where lambda > 0, "regular" where lambda <= 0 (undetermined counts as
disagreement).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
import tracemalloc
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from drillstring_analysis.chaos.data import analyse, embedding  # noqa: E402
from drillstring_analysis.chaos.data.analysis import (TRUSTED_MAP_SAMPLES, TRUSTED_PERIODS,  # noqa: E402
                                                      TRUSTED_SAMPLES_PER_PERIOD)
from drillstring_analysis.chaos.reference_systems import lorenz_rhs  # noqa: E402
from drillstring_analysis.chaos.regimes import (CHAOTIC, DATA_VERDICTS, NOISE, REGULAR,  # noqa: E402
                                                UNDETERMINED)


def lorenz_x(n: int, dt: float = 0.01) -> np.ndarray:
    from scipy.integrate import solve_ivp
    t = 20.0 + np.arange(n) * dt
    return solve_ivp(lorenz_rhs, (0, t[-1]), [1.0, 1.0, 20.0], t_eval=t, method="DOP853", rtol=1e-9, atol=1e-9).y[0]


def brute_force_neighbours(y: np.ndarray, theiler: int) -> np.ndarray:
    """Nearest neighbour outside the Theiler window from the full N x N distance matrix."""
    d = np.sqrt(((y[:, None, :] - y[None, :, :]) ** 2).sum(-1))
    i = np.arange(len(y))
    d[np.abs(i[:, None] - i[None, :]) <= theiler] = np.inf
    return np.argmin(d, axis=1)


def timed(fn, *args, repeat: int = 2):
    """(best wall time [s], the result); the CPU time of that run is kept in timed.cpu [s]."""
    best, out = np.inf, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn(*args)
        wall = time.perf_counter() - t0
        if wall < best:
            best, timed.cpu = wall, time.process_time() - c0
    return best, out


def speed(n: int) -> None:
    x = lorenz_x(n)
    noise = np.random.default_rng(0).normal(size=n)
    analyse(x[:5000], 0.01)                                   # warm-up (imports, FFT plans)
    t_lorenz, r = timed(analyse, x, 0.01)
    cpu_lorenz = timed.cpu
    t_noise, rn = timed(analyse, noise, 0.01)
    cpu_noise = timed.cpu
    tracemalloc.start()
    analyse(x, 0.01)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    # baseline: neighbour search on a subset of the same embedding, brute force vs KD-tree
    y = embedding.embed(embedding.as_channels(x[::6]), (3,), 3)
    sub = y[:3000]
    t_brute, j_brute = timed(brute_force_neighbours, sub, 36, repeat=1)
    t_tree, (j_tree, _) = timed(lambda: embedding.neighbours_outside(sub, np.arange(len(sub)), 36), repeat=3)
    assert np.array_equal(j_brute, j_tree[:, 0]), "KD-tree and brute force disagree"
    n_dm = min(n, len(y) * 6)
    scale = (n / 6 / len(sub)) ** 2
    print(f"{n} samples, Lorenz x dt 0.01 s: {t_lorenz:.2f} s wall, {cpu_lorenz:.2f} s CPU ({r.verdict}, lambda {r.max_lyapunov:.3f} 1/s,"
          f" analysis dt {r.details['analysis_dt_s']:g} s, {r.details['n_samples']} samples)  target <= 1 s")
    print(f"{n} samples, white noise:          {t_noise:.2f} s wall, {cpu_noise:.2f} s CPU ({rn.verdict}, embedding dim {rn.embedding_dimension})")
    print(f"peak traced memory of one analysis: {peak / 2**20:.0f} MiB "
          f"(an N x N float64 matrix at N = {n}: {8 * n * n / 2**30:.1f} GiB)")
    print(f"neighbour search, {len(sub)} points: brute force O(N^2) {t_brute * 1e3:.0f} ms, KD-tree "
          f"{t_tree * 1e3:.1f} ms -> {t_brute / t_tree:.0f}x; brute force scaled to the "
          f"{n // 6} decimated points: {t_brute * scale:.0f} s -> analysis is {t_brute * scale / t_lorenz:.0f}x faster")
    del n_dm
    live_update()


def live_update(window_s: float = 120.0, rate_hz: float = 200.0) -> None:
    """CPU time of one MeasuredChaosCore.update (source:=measured): the midspan (x, y) of the drill
    string at 55 rpm, 30 dB sensor noise, a full window."""
    from drillstring_analysis.live.measured import MeasuredChaosCore, MeasuredSettings
    from drillstring_sim.integration import stepper
    from drillstring_sim.model.config import ModelConfig
    from drillstring_sim.dynamics.modal_system import ModalSystem
    system = ModalSystem.from_config(ModelConfig())
    settle = stepper.simulate(system, 55.0, revolutions=2000, sampling="none")
    run = stepper.simulate(system, 55.0, duration_s=window_s, state=settle.final, sampling="rate",
                              sample_rate_hz=rate_hz)
    xy = run.points["midspan_displacement"]
    xy = xy + np.random.default_rng(0).normal(size=xy.shape) * xy.std(axis=0) * 10 ** (-1.5)
    core = MeasuredChaosCore(MeasuredSettings(window_s=window_s, fields=("x", "y")))
    for t, v in zip(run.t, xy):
        core.feed(t, v)
    cpu = []
    for _ in range(3):
        v = core.update()
        cpu.append(v.cpu_time_s)
    print(f"live update (source:=measured), {window_s:g} s window at {rate_hz:g} Hz, 2 channels, 55 rpm: "
          f"{v.verdict}, CPU {min(cpu):.3f}-{max(cpu):.3f} s per update (target <= 0.3 s on one core)")


def _data_point(job):
    rpm, revolutions, snr_db, seed = job
    from drillstring_sim.integration import stepper
    from drillstring_sim.model.config import ModelConfig
    from drillstring_sim.dynamics.modal_system import ModalSystem
    system = ModalSystem.from_config(ModelConfig())
    settle = stepper.simulate(system, rpm, revolutions=2000, sampling="none")
    run = stepper.simulate(system, rpm, revolutions=revolutions, state=settle.final,
                              sampling="rate", sample_rate_hz=200)
    xy = run.points["midspan_displacement"]
    rng = np.random.default_rng(seed)
    xy = xy + rng.normal(size=xy.shape) * xy.std(axis=0) * 10 ** (-snr_db / 20)
    r = analyse(xy, 1 / 200)
    return rpm, r.summary()


def sweep(args) -> None:
    from drillstring_sim.model.config import ModelConfig
    from drillstring_analysis.studies.bifurcation import SweepSpec, parse_range, run_sweep
    rpms = parse_range(args.rpm)
    t0 = time.perf_counter()
    model = run_sweep(SweepSpec(ModelConfig(), "rpm", tuple(rpms)), workers=args.workers)
    t_model = time.perf_counter() - t0
    t0 = time.perf_counter()
    jobs = [(rpm, args.revolutions, args.snr_db, i) for i, rpm in enumerate(rpms)]
    with ProcessPoolExecutor(args.workers) as pool:
        data = dict(pool.map(_data_point, jobs))
    t_data = time.perf_counter() - t0
    agree, rows = 0, []
    for rpm, point in zip(rpms, model.points):
        lam = point.max_lyapunov
        want = CHAOTIC if lam > 0 else REGULAR
        s = data[rpm]
        ok = s["verdict"] == want
        agree += ok
        rows.append(f"{rpm:6.1f} {lam:+8.3f} {want:8s} {s['verdict']:12s} {s['max_lyapunov']:+7.3f} "
                    f"[{s['max_lyapunov_range'][0]:+.3f},{s['max_lyapunov_range'][1]:+.3f}] "
                    f"K {s['zero_one_K']:.2f} rank {s['surrogate_rank']:2d} gain {s['prediction_gain']:.2f} "
                    f"{'' if ok else '  <-- ' + '; '.join(s['reasons'])}")
    print(" rpm   model_l  model    data         data_l  range            ")
    print("\n".join(rows))
    print(f"agreement {agree}/{len(rpms)} = {100 * agree / len(rpms):.0f} % (target >= 90 %); "
          f"{args.revolutions:g} rev at 200 Hz, {args.snr_db:g} dB sensor noise; "
          f"model sweep {t_model:.0f} s, data {t_data:.0f} s wall")


#: (periods, samples per period) of every flow, regular signal and noise process; maps: iterations.
FLOW_CASES = ((10, 40), (50, 40), (200, 40), (1000, 40), (200, 10), (200, 100), (200, 400))
MAP_CASES = ((100, 1), (500, 1), (2000, 1), (10000, 1))
#: Chaotic series this long (periods, or iterations / 10 for maps) count towards the 90 % target.
TARGET_PERIODS = 50
LAMBDA_TOL = 0.15


def _bench_system(job):
    """Every case of one system: the longest series at the common rate is made once and its
    latest part analysed for the shorter lengths (a record cut short, not a new run)."""
    name, seed = job
    from drillstring_analysis.chaos.data import reference_series
    series = reference_series.BY_NAME[name]
    cases = MAP_CASES if series.is_map else FLOW_CASES
    rate0 = cases[0][1]
    longest = max(p for p, r in cases if r == rate0)
    x0, dt0 = series.make(longest, rate0, seed)
    out = []
    for periods, rate in cases:
        x, dt = (x0[len(x0) - int(round(periods * rate)):], dt0) if rate == rate0 else series.make(periods, rate, seed)
        t0 = time.process_time()
        r = analyse(x, dt)
        out.append((name, periods, rate, r.summary(), time.process_time() - t0))
    return out


def _counts_at_target(label, periods, is_map) -> bool:
    return (periods >= 10 * TARGET_PERIODS) if is_map else periods >= TARGET_PERIODS


def labelled(args) -> None:
    from drillstring_analysis.chaos.data import reference_series
    jobs = [(s.name, args.seed) for s in reference_series.CATALOGUE]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        results = [case for system in pool.map(_bench_system, jobs) for case in system]
    wall = time.perf_counter() - t0
    cpu = sum(r[4] for r in results)
    if args.save:
        with open(args.save, "w") as f:
            json.dump([r[:4] for r in results], f)
    confusion = {label: dict.fromkeys(DATA_VERDICTS, 0) for label in (CHAOTIC, REGULAR, NOISE)}
    target = {"n": 0, CHAOTIC: 0}
    lam_rows, regular_rows, grid, failures = [], [], {}, []
    for name, periods, rate, s, _ in results:
        series = reference_series.BY_NAME[name]
        verdict = s["verdict"]
        confusion[series.label][verdict] += 1
        grid.setdefault(name, []).append(verdict[0].upper() if verdict != UNDETERMINED else "u")
        if series.label != CHAOTIC and verdict == CHAOTIC:
            failures.append(f"FALSE ALARM {name} {periods}x{rate}: " + "; ".join(s["reasons"]))
        if series.label == CHAOTIC and _counts_at_target(series.label, periods, series.is_map):
            target["n"] += 1
            target[CHAOTIC] += verdict == CHAOTIC
            if verdict != CHAOTIC:
                failures.append(f"missed {name} {periods}x{rate} ({verdict}): " + "; ".join(s["reasons"]))
        if series.label == CHAOTIC and verdict == CHAOTIC and series.lambda_max:
            err = s["max_lyapunov"] / series.lambda_max - 1
            low, high = s["max_lyapunov_range"]
            lam_rows.append((name, periods, rate, s["max_lyapunov"], series.lambda_max, err,
                             low <= series.lambda_max <= high, s["lambda_rough"], s["lambda_uncertainty"],
                             s["lambda_trusted_record"], s))
            if abs(err) > LAMBDA_TOL or s["lambda_rough"]:
                failures.append(f"lambda {'rough' if s['lambda_rough'] else 'off'} {name} {periods}x{rate}: "
                                f"{s['max_lyapunov']:.4f} vs {series.lambda_max}")
        cycle = s.get("limit_cycle")
        if series.label == REGULAR and verdict == REGULAR and cycle:
            regular_rows.append((name, periods, rate, cycle))
    print(f"labelled benchmark: {len(results)} series ({len(reference_series.CATALOGUE)} systems), seed {args.seed}: "
          f"analyses {cpu:.0f} s CPU, all {wall:.0f} s wall on {args.workers} worker(s)")
    print("\nconfusion matrix (rows: label, columns: verdict)")
    print(f"{'':10s}" + "".join(f"{v:>14s}" for v in DATA_VERDICTS))
    for label, row in confusion.items():
        print(f"{label:10s}" + "".join(f"{row[v]:14d}" for v in DATA_VERDICTS))
    alarms = confusion[REGULAR][CHAOTIC] + confusion[NOISE][CHAOTIC]
    share = 100 * target[CHAOTIC] / max(1, target["n"])
    print(f"false alarms (regular or noise called chaotic): {alarms} (target 0) -> {'met' if alarms == 0 else 'NOT met'}")
    print(f"chaotic series called chaotic at >= {TARGET_PERIODS} periods (maps: >= {10 * TARGET_PERIODS} iterations): "
          f"{target['chaotic']}/{target['n']} = {share:.0f} % (target >= 90 %) -> {'met' if share >= 90 else 'NOT met'}")
    print("\nlambda of every chaotic series called chaotic (per time unit or per iteration)")
    print(f"{'system':14s}{'periods':>8s}{'rate':>6s}{'lambda':>10s}{'literature':>12s}{'error':>8s}  in range"
          f"  U (95 %)    method      Jacobian  divergence  trusted")
    for name, periods, rate, lam, ref, err, inside, rough, spread, trusted, s in lam_rows:
        print(f"{name:14s}{periods:8d}{rate:6d}{lam:10.4f}{ref:12.4f}{100 * err:+7.1f}%  {'yes' if inside else 'no ':3s}"
              f"       {_fmt(None if spread is None else 100 * spread, '5.1f')} %  {s['lambda_method'][:10]:10s}"
              f"{_pct(s['lambda_jacobian'], ref)}{_pct(s['lambda_divergence_median'], ref)}  "
              f"{'yes' if trusted else 'no '}"
              + ("  rough (a miss)" if rough else ""))
    worst = max((abs(r[5]) for r in lam_rows), default=float("nan"))
    within = sum(abs(r[5]) <= LAMBDA_TOL and not r[7] for r in lam_rows)
    rough = sum(r[7] for r in lam_rows)
    off = sum(abs(r[5]) > LAMBDA_TOL and not r[7] for r in lam_rows)
    print(f"largest |error|: {100 * worst:.1f} % (target <= {100 * LAMBDA_TOL:.0f} %); within {100 * LAMBDA_TOL:.0f} % "
          f"and not rough: {within}/{len(lam_rows)} (target: all) -> {'met' if within == len(lam_rows) else 'NOT met'}; "
          f"misses: {rough} rough (reported with the reason; {sum(abs(r[5]) > LAMBDA_TOL and r[7] for r in lam_rows)} "
          f"of them off by > {100 * LAMBDA_TOL:.0f} %), {off} off by > {100 * LAMBDA_TOL:.0f} % and not rough; "
          f"literature value inside the reported range: {sum(r[6] for r in lam_rows)}/{len(lam_rows)}")
    trusted = [r for r in lam_rows if r[9]]
    held = sum(abs(r[5]) <= LAMBDA_TOL and not r[7] for r in trusted)
    sound = [r for r in lam_rows if not r[7]]
    print(f"lambda reported sound (not rough: U <= 15 % and none of the other reasons): {len(sound)}/{len(lam_rows)}; "
          f"within {100 * LAMBDA_TOL:.0f} %: {sum(abs(r[5]) <= LAMBDA_TOL for r in sound)}/{len(sound)}; largest |error| "
          f"{100 * max((abs(r[5]) for r in sound), default=float('nan')):.1f} %")
    print(f"restricted to records lambda is trusted on (>= {TRUSTED_PERIODS} mean periods; a flow >= "
          f"{TRUSTED_SAMPLES_PER_PERIOD} samples per period; a map >= {TRUSTED_MAP_SAMPLES} iterations): within {100 * LAMBDA_TOL:.0f} % and not rough "
          f"{held}/{len(trusted)} -> {'met' if held == len(trusted) else 'NOT met'}; largest |error| "
          f"{100 * max((abs(r[5]) for r in trusted), default=float('nan')):.1f} %")
    print("\nlimit cycles (regular verdicts): period, amplitude, cycle-to-cycle variation")
    for name, periods, rate, c in regular_rows:
        print(f"{name:14s}{periods:8d}{rate:6d}  period {c['period_s']:.4g}, amplitude {c['amplitude']:.4g}, "
              f"variation {c['variation_percent']:.2f} %")
    print("\nverdict per case (C chaotic, R regular, N noise, u undetermined)")
    print("  flows etc. (periods x rate): " + "  ".join(f"{p}x{r}" for p, r in FLOW_CASES))
    print("  maps (iterations): " + "  ".join(str(p) for p, _ in MAP_CASES))
    for name, marks in grid.items():
        print(f"  {name:14s} " + " ".join(marks))
    if failures:
        print("\nmisses:\n  " + "\n  ".join(failures))
    issue_cases()


def issue_cases() -> None:
    """The three signals of the issue: an 18 s stick-slip record at 1 kHz, its 4 s window, Rossler
    with 20,000 samples at 60 samples per mean period."""
    from drillstring_analysis.chaos.data import reference_series as rs
    rpm, dt = rs.stick_slip()
    x, dtr = rs.rossler(20000 / 60, 60)
    print("\nthe issue's cases")
    for label, series, step in (("stick-slip 18 s at 1 kHz", rpm, dt), ("stick-slip, 4 s window", rpm[-4000:], dt),
                                ("Rossler, 20,000 samples at 60 per period", x, dtr)):
        s = analyse(series, step).summary()
        print(f"  {label}: {s['regime']}, lambda {_fmt(s['max_lyapunov'], '+.4f')} 1/time unit, "
              f"K {_fmt(s['zero_one_K'], '.2f')}")
        cycle = s.get("limit_cycle")
        if cycle:
            print(f"    limit cycle: period {cycle['period_s']:.4g} s ({1 / cycle['period_s']:.3f} Hz), amplitude "
                  f"{cycle['amplitude']:.4g}, cycle-to-cycle variation {cycle['variation_percent']:.2f} %")
        print("    " + "\n    ".join(s["reasons"]))


def _tangent_lorenz(u, v):
    x, y, z = u
    a, b, c = v
    return (np.array([10 * (y - x), x * (28 - z) - y, x * y - 8 / 3 * z]),
            np.array([10 * (b - a), (28 - z) * a - b - x * c, y * a + x * b - 8 / 3 * c]))


def _tangent_chua(u, v):
    x, y, z = u
    a, b, c = v
    m0, m1 = -8 / 7, -5 / 7
    f = m1 * x + 0.5 * (m0 - m1) * (np.abs(x + 1) - np.abs(x - 1))
    slope = np.where(np.abs(x) < 1, m0, m1)
    return (np.array([9 * (y - x - f), x - y + z, -100 / 7 * y]),
            np.array([9 * (b - a - slope * a), a - b + c, -100 / 7 * b]))


def _tangent_ueda(u, v):
    x, y, phase = u
    a, b, _ = v
    return (np.array([y, -0.05 * y - x ** 3 + 7.5 * np.sin(phase), np.ones_like(x)]),
            np.array([b, -0.05 * b - 3 * x * x * a, np.zeros_like(a)]))


def _tangent_rossler(u, v):
    x, y, z = u
    a, b, c = v
    return (np.array([-y - z, x + 0.2 * y, 0.2 + z * (x - 5.7)]),
            np.array([-b - c, a + 0.2 * b, z * a + (x - 5.7) * c]))


def finite_time_lambdas(rhs, u0, period, h, periods, n, seed=0) -> dict[int, np.ndarray]:
    """{P: finite-time lambda_max over P median periods of ``n`` trajectories}: RK4 of the state
    and a tangent vector (renormalised every 0.5 time units) after 300 time units of transient."""
    rng = np.random.default_rng(seed)
    u = np.asarray(u0, float)[:, None] + 1e-2 * rng.normal(size=(3, n))
    v = rng.normal(size=(3, n))
    if rhs is _tangent_ueda:
        u[2], v[2] = rng.uniform(0, 2 * np.pi, n), 0.0

    def step(u, v):
        k1 = rhs(u, v)
        k2 = rhs(u + h / 2 * k1[0], v + h / 2 * k1[1])
        k3 = rhs(u + h / 2 * k2[0], v + h / 2 * k2[1])
        k4 = rhs(u + h * k3[0], v + h * k3[1])
        return (u + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]), v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))
    for _ in range(int(300 / h)):
        u, v = step(u, v)
        v /= np.linalg.norm(v, axis=0)
    marks = {int(p * period / h): p for p in periods}
    logs, every, out = np.zeros(n), max(1, int(0.5 / h)), {}
    for i in range(1, max(marks) + 1):
        u, v = step(u, v)
        if i % every == 0:
            norm = np.linalg.norm(v, axis=0)
            logs, v = logs + np.log(norm), v / norm
        if i in marks:
            out[marks[i]] = (logs + np.log(np.linalg.norm(v, axis=0))) / (i * h)
    return out


def record_spread(args) -> None:
    """The spread of a record's own lambda: why lambda within 15 % cannot hold on every short record."""
    from drillstring_analysis.chaos.data import reference_series as rs
    systems = (("lorenz", _tangent_lorenz, (1, 1, 20), rs.LORENZ_PERIOD, 0.005),
               ("chua", _tangent_chua, (0.7, 0, 0), rs.CHUA_PERIOD, 0.01),
               ("ueda", _tangent_ueda, (2.5, 0, 0), rs.UEDA_PERIOD, 0.01),
               ("rossler", _tangent_rossler, (1, 1, 0), rs.ROSSLER_PERIOD, 0.01))
    print(f"finite-time lambda_max over a record, {args.trajectories} trajectories (RK4 tangent vector), against the literature")
    for name, rhs, u0, period, h in systems:
        ref = rs.BY_NAME[name].lambda_max
        for p, lam in sorted(finite_time_lambdas(rhs, u0, period, h, (50, 100, 150, 200), args.trajectories, args.seed).items()):
            e = lam / ref - 1
            print(f"  {name:8s} {p:4d} periods: mean {100 * e.mean():+5.1f} %, standard deviation {100 * e.std():4.1f} %, "
                  f"5-95 % {100 * np.percentile(e, 5):+5.1f} .. {100 * np.percentile(e, 95):+5.1f} %, "
                  f"within 15 %: {100 * np.mean(np.abs(e) <= 0.15):.0f} %", flush=True)


#: The flows whose records --own measures, and (periods run, samples per period, (periods analysed,
#: the latest ones, as _bench_system cuts the records at 40 per period)); 200 x 400 is 200 x 100's orbit.
OWN_RECORDS = (("lorenz", _tangent_lorenz), ("rossler", _tangent_rossler), ("chua", _tangent_chua),
               ("ueda", _tangent_ueda))
OWN_CASES = ((1000, 40, (200, 1000)), (200, 100, (200,)))


def own_lambda(sol, tangent, t0: float, t1: float, align: float = 50.0) -> float:
    """The finite-time lambda_max of one record's own orbit over [t0, t1]: the linearised
    equations integrated along the orbit's dense output (DOP853), the tangent vector aligned
    over ``align`` time units before t0 and renormalised every 5."""
    from scipy.integrate import solve_ivp
    edges = np.r_[np.arange(max(0.0, t0 - align), t1, 5.0), t1]
    v, total = np.array([1.0, 1.0, 0.0]) / np.sqrt(2), 0.0      # Ueda's third coordinate is its forcing phase
    for a, b in zip(edges[:-1], edges[1:]):
        v = solve_ivp(lambda t, w: tangent(sol.sol(t), w)[1], (a, b), v, method="DOP853", rtol=1e-9, atol=1e-12).y[:, -1]
        norm = np.linalg.norm(v)
        v /= norm
        total += np.log(norm) if a >= t0 - 1e-9 else 0.0
    return total / (t1 - t0)


def records_own_lambda(args) -> None:
    """Each benchmark record's own lambda against the literature: what an exact estimator would
    report, so a miss of the analysis splits into the record's spread and the estimator's bias."""
    from drillstring_analysis.chaos.data import reference_series as rs
    print(f"seed {args.seed}: finite-time lambda_max of each benchmark record's own orbit (linearised equations)")
    for name, tangent in OWN_RECORDS:
        if args.systems and name not in args.systems.split(","):
            continue
        series = rs.BY_NAME[name]
        for periods, rate, windows in OWN_CASES:
            sol, t = series.make(periods, rate, args.seed, trajectory=True)
            for window in windows:
                lam = own_lambda(sol, tangent, t[-1] - window / periods * (t[-1] - t[0]), t[-1])
                print(f"  {name:8s} last {window:4d} periods at {rate:3d} per period: {lam:.4f} "
                      f"({100 * (lam / series.lambda_max - 1):+5.1f} % from {series.lambda_max})", flush=True)


def _fmt(value, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def _pct(value, ref) -> str:
    """An estimate as its error against the literature, 10 wide (NaN / None: n/a)."""
    return f"{'n/a':>10s}" if value is None or not np.isfinite(value) else f"{100 * (value / ref - 1):+9.1f}%"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=50_000)
    parser.add_argument("--speed", action="store_true", help="time the analysis instead")
    parser.add_argument("--sweep", action="store_true", help="run the Fig. 4.9d agreement sweep instead")
    parser.add_argument("--seed", type=int, default=0, help="seed of the labelled series")
    parser.add_argument("--rpm", default="40:60:0.4")
    parser.add_argument("--revolutions", type=float, default=600.0)
    parser.add_argument("--snr-db", type=float, default=30.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--spread", action="store_true", help="the spread of a record's own lambda instead")
    parser.add_argument("--save", help="labelled benchmark: also write every case's summary to this JSON file")
    parser.add_argument("--own", action="store_true", help="each benchmark record's own lambda from its equations instead")
    parser.add_argument("--systems", default="", help="--own: only these systems (comma-separated)")
    parser.add_argument("--trajectories", type=int, default=100, help="--spread: trajectories per system")
    args = parser.parse_args()
    if args.own:
        records_own_lambda(args)
    elif args.spread:
        record_spread(args)
    elif args.sweep:
        sweep(args)
    elif args.speed:
        speed(args.samples)
    else:
        labelled(args)


if __name__ == "__main__":
    main()
