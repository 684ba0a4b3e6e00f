"""Analysis of one operating point: settle, Poincare section, Lyapunov exponents, spectrum.

The procedure follows the thesis (§2.5, §4.1): start from rest (or a given state), integrate
``settle_revolutions`` revolutions to reach the attractor while sampling the midspan once per
revolution at a fixed spindle phase (the Poincare section; the last ``poincare_revolutions``
are kept), then integrate the variational equations for ``intervals`` intervals of
``interval_revolutions`` revolutions each, re-orthonormalising at every interval.  The regime
combines the Poincare classifier with the sign of lambda_max (as the thesis does, so its onsets
are reproduced); ``lyapunov_verdict`` is the stricter reading of lambda_max alone: "chaotic" or
"periodic" only when its confidence interval excludes zero.  With ``target_ci`` / ``rel_ci``
the tangent stage continues past ``intervals`` until that interval is narrow enough
(:class:`~drillstring_analysis.chaos.lyapunov.StoppingRule`).
"""
from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.chaos import poincare, spectrum
from drillstring_analysis.chaos.lyapunov import DEFAULT_CI_LEVEL, StoppingRule, lyapunov_spectrum
from drillstring_analysis.chaos.values import finite_or_none

from .tangent_flow import DrillstringTangentFlow

__all__ = ["AnalysisSettings", "PointResult", "analyse_point", "classify_regime",
           "add_settings_arguments", "settings_from_args"]


@dataclass(frozen=True)
class AnalysisSettings:
    """How an operating point is analysed (thesis defaults: N_s = 2000, N_t = 500, 0.1 rev)."""

    settle_revolutions: float = 2000.0   # N_s
    intervals: int = 500                 # N_t
    interval_revolutions: float = 0.1    # Delta t as a fraction of a revolution
    exponents: int = 1                   # k: 1 = lambda_max only, up to 2 N_r
    poincare_revolutions: int = 500      # last section points kept from the settling run
    poincare_phase_rad: float = 0.0      # spindle phase of the section [rad]
    spectrum_revolutions: float = 0.0    # > 0: also sample the midspan for a spectrum
    spectrum_rate_hz: float = 20.0       # sample rate of that record [Hz]
    ci_level: float = DEFAULT_CI_LEVEL   # confidence level of the interval on lambda
    target_ci: float | None = None       # 1/s: continue until lambda_max's half-width is this small
    rel_ci: float | None = None          # -: ... or this fraction of |lambda_max|
    max_intervals: int | None = None     # limit with a target (default 20 x intervals)
    max_wall_s: float | None = None      # s of wall time for the tangent stage
    align_intervals: int = 0             # tangent alignment before the sums (0: the thesis)

    def __post_init__(self) -> None:
        checks = {"settle_revolutions": self.settle_revolutions >= 0,
                  "intervals": self.intervals >= 1,
                  "interval_revolutions": self.interval_revolutions > 0,
                  "exponents": self.exponents >= 1,
                  "poincare_revolutions": self.poincare_revolutions >= 0,
                  "spectrum_revolutions": self.spectrum_revolutions >= 0,
                  "spectrum_rate_hz": self.spectrum_rate_hz > 0,
                  "align_intervals": self.align_intervals >= 0}
        for name, ok in checks.items():
            if not ok or not np.isfinite(getattr(self, name)):
                raise ValueError(f"{name}: invalid value {getattr(self, name)!r}")
        if not 0.0 < self.ci_level < 1.0:
            raise ValueError(f"ci_level: must be in (0, 1), got {self.ci_level!r}")
        self.stopping_rule()     # validates target_ci, rel_ci, max_intervals, max_wall_s

    def stopping_rule(self) -> StoppingRule:
        """The tangent stage's :class:`StoppingRule`."""
        return StoppingRule(target_ci=self.target_ci, rel_ci=self.rel_ci,
                            max_intervals=self.max_intervals, max_wall_s=self.max_wall_s)


@dataclass
class PointResult:
    """Outcome at one operating point (JSON-friendly via :meth:`summary`)."""

    rpm: float
    exponents: np.ndarray               # 1/s
    history_t: np.ndarray               # s
    history: np.ndarray                 # 1/s, running estimates per interval
    orthonormality_error: np.ndarray
    converged: bool
    convergence: float
    poincare: np.ndarray                # (n, 4) midspan x, y, vx, vy on the section
    regime: str
    period: int | None
    poincare_spread: float
    contact_fraction: float
    final_state: np.ndarray
    wall_time_s: float
    spectrum: dict | None = None
    max_lyapunov_ci: tuple[float, float] = (float("nan"), float("nan"))   # 1/s, at ci_level
    stderr: float = float("nan")        # 1/s, of lambda_max
    ci_level: float = DEFAULT_CI_LEVEL
    intervals: int = 0                  # renormalisation intervals done
    stopped_by: str = "intervals"       # see chaos.lyapunov.STOP_REASONS
    lyapunov_verdict: str = "undetermined"   # chaotic / periodic / undetermined, from the interval
    verdict_reason: str = ""

    @property
    def max_lyapunov(self) -> float:
        """lambda_max [1/s]."""
        return float(self.exponents[0])

    def summary(self, history: bool = False) -> dict:
        out = {"rpm": self.rpm, "max_lyapunov": self.max_lyapunov,
               "exponents": [float(e) for e in self.exponents], "regime": self.regime,
               "period": self.period, "converged": bool(self.converged),
               "convergence": finite_or_none(self.convergence),
               "poincare_spread": float(self.poincare_spread),
               "contact_fraction": float(self.contact_fraction),
               "max_orthonormality_error": float(np.max(self.orthonormality_error, initial=0.0)),
               "max_lyapunov_ci": [finite_or_none(v) for v in self.max_lyapunov_ci],
               "stderr": finite_or_none(self.stderr), "ci_level": self.ci_level,
               "intervals": self.intervals, "stopped_by": self.stopped_by,
               "lyapunov_verdict": self.lyapunov_verdict, "verdict_reason": self.verdict_reason,
               "wall_time_s": self.wall_time_s}
        if self.spectrum is not None:
            out["spectrum"] = self.spectrum
        if history:
            out["history_t_s"] = self.history_t.tolist()
            out["history"] = self.history[:, 0].tolist()
        return out


def classify_regime(points: np.ndarray, max_lyapunov: float) -> poincare.PoincareClass:
    """Poincare classification with lambda_max as the tie-breaker (see poincare.classify_poincare)."""
    return poincare.classify_poincare(points, max_lyapunov=max_lyapunov)


def analyse_point(cfg: ModelConfig, rpm: float, settings: AnalysisSettings = AnalysisSettings(),
                  state: stepper.IntegratorState | None = None,
                  system: ModalSystem | None = None) -> PointResult:
    """Settle, record the Poincare section, estimate the exponents (and optionally a spectrum).

    Parameters
    ----------
    cfg : ModelConfig
        The model.
    rpm : float
        Spindle speed [rev/min].
    settings : AnalysisSettings
        N_s, N_t, Delta t, k, section phase, interval level and stopping rule.
    state : IntegratorState, optional
        Start here instead of from rest (continuation).
    system : ModalSystem, optional
        The model's modal system, if already built for ``cfg``.

    Returns
    -------
    PointResult
        Exponents [1/s] with lambda_max's interval, regime, Poincare section [m, m/s], contact
        fraction, final state, wall time [s].
    """
    wall0 = time.perf_counter()
    system = ModalSystem.from_config(cfg) if system is None else system
    rpm = stepper.check_rpm(rpm)
    if settings.exponents > system.tangent_size:
        raise ValueError(f"exponents: at most {system.tangent_size} for {system.n_modes} modes")
    period_s = 60.0 / rpm
    settle = stepper.simulate(system, rpm, revolutions=settings.settle_revolutions, state=state,
                                 sampling="revolution", phase_rad=settings.poincare_phase_rad)
    section = np.column_stack([settle.points["midspan_displacement"], settle.points["midspan_velocity"]])
    section = section[-settings.poincare_revolutions:] if settings.poincare_revolutions else section[:0]
    contact = max(settle.stats["contact_fraction_upper"], settle.stats["contact_fraction_lower"])
    final = settle.final
    flow = DrillstringTangentFlow(system, rpm)
    lyap = lyapunov_spectrum(flow, flow.pack(final), t0=final.t, n_intervals=settings.intervals,
                             interval=settings.interval_revolutions * period_s, k=settings.exponents,
                             stop=settings.stopping_rule(), ci_level=settings.ci_level,
                             align_intervals=settings.align_intervals)
    spec = None
    if settings.spectrum_revolutions > 0:
        after = flow.unpack(lyap.final_state, lyap.final_time)   # z + contact flags
        run = stepper.simulate(system, rpm, revolutions=settings.spectrum_revolutions, state=after,
                                  sampling="rate", sample_rate_hz=settings.spectrum_rate_hz)
        spec = spectrum.spectrum_summary(run.points["midspan_displacement"][:, 0], settings.spectrum_rate_hz)
    cls = classify_regime(section, float(lyap.exponents[0])) if len(section) else None
    return PointResult(
        rpm=rpm, exponents=lyap.exponents, history_t=lyap.history_t, history=lyap.history,
        orthonormality_error=lyap.orthonormality_error, converged=lyap.converged,
        convergence=lyap.convergence, poincare=section,
        regime=cls.regime if cls else ("chaotic" if lyap.exponents[0] > 0 else "non-chaotic"),
        period=cls.period if cls else None, poincare_spread=cls.spread if cls else float("nan"),
        contact_fraction=contact, final_state=np.asarray(lyap.final_state),
        wall_time_s=time.perf_counter() - wall0, spectrum=spec,
        max_lyapunov_ci=lyap.max_lyapunov_ci, stderr=float(lyap.stderr[0]), ci_level=lyap.ci_level,
        intervals=lyap.intervals, stopped_by=lyap.stopped_by, lyapunov_verdict=lyap.verdict,
        verdict_reason=lyap.verdict_reason)


# --- command-line options of the settings (shared by the lyapunov and bifurcation executables) ----
def add_settings_arguments(parser: argparse.ArgumentParser,
                           defaults: AnalysisSettings = AnalysisSettings()) -> None:
    """Add the :class:`AnalysisSettings` options (``--settle-revolutions``, ``--intervals``, ...)."""
    g = parser.add_argument_group("Lyapunov / Poincare settings")
    g.add_argument("--settle-revolutions", type=float, default=defaults.settle_revolutions,
                   help="N_s, revolutions to reach the attractor")
    g.add_argument("--intervals", type=int, default=defaults.intervals, help="N_t, renormalisation intervals")
    g.add_argument("--interval-revolutions", type=float, default=defaults.interval_revolutions,
                   help="Delta t as a fraction of a revolution")
    g.add_argument("--exponents", type=int, default=defaults.exponents, help="number of exponents k")
    g.add_argument("--poincare-revolutions", type=int, default=defaults.poincare_revolutions,
                   help="section points kept (last revolutions of the settling run)")
    g.add_argument("--phase", type=float, default=defaults.poincare_phase_rad, help="section phase [rad]")
    g.add_argument("--ci-level", type=float, default=defaults.ci_level,
                   help="confidence level of the interval on lambda (default %(default)s)")
    g.add_argument("--target-ci", type=float, default=defaults.target_ci, metavar="PER_S",
                   help="continue past --intervals until lambda_max's half-width is at most this [1/s]")
    g.add_argument("--rel-ci", type=float, default=defaults.rel_ci, metavar="FRACTION",
                   help="... or at most this fraction of |lambda_max|")
    g.add_argument("--max-intervals", type=int, default=defaults.max_intervals,
                   help="limit with a target (default 20 x --intervals)")
    g.add_argument("--align-intervals", type=int, default=defaults.align_intervals,
                   help="intervals the tangent vector turns into the growing direction before lambda "
                        "accumulates (removes the start-up bias; 0 = the thesis's procedure)")
    g.add_argument("--max-wall-time", type=float, default=defaults.max_wall_s, metavar="SECONDS",
                   help="wall-time limit of the tangent stage [s]")


def settings_from_args(args: argparse.Namespace, **extra) -> AnalysisSettings:
    """The validated :class:`AnalysisSettings` from :func:`add_settings_arguments` options;
    ``extra`` sets fields that have no option there (e.g. ``spectrum_revolutions``)."""
    return AnalysisSettings(settle_revolutions=args.settle_revolutions, intervals=args.intervals,
                            interval_revolutions=args.interval_revolutions, exponents=args.exponents,
                            poincare_revolutions=args.poincare_revolutions,
                            poincare_phase_rad=args.phase, ci_level=args.ci_level,
                            target_ci=args.target_ci, rel_ci=args.rel_ci,
                            max_intervals=args.max_intervals, max_wall_s=args.max_wall_time,
                            align_intervals=args.align_intervals, **extra)
