"""Make the fixed series the data-path tests read (run once; the files are committed).

    python test/data/make_series.py

lorenz_xy.npz: Lorenz (sigma 10, rho 28, beta 8/3) x and y, 10,000 samples every 0.01 s after
a 20 s transient from (1, 1, 20), scipy DOP853 at rtol = atol = 1e-9, stored as float32.  A
chaotic orbit integrated for 120 s differs between CPUs, BLAS kernels and scipy builds after
~30 s (an error of 1e-16 grows as e^{0.9 t}), so a test that integrated it itself checked a
different trajectory on every machine; the tests that need one fixed Lorenz record read this
file instead (lambda, delay, Cao's dimension), the others assert what holds for any seed.
"""
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from drillstring_analysis.chaos.reference_systems import lorenz_rhs  # noqa: E402


def lorenz_xy(n=10_000, dt=0.01, transient=20.0):
    t = transient + np.arange(n) * dt
    sol = solve_ivp(lorenz_rhs, (0, t[-1]), [1.0, 1.0, 20.0], t_eval=t, method="DOP853", rtol=1e-9, atol=1e-9)
    return sol.y[0], sol.y[1]


def main():
    x, y = lorenz_xy()
    np.savez_compressed(HERE / "lorenz_xy.npz", x=x.astype(np.float32), y=y.astype(np.float32), dt=0.01)


if __name__ == "__main__":
    main()
