"""Two threads integrating two systems in one process: the kernels release the GIL.

    python bench/threads.py                    # 300 revolutions per run at 55 rpm
    python bench/threads.py --revolutions 100

Runs, in one process: one Stepper over the span (the baseline), then two Steppers over the
same span each, sequentially in one thread and concurrently in two threads (two systems: the
default model and one with mu_b = 0.1, like a sim node beside a forecast worker).  Prints the
throughput of two threads over one (target: close to 2 on 2 free cores).  Each measurement is
the best of ``--repeats``; on a machine shared with other work the ratio is lower than the
cores allow, so the load average is printed beside it.
"""
from __future__ import annotations

import argparse
import os
import threading
import time

import _common  # noqa: F401

from drillstring_sim.model.config import ModelConfig  # noqa: E402
from drillstring_sim.dynamics.modal_system import ModalSystem  # noqa: E402
from drillstring_sim.integration.stepper import Stepper  # noqa: E402

RPM = 55.0


def run(system: ModalSystem, revolutions: float) -> None:
    stepper = Stepper(system, RPM)
    stepper.advance(revolutions * 60.0 / RPM)


def timed(systems, revolutions: float, threaded: bool) -> float:
    start = time.perf_counter()
    if threaded:
        threads = [threading.Thread(target=run, args=(s, revolutions)) for s in systems]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    else:
        for s in systems:
            run(s, revolutions)
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--revolutions", type=float, default=300.0, help="span of each run [rev]")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many measurements")
    args = parser.parse_args(argv)
    systems = [ModalSystem.from_config(ModelConfig()), ModalSystem.from_config(ModelConfig(friction_coefficient=0.1))]
    for s in systems:
        run(s, 2.0)                                              # compile / load the cache
    one = min(timed(systems[:1], args.revolutions, False) for _ in range(args.repeats))
    sequential = min(timed(systems, args.revolutions, False) for _ in range(args.repeats))
    threaded = min(timed(systems, args.revolutions, True) for _ in range(args.repeats))
    print(f"one system, one thread:   {one:.3f} s")
    print(f"two systems, one thread:  {sequential:.3f} s")
    print(f"two systems, two threads: {threaded:.3f} s")
    print(f"throughput, two threads over one: {sequential / threaded:.2f}x "
          f"(target close to 2; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
