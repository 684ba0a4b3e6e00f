"""Finite-element / modal model of a drill collar between two stabilizers and its compiled
time integration (no ROS import).

Pipeline: ``config`` (one typed, validated configuration) -> ``elements`` (beam element
matrices) -> ``assembly`` (finite-element model) -> ``modal`` (modes, modal reduction) ->
``forces`` / ``dynamics`` (nonlinear modal system) -> ``integrator`` (time stepping).
Executables: ``modes``, ``simulate``; ``cli`` is their shared command-line plumbing.

The names below are the public API; they are imported on first use, so importing the
configuration does not load the compiled kernels.
"""
from importlib import import_module

_EXPORTS = {
    "config": ("ModelConfig", "apply_overrides"),
    "elements": ("TimoshenkoBeamElement",),
    "assembly": ("FiniteElementModel",),
    "modal": ("ModalAnalysis", "ModalModel"),
    "dynamics": ("ModalSystem", "PhysicalSystem"),
    "integrator": ("Stepper", "simulate", "IntegrationError"),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_MODULE_OF)


def __getattr__(name: str):
    if name not in _MODULE_OF:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{_MODULE_OF[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
