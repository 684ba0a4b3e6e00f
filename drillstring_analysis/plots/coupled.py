"""The coupled model's figures at the field preset (issue 20, item 5): the regime map over
WOB x rpm, a stick-slip cycle's bit speed and torque, lambda_max over rpm.  The data come from
:mod:`drillstring_analysis.studies.coupled_map`."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from drillstring_sim.cli.plotting import pyplot, save_figure
from drillstring_sim.torsion.system import rpm_to_rad_s

from drillstring_analysis.studies.coupled_map import REGIMES, stick_slip_boundary

#: One colour per regime word, in REGIMES order.
COLOURS = ("#4c9a2a", "#d62728", "#1f77b4", "#9467bd", "#ff7f0e")


def regime_map_figure(points, chaos_growth: float, path: Path) -> None:
    """Regimes on the (rpm, WOB) grid (cells at the grid's indices, labelled with its values),
    the stick-slip boundary (lowest WOB with stick-slip per rpm) as a line, and a cross on every
    point whose twin runs diverged (``twin_growth >= chaos_growth``) whatever its word."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    wobs, rpms = sorted({p.wob_kn for p in points}), sorted({p.rpm for p in points})
    grid = np.zeros((len(wobs), len(rpms)))
    for p in points:
        grid[wobs.index(p.wob_kn), rpms.index(p.rpm)] = REGIMES.index(p.regime)
    fig, ax = pyplot().subplots(figsize=(9.0, 5.0))
    ax.imshow(grid, origin="lower", cmap=ListedColormap(COLOURS), vmin=-0.5, vmax=len(REGIMES) - 0.5,
              aspect="auto")
    _boundary_line(ax, [(rpms.index(r), wobs.index(w) - 0.5) for r, w in stick_slip_boundary(points).items()
                        if w is not None])
    twins = [(rpms.index(p.rpm), wobs.index(p.wob_kn)) for p in points if p.twin_growth >= chaos_growth]
    if twins:
        ax.plot(*zip(*twins), "kx", ms=7, label="twin runs diverge")
    ax.set_xticks(range(len(rpms)), [f"{r:g}" for r in rpms])
    ax.set_yticks(range(len(wobs)), [f"{w:g}" for w in wobs])
    ax.set(xlabel="surface speed [rpm]", ylabel="weight on bit [kN]",
           title="Coupled model, field preset: regime after the settle")
    handles = [Patch(color=c, label=r) for c, r in zip(COLOURS, REGIMES)] + ax.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    save_figure(fig, path, dpi=100)


def _boundary_line(ax, cells) -> None:
    """The lower edge of the stick-slip cells (column, edge height), joined column to column."""
    xs, ys = [], []
    for column, edge in cells:
        if xs and xs[-1] != column - 0.5:     # a column without stick-slip breaks the line
            xs.append(np.nan), ys.append(np.nan)
        xs += [column - 0.5, column + 0.5]
        ys += [edge, edge]
    if xs:
        ax.plot(xs, ys, "k-", lw=2, label="stick-slip boundary")


def cycle_figure(cycle, path: Path) -> None:
    """Bit speed (with the set speed) and bit torque against time; stuck spans shaded."""
    fig, (top, bottom) = pyplot().subplots(2, 1, figsize=(8, 5.5), sharex=True)
    top.plot(cycle.t, cycle.bit_speed, lw=1.0)
    top.axhline(rpm_to_rad_s(cycle.rpm), color="grey", ls="--", lw=0.8, label="set speed")
    top.set(ylabel="bit speed [rad/s]", title=f"Stick-slip at {cycle.wob_kn:g} kN, {cycle.rpm:g} rpm"
            + (f" (period {cycle.period_s:.2f} s)" if cycle.period_s else ""))
    top.legend(loc="upper right", fontsize=8)
    bottom.plot(cycle.t, 1e-3 * cycle.bit_torque, lw=1.0, color="C3")
    bottom.set(xlabel="time after the settle [s]", ylabel="bit torque [kN m]")
    for ax in (top, bottom):
        ax.fill_between(cycle.t, 0, 1, where=cycle.stuck, transform=ax.get_xaxis_transform(), color="grey",
                        alpha=0.2, lw=0)
    save_figure(fig, path, dpi=100)


def lyapunov_figure(points, path: Path) -> None:
    """lambda_max with its confidence interval against rpm."""
    rpm = np.array([p.rpm for p in points])
    lam = np.array([p.max_lyapunov for p in points])
    # An undefined interval (too few intervals) is drawn without a bar.
    err = np.array([[0.0 if p.ci_low is None else p.max_lyapunov - p.ci_low for p in points],
                    [0.0 if p.ci_high is None else p.ci_high - p.max_lyapunov for p in points]])
    fig, ax = pyplot().subplots(figsize=(6, 3.8))
    ax.errorbar(rpm, lam, yerr=err, fmt="o-", capsize=4)
    ax.axhline(0, color="grey", lw=0.8)
    wob = points[0].wob_kn if points else 0.0
    ax.set(xlabel="surface speed [rpm]", ylabel="λ_max [1/s]", title=f"λ_max at {wob:g} kN (95 % interval)")
    save_figure(fig, path, dpi=100)
