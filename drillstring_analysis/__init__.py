"""Plain-Python analysis of drill-collar vibration: Lyapunov exponents, Poincare sections,
spectra, operating points and bifurcation sweeps (no ROS import).

Generic (any :class:`TangentFlow` or any sampled signal): ``lyapunov_estimator``, ``poincare``,
``spectrum``, ``reference_systems`` (Lorenz, for tests and benchmarks).  Drill-string adapters: ``drillstring_flow`` (the modal model as a TangentFlow),
``operating_point`` (settle, section, exponents at one rpm), ``bifurcation`` (sweeps), ``plots``.
Executables: ``lyapunov``, ``bifurcation_cli``.

The names below are the public API; they are imported on first use, so importing one light
module (e.g. ``lyapunov_estimator``) does not load the compiled model.
"""
from drillstring_sim.lazy import lazy_exports

_EXPORTS = {
    "chaos.lyapunov": ("TangentFlow", "OdeTangentFlow", "LyapunovAccumulator", "LyapunovResult",
                           "lyapunov_spectrum", "StreamingLyapunov", "StoppingRule", "growth_variance",
                           "lyapunov_verdict"),
    "chaos.reference_systems": ("LorenzFlow",),
    "chaos.poincare": ("PoincareBuffer", "PoincareClass", "classify_poincare"),
    "chaos.spectrum": ("amplitude_spectrum", "dominant_peaks", "spectrum_summary"),
    "drillstring.tangent_flow": ("DrillstringTangentFlow",),
    "drillstring.operating_point": ("AnalysisSettings", "PointResult", "analyse_point"),
    "studies.bifurcation": ("SweepSpec", "SweepResult", "PointJob", "Onset", "run_sweep", "find_onset",
                    "parse_range"),
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
