"""Finite-element / modal model of a drill collar between two stabilizers and its compiled
time integration (no ROS import).

Pipeline: ``config`` (one typed, validated configuration) -> ``elements`` (beam element
matrices) -> ``assembly`` (finite-element model) -> ``modal`` (modes, modal reduction) ->
``forces`` / ``dynamics`` (nonlinear modal system) -> ``integrator`` (time stepping).
Executables: ``modes``, ``simulate``; ``cli`` is their shared command-line plumbing.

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
