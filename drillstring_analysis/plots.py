"""Figures of the analysis results (matplotlib, non-interactive Agg backend).

Imported only by the executables that draw, so the libraries do not need matplotlib.
"""
from __future__ import annotations

from .bifurcation import SweepResult, diagram_points
from .operating_point import PointResult

__all__ = ["bifurcation_figure", "lyapunov_history_figure"]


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


def lyapunov_history_figure(point: PointResult, path: str) -> None:
    """Running lambda_max [1/s] against time [s] at one operating point; written to ``path``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(point.history_t, point.history[:, 0], lw=1.0)
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("running lambda_max [1/s]")
    ax.set_title(f"{point.rpm:g} rpm: lambda_max = {point.max_lyapunov:+.4f} 1/s ({point.regime})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
