"""Time integration of the modal model (no ROS import).

``kernel`` (the compiled Dormand-Prince 5(4) with contact-event location, state and tangent
vectors) and ``stepper`` (the :class:`Stepper` solver object, ``simulate`` over a span,
:class:`SampleBuffer`, :class:`IntegratorState`, rpm helpers).

May import: numpy, numba, ``drillstring_sim.model``, ``drillstring_sim.dynamics`` and this
folder.  Public names: ``stepper.Stepper``, ``stepper.simulate``, ``stepper.IntegrationError``,
``stepper.IntegratorState``.
"""
