"""Figures of the analysis results (matplotlib, non-interactive Agg backend).

Imported only by the executables that draw, so the libraries do not need matplotlib.  The
folder for every figure of the package (``data_chaos.py``: the data path's figure).  May import:
matplotlib, ``drillstring_sim.model``, ``drillstring_analysis.studies`` and ``.drillstring``
results.  Public names: ``bifurcation_figure``, ``grid_figures``.
"""
from __future__ import annotations

import functools
import inspect
import math
from pathlib import Path

import numpy as np

from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.studies.bifurcation import SweepResult, diagram_points

__all__ = ["bifurcation_figure", "grid_figures", "axis_label"]


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def bifurcation_figure(result: SweepResult, path: str) -> None:
    """Bifurcation diagram (midspan v_x on the Poincare section [m/s] vs the parameter) above
    lambda_max [1/s] vs the parameter, with the chaos onset marked; written to ``path``."""
    plt = _pyplot()
    xs, vx = diagram_points(result)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 7))
    ax1.plot(xs, vx, ",k", alpha=0.6)
    ax1.set_ylabel("midspan v_x on section [m/s]")
    ax1.set_title("Bifurcation diagram")
    ax2.plot(result.values, result.max_lyapunov, "o-", ms=3)
    ax2.axhline(0.0, color="grey", lw=0.8)
    onset = result.onset().value
    if onset is not None:
        for ax in (ax1, ax2):
            ax.axvline(onset, color="r", lw=0.8, ls="--")
    ax2.set_ylabel("lambda_max [1/s]")
    ax2.set_xlabel(result.spec.param)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@functools.lru_cache(maxsize=None)
def field_unit(name: str) -> str:
    """Unit of a configuration field, read from its comment in ModelConfig ('' if none)."""
    if name == "rpm":
        return "rev/min"
    for line in inspect.getsource(ModelConfig).splitlines():
        if line.strip().startswith(f"{name}:") and "#" in line:
            unit = line.split("#", 1)[1].split(",")[0].strip()
            return "" if unit == "-" or " " in unit else unit
    return ""


def axis_label(name: str) -> str:
    unit = field_unit(name)
    return f"{name} [{unit}]" if unit else name


# --- figures of a parameter grid (drillstring_analysis.studies.sweep.GridResult) ----------------------------------------------------------------------------------------------
MAX_PANELS = 12
REGIME_COLOURS = {"period-1": "#1f77b4", "quasi-periodic": "#2ca02c", "chaotic": "#d62728"}


def regime_colour(regime: str) -> str:
    if regime in REGIME_COLOURS:
        return REGIME_COLOURS[regime]
    return "#9467bd" if regime.startswith("period-") else "#7f7f7f"


def line_title(line: dict) -> str:
    return ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in line.items()) or "base"


def grid_figures(result, directory: Path) -> list[Path]:
    """Bifurcation diagrams, lambda_max vs rpm and, with grid parameters, onset vs the first
    parameter and the regime map rpm x first parameter."""
    plt = _pyplot()

    paths = [plot_bifurcation(result, directory / "bifurcation.png", plt),
             plot_lyapunov(result, directory / "lyapunov.png", plt)]
    if result.grid.params:
        paths += [plot_onset(result, directory / "onset.png", plt),
                  plot_regime_map(result, directory / "regime_map.png", plt)]
    return paths


def _panels(plt, n: int, width: float = 4.2, height: float = 3.0):
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def plot_bifurcation(result, path: Path, plt) -> Path:
    """Midspan transverse velocity v_x2 on the Poincare section vs rpm (the thesis's diagram)."""
    lines = result.grid.lines()[:MAX_PANELS]
    fig, axes = _panels(plt, len(lines))
    for j, (ax, line) in enumerate(zip(axes, lines)):
        sweep = result.line_result(j)
        ax.plot(*diagram_points(sweep), ".", color="k", ms=1.5, alpha=0.6)
        onset, _ = sweep.onset()
        if onset is not None:
            ax.axvline(onset, color="r", lw=0.8, ls="--", label=f"onset {onset:g} rpm")
            ax.legend(loc="upper left", fontsize=7)
        ax.set_title(line_title(line), fontsize=9)
        ax.set_xlabel("rpm [rev/min]")
        ax.set_ylabel("midspan v_x2 on section [m/s]")
    fig.suptitle("Bifurcation diagram (Poincare section, once per revolution)")
    return _save(fig, path, plt)


def plot_lyapunov(result, path: Path, plt) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for j, line in enumerate(result.grid.lines()[:MAX_PANELS]):
        sweep = result.line_result(j)
        ax.plot(sweep.values, sweep.max_lyapunov, "o-", ms=2.5, lw=1, label=line_title(line))
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_xlabel("rpm [rev/min]")
    ax.set_ylabel("lambda_max [1/s]")
    if result.grid.params:
        ax.legend(fontsize=7)
    ax.set_title("Largest Lyapunov exponent")
    return _save(fig, path, plt)


def _split_lines(result):
    """{values of the other parameters: [(first parameter value, line index)]}."""
    groups: dict = {}
    for j, line in enumerate(result.grid.lines()):
        values = list(line.values())
        groups.setdefault(tuple(values[1:]), []).append((values[0], j))
    return groups


def plot_onset(result, path: Path, plt) -> Path:
    name = result.grid.names[0]
    onsets = result.lines_summary()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for rest, members in list(_split_lines(result).items())[:MAX_PANELS]:
        xs = [x for x, j in members if onsets[j]["onset_rpm"] is not None]
        ys = [onsets[j]["onset_rpm"] for x, j in members if onsets[j]["onset_rpm"] is not None]
        label = line_title(dict(zip(result.grid.names[1:], rest))) if rest else None
        ax.plot(xs, ys, "o-", label=label)
    ax.set_xlabel(axis_label(name))
    ax.set_ylabel("chaos onset [rev/min]")
    ax.set_title("Chaos onset (first upward zero crossing of lambda_max); lines without onset omitted",
                 fontsize=9)
    if len(result.grid.names) > 1:
        ax.legend(fontsize=7)
    return _save(fig, path, plt)


def plot_regime_map(result, path: Path, plt) -> Path:
    from matplotlib.patches import Patch
    name = result.grid.names[0]
    rpms = np.array(result.grid.rpms)
    groups = list(_split_lines(result).items())[:MAX_PANELS]
    fig, axes = _panels(plt, len(groups), width=5.0, height=3.6)
    seen = {}
    for ax, (rest, members) in zip(axes, groups):
        for row, (value, j) in enumerate(members):
            for i, rpm in enumerate(rpms):
                p = result.results.get((j, i))
                if p is None:
                    continue
                colour = regime_colour(p.regime)
                seen[p.regime] = colour
                width = np.min(np.diff(np.sort(rpms))) if len(rpms) > 1 else 1.0
                ax.add_patch(plt.Rectangle((rpm - width / 2, row - 0.5), width, 1.0, color=colour, lw=0))
        ax.set_xlim(rpms.min() - 0.5, rpms.max() + 0.5)
        ax.set_ylim(-0.5, len(members) - 0.5)
        ax.set_yticks(range(len(members)), [f"{v:g}" if isinstance(v, float) else str(v) for v, _ in members])
        ax.set_xlabel("rpm [rev/min]")
        ax.set_ylabel(axis_label(name))
        ax.set_title(line_title(dict(zip(result.grid.names[1:], rest))) if rest else "Regime map", fontsize=9)
    fig.legend(handles=[Patch(color=c, label=r) for r, c in sorted(seen.items())], loc="upper right", fontsize=8)
    return _save(fig, path, plt)


def _save(fig, path: Path, plt) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
