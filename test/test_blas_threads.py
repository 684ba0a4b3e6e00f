"""The modal basis does not depend on how many BLAS threads a process has.

A threaded LAPACK (OpenBLAS under numpy 1.26) splits the eigen-solution's sums by the thread count;
``ModalSystem.from_config`` solves on one thread, so a serial run and a dask worker (one thread)
build the same bits. Exact by construction: the same code, the same inputs, one host.
"""
import os
import subprocess
import sys

from conftest import REPO_ROOT

DIGEST = ("import hashlib, numpy as np\n"
          "from drillstring_sim.model.config import ModelConfig\n"
          "from drillstring_sim.dynamics.modal_system import ModalSystem\n"
          "s = ModalSystem.from_config(ModelConfig())\n"
          "h = hashlib.sha1()\n"
          "for a in (s.omega2, s.damping, s.midspan_map, s.stabilizer_maps):\n"
          "    h.update(np.ascontiguousarray(a).tobytes())\n"
          "print(h.hexdigest())\n")


def _modes_digest(threads: int) -> str:
    env = dict(os.environ, OPENBLAS_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads),
               PYTHONPATH=str(REPO_ROOT))
    out = subprocess.run([sys.executable, "-c", DIGEST], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_modes_are_the_same_bits_with_one_or_two_blas_threads():
    assert _modes_digest(1) == _modes_digest(2)
