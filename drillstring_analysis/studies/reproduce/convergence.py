"""Tables 4.3-4.5: lambda_max at 55 rpm against settling time, number and length of intervals."""
from __future__ import annotations

import numpy as np

from .markdown import Report, fmt, table
from .runner import Level

HEADERS = ["thesis λ_max [1/s]", "package λ_max [1/s]", "Δ"]


def add_convergence_sections(rep: Report, level: Level, results: dict) -> None:
    from drillstring_analysis.plots.reproduction import convergence_figure
    rep.add("## Tables 4.3-4.5 — λ_max convergence at 55 rpm (μ_b = 0.1)\n\nThe published values are not in "
            "the excerpt; the thesis column is left for a later comparison.")
    t43 = [(g.grid.settings.settle_revolutions, g.results[(0, 0)].max_lyapunov) for g in results["table_4_3"]]
    rep.add("### Table 4.3 — vs settling time N_s (N_t = 200, Δt = 0.1 rev)\n\n"
            + table(["N_s [rev]", *HEADERS], [[fmt(ns, 0), "", fmt(lam), "—"] for ns, lam in t43]))
    p44 = results["table_4_4"][0].results[(0, 0)]
    t44 = [(nt, float(p44.history[nt - 1, 0])) for nt in level.table_intervals]
    rep.add(f"### Table 4.4 — vs number of intervals N_t (N_s = {level.settle_revolutions:g}, Δt = 0.1 rev)\n\n"
            + table(["N_t", *HEADERS], [[nt, "", fmt(lam), "—"] for nt, lam in t44]))
    t45 = [(g.grid.settings.interval_revolutions, g.results[(0, 0)].max_lyapunov) for g in results["table_4_5"]]
    rep.add(f"### Table 4.5 — vs interval length Δt (N_s = {level.settle_revolutions:g}, N_t = {level.intervals})\n\n"
            + table(["Δt [rev]", *HEADERS], [[fmt(dt, 2), "", fmt(lam), "—"] for dt, lam in t45]))
    for name, data, xlabel in (("table_4_3", t43, "N_s [rev]"), ("table_4_4", t44, "N_t"),
                               ("table_4_5", t45, "Δt [rev]")):
        convergence_figure(*zip(*data), xlabel, name.replace("_", " ").title(), rep.fig_dir / f"{name}.png")
        rep.figure(rep.fig_dir / f"{name}.png", f"λ_max at 55 rpm vs {xlabel}")
    rep.add(convergence_discussion(t43, t44, t45))


def convergence_discussion(t43, t44, t45) -> str:
    def spread(data):
        v = np.array([lam for _, lam in data])
        return (v.max() - v.min()) / abs(v[-1]) if len(v) and v[-1] else float("nan")
    return (f"Relative spread (max − min over the last value): {spread(t43):.2f} over N_s, {spread(t44):.2f} "
            f"over N_t, {spread(t45):.2f} over Δt. λ_max of a chaotic attractor is a time average, so finite "
            "runs scatter around it; the thesis settled on N_s = 2000, N_t = 500, Δt = 0.1 rev from these "
            "studies, and λ_max stays positive throughout here where it does.")
