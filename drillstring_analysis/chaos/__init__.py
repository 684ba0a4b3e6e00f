"""Generic chaos indicators: nothing here knows about drill strings (no ROS import).

``lyapunov`` (tangent-space Lyapunov exponents of any :class:`TangentFlow`: flows, result,
uncertainty, accumulator, stopping rule and batch run, streaming), ``poincare`` (section buffers
and their classification), ``spectrum`` (amplitude spectra and their breadth), ``regimes`` (the
one regime vocabulary and its mappings), ``reference_systems`` (Lorenz and its one right-hand
side, for tests and benchmarks), ``values`` (JSON-safe numbers), ``data/`` (the same questions
asked of a measured series: delay embedding, divergence and local-Jacobian exponents, 0-1 test,
surrogates, cycles, the verdict, and the labelled benchmark series).  A new chaos indicator goes
here, with a test on a reference system of known answer, answering in the words of ``regimes``.

May import: numpy, scipy, numba and this folder only (no ``drillstring_sim``, no other folder
of ``drillstring_analysis``): ``test/test_layout.py`` checks it.
"""
