"""Plain-Python analysis of drill-collar vibration: Lyapunov exponents, Poincare sections,
spectra, operating points and bifurcation sweeps (no ROS import).

Generic (any :class:`TangentFlow` or any sampled signal): ``lyapunov_estimator``, ``poincare``,
``spectrum``.  Drill-string adapters: ``drillstring_flow`` (the modal model as a TangentFlow),
``operating_point`` (settle, section, exponents at one rpm), ``bifurcation`` (sweeps), ``plots``.
Executables: ``lyapunov``, ``bifurcation_cli``.

The names below are the public API; they are imported on first use, so importing one light
module (e.g. ``lyapunov_estimator``) does not load the compiled model.
"""
from importlib import import_module

_EXPORTS = {
    "lyapunov_estimator": ("TangentFlow", "OdeTangentFlow", "LyapunovAccumulator", "LyapunovResult",
                           "lyapunov_spectrum", "StreamingLyapunov"),
    "poincare": ("PoincareBuffer", "PoincareClass", "classify_poincare"),
    "spectrum": ("amplitude_spectrum", "dominant_peaks", "spectrum_summary"),
    "drillstring_flow": ("DrillstringTangentFlow",),
    "operating_point": ("AnalysisSettings", "PointResult", "analyse_point"),
    "bifurcation": ("SweepSpec", "SweepResult", "PointJob", "Onset", "run_sweep", "find_onset",
                    "parse_range"),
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
