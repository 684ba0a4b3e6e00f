"""The drill-collar model and its integration; never imports ``drillstring_analysis``.

Folders: ``model/`` (configuration, beam elements, FE assembly, modes) -> ``dynamics/`` (force
laws, modal and physical equations of motion; ``torsion/`` is the torsional library) ->
``integration/`` (the compiled DP5(4) kernel and the :class:`Stepper`).  ``realtime``
(:class:`SimulationCore`: the simulator against a clock, no ROS), ``interface`` (the wire
contract: topics, joint names, QoS as data, stamps), ``parameters`` (:class:`ParameterSpec`),
``ros/`` (the ``sim_node`` and what every node needs from rclpy; the only folder that imports
ROS), ``cli/`` (the ``modes`` and ``simulate`` executables).

The names below are the public API; they are imported on first use, so importing the
configuration does not load the compiled kernels.
"""
from .lazy import lazy_exports

_EXPORTS = {
    "model.config": ("ModelConfig", "apply_overrides"),
    "model.elements": ("TimoshenkoBeamElement",),
    "model.assembly": ("FiniteElementModel",),
    "model.modal": ("ModalAnalysis", "ModalModel"),
    "dynamics.modal_system": ("ModalSystem", "PhysicalSystem"),
    "integration.stepper": ("Stepper", "IntegrationError"),
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
