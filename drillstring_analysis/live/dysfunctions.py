"""The dysfunctions on /diagnostics: a regime word each, with its severity and period.

:func:`dysfunction_status` adds to the analysis node's status (level, message, key values):

* **torsional** (``torsional_regime``: ``stable`` / ``stick-slip`` / ``waiting``;
  ``stick_slip_severity``, ``stick_fraction``, ``stick_slip_period_s``, ...) from the model's
  bit speed (:class:`~.stick_slip_monitor.SpeedStickSlip` on /drillstring/torsional_state) once
  a torsional state has arrived -- a lateral-only model publishes none, and its status has no
  torsional keys (and nothing goes on the stick-slip topics); or from the measured speed
  (``source:=measured``);
* with both (``source:=both``, ``measured_kind:=speed``): the measured figures under
  ``measured_*`` keys and ``torsional_agreement`` (agree / disagree / unknown, within
  ``torsional_agreement_tol``: :func:`~.stick_slip_monitor.torsional_agreement`);
* **lateral** (``lateral_regime``: ``stable`` / ``forward whirl`` / ``backward whirl`` /
  ``chaotic lateral`` / ``waiting``; ``whirl_direction``, ``whirl_frequency_hz``,
  ``whirl_period_s``, the lower stabilizer's contact, ...) from
  :class:`~.whirl_monitor.LateralWhirl` and the live chaos flag (model and both); while the
  model's torsional regime is stick-slip the whirl's window spans whole cycles of its period
  (:meth:`Dysfunctions.feed_model_speed`).

A whirl regime raises the level to WARN, as the stick-slip flag does (chaos is already ERROR).
May import: ``drillstring_sim.interface``, ``drillstring_analysis.drillstring``, this package's monitors; no rclpy.
"""
from __future__ import annotations

from dataclasses import dataclass

from drillstring_sim.interface import DiagnosticLevel

from drillstring_analysis.drillstring.stick_slip import StickSlipUpdate
from drillstring_analysis.drillstring.whirl import BACKWARD_WHIRL, FORWARD_WHIRL

from .stick_slip_monitor import SpeedStickSlip, torsional_agreement
from .whirl_monitor import LATERAL_REGIME_KEY, LateralWhirl


@dataclass
class Dysfunctions:
    """What the node follows: the model's bit speed, a measured speed, the whirl (each may be None)."""

    model_speed: SpeedStickSlip | None = None
    measured_speed: SpeedStickSlip | None = None
    whirl: LateralWhirl | None = None
    agreement_tol: float = 0.2      # torsional_agreement_tol (absolute severity difference)

    def feed_model_speed(self, msg, now_s: float) -> StickSlipUpdate | None:
        """A /drillstring/torsional_state message to the model's bit speed (its time: the stamp,
        or ``now_s`` [s]); the whirl's window follows the torsional verdict and period."""
        update = self.model_speed.feed_message(msg, now_s)
        if update is not None and self.whirl is not None:
            self.whirl.follow_torsion(update.flag, update.estimate.period_s)
        return update

    @property
    def published_speed(self) -> SpeedStickSlip | None:
        """The speed whose severity and flag go on the topics: the model's when it is followed
        (source:=model|both, as the chaos topics carry the model), else the measured one."""
        return self.model_speed if self.model_speed is not None else self.measured_speed


def dysfunction_status(d: Dysfunctions, level: int, message: str, values: dict,
                       chaotic: bool | None) -> tuple[int, str, dict]:
    """The status with the torsional and lateral figures added (module docstring);
    ``chaotic``: the live chaos flag of the model path."""
    if d.model_speed is not None and d.model_speed.messages:
        level, message, values = d.model_speed.diagnostics(level, message, values)
    if d.measured_speed is not None:
        if d.model_speed is None:
            level, message, values = d.measured_speed.diagnostics(level, message, values)
        else:
            level, message, values = d.measured_speed.diagnostics(level, message, values, "measured_",
                                                                  "measured torsional")
            values["torsional_agreement"] = torsional_agreement(d.model_speed, d.measured_speed, d.agreement_tol)
            values["torsional_agreement_tol"] = f"{d.agreement_tol:g}"
    if d.whirl is not None:
        whirl_values = d.whirl.key_values(chaotic)
        regime = whirl_values[LATERAL_REGIME_KEY]
        if regime in (FORWARD_WHIRL, BACKWARD_WHIRL):
            level = max(level, DiagnosticLevel.WARN)
        if d.whirl.last is not None:
            message = f"{message}; lateral: {regime}"
        values = dict(values, **whirl_values)
    return level, message, values
