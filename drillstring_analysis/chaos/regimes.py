"""The one regime vocabulary: the words every chaos indicator of the package answers in.

These words are printed to users and published on /diagnostics, so they are part of what a
user sees: changing one changes the interface.  Each function is one mapping from an
indicator's evidence to a word:

* :func:`interval_regime` -- the Lyapunov verdict: lambda_1's confidence interval against 0;
* :func:`exponent_regime` and :func:`period_regime` -- the Poincare section's words;
* :func:`model_regime` -- the live model path's reading of its chaos flag and section;
* :func:`data_regime`, :func:`chaos_flag` and :func:`agreement` -- the data path's verdict,
  what it means for the chaos flag, and whether it confirms the model's regime.

May import: nothing but the standard library.
"""
from __future__ import annotations

import math

__all__ = ["CHAOTIC", "PERIODIC", "QUASI_PERIODIC", "UNDETERMINED", "REGULAR", "LIMIT_CYCLE",
           "NOISE", "INSUFFICIENT_DATA", "WAITING", "SETTLING", "MODEL_REGIMES", "DATA_VERDICTS", "interval_regime",
           "exponent_regime", "period_regime", "is_period_regime", "model_regime", "data_regime",
           "chaos_flag", "agreement"]

#: A positive largest Lyapunov exponent: sensitive dependence on initial conditions.
CHAOTIC = "chaotic"
#: A negative largest exponent of the forced system: a stable periodic (or steady) response.
PERIODIC = "periodic"
#: A largest exponent of zero: motion on a torus, a closed curve on the Poincare section.
QUASI_PERIODIC = "quasi-periodic"
#: The evidence does not decide (too short a run, an interval containing 0, disagreeing tests).
UNDETERMINED = "undetermined"
#: Data path: no exponential divergence -- periodic or quasi-periodic, the data cannot tell.
REGULAR = "regular"
#: Data path: regular, and the cycles repeat (period and amplitude vary little cycle to cycle).
LIMIT_CYCLE = "limit cycle"
#: Data path: no deterministic structure (surrogates predict as well as the data).
NOISE = "noise"
#: Poincare section: too few points to classify.
INSUFFICIENT_DATA = "insufficient-data"
#: Live path: no model or no modal state yet.
WAITING = "waiting"
#: Live path: the transient is being discarded.
SETTLING = "settling"
#: The model path's decisive regimes (those a data verdict can confirm or contradict).
MODEL_REGIMES = (CHAOTIC, PERIODIC, QUASI_PERIODIC)
#: The data path's verdicts (:func:`drillstring_analysis.chaos.data.decide`).
DATA_VERDICTS = (CHAOTIC, REGULAR, NOISE, UNDETERMINED)
_PERIOD_PREFIX = "period-"
#: The model regimes a decisive data verdict confirms.
_CONFIRMED_BY = {CHAOTIC: (CHAOTIC,), REGULAR: (PERIODIC, QUASI_PERIODIC)}


def interval_regime(ci_low: float, ci_high: float) -> str:
    """Chaotic if lambda_1's interval [1/s] lies above 0, periodic if below, else undetermined
    (also when the interval is undefined, NaN)."""
    if not (math.isfinite(ci_low) and math.isfinite(ci_high)):
        return UNDETERMINED
    if ci_low > 0.0:
        return CHAOTIC
    if ci_high < 0.0:
        return PERIODIC
    return UNDETERMINED


def exponent_regime(max_lyapunov: float | None, threshold: float) -> str | None:
    """Chaotic for lambda_1 > ``threshold`` [1/s], quasi-periodic for lambda_1 < -``threshold``
    (on a section that is not a finite point set); ``None`` near zero, absent or not finite."""
    if max_lyapunov is None or not math.isfinite(max_lyapunov):
        return None
    if max_lyapunov > threshold:
        return CHAOTIC
    if max_lyapunov < -threshold:
        return QUASI_PERIODIC
    return None


def period_regime(period: int) -> str:
    """``"period-n"``: a section of ``n`` distinct points (an n-periodic sub-harmonic)."""
    return f"{_PERIOD_PREFIX}{int(period)}"


def is_period_regime(regime: str) -> bool:
    """Whether ``regime`` is one of :func:`period_regime`'s words."""
    return regime.startswith(_PERIOD_PREFIX)


def model_regime(chaotic: bool, section_regime: str | None) -> str:
    """The live model path's decided regime: chaotic by the flag, else quasi-periodic when the
    Poincare section says so, else periodic."""
    if chaotic:
        return CHAOTIC
    return QUASI_PERIODIC if section_regime == QUASI_PERIODIC else PERIODIC


def data_regime(verdict: str, limit_cycle: bool) -> str:
    """The data path's regime: the verdict, or limit cycle for a regular one whose cycles repeat."""
    return LIMIT_CYCLE if verdict == REGULAR and limit_cycle else verdict


def chaos_flag(verdict: str) -> bool | None:
    """The chaos flag a data verdict sets: chaotic True, regular or noise False, undetermined
    ``None`` (leaves the flag as it was)."""
    return {CHAOTIC: True, REGULAR: False, NOISE: False}.get(verdict)


def agreement(model: str, verdict: str | None) -> str:
    """agree / disagree / unknown (either side has no decisive answer yet): whether the data
    verdict confirms the model's regime."""
    if verdict not in _CONFIRMED_BY or model not in MODEL_REGIMES:
        return "unknown"
    return "agree" if model in _CONFIRMED_BY[verdict] else "disagree"
