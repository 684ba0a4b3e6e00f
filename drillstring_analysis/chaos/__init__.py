"""Generic chaos indicators: nothing here knows about drill strings (no ROS import).

``lyapunov`` (tangent-space Lyapunov exponents of any :class:`TangentFlow`: accumulator,
uncertainty, stopping rule, batch and streaming estimators), ``poincare`` (section buffers and
their classification), ``spectrum`` (amplitude spectra and their breadth), ``reference_systems``
(Lorenz, for tests and benchmarks).  A new chaos indicator goes here, with a test on a reference
system of known answer.

May import: numpy, scipy, numba and this folder only (no ``drillstring_sim``, no other folder
of ``drillstring_analysis``): ``test/test_layout.py`` checks it.
"""
