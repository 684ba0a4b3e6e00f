"""Compile the numba kernels once and cache them, so that later processes start at once.

A process that compiles the kernels itself spends about a minute on it before its first step; every
later process loads numba's cached object code in a second or two. ``make build`` runs this for
the source tree and for the installed tree (numba caches next to each copy of the sources), so
that tests, nodes and sweep workers never compile.  The numbers do not depend on it: the
kernels use strict IEEE arithmetic (``forces.JIT``), so a fresh build and the cached one give
the same bits (``test_integrator.py`` checks it).

    python -m drillstring_analysis.cli.compile_kernels
"""
from __future__ import annotations

import time

import numpy as np

from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.dynamics.coupled_system import CoupledSystem
from drillstring_sim.integration.coupled_kernel import CoupledKernel
from drillstring_sim.integration.stepper import simulate
from drillstring_sim.integration.torsional_kernel import TorsionalKernel
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.model.presets import field_string
from drillstring_sim.realtime import load_kernels
from drillstring_sim.torsion.chain import nlc_2007_chain
from drillstring_sim.torsion.system import from_chain

from drillstring_analysis.chaos.data import analyse
from drillstring_analysis.drillstring.operating_point import AnalysisSettings, analyse_point

#: Just enough of each path to compile it: settling, section, tangent vectors, spectrum.
TINY = AnalysisSettings(settle_revolutions=3.0, intervals=3, poincare_revolutions=2,
                        spectrum_revolutions=1.0)


def compile_kernels(cfg: ModelConfig = ModelConfig()) -> None:
    """Run every compiled path once: batch analysis, each sampling mode, the live simulator."""
    analyse_point(cfg, 55.0, TINY)
    system = ModalSystem.from_config(cfg)
    for sampling in ("none", "steps", "rate", "revolution"):
        simulate(system, 55.0, revolutions=1.0, sampling=sampling)
    load_kernels(cfg)                                                     # the live lateral outputs
    chain = nlc_2007_chain()
    TorsionalKernel(from_chain(chain)).run(np.zeros(chain.dim), 10.0, np.eye(chain.dim))
    coupled = CoupledSystem.from_config(field_string(friction_velocity="slip"), 60.0)
    run = CoupledKernel(coupled).run(coupled.initial_state(), 1.0, np.eye(coupled.tangent_size)[:, :1],
                                     sample_dt_s=0.5)
    coupled.rhs(run.z_end, run.flags_end, run.flags_end[2])
    coupled.wall_moments(run.z_end, run.flags_end)
    load_kernels(field_string(friction_velocity="slip"), 60.0)          # the live coupled outputs
    cycle = np.sin(0.3 * np.arange(2000)) + 0.1 * np.random.default_rng(0).normal(size=2000)
    analyse(cycle, 0.01)                                                  # the data path's divergence curves


def main() -> int:
    start = time.perf_counter()
    compile_kernels()
    print(f"compile_kernels: numba kernels cached in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
