"""Everything that consumes the model: chaos indicators, the live analysis, studies, recording.

Folders: ``chaos/`` (generic: Lyapunov exponents, Poincare sections, spectra, reference systems;
imports nothing drill-string specific), ``drillstring/`` (the models as tangent flows, one
operating point), ``live/`` (:class:`AnalysisCore`: what the analysis node does with samples, no
ROS), ``studies/`` (engine, sweeps, bifurcation, advisor, reproduction), ``recording/`` (MCAP
files, the offline replay), ``plots/`` (figures), ``ros/`` (the nodes, bringup, demo: the only
folder that imports ROS), ``cli/`` (``lyapunov``, ``bifurcation``, ``compile_kernels``,
``data_chaos``).  The indicators of measured series are ``chaos/data/``.

May import ``drillstring_sim`` (never the other way round).  The names below are the public
API; they are imported on first use, so importing one light module (e.g. ``chaos.lyapunov``)
does not load the compiled model.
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
