"""Command-line executables of the analysis (no ROS import).

``lyapunov`` (executable ``lyapunov``), ``bifurcation`` (executable ``bifurcation``),
``compile_kernels`` (the numba cache, run by ``make build``).  The executables ``sweep``,
``reproduce``, ``replay`` and ``data_chaos`` keep their ``main`` next to their library for now.

May import: ``drillstring_sim`` (its ``cli.common``), the rest of ``drillstring_analysis``
except ``ros/``.
"""
