"""Stick-slip from a live measured speed (``measured_kind:=speed``): :class:`SpeedStickSlip`.

The analysis node feeds it the same messages as :class:`~.measured.MeasuredChaosCore` (and the
replay can feed it recorded ones): ``feed_message(msg, now_s)`` reads the speed field (a bit or
surface speed, any unit: the severity and the stick band are relative to the mean), and every
``update_period_s`` of sample time it returns a
:class:`~drillstring_analysis.drillstring.stick_slip.StickSlipUpdate` -- the severity for
``/drillstring/stick_slip_severity``, the hysteresis flag for ``/drillstring/stick_slip``.
:meth:`diagnostics` adds the torsional regime (``stable`` / ``stick-slip``; ``waiting`` before
the flag decides), the severity, stick fraction and period to a /diagnostics status.  The
rules are those of :mod:`drillstring_analysis.drillstring.stick_slip`.

May import: ``drillstring_sim.interface``, ``drillstring_analysis.drillstring``, ``.measured``; no rclpy.
"""
from __future__ import annotations

from drillstring_sim.interface import NOT_AVAILABLE, DiagnosticLevel, diagnostic_text, message_seconds

from drillstring_analysis.chaos import regimes
from drillstring_analysis.drillstring.stick_slip import (STABLE, STICK_SLIP, StickSlipMonitor, StickSlipSettings,
                                                         StickSlipUpdate)

from .measured import field_value


class SpeedStickSlip:
    """The stick-slip monitor of one measured speed field (see the module docstring)."""

    def __init__(self, field: str, settings: StickSlipSettings = StickSlipSettings()):
        self.field = field
        self.monitor = StickSlipMonitor(settings)

    def feed_message(self, msg, now_s: float) -> StickSlipUpdate | None:
        """One decoded message; its time is the header stamp, or ``now_s`` [s] without one."""
        try:
            w = field_value(msg, self.field)
        except (KeyError, ValueError, IndexError, TypeError):
            self.monitor.skip("field not in message")
            return None
        return self.monitor.feed(message_seconds(msg, now_s), w)

    @property
    def flag(self) -> bool | None:
        return self.monitor.flag.value

    def regime(self) -> str:
        return regimes.WAITING if self.flag is None else (STICK_SLIP if self.flag else STABLE)

    def key_values(self) -> dict[str, str]:
        """/diagnostics key values (strings; NOT_AVAILABLE for what is not known yet)."""
        e = self.monitor.last
        ready = e is not None and e.ready
        values = {"torsional_regime": self.regime(),
                  "stick_slip": NOT_AVAILABLE if self.flag is None else str(self.flag).lower(),
                  "stick_slip_severity": diagnostic_text(e.severity if ready else None, ".3f"),
                  "stick_fraction": diagnostic_text(e.stick_fraction if ready else None, ".3f"),
                  "stick_slip_period_s": diagnostic_text(e.period_s if ready else None, ".4g"),
                  "stick_slip_cycles": str(e.cycles if ready else 0),
                  "stick_slip_status": "ok" if ready else (e.reason if e else "no samples yet")}
        values.update({f"dropped_stick_slip.{k}": str(n) for k, n in sorted(self.monitor.dropped.items())})
        return values

    def text(self) -> str:
        e = self.monitor.last
        if e is None or not e.ready:
            return f"torsional: {self.regime()}"
        period = f", period {e.period_s:.3g} s" if e.period_s is not None else ""
        return f"torsional: {self.regime()}, severity {e.severity:.2f}{period}"

    def diagnostics(self, level: int, message: str, values: dict) -> tuple[int, str, dict]:
        """A status with the stick-slip figures added (WARN at least while the flag is set)."""
        level = max(level, DiagnosticLevel.WARN) if self.flag else level
        return level, f"{message}; {self.text()}", dict(values, **self.key_values())
