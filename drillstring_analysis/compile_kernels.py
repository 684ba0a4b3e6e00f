"""Compile the numba kernels once and cache them, so that every later process loads the same code.

Why this exists: the first process that compiles a kernel keeps its own in-memory build while
every later process loads numba's cached object code, and the two can differ in the last bit
of a floating-point sum (fast-math lets the compiler reassociate). On a chaotic orbit that bit
grows, so a parallel sweep (worker processes) would not equal a serial run made in the process
that compiled first. Compiling here, in a process that then exits, makes every later process --
tests, nodes, sweep workers -- load one cached build. ``make build`` runs this for the source
tree and for the installed tree (numba caches next to each copy of the sources); about 20 s
the first time, a second or two when the cache is current.

    python -m drillstring_analysis.compile_kernels
"""
from __future__ import annotations

import time

from drillstring_sim.config import ModelConfig
from drillstring_sim.dynamics import ModalSystem
from drillstring_sim.integrator import simulate
from drillstring_sim.sim_core import SimulationCore

from .operating_point import AnalysisSettings, analyse_point

#: Just enough of each path to compile it: settling, section, tangent vectors, spectrum.
TINY = AnalysisSettings(settle_revolutions=3.0, intervals=3, poincare_revolutions=2,
                        spectrum_revolutions=1.0)


def compile_kernels(cfg: ModelConfig = ModelConfig()) -> None:
    """Run every compiled path once: batch analysis, each sampling mode, the live simulator."""
    analyse_point(cfg, 55.0, TINY)
    system = ModalSystem.from_config(cfg)
    for sampling in ("none", "steps", "rate", "revolution"):
        simulate(system, 55.0, revolutions=1.0, sampling=sampling)
    core = SimulationCore(cfg)
    core.contact_forces(core.run_until(0.2))


def main() -> int:
    start = time.perf_counter()
    compile_kernels()
    print(f"compile_kernels: numba kernels cached in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
