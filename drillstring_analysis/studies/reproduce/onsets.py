"""The onset sections: Table 4.2 (retained modes) and Fig. 4.9 (the four force cases)."""
from __future__ import annotations

from .markdown import ONSET_HEADERS, Report, onset_row, onset_rows, table
from .thesis import FIG_4_9, TABLE_4_2


def add_table_4_2(rep: Report, result, step: float) -> None:
    rows, deltas = onset_rows(result, "modes", TABLE_4_2, step)
    rep.add("## Table 4.2 — chaos onset vs retained modes (μ_b = 0.1)\n\n" + table(["modes"] + ONSET_HEADERS, rows))
    figs = rep.grid_figures(result, "table_4_2")
    rep.figure(figs["lyapunov"], "λ_max vs rpm for 8-12 retained modes (μ_b = 0.1)")
    rep.add(onset_discussion(deltas, step, "mode counts"))


def add_fig_4_9(rep: Report, result, step: float) -> None:
    lines = result.lines_summary()
    rows, deltas = [], []
    for panel, desc, changes, thesis in FIG_4_9:
        line = next(ln for ln in lines if ln["parameters"] == changes)
        deltas.append(None if line["onset_rpm"] is None else line["onset_rpm"] - thesis)
        rows.append(onset_row(f"({panel}) {desc}", thesis, line, step))
    rep.add("## Fig. 4.9 — the four nonlinear-force cases\n\n" + table(["case"] + ONSET_HEADERS, rows))
    figs = rep.grid_figures(result, "fig_4_9")
    rep.figure(figs["bifurcation"], "Fig. 4.9 (a)-(d): midspan v_x2 on the Poincaré section vs rpm")
    rep.figure(figs["lyapunov"], "λ_max vs rpm for the four force cases")
    rep.add(onset_discussion(deltas, step, "force cases"))


def onset_discussion(deltas, step: float, what: str) -> str:
    known = [d for d in deltas if d is not None]
    if not known:
        return "No onset was found in the range: see the λ_max plot."
    worst = max(abs(d) for d in known)
    missing = len(deltas) - len(known)
    text = (f"Across the {len(deltas)} {what} the largest onset difference is {worst:.1f} rpm "
            f"({worst / step:.1f} sweep steps)")
    text += f"; {missing} case(s) show no onset in the range." if missing else "."
    if worst <= step + 1e-9:
        text += " That is within the sweep's resolution."
    else:
        text += (" Beyond one step the difference is real at these settings: near the onset λ_max is small "
                 "and the attractor can take longer to settle than N_s, and coexisting attractors make the "
                 "first crossing depend on the start (here every point starts from rest, as in the thesis).")
    return text
