"""Torsional dynamics of a drill string: a plain library (no ROS import), in progress (issue 20).

* :mod:`.bit_friction` -- the velocity-weakening bit-rock friction law of Navarro-Lopez &
  Cortes (2007) with a Karnopp stick band, and its regularised (tanh) counterpart.
* :mod:`.chain` -- a lumped torsional chain (rotary table, pipe, BHA, bit) with the NL&C
  4-DOF reference parameters.
* :mod:`.hybrid` -- event-driven integration of the stick/slip hybrid system (every
  transition located), with the tangent vectors jumping by the saltation matrix at each switch
  (``drillstring_analysis.drillstring.torsion_flow.ChainTangentFlow`` wraps it for
  :func:`drillstring_analysis.chaos.lyapunov.lyapunov_spectrum`).
* :mod:`.stability` -- steady rotation, its Jacobian eigenvalues and the predicted onset of
  stick-slip in drive torque.
* :mod:`.shaft_modes` -- FE torsional modes of a uniform shaft with end inertias (the project's
  beam element's torsion blocks) and their closed forms.

The lateral FE/modal model (``drillstring_sim.integration.kernel`` and friends) does not use
this package yet; coupling it in is the rest of issue 20.  May import: numpy, scipy and itself.
"""
