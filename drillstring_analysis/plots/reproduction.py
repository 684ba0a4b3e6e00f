"""The figures of the ``reproduce`` report drawn from its own data: the case study of Figs.
4.15-4.16 and the lambda_max convergence plots of Tables 4.3-4.5 (the grid figures are
:func:`drillstring_analysis.plots.grid_figures`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from drillstring_sim.cli.plotting import pyplot, save_figure


def case_figure(points: dict, records: dict, path: Path) -> None:
    """Per rpm (``points``: rpm -> PointResult, ``records``: rpm -> its ``CaseRecord``): time
    response, Poincare map, spectrum and lambda_max convergence in one row."""
    fig, axes = pyplot().subplots(len(points), 4, figsize=(17, 3.6 * len(points)), squeeze=False)
    for row, (rpm, p) in zip(axes, points.items()):
        rec = records[rpm]
        shown = rec.t <= rec.t[0] + 30.0
        row[0].plot(rec.t[shown] - rec.t[0], 1e3 * rec.x[shown], lw=0.8)
        row[0].set(xlabel="time [s]", ylabel="midspan x_2 [mm]", title=f"{rpm:g} rpm: time response")
        row[1].plot(1e3 * p.poincare[:, 0], p.poincare[:, 2], ".", ms=2)
        row[1].set(xlabel="midspan x_2 on section [mm]", ylabel="midspan v_x2 on section [m/s]",
                   title=f"Poincare map ({len(p.poincare)} revolutions)")
        row[2].semilogy(rec.freqs_hz, np.maximum(rec.amplitude, 1e-12) * 1e3, lw=0.8)
        row[2].set(xlim=(0, 5), xlabel="frequency [Hz]", ylabel="amplitude [mm]", title="spectrum of x_2")
        row[3].plot(p.history_t, p.history[:, 0], lw=0.9)
        row[3].axhline(0, color="grey", lw=0.8)
        row[3].set(xlabel="time [s]", ylabel="running λ_max [1/s]",
                   title=f"λ_max = {p.max_lyapunov:+.4f} 1/s ({p.regime})")
    save_figure(fig, path, dpi=100)


def convergence_figure(xs, lams, xlabel: str, title: str, path: Path) -> None:
    """lambda_max at 55 rpm [1/s] against one run setting."""
    fig, ax = pyplot().subplots(figsize=(6, 3.8))
    ax.plot(xs, lams, "o-")
    ax.set(xlabel=xlabel, ylabel="λ_max at 55 rpm [1/s]", title=title)
    save_figure(fig, path, dpi=100)
