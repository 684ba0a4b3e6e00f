"""The ``--plot`` figure: divergence curves with their fitted regions, the 0-1 test's (p, q)
plane and K_c against c."""
from __future__ import annotations

import os

import numpy as np

from drillstring_sim.cli.plotting import pyplot, save_figure


def plot_result(result, path: str) -> None:
    fig, (ax_d, ax_pq, ax_k) = pyplot().subplots(1, 3, figsize=(15, 4.5))
    for c in result.curves:
        label = f"{c.method} m={c.dimension}" + (f" r={c.radius:.2g}" if c.radius else "")
        line, = ax_d.plot(c.t, c.s, lw=1, label=f"{label}: {c.slope:.3f} 1/s")
        if c.has_region:
            sel = (c.t >= c.region[0]) & (c.t <= c.region[1])
            fit = np.polyfit(c.t[sel], c.s[sel], 1)
            ax_d.plot(c.t[sel], np.polyval(fit, c.t[sel]), "--", color=line.get_color(), lw=2)
    ax_d.set(xlabel="time since closest approach [s]", ylabel="<ln separation> [-]",
             title=f"divergence: lambda_max = {result.max_lyapunov:.3f} 1/s")
    ax_d.legend(fontsize=7)
    zo = result.zero_one
    if zo is None:                                  # too few decimated samples for the 0-1 test
        ax_pq.set(title="0-1 test not run")
        ax_k.set(title=f"verdict: {result.verdict}")
        _save(fig, path)
        return
    ax_pq.plot(zo.p, zo.q, lw=0.5)
    ax_pq.set(xlabel="p(n) [signal units]", ylabel="q(n) [signal units]",
              title=f"0-1 test (p, q), {zo.n_points} samples, step {zo.step}")
    ax_k.plot(zo.c, zo.k_c, ".")
    ax_k.axhline(zo.k, color="k", lw=1, label=f"median K = {zo.k:.3f}")
    ax_k.set(xlabel="c [rad]", ylabel="K_c [-]", ylim=(-1.05, 1.05), title=f"verdict: {result.verdict}")
    ax_k.legend()
    _save(fig, path)


def _save(fig, path: str) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    save_figure(fig, path, dpi=100)
