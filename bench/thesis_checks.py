"""Checks of the model against the thesis's Lyapunov/bifurcation results (not a test suite:
its output goes into the closing note).

    python bench/thesis_checks.py                       # all parts (long: ~10-20 min)
    python bench/thesis_checks.py --part points --part tables
    python bench/thesis_checks.py --part modes --all-modes --json-out modes.json

Parts (``--part``, repeatable or comma-separated; default all):

sweeps  Fig. 4.9 (a)-(d): rpm 40..60 step 0.4, independent starts from rest, thesis defaults
        (N_s = 2000, N_t = 500, Delta t = 0.1 rev), with (a) drag off, friction off -> thesis
        onset 55.2 rpm; (b) drag only -> 52.8; (c) friction only -> 52.4; (d) both -> 49.6.
        Pass: measured onset within +-0.8 rpm (two sweep steps) of the thesis.
modes   Table 4.2: chaos onset with 10 modes at mu_b = 0.1 -> 51.6 rpm; with ``--all-modes``
        also 8, 9, 11, 12 modes (52.8, 52, 51.6, 51.6).
tables  Tables 4.3-4.5 at 55 rpm, mu_b = 0.1 (the excerpt does not reproduce their values, so
        ours are printed with their spread): lambda_max vs N_s (N_t = 200, Delta t = 0.1 rev),
        vs N_t (N_s = 2000, Delta t = 0.1 rev), vs Delta t (N_s = 2000, N_t = 500).
points  Figs. 4.15/4.16 (mu_b = 0.2): 45 rpm (lambda < 0, Poincare fixed point, single
        spectral peak at 0.75 Hz) and 55 rpm (lambda > 0, chaotic section, broad spectrum).

The model is the default configuration (``ModelConfig()``, thesis Table 3.1) plus the changes
named above; ``--set NAME=VALUE`` changes it for every part.  Smaller settings for a smoke
test: ``--rpm-range``, ``--settle-revolutions``, ``--intervals`` (sweeps, modes, points) and
``--table-ns``/``--table-nt``/``--table-dt``/``--table-settle``/``--table-intervals``.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

import _common  # noqa: F401,E402  (puts this checkout on sys.path)

from drillstring_analysis.chaos import poincare  # noqa: E402
from drillstring_analysis.studies.bifurcation import SweepSpec, default_workers, parse_range, run_sweep  # noqa: E402
from drillstring_analysis.studies.engine import Engine  # noqa: E402
from drillstring_analysis.drillstring.operating_point import AnalysisSettings, analyse_point  # noqa: E402
from drillstring_sim.model.config import ModelConfig, apply_overrides  # noqa: E402

PARTS = ("sweeps", "modes", "tables", "points")
ONSET_TOLERANCE_RPM = 0.8
#: Fig. 4.9: (label, configuration changes, thesis onset [rpm]).
FIG_4_9 = (("a", "no drag, no friction", {"drag": False, "friction": False}, 55.2),
           ("b", "drag only", {"drag": True, "friction": False}, 52.8),
           ("c", "friction only", {"drag": False, "friction": True}, 52.4),
           ("d", "drag and friction", {"drag": True, "friction": True}, 49.6))
#: Table 4.2: modes -> thesis onset [rpm] (mu_b = 0.1).
TABLE_4_2 = {8: 52.8, 9: 52.0, 10: 51.6, 11: 51.6, 12: 51.6}
TABLE_MU = 0.1
TABLE_RPM = 55.0


def log(msg: str) -> None:
    print(msg, flush=True)


def sign_string(values, lambdas) -> str:
    """'-' / '+' per sweep value in increasing order (a compact picture of the sweep)."""
    order = np.argsort(values)
    return "".join("+" if lambdas[i] > 0 else "-" for i in order)


# --- (i)/(ii) onset sweeps -----------------------------------------------------------------------
def onset_sweep(cfg: ModelConfig, rpms, settings: AnalysisSettings, workers: int) -> dict:
    t0 = time.perf_counter()
    result = run_sweep(SweepSpec(cfg, "rpm", tuple(rpms), settings=settings), workers=workers)
    onset, confirmed = result.onset()
    lam = result.max_lyapunov
    positive = [float(v) for v, l in zip(result.values, lam) if l > 0]
    return {"onset_rpm": onset, "onset_confirmed": confirmed,
            "first_positive_rpm": min(positive) if positive else None,
            "signs": sign_string(result.values, lam),
            "rpm": [float(v) for v in result.values], "max_lyapunov": [float(v) for v in lam],
            "regimes": [p.regime for p in result.points], "wall_time_s": time.perf_counter() - t0}


def judge(measured, thesis) -> dict:
    ok = measured is not None and abs(measured - thesis) <= ONSET_TOLERANCE_RPM + 1e-9
    return {"thesis_onset_rpm": thesis, "difference_rpm": None if measured is None else measured - thesis,
            "pass": bool(ok)}


def part_sweeps(base: ModelConfig, rpms, settings, workers) -> dict:
    out = {}
    for label, name, changes, thesis in FIG_4_9:
        log(f"[sweeps] Fig. 4.9{label} ({name}): {len(rpms)} values ...")
        res = onset_sweep(base.replace(**changes), rpms, settings, workers)
        res.update(judge(res["onset_rpm"], thesis), description=name, changes=changes)
        out[label] = res
        log(f"[sweeps] Fig. 4.9{label}: onset {res['onset_rpm']} rpm (thesis {thesis}) "
            f"{'PASS' if res['pass'] else 'FAIL'}  signs {res['signs']}  ({res['wall_time_s']:.0f} s)")
    return out


def part_modes(base: ModelConfig, rpms, settings, workers, all_modes: bool) -> dict:
    out = {}
    for modes in (sorted(TABLE_4_2) if all_modes else [10]):
        thesis = TABLE_4_2[modes]
        log(f"[modes] {modes} modes, mu_b = {TABLE_MU}: {len(rpms)} values ...")
        res = onset_sweep(base.replace(modes=modes, friction_coefficient=TABLE_MU), rpms, settings, workers)
        res.update(judge(res["onset_rpm"], thesis))
        out[str(modes)] = res
        log(f"[modes] {modes} modes: onset {res['onset_rpm']} rpm (thesis {thesis}) "
            f"{'PASS' if res['pass'] else 'FAIL'}  signs {res['signs']}  ({res['wall_time_s']:.0f} s)")
    return out


# --- (iii) Tables 4.3-4.5 -----------------------------------------------------------------------------
def _point(job):
    cfg, rpm, settings = job
    r = analyse_point(cfg, rpm, settings)
    return {"max_lyapunov": r.max_lyapunov, "history": r.history[:, 0].tolist(), "regime": r.regime,
            "converged": bool(r.converged), "convergence": float(r.convergence), "wall_time_s": r.wall_time_s}


def parallel_map(fn, jobs, workers):
    """``fn`` over ``jobs`` in order, on the sweep engine (the sweeps' own parallel path;
    one worker or one job: in this process)."""
    with Engine(workers=0 if workers <= 1 or len(jobs) <= 1 else workers) as engine:
        return engine.map(fn, jobs)


def spread(values) -> float:
    """(max - min) / |last| of a study's lambda values."""
    v = np.asarray(values, dtype=float)
    return float((v.max() - v.min()) / abs(v[-1])) if len(v) and v[-1] != 0 else float("nan")


def part_tables(base: ModelConfig, ns_list, nt_list, dt_list, settle, intervals, workers,
                studies=("ns", "nt", "dt")) -> dict:
    cfg = base.replace(friction_coefficient=TABLE_MU)
    out = {}
    if "ns" in studies:
        out["4.3_settle"] = table_settle(cfg, ns_list, workers)
    if "nt" in studies:
        out["4.4_intervals"] = table_intervals(cfg, nt_list, settle)
    if "dt" in studies:
        out["4.5_interval_length"] = table_interval_length(cfg, dt_list, settle, intervals, workers)
    for key, study in out.items():
        axis = next(k for k in ("N_s", "N_t", "dt_rev") if isinstance(study[k], list))
        log(f"[tables] {key}: " + ", ".join(f"{axis}={x:g}: {l:+.4f}" for x, l in zip(study[axis], study["max_lyapunov"]))
            + f"  (spread {study['spread']:.2f} of the last value)")
    return out


def table_settle(cfg, ns_list, workers) -> dict:
    """Table 4.3: lambda_max vs N_s (N_t = 200, Delta t = 0.1 rev)."""
    jobs = [(cfg, TABLE_RPM, AnalysisSettings(settle_revolutions=ns, intervals=200, interval_revolutions=0.1,
                                              poincare_revolutions=0)) for ns in ns_list]
    log(f"[tables] 4.3: lambda vs N_s {ns_list} ...")
    res = parallel_map(_point, jobs, workers)
    return {"N_s": list(ns_list), "N_t": 200, "dt_rev": 0.1,
            "max_lyapunov": [r["max_lyapunov"] for r in res],
            "spread": spread([r["max_lyapunov"] for r in res])}


def table_intervals(cfg, nt_list, settle) -> dict:
    """Table 4.4: lambda_max vs N_t (N_s = settle, Delta t = 0.1 rev): one run of max(N_t)
    intervals; the estimate after N_t intervals is exactly that of a run of N_t intervals."""
    log(f"[tables] 4.4: lambda vs N_t {nt_list} (N_s = {settle}) ...")
    r = _point((cfg, TABLE_RPM, AnalysisSettings(settle_revolutions=settle, intervals=max(nt_list),
                                                 interval_revolutions=0.1, poincare_revolutions=0)))
    lam_nt = [r["history"][nt - 1] for nt in nt_list]
    return {"N_t": list(nt_list), "N_s": settle, "dt_rev": 0.1, "max_lyapunov": lam_nt,
            "spread": spread(lam_nt), "wall_time_s": r["wall_time_s"]}


def table_interval_length(cfg, dt_list, settle, intervals, workers) -> dict:
    """Table 4.5: lambda_max vs Delta t (N_s = settle, N_t = intervals)."""
    jobs = [(cfg, TABLE_RPM, AnalysisSettings(settle_revolutions=settle, intervals=intervals,
                                              interval_revolutions=dt, poincare_revolutions=0)) for dt in dt_list]
    log(f"[tables] 4.5: lambda vs Delta t {dt_list} rev (N_s = {settle}, N_t = {intervals}) ...")
    res = parallel_map(_point, jobs, workers)
    return {"dt_rev": list(dt_list), "N_s": settle, "N_t": intervals,
            "max_lyapunov": [r["max_lyapunov"] for r in res],
            "spread": spread([r["max_lyapunov"] for r in res])}


# --- (iv) Figs. 4.15 / 4.16 ---------------------------------------------------------------------------
def part_points(base: ModelConfig, settings: AnalysisSettings, workers) -> dict:
    settings = AnalysisSettings(settle_revolutions=settings.settle_revolutions, intervals=settings.intervals,
                                interval_revolutions=settings.interval_revolutions,
                                poincare_revolutions=settings.poincare_revolutions, spectrum_revolutions=200.0)
    out = {}
    results = parallel_map(_full_point, [(base, rpm, settings) for rpm in (45.0, 55.0)], workers)
    for rpm, res in zip((45.0, 55.0), results):
        out[f"{rpm:g}"] = res
    p45, p55 = out["45"], out["55"]
    p45["pass"] = bool(p45["max_lyapunov"] < 0 and p45["regime"] == "period-1" and p45["n_clusters"] == 1
                       and len(p45["peaks_hz"]) == 1 and abs(p45["peaks_hz"][0] - 0.75) <= 0.01)
    p55["pass"] = bool(p55["max_lyapunov"] > 0 and p55["regime"] == "chaotic"
                       and p55["breadth"] > 0.05 and p55["breadth"] > 10 * p45["breadth"])
    for rpm, p in out.items():
        log(f"[points] {rpm} rpm: lambda {p['max_lyapunov']:+.4f} 1/s, {p['regime']}, Poincare spread "
            f"{p['poincare_spread']:.2e} ({p['n_clusters']} clusters), peaks "
            f"{', '.join(f'{f:.4f}' for f in p['peaks_hz'][:3])} Hz, breadth {p['breadth']:.3g} "
            f"-> {'PASS' if p['pass'] else 'FAIL'}")
    return out


def _full_point(job):
    cfg, rpm, settings = job
    r = analyse_point(cfg, rpm, settings)
    cls = poincare.classify_poincare(r.poincare, max_lyapunov=r.max_lyapunov)
    return {"max_lyapunov": r.max_lyapunov, "regime": r.regime, "period": r.period,
            "poincare_spread": r.poincare_spread, "n_clusters": cls.n_clusters,
            "converged": bool(r.converged), "convergence": float(r.convergence),
            "peaks_hz": [p["freq_hz"] for p in r.spectrum["peaks"]], "breadth": r.spectrum["breadth"],
            "contact_fraction": r.contact_fraction, "wall_time_s": r.wall_time_s}


# --- command line -----------------------------------------------------------------------------------
def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v.strip()]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", action="append", default=[], help=f"one of {', '.join(PARTS)} (repeatable)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    parser.add_argument("--json-out", help="write every result to this JSON file")
    parser.add_argument("--all-modes", action="store_true", help="Table 4.2 with 8, 9, 11, 12 modes too")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="change the base configuration (repeatable)")
    parser.add_argument("--rpm-range", default="40:60:0.4", help="sweep values (start:stop:step or list)")
    parser.add_argument("--settle-revolutions", type=float, default=2000.0, help="N_s of sweeps/points")
    parser.add_argument("--intervals", type=int, default=500, help="N_t of sweeps/points")
    parser.add_argument("--tables", default="ns,nt,dt",
                        help="studies of the tables part: ns (Table 4.3), nt (4.4), dt (4.5)")
    parser.add_argument("--table-ns", default="500,1000,1500,2000,2500,3000", help="Table 4.3 N_s values")
    parser.add_argument("--table-nt", default="100,200,300,400,500,600,700,800,900,1000", help="Table 4.4 N_t values")
    parser.add_argument("--table-dt", default="0.05,0.1,0.2,0.5", help="Table 4.5 Delta t values [rev]")
    parser.add_argument("--table-settle", type=float, default=2000.0, help="N_s of Tables 4.4/4.5")
    parser.add_argument("--table-intervals", type=int, default=500, help="N_t of Table 4.5")
    args = parser.parse_args(argv)
    parts = [p.strip() for item in args.part for p in item.split(",") if p.strip()] or list(PARTS)
    unknown = set(parts) - set(PARTS)
    if unknown:
        parser.error(f"--part: unknown {', '.join(sorted(unknown))} (choose from {', '.join(PARTS)})")
    workers = default_workers() if args.workers is None else args.workers
    base = apply_overrides(ModelConfig(), args.set)
    rpms = parse_range(args.rpm_range, "--rpm-range")
    settings = AnalysisSettings(settle_revolutions=args.settle_revolutions, intervals=args.intervals)
    report = {"config": base.to_dict(), "settings": {"rpm": rpms, "settle_revolutions": args.settle_revolutions,
                                                      "intervals": args.intervals, "workers": workers}}
    wall0 = time.perf_counter()
    if "points" in parts:
        report["points"] = part_points(base, settings, workers)
    if "tables" in parts:
        report["tables"] = part_tables(base, [int(v) for v in floats(args.table_ns)],
                                       [int(v) for v in floats(args.table_nt)], floats(args.table_dt),
                                       args.table_settle, args.table_intervals, workers,
                                       studies=[v.strip() for v in args.tables.split(",")])
    if "modes" in parts:
        report["modes"] = part_modes(base, rpms, settings, workers, args.all_modes)
    if "sweeps" in parts:
        report["sweeps"] = part_sweeps(base, rpms, settings, workers)
    report["wall_time_s"] = time.perf_counter() - wall0

    log("\n=== summary ===")
    for label, res in report.get("sweeps", {}).items():
        log(f"Fig. 4.9{label} {res['description']:<20} onset {str(res['onset_rpm']):>6} rpm  thesis "
            f"{res['thesis_onset_rpm']:>5}  {'PASS' if res['pass'] else 'FAIL'} (+-{ONSET_TOLERANCE_RPM})")
    for modes, res in report.get("modes", {}).items():
        log(f"Table 4.2 {modes:>2} modes, mu_b {TABLE_MU}  onset {str(res['onset_rpm']):>6} rpm  thesis "
            f"{res['thesis_onset_rpm']:>5}  {'PASS' if res['pass'] else 'FAIL'} (+-{ONSET_TOLERANCE_RPM})")
    for key, study in report.get("tables", {}).items():
        log(f"Table {key}: lambda_max {', '.join(f'{l:+.3f}' for l in study['max_lyapunov'])} 1/s "
            f"(spread {study['spread']:.2f})")
    for rpm, p in report.get("points", {}).items():
        log(f"{rpm} rpm: lambda {p['max_lyapunov']:+.4f} 1/s, {p['regime']}, peaks "
            f"{', '.join(f'{f:.3f}' for f in p['peaks_hz'][:2])} Hz, breadth {p['breadth']:.3g}  "
            f"{'PASS' if p['pass'] else 'FAIL'}")
    log(f"wall time {report['wall_time_s']:.0f} s")
    if args.json_out:
        with open(args.json_out, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2)
        log(f"results written to {args.json_out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
