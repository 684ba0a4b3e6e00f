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
    "config": ("ModelConfig", "apply_overrides"),
    "elements": ("TimoshenkoBeamElement",),
    "assembly": ("FiniteElementModel",),
    "modal": ("ModalAnalysis", "ModalModel"),
    "dynamics": ("ModalSystem", "PhysicalSystem"),
    "integrator": ("Stepper", "IntegrationError"),   # integrator.simulate: the name is the executable module
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
