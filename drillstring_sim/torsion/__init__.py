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
  beam element's torsion blocks) and their closed forms (one section, two sections).
* :mod:`.system` -- ``x' = A x + c + g T_f``: one linear form with bit friction for the chain
  and for the FE torsional string of a ``ModelConfig`` (retained torsional modes, kinematic or
  inertia + PI top drive), its steady rotation and Hopf onset in WOB.
  ``drillstring_sim.integration.torsional_kernel`` integrates it compiled (events, saltation);
  ``drillstring_sim.model.presets.field_string`` is the field-like string.

The lateral FE/modal model (``drillstring_sim.integration.kernel`` and friends) does not use
this package yet; coupling it in is the rest of issue 20.  May import: numpy, scipy, itself and
``drillstring_sim.model`` (the FE mesh and the configuration).
"""
