"""One coupled operating point (issue 20): the regime word of a lateral-torsional run, the unit
of work the sweep engine runs when a grid's settings are :class:`CoupledSettings`.

The point is one run of :class:`~drillstring_sim.integration.coupled_kernel.CoupledKernel` at
``cfg`` (``torsional_modes`` > 0; the WOB is ``cfg.wob_n``) and ``rpm``, from start-up (string
untwisted, bit at rest, collar on the axis): ``settle_s`` of transient discarded, then
``window_s`` sampled every ``sample_dt_s``.  Its regime word, by the first rule that holds (the
rule is reported with the word):

1. ``stick-slip`` -- the bit sticks at least once in the window (a located stick event) or the
   stick-slip severity (:func:`drillstring_analysis.drillstring.stick_slip.severity`, SSI) of
   the bit speed is >= ``ssi_threshold`` (0.8, the stick-slip flag's on-threshold);
2. ``chaotic`` -- a twin run from the settled state with the lateral displacement kicked by
   ``twin_kick`` (relative) ends ``chaos_growth`` times further from the first run than the kick
   (at the midspan, over the window): a finite-time exponent above ln(growth) / window_s.  This
   is the cheap test (one extra run); the estimator's lambda_max with its interval is
   :func:`drillstring_analysis.studies.coupled_map.lyapunov_over_rpm`;
3. ``backward whirl`` / ``forward whirl`` -- the lower stabilizer is in wall contact for at
   least ``contact_threshold`` of the window, and the whirl direction of the midspan orbit x+iy
   (:func:`drillstring_analysis.drillstring.whirl.whirl`) is backward / forward;
4. ``stable rotation`` -- otherwise (the bit turns, the collar orbits inside the clearance or
   its whirl has no dominant direction).

May import: numpy, drillstring_sim, drillstring_analysis (no ROS).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from drillstring_sim.dynamics.coupled_system import STUCK, CoupledSystem
from drillstring_sim.integration.coupled_kernel import EVENT_BIT, CoupledKernel
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.drillstring.stick_slip import STICK_SLIP, StickSlipSettings, severity
from drillstring_analysis.drillstring.whirl import BACKWARD, BACKWARD_WHIRL, FORWARD, FORWARD_WHIRL, whirl

__all__ = ["CoupledSettings", "MapPoint", "CHAOTIC", "STABLE_ROTATION", "REGIMES", "FREE_REGIMES",
           "classify_point", "is_free", "check_coupled", "settled_state", "midspan", "severity_settings"]

CHAOTIC, STABLE_ROTATION = "chaotic", "stable rotation"
#: The regime words in drawing order.
REGIMES = (STABLE_ROTATION, STICK_SLIP, FORWARD_WHIRL, BACKWARD_WHIRL, CHAOTIC)
#: Words of an operating point free of stick-slip and chaos (what the advice looks for).
FREE_REGIMES = (STABLE_ROTATION, FORWARD_WHIRL, BACKWARD_WHIRL)


@dataclass(frozen=True)
class CoupledSettings:
    """How a coupled point is classified (module docstring)."""

    settle_s: float = 90.0          # transient discarded from start-up [s] (a start-up stick-slip
                                    # at 150 kN, 40 rpm dies out only after about 80 s)
    window_s: float = 40.0          # span classified [s]
    sample_dt_s: float = 0.01       # [s]
    ssi_threshold: float = 0.8      # severity at or above which the point is stick-slip
    contact_threshold: float = 0.5  # lower-stabilizer contact fraction that makes a whirl
    twin_kick: float = 1e-9         # relative kick of the twin run's lateral displacement
    start_kick: float = 0.0         # added to the first lateral modal coordinate at start-up (other starts)
    chaos_growth: float = 1e4       # twin separation growth over the window that makes "chaotic"

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            ok = isinstance(value, (int, float)) and math.isfinite(value)
            if not ok or (f.name != "start_kick" and value <= 0):
                raise ValueError(f"{f.name}: must be a finite number{'' if f.name == 'start_kick' else ' > 0'}, "
                                 f"got {value!r}")


@dataclass(frozen=True)
class MapPoint:
    wob_kn: float
    rpm: float
    regime: str
    rule: str                   # which rule gave the word (module docstring)
    ssi: float                  # stick-slip severity of the bit speed over the window
    stick_fraction: float
    sticks: int                 # located stick events in the window
    bit_min_rad_s: float
    bit_max_rad_s: float
    whirl_direction: str        # of the midspan orbit
    whirl_hz: float             # signed dominant whirl frequency [Hz]
    contact_fraction: float     # lower stabilizer's share of the window in wall contact
    twin_growth: float          # twin-run separation at the end over the kick (midspan)


def is_free(point: MapPoint) -> bool:
    """Free of stick-slip and chaos (an operating point the advice may recommend)."""
    return point.regime in FREE_REGIMES


def check_coupled(cfg: ModelConfig) -> None:
    """A coupled point needs retained torsional modes (refused by name otherwise)."""
    if not cfg.coupled:
        raise ValueError(f"torsional_modes: a coupled point needs torsional_modes > 0, got {cfg.torsional_modes}")


def settled_state(kernel: CoupledKernel, s: CoupledSettings) -> np.ndarray:
    """The state ``settle_s`` after start-up (kicked by ``start_kick``)."""
    z = kernel.system.initial_state()
    z[0] += s.start_kick
    return kernel.run(z, s.settle_s).z_end


def midspan(system: CoupledSystem, z: np.ndarray) -> np.ndarray:
    """Midspan x, y [m] of states z (samples, size)."""
    return z[:, :system.n_modes] @ system.arrays.maps[0].T


def severity_settings(span_s: float) -> StickSlipSettings:
    return StickSlipSettings(window_s=span_s, min_span_s=min(10.0, span_s))


def _stick_times(run) -> np.ndarray:
    """Times [s] of the located stick events of a run."""
    return run.event_t[(run.event_kind == EVENT_BIT) & (run.event_after == STUCK)]


def _twin_growth(kernel: CoupledKernel, z0: np.ndarray, end_xy: np.ndarray, s: CoupledSettings) -> float:
    """Midspan separation at the window's end of a twin run kicked by twin_kick, over the kick."""
    system, n = kernel.system, kernel.system.n_modes
    scale = max(float(np.abs(z0[:n]).max()), 1e-12)
    z1 = z0.copy()
    z1[:n] += s.twin_kick * scale
    kick = float(np.linalg.norm(system.arrays.maps[0] @ (z1[:n] - z0[:n])))
    end = midspan(system, kernel.run(z1, s.window_s).z_end[None, :])[0]
    return float(np.linalg.norm(end - end_xy)) / kick


def _word(ssi: float, sticks: int, growth: float, contact: float, direction: str, s: CoupledSettings):
    if sticks > 0:
        return STICK_SLIP, "bit sticks"
    if ssi >= s.ssi_threshold:
        return STICK_SLIP, f"SSI >= {s.ssi_threshold:g}"
    if growth >= s.chaos_growth:
        return CHAOTIC, f"twin growth >= {s.chaos_growth:g}"
    if contact >= s.contact_threshold and direction in (BACKWARD, FORWARD):
        return (BACKWARD_WHIRL if direction == BACKWARD else FORWARD_WHIRL), "contact + whirl direction"
    return STABLE_ROTATION, "none of the above"


def classify_point(task) -> MapPoint:
    """The point of ``task`` (a :class:`~drillstring_analysis.studies.engine.PointTask` whose
    settings are :class:`CoupledSettings`; it starts from start-up, never from ``start_z``)."""
    cfg, rpm, s = task.cfg, task.rpm, task.settings
    check_coupled(cfg)
    system = CoupledSystem.from_config(cfg, rpm)
    kernel = CoupledKernel(system)
    z0 = settled_state(kernel, s)
    run = kernel.run(z0, s.window_s, t0=s.settle_s, sample_dt_s=s.sample_dt_s)
    w = system.bit_speed(run.z)
    est = severity(run.t, w, severity_settings(s.window_s))
    sticks = len(_stick_times(run))
    xy = midspan(system, run.z)
    orbit = whirl(xy[:, 0], xy[:, 1], s.sample_dt_s)
    contact = float(np.mean(run.flags[:, 1] != 0))
    growth = _twin_growth(kernel, z0, midspan(system, run.z_end[None, :])[0], s)
    regime, rule = _word(est.severity, sticks, growth, contact, orbit.direction, s)
    return MapPoint(1e-3 * float(cfg.wob_n), float(rpm), regime, rule, est.severity, est.stick_fraction, sticks,
                    float(w.min()), float(w.max()), orbit.direction, orbit.frequency_hz, contact, growth)
