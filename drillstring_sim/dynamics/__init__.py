"""Equations of motion of the drill collar (no ROS import).

``forces`` (the compiled nodal force laws and their Jacobians: contact, friction, fluid, gravity)
and ``modal_system`` (:class:`ModalSystem`, the nonlinear modal equations with their tangent
equations, and :class:`PhysicalSystem`, the same forces on the full FE coordinates).  A new force
law goes into ``forces`` (with its Jacobian) and is switched by a :class:`ModelConfig` field.

May import: numpy, scipy, numba, ``drillstring_sim.model`` and this folder.  Public names:
``modal_system.ModalSystem``, ``modal_system.PhysicalSystem``.
"""
