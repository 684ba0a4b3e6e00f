"""Command-line executables of the analysis (no ROS import).

``lyapunov`` (executable ``lyapunov``), ``bifurcation`` (executable ``bifurcation``),
``compile_kernels`` (the numba cache, run by ``make build``), ``data_chaos`` (executable
``data_chaos``; ``data_chaos_inputs``: its readers).  The executables ``sweep``, ``reproduce``
(``studies/``) and ``replay`` (``recording/``) keep their ``main`` next to their library, where
``setup.py``'s entry points name them.

May import: ``drillstring_sim`` (its ``cli.common``), the rest of ``drillstring_analysis``
except ``ros/``.
"""
