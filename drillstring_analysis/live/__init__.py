"""What the analysis node does with its samples, as a plain class: :class:`AnalysisCore`.

No rclpy and no message types here: the node (``analysis_node``), the MCAP replay, the tests
and the benchmarks all drive this one class with numpy arrays and read plain dataclasses back,
so the replay gets exactly what the node published.  A folder so that its parts (settings,
samples, events, flag, forecaster, core) can stand apart; ``from drillstring_analysis import
live`` stays the entry.  May import: ``drillstring_sim`` (model, integration, interface; not
``ros/``), ``drillstring_analysis.chaos`` and ``.drillstring``; no rclpy.

API
---
::

    core = AnalysisCore(LiveSettings(...), forecaster="sync")  # node: "process"; or "thread", "none"
    events = core.set_model(json_text)                 # std_msgs/String on /drillstring/model
    events = core.feed_modal_state(t, names, position, velocity)          # /drillstring/modal_state
    events = core.feed_lateral_state(t, names, position, velocity, effort)  # /drillstring/lateral_state
    events = core.poll()                               # forecasts finished by the worker
    snapshot = core.diagnostics(lag_s=None)            # DiagnosticsSnapshot, for /diagnostics
    core.configure(settings)                           # new LiveSettings (restarts if the estimator changes)
    core.close()                                       # stop the forecast worker
    core.regime(), core.max_lyapunov, core.rpm, core.flag.value, core.dropped   # current state

``t`` is simulated time [s], from the message's header stamp by
:func:`drillstring_sim.interface.stamp_seconds` (use that function in every reader, so the node
and the replay see the same floats).  The sample
layouts are those of the sim node's ``sensor_msgs/JointState`` messages:

* modal state: names ``mode_1 .. mode_N`` (position = modal coordinate [sqrt(kg) m],
  velocity = its rate [sqrt(kg) m/s]), ``spindle`` (position = angle [rad], wrapped or not;
  velocity = speed [rad/s]), ``contact_top``, ``contact_bottom`` (position 0/1).  The names may
  come in any order.  ``feed_modal(ModalSample)`` takes the same sample as arrays.
* lateral state: names :data:`LATERAL_NAMES`, position [m], velocity [m/s], effort [N] (the
  wellbore contact force; may be empty).

Every call returns a list of events, in the order they happened:

* :class:`Restart` -- the estimator started again (``reason``: start, rpm, model, time_jump,
  overload, settings, integration_error) and reports ``settling`` until ``settle_until`` [s];
* :class:`LyapunovInterval` -- one per renormalisation interval: the running finite-time
  lambda_max [1/s] (published on ``/drillstring/max_lyapunov``), the flag and the regime;
* :class:`FlagTransition` -- the live chaos flag changed (``/drillstring/chaotic``); the first
  verdict after start is a transition from "unknown";
* :class:`PoincarePoint` -- one per spindle revolution at ``poincare_phase_rad``
  (``/drillstring/poincare``: x = midspan x [m], y = midspan vx [m/s]);
* :class:`ForecastRequested` / :class:`ForecastResult` / :class:`ForecastFailed` -- the batch
  analysis (thesis: 2000 settling revolutions, lambda over 500 x 0.1 rev) at a new operating
  point, from the state at the change (``/drillstring/forecast_chaotic``, ``/forecast_lyapunov``);
* :class:`SampleDropped` -- a message was skipped (``source``, ``reason``, ``detail``); the
  counts per ``source.reason`` are in :attr:`AnalysisCore.dropped`.

No event carries a non-finite number.  Regimes: waiting (no model or sample yet), settling,
undetermined (settled, lambda not held beyond the threshold or its interval containing zero), periodic, quasi-periodic
(not chaotic and the section is a closed curve), chaotic.  A live parameter change reaches
the core through :meth:`configure`, not through the samples: a replay of a recording made
with changed settings needs the same settings to reproduce it.

Behaviour
---------
* The rpm is the spindle speed of the modal state (rpm = speed * 60 / 2 pi).  A change of it
  (relative 1e-9), a new model, or a jump in time (forward or confirmed backward by more
  than ``time_jump_s``) restarts the estimator: ``settling`` for ``settling_revolutions``,
  then lambda accumulates from there (:class:`StreamingLyapunov`, shadowing the received
  states, interval ``interval_revolutions`` of a revolution).
* Samples missing from the stream: a step in time longer than :data:`GAP_SPACING_RATIO` times
  the previous step (and no longer than ``time_jump_s``) means samples were lost on the way
  (counted as ``modal_state.lost``, as many as the spacing says); samples the node sheds on
  purpose when it cannot keep pace are counted by :meth:`AnalysisCore.shed` (``*.overload``).
  Either way the estimate restarts at the next sample with reason ``overload``: lambda never
  integrates across a gap. It is the same operating point, so the settling still ends when
  it would have (the simulator's orbit went on meanwhile) and a forecast still due stays due.
* Chaos flag with hysteresis (:class:`ChaosFlag`): once ``judge_after_intervals`` intervals
  have accumulated (the tangent vector's alignment transient: at 45 rpm the running lambda is
  still +0.06 1/s after 20 intervals, -0.36 after 50), lambda must stay above
  +``lyapunov_threshold`` (chaotic) or below -``lyapunov_threshold`` (not chaotic) for
  ``flag_hold_intervals`` consecutive intervals, *and* lambda's confidence interval (the
  estimator's, at its ``ci_level``) must exclude zero on that side (low > 0 to set the flag,
  high < 0 to clear it).  The hold is a minimum: while the interval still contains zero the
  run keeps counting, and the flag changes at the first interval where both hold (at 55 rpm
  the interval needs about 60-100 intervals, the hold's 50 + 30 about 80).  The flag keeps its
  value through a restart until the new segment decides; the regime says ``settling``
  meanwhile, then ``undetermined`` (with :meth:`AnalysisCore.verdict_reason`) until it decides
  and whenever the interval contains zero.
* The interval costs O(kept history), ~0.5 ms: it is evaluated every
  :data:`CI_EVERY_INTERVALS` intervals and when the flag's hold is complete and only the
  interval can decide, never per sample, and never by :meth:`diagnostics` (which reports the
  last evaluation), so the same samples give the same events.
* Forecast: ``rpm_steady_s`` [s simulated] after the start or the last rpm/model change (so
  a ramp asks once, at its end; a time jump is no new operating point) the state of that sample is sent to the forecaster.  A newer request
  supersedes an older one: a queued one is skipped, a running one's result is discarded.
  ``"process"`` runs it in a spawned worker process (the kernels hold the GIL; a thread would
  stall the caller for ~2 s), ``"thread"`` in a thread (for GIL-free kernels), ``"sync"``
  in the caller (deterministic, for replay and tests), ``"none"`` not at all (not "off":
  YAML, and so ``-p name:=off``, reads that as false).
* Section source: the midspan motion of the Poincare section and the spectrum comes from
  the lateral state (``section_source="lateral"``, the topic the issue names; the spindle phase
  is then the nearest modal sample's, extrapolated at its speed) or from the modal state
  itself (``"modal"``: midspan = the model's midspan map times the modal coordinates, the
  same numbers the sim node publishes; half the messages to handle, and the section no
  longer depends on how the two topics interleave).
* Determinism: the same sequence of calls gives the same events with the same numbers,
  whatever the forecaster (a ``"sync"`` forecast gives the same lambda as a worker's, but
  its events come at the request instead of at a later :meth:`poll`).  Poincare points use
  the spindle phase of the nearest modal sample, so they also depend on how the two topics
  interleave; lambda, the flag and the Lyapunov intervals do not.
"""
from __future__ import annotations

import ctypes
import math
import multiprocessing
import os
import queue
import signal
import threading
from collections import Counter, deque
from dataclasses import asdict, dataclass, fields
from typing import Callable, Sequence, Union

import numpy as np

from drillstring_sim.dynamics.modal_system import N_STABILIZERS, ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.interface import CONTACT_NAMES, LATERAL_NAMES, SPINDLE_NAME, modal_names
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.chaos import poincare, spectrum
from drillstring_analysis.chaos.lyapunov import StreamingLyapunov, lyapunov_verdict
from drillstring_analysis.chaos.values import finite_or_none as _finite_or_none
from drillstring_analysis.drillstring.operating_point import AnalysisSettings, analyse_point
from drillstring_analysis.drillstring.tangent_flow import DrillstringTangentFlow

TWO_PI = 2.0 * math.pi

#: Name of the status on /diagnostics.
DIAGNOSTIC_NAME = "drillstring_analysis: lateral vibration"
#: diagnostic_msgs/DiagnosticStatus levels.
OK, WARN, ERROR = 0, 1, 2
#: Where the midspan motion of the Poincare section and the spectrum comes from.
SECTION_SOURCES = ("lateral", "modal")
#: Relative change of the spindle speed that counts as an rpm change.
RPM_CHANGE_REL_TOL = 1e-9
#: Modal samples kept to look up the spindle phase of a lateral sample.
PHASE_RECORDS = 16
#: New Poincare points after which the section is classified again.
POINCARE_CLASSIFY_EVERY = 16
#: Fewest lateral samples for a spectrum.
MIN_SPECTRUM_SAMPLES = 64
#: Intervals of lambda history the streaming estimator keeps (its convergence window is the
#: last 20 % of it).
HISTORY_CAPACITY = 1000
#: A step in simulated time longer than this many times the previous step means samples were
#: lost (the simulator samples on a uniform grid; 1.5 leaves room for rounding of the stamps
#: and is exceeded by a single missing sample).
GAP_SPACING_RATIO = 1.5
#: Drop reasons of samples that never reached the core (the others were received and refused).
GAP_REASONS = ("lost", "overload")
#: Two steps in time this close (relative) are one uniform spacing (stamps are rounded to 1 ns).
UNIFORM_REL_TOL = 1e-6
#: Consecutive equal steps that make a stream uniform (an adaptive integrator's steps repeat
#: at most twice or three times, when it splits one).
UNIFORM_STEPS = 5
#: Restart reasons that mean a new operating point (and so a forecast).
FORECAST_REASONS = ("start", "rpm", "model")
#: Text of a value that is not available yet (never "nan").
NOT_AVAILABLE = "n/a"
#: Intervals between two evaluations of lambda's confidence interval (besides those the flag
#: asks for when only the interval can decide).
CI_EVERY_INTERVALS = 10
#: prctl option: a signal for this process when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1


# --- settings ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class LiveSettings:
    """Settings of the live analysis; the names are the analysis node's parameter names."""

    interval_revolutions: float = 0.1       # rev, Delta t of the streaming estimator (thesis 0.1 rev)
    estimator_rate_hz: float = 200.0        # Hz, most samples per simulated second the estimator
                                            # shadows (the rest are checked, not integrated)
    settling_revolutions: float = 300.0     # rev, settling after an rpm/model change or time jump
    lyapunov_threshold: float = 0.05        # 1/s, lambda must cross +-this to set the flag
    flag_hold_intervals: int = 30           # intervals lambda must stay beyond the threshold (at least:
                                            # the flag also waits for its interval to exclude 0)
    judge_after_intervals: int = 50         # intervals accumulated before the flag is judged
    convergence_tol: float = 0.05           # -, relative spread of lambda for "converged"
    time_jump_s: float = 1.0                # s, a larger gap (or confirmed step back) restarts
    rpm_steady_s: float = 0.5               # s, rpm/model unchanged this long before a forecast
    poincare_phase_rad: float = 0.0         # rad, spindle phase of the Poincare section
    section_source: str = "lateral"         # midspan motion for the section and spectrum: the
                                            # lateral_state topic, or the modal state's own
    poincare_capacity: int = 2000           # points kept
    spectrum_samples: int = 4096            # lateral samples in the rolling spectrum
    forecast: bool = True                   # run the forecast at each new operating point
    forecast_settling_revolutions: float = 2000.0   # rev, thesis N_s
    forecast_intervals: int = 500           # thesis N_t
    forecast_interval_revolutions: float = 0.1      # rev, thesis Delta t

    def __post_init__(self) -> None:
        positive = ("interval_revolutions", "estimator_rate_hz", "lyapunov_threshold", "flag_hold_intervals",
                    "convergence_tol", "time_jump_s", "poincare_capacity", "spectrum_samples",
                    "forecast_intervals", "forecast_interval_revolutions")
        non_negative = ("settling_revolutions", "judge_after_intervals", "rpm_steady_s",
                        "forecast_settling_revolutions")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "bool":
                if not isinstance(value, bool):
                    raise ValueError(f"{f.name}: expected true or false, got {value!r}")
                continue
            if f.type == "str":
                if value not in SECTION_SOURCES:
                    raise ValueError(f"{f.name}: must be one of {', '.join(SECTION_SOURCES)}, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{f.name}: expected a finite number, got {value!r}")
            if f.type == "int" and not float(value).is_integer():
                raise ValueError(f"{f.name}: expected an integer, got {value!r}")
            if f.name in positive and not value > 0:
                raise ValueError(f"{f.name}: must be > 0, got {value!r}")
            if f.name in non_negative and not value >= 0:
                raise ValueError(f"{f.name}: must be >= 0, got {value!r}")

    @property
    def forecast_analysis(self) -> AnalysisSettings:
        """The batch analysis the forecast runs."""
        return AnalysisSettings(settle_revolutions=self.forecast_settling_revolutions,
                                intervals=int(self.forecast_intervals),
                                interval_revolutions=self.forecast_interval_revolutions,
                                poincare_phase_rad=self.poincare_phase_rad)

    def estimator_fields(self) -> tuple:
        """The fields whose change restarts the estimator."""
        return (self.interval_revolutions, self.settling_revolutions, self.poincare_phase_rad,
                self.poincare_capacity, self.spectrum_samples, self.section_source)


# --- samples ----------------------------------------------------------------------------------

class SampleError(ValueError):
    """A sample that cannot be used; ``reason`` is the counter key (e.g. ``wrong_names``)."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class ModalSample:
    """One flow state of the modal model, as the sim node publishes it."""

    t: float                    # s, simulated time
    coordinates: np.ndarray     # (N,) modal coordinates [sqrt(kg) m]
    rates: np.ndarray           # (N,) their rates [sqrt(kg) m/s]
    spindle_angle: float        # rad (wrapped or unwrapped)
    spindle_speed: float        # rad/s
    contact: np.ndarray         # (2,) 0/1, upper (top) and lower (bottom) stabilizer

    @property
    def rpm(self) -> float:
        return self.spindle_speed * 60.0 / TWO_PI


@dataclass(frozen=True)
class LateralSample:
    """Displacement [m], velocity [m/s] and contact force [N] at the points of LATERAL_NAMES."""

    t: float
    position: np.ndarray        # (6,)
    velocity: np.ndarray        # (6,)
    effort: np.ndarray          # (6,) or (0,)


class NameMap:
    """Index of each expected name in a message's name list (cached per name list)."""

    def __init__(self, expected: Sequence[str]):
        self.expected = tuple(expected)
        self._cache: dict[tuple, np.ndarray | None] = {self.expected: None}

    def order(self, names: Sequence[str]) -> np.ndarray | None:
        """``None`` for the expected order, else the permutation; SampleError if not a permutation."""
        key = tuple(names)
        if key not in self._cache:
            if len(key) != len(self.expected):
                raise SampleError("wrong_length", f"{len(key)} names, expected {len(self.expected)}")
            if len(set(key)) != len(key) or set(key) != set(self.expected):
                missing = sorted(set(self.expected) - set(key))
                raise SampleError("wrong_names", f"expected {', '.join(self.expected[:3])}, ...; "
                                  f"missing {', '.join(missing) or 'none'} (duplicates or extras given)")
            if len(self._cache) > 16:
                self._cache = {self.expected: None}
            self._cache[key] = np.array([key.index(n) for n in self.expected])
        return self._cache[key]


def _finite(arr: np.ndarray) -> bool:
    """All entries finite (one reduction: a NaN or inf makes the sum non-finite; so would
    finite values near 1e308, which no physical sample has)."""
    return math.isfinite(float(np.add.reduce(arr)))


def _ordered(values, n: int, order: np.ndarray | None, what: str) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise SampleError("invalid_value", f"{what}: not numbers") from None
    if arr.size != n:
        raise SampleError("wrong_length", f"{what}: {arr.size} values, expected {n}")
    if not _finite(arr):
        raise SampleError("non_finite", f"{what}: non-finite value")
    return arr if order is None else arr[order]


def _check_values(t: float, angle: float, speed: float, contact: np.ndarray) -> None:
    """Raise SampleError for a non-finite time or angle, a speed <= 0, a flag not 0/1."""
    if not (math.isfinite(t) and math.isfinite(angle) and math.isfinite(speed)):
        raise SampleError("non_finite", "non-finite time, spindle angle or speed")
    if not speed > 0.0:
        raise SampleError("invalid_value", f"spindle speed must be > 0 rad/s, got {speed!r}")
    if any(c != 0.0 and c != 1.0 for c in contact.tolist()):
        raise SampleError("invalid_value", f"contact flags must be 0 or 1, got {contact.tolist()}")


def parse_modal_state(t: float, names: Sequence[str], position, velocity, name_map: NameMap) -> ModalSample:
    """A :class:`ModalSample` from JointState arrays; raises :class:`SampleError`."""
    order = name_map.order(names)
    n = len(name_map.expected)
    pos = _ordered(position, n, order, "position")
    vel = _ordered(velocity, n, order, "velocity")
    n_modes = n - 1 - N_STABILIZERS
    sample = ModalSample(float(t), pos[:n_modes], vel[:n_modes], float(pos[n_modes]), float(vel[n_modes]),
                         pos[n_modes + 1:])
    _check_values(sample.t, sample.spindle_angle, sample.spindle_speed, sample.contact)
    return sample


def parse_lateral_state(t: float, names: Sequence[str], position, velocity, effort,
                        name_map: NameMap) -> LateralSample:
    """A :class:`LateralSample` from JointState arrays; raises :class:`SampleError`."""
    order = name_map.order(names)
    n = len(LATERAL_NAMES)
    eff = np.zeros(0) if effort is None or len(effort) == 0 else _ordered(effort, n, order, "effort")
    return LateralSample(float(t), _ordered(position, n, order, "position"),
                         _ordered(velocity, n, order, "velocity"), eff)


# --- events -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Restart:
    t: float                # s, sample at which the estimator restarted
    reason: str             # start, rpm, model, time_jump, overload, settings, integration_error
    rpm: float
    settle_until: float     # s, end of settling


@dataclass(frozen=True)
class LyapunovInterval:
    t: float                # s, end of the interval
    rpm: float
    max_lyapunov: float     # 1/s, running finite-time estimate since the end of settling
    intervals: int          # intervals accumulated
    converged: bool
    chaotic: bool | None    # the live flag after this interval (None: no verdict yet)
    regime: str
    # lambda's confidence interval and standard error [1/s] as of the last evaluation (at
    # most CI_EVERY_INTERVALS - 1 intervals old); None while undefined (< 30 intervals).
    max_lyapunov_ci_low: float | None = None
    max_lyapunov_ci_high: float | None = None
    max_lyapunov_stderr: float | None = None


@dataclass(frozen=True)
class FlagTransition:
    t: float
    chaotic: bool
    max_lyapunov: float
    rpm: float
    max_lyapunov_ci_low: float      # 1/s, the interval that allowed the transition
    max_lyapunov_ci_high: float


@dataclass(frozen=True)
class PoincarePoint:
    t: float                # s, time of the section crossing
    x: float                # m, midspan displacement
    y: float
    vx: float               # m/s, midspan velocity
    vy: float


@dataclass(frozen=True)
class ForecastRequested:
    request_id: int
    t: float                # s, sample whose state the forecast starts from
    rpm: float


@dataclass(frozen=True)
class ForecastResult:
    request_id: int
    t: float                # s, of the request
    rpm: float
    max_lyapunov: float     # 1/s, batch estimate at the new operating point
    chaotic: bool           # max_lyapunov > lyapunov_threshold
    regime: str             # operating_point.analyse_point's regime (period-1, chaotic, ...)
    converged: bool
    wall_time_s: float
    max_lyapunov_ci_low: float | None = None    # 1/s, at ci_level; None if undefined
    max_lyapunov_ci_high: float | None = None
    max_lyapunov_stderr: float | None = None    # 1/s
    ci_level: float | None = None
    lyapunov_verdict: str = "undetermined"      # from the interval (chaotic / periodic / undetermined)


@dataclass(frozen=True)
class ForecastFailed:
    request_id: int
    t: float
    rpm: float
    reason: str


@dataclass(frozen=True)
class SampleDropped:
    source: str             # modal_state, lateral_state, model
    reason: str             # wrong_length, wrong_names, non_finite, invalid_value, duplicate,
                            # out_of_order, no_model, invalid_model, integration_error
    detail: str
    t: float | None = None


Event = Union[Restart, LyapunovInterval, FlagTransition, PoincarePoint, ForecastRequested,
              ForecastResult, ForecastFailed, SampleDropped]


@dataclass
class DiagnosticsSnapshot:
    """What ``/diagnostics`` reports (level OK/WARN/ERROR = 0/1/2, key values as strings)."""

    level: int
    message: str
    values: dict[str, str]
    name: str = DIAGNOSTIC_NAME


# --- the chaos flag ---------------------------------------------------------------------------

class ChaosFlag:
    """Live chaos flag with hysteresis and the confidence interval (see the module docstring)."""

    def __init__(self, threshold: float, hold: int, judge_after: int):
        self.threshold, self.hold, self.judge_after = float(threshold), int(hold), int(judge_after)
        self.value: bool | None = None
        self.restart()

    def restart(self) -> None:
        """A new segment: forget the run, keep the value until the segment decides."""
        self.decided = False
        self.blocked = False        # the hold is complete but the interval contains zero
        self._run_sign = 0
        self._run = 0

    @property
    def run(self) -> int:
        """Consecutive intervals lambda has stayed beyond the threshold on one side."""
        return self._run

    def update(self, max_lyapunov: float, intervals: int,
               interval: Callable[[], tuple[float, float]]) -> bool:
        """Account one interval's estimate; ``True`` when the flag changed.

        ``interval()`` gives lambda's confidence interval ``(low, high)`` [1/s] (NaN while
        undefined); it is called only when the hold is complete and the flag would change
        or decide, so an expensive interval is evaluated only when it matters."""
        if intervals < self.judge_after:
            return False
        sign = 1 if max_lyapunov > self.threshold else (-1 if max_lyapunov < -self.threshold else 0)
        self._run = self._run + 1 if (sign != 0 and sign == self._run_sign) else (1 if sign else 0)
        self._run_sign = sign
        self.blocked = False
        if sign == 0 or self._run < self.hold:
            return False
        chaotic = sign > 0
        if self.decided and self.value is chaotic:
            return False
        low, high = interval()
        if not (low > 0.0 if chaotic else high < 0.0):       # NaN: not yet defined
            self.blocked = True
            return False
        self.decided = True
        if self.value is chaotic:
            return False
        self.value = chaotic
        return True


# --- forecast workers -------------------------------------------------------------------------

@dataclass(frozen=True)
class ForecastRequest:
    request_id: int
    t: float
    rpm: float
    model_json: str
    z: np.ndarray               # modal state [y, y', theta]
    flags: np.ndarray           # contact flags (int)
    settings: AnalysisSettings
    threshold: float            # 1/s


def run_forecast(request: ForecastRequest, systems: dict | None = None) -> Union[ForecastResult, ForecastFailed]:
    """The batch analysis of one request (any thread or process); never raises."""
    try:
        systems = {} if systems is None else systems
        cfg = ModelConfig.from_json(request.model_json)
        if request.model_json not in systems:
            systems.clear()
            systems[request.model_json] = ModalSystem.from_config(cfg)
        state = stepper.IntegratorState(request.t, np.array(request.z, dtype=float),
                                           np.array(request.flags, dtype=np.int64))
        res = analyse_point(cfg, request.rpm, request.settings, state=state,
                            system=systems[request.model_json])
        lam = res.max_lyapunov
        if not math.isfinite(lam):
            return ForecastFailed(request.request_id, request.t, request.rpm, "non-finite exponent")
        low, high = res.max_lyapunov_ci
        return ForecastResult(request.request_id, request.t, request.rpm, lam, lam > request.threshold,
                              res.regime, bool(res.converged), res.wall_time_s, _finite_or_none(low),
                              _finite_or_none(high), _finite_or_none(res.stderr), res.ci_level,
                              res.lyapunov_verdict)
    except Exception as err:        # a worker must report, never die
        return ForecastFailed(request.request_id, request.t, request.rpm, f"{type(err).__name__}: {err}")


def _warm_up() -> None:
    """Load (or compile) the kernels a forecast uses, so the first one takes ~2 s, not ~20 s."""
    run_forecast(ForecastRequest(0, 0.0, 45.0, ModelConfig().to_json(), ModalSystem.from_config(
        ModelConfig()).initial_state(), np.zeros(N_STABILIZERS, dtype=np.int64),
        AnalysisSettings(settle_revolutions=1.0, intervals=1, poincare_revolutions=0), 0.0))


def serve_forecasts(requests, results, warm_up: bool = True) -> None:
    """Worker loop: run the newest queued request, put its result; ``None`` ends the loop."""
    if warm_up:
        _warm_up()
    systems: dict = {}
    while True:
        request = requests.get()
        while request is not None:          # skip superseded requests still queued
            try:
                newer = requests.get_nowait()
            except queue.Empty:
                break
            request = newer
        if request is None:
            return
        results.put(run_forecast(request, systems))


def die_with_parent(parent_pid: int) -> None:
    """Linux: the kernel kills this process when its parent dies, even by SIGKILL (a closed
    queue is only noticed at the next request, which never comes)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        return                          # not Linux: the EOF on the queue remains
    if os.getppid() != parent_pid:      # the parent died before the request took effect
        os._exit(0)


def _serve_in_process(requests, results, parent_pid: int) -> None:
    """Worker process body: Ctrl-C in a terminal reaches the whole process group, but only
    the parent decides when the worker ends; a parent that died closes the pipe (EOFError)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent_pid)
    try:
        serve_forecasts(requests, results)
    except (EOFError, OSError, BrokenPipeError):
        pass


class Forecaster:
    """Runs forecast requests: ``mode`` = "process", "thread", "sync" or "none"."""

    MODES = ("process", "thread", "sync", "none")

    def __init__(self, mode: str = "process"):
        if mode not in self.MODES:
            raise ValueError(f"forecaster: must be one of {', '.join(self.MODES)}, got {mode!r}")
        self.mode = mode
        self._worker = None
        self._ready: list = []
        if mode == "process":
            ctx = multiprocessing.get_context("spawn")     # never fork a process with DDS threads
            self._requests, self._results = ctx.Queue(), ctx.Queue()
            self._worker = ctx.Process(target=_serve_in_process, args=(self._requests, self._results, os.getpid()),
                                       name="drillstring-forecast", daemon=True)
        elif mode == "thread":
            self._requests, self._results = queue.Queue(), queue.Queue()
            self._worker = threading.Thread(target=serve_forecasts, args=(self._requests, self._results),
                                            name="drillstring-forecast", daemon=True)
        if self._worker is not None:
            self._worker.start()

    def submit(self, request: ForecastRequest) -> None:
        if self.mode == "sync":
            self._ready.append(run_forecast(request))
        elif self._worker is not None:
            self._requests.put(request)

    def poll(self) -> list:
        """Results finished since the last call."""
        out, self._ready = self._ready, []
        if self._worker is not None:
            while True:
                try:
                    out.append(self._results.get_nowait())
                except (queue.Empty, OSError, ValueError):
                    break
        return out

    def close(self, timeout_s: float = 0.5) -> None:
        """Stop the worker (a process mid-forecast is terminated)."""
        worker, self._worker = self._worker, None
        if worker is None:
            return
        if isinstance(worker, threading.Thread):
            self._requests.put(None)
            worker.join(timeout_s)           # a daemon thread mid-forecast dies with the process
            return
        stop_process(worker, self._requests, self._results, min(timeout_s, 0.1), timeout_s,
                     lambda process: process.terminate())


def stop_process(process, requests, results, grace_s: float, timeout_s: float, kill: Callable) -> None:
    """End a worker process that serves ``requests``: None on the queue, ``grace_s`` [s] to leave
    by itself, then ``kill(process)`` and up to ``timeout_s`` [s] more; both queues are closed
    without waiting for their feeder threads (the process may have died holding a message)."""
    try:
        requests.put(None)
    except (OSError, ValueError):
        pass
    process.join(grace_s)
    if process.is_alive():
        kill(process)
        process.join(timeout_s)
    for q in (requests, results):
        q.cancel_join_thread()
        q.close()


# --- the watchdog -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Stall:
    """No sample analysed for ``idle_s`` [s wall] while the simulated clock advanced ``advanced_s`` [s]."""

    idle_s: float
    advanced_s: float

    def text(self) -> str:
        return (f"no samples analysed for {self.idle_s:.1f} s while the simulator advanced "
                f"{self.advanced_s:.1f} s")


class StallWatchdog:
    """Whether the analysis stands still while the simulation goes on: :meth:`check` with the
    analysed time and the clock [s simulated] and a wall time [s] gives a :class:`Stall` once
    ``timeout_s`` of wall time passed without a newly analysed sample while the clock advanced
    (a paused or stopped simulator is no stall). :meth:`recovery_due` says when to try to
    recover: at the stall, then every ``timeout_s`` while it lasts."""

    def __init__(self, timeout_s: float):
        self.timeout_s = float(timeout_s)
        self.recoveries = 0
        self._analysed: float | None = None
        self._since: float | None = None        # s wall, when the analysed time last moved
        self._clock_then: float | None = None   # s simulated, the clock at that moment
        self._recovered_at: float | None = None

    def check(self, analysed_t: float | None, clock_t: float | None, now: float) -> Stall | None:
        if self._since is None or analysed_t != self._analysed:
            self._analysed, self._since, self._clock_then, self._recovered_at = analysed_t, now, clock_t, None
            return None
        if self._clock_then is None:
            self._clock_then = clock_t
        idle = now - self._since
        advanced = 0.0 if clock_t is None or self._clock_then is None else clock_t - self._clock_then
        return Stall(idle, advanced) if idle >= self.timeout_s and advanced > 0.0 else None

    def recovery_due(self, now: float) -> bool:
        """True (and counted) when a recovery should be tried now; call it only during a stall."""
        if self._recovered_at is not None and now - self._recovered_at < self.timeout_s:
            return False
        self._recovered_at, self.recoveries = now, self.recoveries + 1
        return True


# --- the core ---------------------------------------------------------------------------------

@dataclass
class _Segment:
    """A stretch of constant rpm and model: one estimator run."""

    rpm: float
    speed: float                # rad/s
    t_start: float
    settle_until: float
    estimator: StreamingLyapunov
    forecast_due: float | None  # s; None once requested
    max_lyapunov: float = math.nan
    converged: bool = False
    lyapunov_events: int = 0
    ci: tuple[float, float] = (math.nan, math.nan)     # 1/s, lambda's interval at ci_at
    stderr: float = math.nan                           # 1/s
    ci_at: int = 0                                     # intervals done at its evaluation
    last_fed: float = -math.inf                        # s, time of the last sample the estimator took
    settle_from: float | None = None                   # s, where the settling began (an overload
                                                       # restart keeps it); None: t_start

    def refresh_interval(self) -> tuple[float, float]:
        """Evaluate lambda's interval now (once per interval count at most)."""
        done = self.estimator.intervals_done
        if done != self.ci_at:
            self.ci, self.stderr, self.ci_at = self.estimator.max_lyapunov_ci, float(self.estimator.stderr[0]), done
        return self.ci

    def interval_excludes_zero(self, chaotic: bool) -> bool:
        low, high = self.ci
        return low > 0.0 if chaotic else high < 0.0


class AnalysisCore:
    """Live analysis of a stream of modal and lateral states (see the module docstring)."""

    def __init__(self, settings: LiveSettings = LiveSettings(), forecaster: str | Forecaster = "sync"):
        self.settings = settings
        self.forecaster = forecaster if isinstance(forecaster, Forecaster) else Forecaster(forecaster)
        self.dropped: Counter = Counter()
        self.restarts: Counter = Counter()
        self.forecasts_superseded = 0
        self.flag = ChaosFlag(settings.lyapunov_threshold, settings.flag_hold_intervals,
                              settings.judge_after_intervals)
        self.model: ModelConfig | None = None
        self.model_json: str | None = None
        self._system: ModalSystem | None = None
        self._flow_template: DrillstringTangentFlow | None = None
        self._modal_names: NameMap | None = None
        self._lateral_names = NameMap(LATERAL_NAMES)
        self._segment: _Segment | None = None
        self._pending_reason = "start"
        self._last_t: float | None = None
        self._step: float | None = None            # s, step between the last two samples
        self._uniform_steps = 0                    # consecutive steps equal to the one before
        self._spacing: float | None = None         # s, the stream's uniform spacing, once seen
        self._carried: _Segment | None = None      # the segment an overload gap interrupted
        self._gap_events: list[Event] = []         # losses seen by _check_time, for the caller
        self._last_sample: ModalSample | None = None
        self._jump_candidate: float | None = None
        self._angle: float | None = None           # unwrapped spindle angle of the last sample
        self._phases: deque = deque(maxlen=PHASE_RECORDS)   # (t, unwrapped angle, speed)
        self._last_lateral_t: float | None = None
        self._forecast_id = 0
        self.forecast: ForecastResult | None = None
        self._forecast_failed = False
        self._poincare_class: poincare.PoincareClass | None = None
        self._poincare_classified_at = 0
        self._new_poincare_buffers()

    # --- inputs ---------------------------------------------------------------------------
    def set_model(self, text: str) -> list[Event]:
        """The model configuration JSON (``ModelConfig.to_json()``); a repeat is ignored."""
        try:
            cfg = ModelConfig.from_json(text)
            if cfg == self.model:
                return []
            system = ModalSystem.from_config(cfg)
        except (ValueError, TypeError, AttributeError, ArithmeticError, np.linalg.LinAlgError) as err:
            return [self._drop("model", "invalid_model", str(err))]
        self.model, self.model_json, self._system = cfg, cfg.to_json(), system
        self._modal_names = NameMap(modal_names(system.n_modes))
        self._segment = None
        self._pending_reason = "start" if self._last_sample is None else "model"
        return []

    def feed_modal_state(self, t: float, names: Sequence[str], position, velocity) -> list[Event]:
        """A ``/drillstring/modal_state`` sample as JointState arrays."""
        if self._modal_names is None:
            return [self._drop("modal_state", "no_model", "no valid model received yet", t)]
        try:
            sample = parse_modal_state(t, names, position, velocity, self._modal_names)
        except SampleError as err:
            return [self._drop("modal_state", err.reason, err.detail, t)]
        return self._accept_modal(sample)

    def shed(self, source: str, count: int, detail: str) -> list[Event]:
        """``count`` messages of ``source`` the node dropped on purpose to catch up (counted as
        ``<source>.overload``); shed modal states restart the estimate at the next sample."""
        if count <= 0:
            return []
        self.dropped[f"{source}.overload"] += count - 1
        if source == "modal_state":
            self._overload_gap()
        return [self._drop(source, "overload", detail)]

    def reject(self, source: str, reason: str, detail: str) -> list[Event]:
        """Count a message that could not even be read (e.g. malformed bytes on ``source``)."""
        return [self._drop(source, reason, detail)]

    def feed_modal(self, sample: ModalSample) -> list[Event]:
        """A modal state sample as arrays (validated like :meth:`feed_modal_state`)."""
        if self._system is None:
            return [self._drop("modal_state", "no_model", "no valid model received yet", sample.t)]
        n = self._system.n_modes
        try:
            coordinates = np.asarray(sample.coordinates, dtype=float)
            rates = np.asarray(sample.rates, dtype=float)
            contact = np.asarray(sample.contact, dtype=float)
            if coordinates.shape != (n,) or rates.shape != (n,) or contact.shape != (N_STABILIZERS,):
                raise SampleError("wrong_length", f"expected {n} modal coordinates and rates, 2 contact flags")
            if not (_finite(coordinates) and _finite(rates) and _finite(contact)):
                raise SampleError("non_finite", "non-finite value")
            _check_values(float(sample.t), float(sample.spindle_angle), float(sample.spindle_speed), contact)
        except (SampleError, TypeError, ValueError) as err:
            reason = err.reason if isinstance(err, SampleError) else "invalid_value"
            return [self._drop("modal_state", reason, str(err), sample.t)]
        return self._accept_modal(ModalSample(float(sample.t), coordinates, rates, float(sample.spindle_angle),
                                              float(sample.spindle_speed), contact))

    def _accept_modal(self, sample: ModalSample) -> list[Event]:
        """A sample whose values are valid: check its time, then analyse it."""
        problem = self._check_time(sample.t)
        if problem is not None:
            return [problem]
        events, self._gap_events = self._gap_events, []
        seg = self._segment
        if seg is None or not _same_speed(sample.spindle_speed, seg.speed):
            if seg is not None:
                self._pending_reason = "rpm"
            events.append(self._start_segment(sample))
            seg = self._segment
        self._track_phase(sample)
        try:
            accepted = self._feed_estimator(seg, sample)
        except (stepper.IntegrationError, ValueError, FloatingPointError) as err:
            events.append(self._drop("modal_state", "integration_error", str(err), sample.t))
            self._segment, self._pending_reason = None, "integration_error"
            accepted = False
        if not accepted and self._segment is not None:
            events.append(self._drop("modal_state", "rejected", "rejected by the estimator", sample.t))
        self._last_t, self._last_sample = sample.t, sample
        if self._segment is not None:
            if self.settings.section_source == "modal":
                events += self._feed_section(sample.t, self._angle, self._system.midspan_map @ sample.coordinates,
                                             self._system.midspan_map @ sample.rates)
            events += self._interval_events(seg)
            events += self._maybe_request_forecast(seg, sample)
        return events + self.poll()

    def _feed_estimator(self, seg: _Segment, sample: ModalSample) -> bool:
        """Samples closer than 1/estimator_rate_hz to the last one the estimator took are
        skipped: it integrates its own model between the samples it shadows, so a faster
        stream only costs time (5 ms between anchors at the 200 Hz default)."""
        if sample.t - seg.last_fed < (1.0 - 1e-6) / self.settings.estimator_rate_hz:
            return True
        seg.last_fed = sample.t
        return seg.estimator.feed(sample.t, self._flow_state(sample))

    def feed_lateral_state(self, t: float, names: Sequence[str], position, velocity, effort=()) -> list[Event]:
        """A ``/drillstring/lateral_state`` sample as JointState arrays."""
        try:
            sample = parse_lateral_state(t, names, position, velocity, effort, self._lateral_names)
        except SampleError as err:
            return [self._drop("lateral_state", err.reason, err.detail, t)]
        return self.feed_lateral(sample)

    def feed_lateral(self, sample: LateralSample) -> list[Event]:
        """A lateral sample as arrays: feeds the Poincare section and the spectrum."""
        last = self._last_lateral_t
        if last is not None and sample.t <= last and last - sample.t <= self.settings.time_jump_s:
            reason = "duplicate" if sample.t == last else "out_of_order"
            return [self._drop("lateral_state", reason, f"t = {sample.t!r} s after {last!r} s", sample.t)]
        self._last_lateral_t = sample.t
        seg = self._segment
        if self.settings.section_source != "lateral" or seg is None or sample.t < seg.t_start:
            return []
        return self._feed_section(sample.t, self._phase_at(sample.t), sample.position[:2], sample.velocity[:2])

    def poll(self) -> list[Event]:
        """Forecast results that arrived; superseded ones are dropped."""
        events: list[Event] = []
        for result in self.forecaster.poll():
            if result.request_id != self._forecast_id:
                self.forecasts_superseded += 1
                continue
            self.forecast = result if isinstance(result, ForecastResult) else None
            self._forecast_failed = isinstance(result, ForecastFailed)
            events.append(result)
        return events

    def configure(self, settings: LiveSettings) -> list[Event]:
        """Apply new settings; a change of the estimator's settings restarts it."""
        old, self.settings = self.settings, settings
        self.flag.threshold = settings.lyapunov_threshold
        self.flag.hold, self.flag.judge_after = settings.flag_hold_intervals, settings.judge_after_intervals
        if old.estimator_fields() != settings.estimator_fields():
            self._new_poincare_buffers()
            if self._segment is not None:
                self._segment, self._pending_reason = None, "settings"
        return []

    def close(self) -> None:
        self.forecaster.close()

    # --- outputs --------------------------------------------------------------------------
    @property
    def rpm(self) -> float | None:
        return None if self._segment is None else self._segment.rpm

    @property
    def max_lyapunov(self) -> float | None:
        """Latest running lambda_max [1/s] of this segment (None before the first interval)."""
        seg = self._segment
        return None if seg is None or not math.isfinite(seg.max_lyapunov) else seg.max_lyapunov

    @property
    def analysed_time(self) -> float | None:
        """Time of the last accepted modal sample [s]."""
        return self._last_t

    def regime(self) -> str:
        """waiting, settling, undetermined, periodic, quasi-periodic or chaotic."""
        seg = self._segment
        if seg is None:
            return "waiting"
        if seg.lyapunov_events == 0 or not self.flag.decided:
            return "settling" if self._last_t is None or self._last_t < seg.settle_until else "undetermined"
        if not seg.interval_excludes_zero(bool(self.flag.value)):
            return "undetermined"
        if self.flag.value:
            return "chaotic"
        cls = self._poincare_class
        return "quasi-periodic" if cls is not None and cls.regime == "quasi-periodic" else "periodic"

    def verdict_reason(self) -> str:
        """Why :meth:`regime` is what it is (one sentence)."""
        seg, regime = self._segment, self.regime()
        if regime in ("waiting", "settling"):
            return regime
        flag = self.flag
        judged = seg.estimator.intervals_done
        if regime == "undetermined" and not flag.decided and not flag.blocked:
            if judged < flag.judge_after:
                return f"judging after {flag.judge_after} intervals ({judged} so far)"
            return (f"lambda_max has stayed beyond +-{flag.threshold:g} 1/s for {flag.run} of "
                    f"{flag.hold} intervals")
        return lyapunov_verdict(*seg.ci, seg.estimator.ci_level)[1]

    def dominant_frequency_hz(self) -> float | None:
        """Largest peak of the midspan x spectrum over the last ``spectrum_samples`` samples."""
        if len(self._spectrum) < MIN_SPECTRUM_SAMPLES:
            return None
        data = np.array(self._spectrum)
        dt = float(np.median(np.diff(data[:, 0])))
        if not dt > 0.0:
            return None
        freqs, amp = spectrum.amplitude_spectrum(data[:, 1], 1.0 / dt)
        peaks = spectrum.dominant_peaks(freqs, amp, n=1)
        return peaks[0][0] if peaks and math.isfinite(peaks[0][0]) else None

    def diagnostics(self, lag_s: float | None = None, max_lag_s: float = 1.0) -> DiagnosticsSnapshot:
        """The status for /diagnostics; ``lag_s`` [s]: how far the analysis is behind the sim."""
        regime = self.regime()
        seg = self._segment
        level = {"periodic": OK, "chaotic": ERROR}.get(regime, WARN)
        lam = self.max_lyapunov
        message = regime
        if regime == "settling" and seg is not None and self._last_t is not None:
            since = seg.t_start if seg.settle_from is None else seg.settle_from
            message = f"settling: {self._last_t - since:.1f} of {seg.settle_until - since:.1f} s"
        elif regime == "waiting":
            message = "waiting for the model and modal states"
        elif lam is not None:
            message = f"{regime}, max Lyapunov exponent {lam:+.3f} 1/s"
            if regime == "undetermined":
                message += f": {self.verdict_reason()}"
        if self._poincare_class is not None and self._poincare_class.period and regime == "periodic":
            message += f" (period-{self._poincare_class.period})"
        if lag_s is not None and math.isfinite(lag_s) and lag_s > max_lag_s:
            level = max(level, WARN)
            message += f"; falling behind by {lag_s:.2f} s"
        freq = self.dominant_frequency_hz()
        forecast = self.forecast
        values = {
            "rpm": _fmt(self.rpm, "{:.3f}"),
            "max_lyapunov": _fmt(lam, "{:.6f}"),
            "converged": str(bool(seg is not None and seg.converged)).lower(),
            "regime": regime,
            "dominant_frequency_hz": _fmt(freq, "{:.4f}"),
            "poincare_points": str(len(self._poincare)),
            "forecast_regime": self._forecast_regime(),
            "forecast_lyapunov": _fmt(None if forecast is None else forecast.max_lyapunov, "{:.6f}"),
            "forecast_lyapunov_ci": forecast_interval_text(forecast),
            "samples_dropped": str(sum(self.dropped.values())),
            "chaotic": "unknown" if self.flag.value is None else str(self.flag.value).lower(),
            "intervals": str(0 if seg is None else seg.estimator.intervals_done),
            "analysed_time_s": _fmt(self._last_t, "{:.3f}"),
            "lag_s": _fmt(lag_s, "{:.3f}"),
            "forecast_rpm": _fmt(None if forecast is None else forecast.rpm, "{:.3f}"),
            "forecasts_superseded": str(self.forecasts_superseded),
            "max_lyapunov_ci_low": _fmt(None if seg is None else seg.ci[0], "{:.6f}"),
            "max_lyapunov_ci_high": _fmt(None if seg is None else seg.ci[1], "{:.6f}"),
            "max_lyapunov_stderr": _fmt(None if seg is None else seg.stderr, "{:.6f}"),
            "ci_level": _fmt(None if seg is None else seg.estimator.ci_level, "{:g}"),
            "verdict_reason": self.verdict_reason(),
        }
        values.update({f"dropped_{key}": str(n) for key, n in sorted(self.dropped.items())})
        return DiagnosticsSnapshot(level, message, values)

    # --- internals ------------------------------------------------------------------------
    def _drop(self, source: str, reason: str, detail: str, t=None) -> SampleDropped:
        self.dropped[f"{source}.{reason}"] += 1
        if source == "modal_state" and reason not in GAP_REASONS:
            self._step = self._spacing = None   # a sample was there: the next step is no loss
        t = float(t) if isinstance(t, (int, float)) and math.isfinite(t) else None
        return SampleDropped(source, reason, detail, t)

    def _check_time(self, t: float) -> SampleDropped | None:
        """Duplicates and out-of-order samples are dropped; a long gap, or a step back that the
        next sample confirms, is a jump in time (the estimate restarts)."""
        last, jump = self._last_t, self.settings.time_jump_s
        candidate, self._jump_candidate = self._jump_candidate, None
        if last is None:
            return None
        if t == last:
            return self._drop("modal_state", "duplicate", f"t = {t!r} s again", t)
        if t < last:
            if last - t > jump and candidate is not None and candidate < t <= candidate + jump:
                self._time_jump()
                return None
            if last - t > jump:
                self._jump_candidate = t      # a new time line if the next sample continues it
            return self._drop("modal_state", "out_of_order", f"t = {t!r} s after {last!r} s", t)
        if t - last > jump:
            if self._pending_reason != "overload" or self._segment is not None:
                self._time_jump()           # (after a shed backlog, the gap is that backlog)
            return None
        if self._spacing is not None and t - last > GAP_SPACING_RATIO * self._spacing:
            self._lost_before(t)
            return None
        # A spacing is known once UNIFORM_STEPS steps of one segment agree: a stream on a uniform
        # grid (the simulator's); an irregular one (integrator steps) is never checked for losses.
        step = t - last if self._segment is not None else None
        same = step is not None and self._step is not None and abs(step - self._step) <= UNIFORM_REL_TOL * step
        self._uniform_steps = self._uniform_steps + 1 if same else 0
        self._step = step
        self._spacing = step if self._uniform_steps >= UNIFORM_STEPS - 1 else None
        return None

    def _lost_before(self, t: float) -> None:
        """Samples were lost before ``t``: counted (the spacing says how many), and the sample
        at ``t`` opens a new segment; the event is returned with that sample's events."""
        last = self._last_t
        missing = max(1, round((t - last) / self._spacing) - 1)
        self.dropped["modal_state.lost"] += missing - 1
        self._gap_events.append(self._drop("modal_state", "lost", f"{missing} sample(s) missing between "
                                           f"t = {last!r} s and {t!r} s", t))
        self._overload_gap()

    def _overload_gap(self) -> None:
        """Samples are missing: the next sample starts a new segment at the same operating point."""
        if self._segment is not None:
            self._carried = self._segment
        self._segment, self._pending_reason = None, "overload"
        self._angle, self._spacing, self._step = None, None, None
        self._phases.clear()

    def _time_jump(self) -> None:
        self._segment, self._pending_reason, self._carried = None, "time_jump", None
        self._last_t, self._angle, self._last_lateral_t = None, None, None
        self._spacing, self._step = None, None
        self._phases.clear()

    def _start_segment(self, s: ModalSample) -> Restart:
        settings = self.settings
        rpm = s.rpm
        period = 60.0 / rpm
        reason, self._pending_reason = self._pending_reason, "rpm"
        carried, self._carried = self._carried, None
        if reason == "overload" and carried is not None and not _same_speed(carried.speed, s.spindle_speed):
            reason = "rpm"      # the rpm changed while samples were missing: a new operating point
        settle_until = s.t + settings.settling_revolutions * period
        # A new operating point is forecast; a time jump or new settings are the same point.
        forecast = self._forecasting() and reason in FORECAST_REASONS
        forecast_due = s.t + settings.rpm_steady_s if forecast else None
        if reason == "overload" and carried is not None:
            # the same operating point: the simulator's orbit went on settling meanwhile
            settle_until, forecast_due = max(s.t, carried.settle_until), carried.forecast_due
        flow = DrillstringTangentFlow(self._system, rpm)
        estimator = StreamingLyapunov(flow, interval=settings.interval_revolutions * period, k=1,
                                      settle_time=settle_until - s.t, history_capacity=HISTORY_CAPACITY,
                                      convergence_tol=settings.convergence_tol)
        self._segment = _Segment(rpm, s.spindle_speed, s.t, settle_until, estimator, forecast_due=forecast_due)
        if reason == "overload" and carried is not None:
            self._segment.settle_from = carried.t_start if carried.settle_from is None else carried.settle_from
        self.restarts[reason] += 1
        self.flag.restart()
        self._new_poincare_buffers()
        return Restart(s.t, reason, rpm, settle_until)

    def _forecasting(self) -> bool:
        return self.settings.forecast and self.forecaster.mode != "none"

    def _new_poincare_buffers(self) -> None:
        self._poincare = poincare.PoincareBuffer(self.settings.poincare_capacity, self.settings.poincare_phase_rad)
        self._spectrum: deque = deque(maxlen=int(self.settings.spectrum_samples))
        self._poincare_class, self._poincare_classified_at, self._poincare_total = None, 0, 0

    def _track_phase(self, s: ModalSample) -> None:
        """Unwrap the spindle angle (the sim may publish it wrapped) and remember it by time."""
        if self._angle is None or self._last_t is None:
            angle = s.spindle_angle
        else:
            predicted = self._angle + s.spindle_speed * (s.t - self._last_t)
            angle = s.spindle_angle + TWO_PI * round((predicted - s.spindle_angle) / TWO_PI)
        self._angle = angle
        self._phases.append((s.t, angle, s.spindle_speed))

    def _phase_at(self, t: float) -> float | None:
        """Unwrapped spindle angle at ``t`` from the nearest earlier (else the oldest) modal sample."""
        if not self._phases:
            return None
        record = self._phases[0]
        for rec in reversed(self._phases):
            if rec[0] <= t:
                record = rec
                break
        t_m, angle, speed = record
        if abs(t - t_m) > self.settings.time_jump_s:
            return None
        return angle + speed * (t - t_m)

    def _feed_section(self, t: float, angle: float | None, xy: np.ndarray, vxy: np.ndarray) -> list[Event]:
        """Midspan displacement xy [m] and velocity vxy [m/s] into the spectrum and the section."""
        self._spectrum.append((t, float(xy[0])))
        if angle is None:
            return []
        stored = self._poincare.feed(t, angle, np.concatenate([xy, vxy]))
        if not stored:
            return []
        self._poincare_total += stored
        times, points = self._poincare.points()
        return [PoincarePoint(float(tp), *map(float, p)) for tp, p in zip(times[-stored:], points[-stored:])]

    def _flow_state(self, s: ModalSample) -> np.ndarray:
        """The estimator's state: [y, y', theta, contact flags]."""
        return np.concatenate([s.coordinates, s.rates, [self._angle], s.contact])

    def _interval_events(self, seg: _Segment) -> list[Event]:
        done = seg.estimator.intervals_done
        new = done - seg.lyapunov_events
        if new <= 0:
            return []
        history_t, history = seg.estimator.history_t[-new:], seg.estimator.history[-new:, 0]
        seg.converged = bool(seg.estimator.converged)
        events: list[Event] = []
        for i, (t, lam) in enumerate(zip(history_t, history)):
            seg.lyapunov_events += 1
            if not math.isfinite(lam):
                self.dropped["lyapunov.non_finite"] += 1
                continue
            seg.max_lyapunov = float(lam)
            n = done - new + i + 1
            # The estimator's interval is that of its latest interval: evaluate it at the last
            # of a batch (a flag asking earlier in a batch gets that one too).
            if n == done and n - seg.ci_at >= CI_EVERY_INTERVALS:
                seg.refresh_interval()
            if self.flag.update(lam, n, seg.refresh_interval):
                events.append(FlagTransition(float(t), bool(self.flag.value), float(lam), seg.rpm, *seg.ci))
            self._classify_poincare(lam)
            events.append(LyapunovInterval(float(t), seg.rpm, float(lam), n, seg.converged, self.flag.value,
                                           self.regime(), _finite_or_none(seg.ci[0]),
                                           _finite_or_none(seg.ci[1]), _finite_or_none(seg.stderr)))
        # Events precede by time: a transition happens at its interval's end.
        return sorted(events, key=lambda e: (e.t, isinstance(e, LyapunovInterval)))

    def _classify_poincare(self, lam: float) -> None:
        """Classify the settled section every POINCARE_CLASSIFY_EVERY new points."""
        n = self._poincare_total
        if n - self._poincare_classified_at < POINCARE_CLASSIFY_EVERY and self._poincare_class is not None:
            return
        if len(self._poincare) < poincare.DEFAULT_MIN_POINTS:
            return
        times, points = self._poincare.points()
        points = points[times >= self._segment.settle_until]
        self._poincare_classified_at = n
        self._poincare_class = poincare.classify_poincare(points, max_lyapunov=lam)

    def _maybe_request_forecast(self, seg: _Segment, s: ModalSample) -> list[Event]:
        if seg.forecast_due is None or s.t < seg.forecast_due:
            return []
        seg.forecast_due = None
        self._forecast_id += 1
        self._forecast_failed = False
        z = np.concatenate([s.coordinates, s.rates, [self._angle]])
        request = ForecastRequest(self._forecast_id, s.t, seg.rpm, self.model_json, z,
                                  s.contact.astype(np.int64), self.settings.forecast_analysis,
                                  self.settings.lyapunov_threshold)
        self.forecaster.submit(request)
        return [ForecastRequested(self._forecast_id, s.t, seg.rpm)]

    def _forecast_regime(self) -> str:
        forecast = self.forecast
        if forecast is not None and forecast.request_id == self._forecast_id:
            return forecast.regime
        if self._forecast_failed:
            return "failed"
        if self._forecast_id > 0:
            return "running"
        return NOT_AVAILABLE


def _same_speed(a: float, b: float) -> bool:
    return abs(a - b) <= RPM_CHANGE_REL_TOL * max(abs(a), abs(b))


def _fmt(value: float | None, spec: str) -> str:
    return spec.format(value) if value is not None and math.isfinite(value) else NOT_AVAILABLE


def forecast_interval_text(forecast: ForecastResult | None) -> str:
    """``[low, high]`` [1/s] of a forecast (JSON-readable), or n/a."""
    if forecast is None or forecast.max_lyapunov_ci_low is None or forecast.max_lyapunov_ci_high is None:
        return NOT_AVAILABLE
    return f"[{forecast.max_lyapunov_ci_low:.6f}, {forecast.max_lyapunov_ci_high:.6f}]"


def event_dict(event: Event) -> dict:
    """A JSON-friendly dict of an event, with its type under ``"event"``."""
    return {"event": type(event).__name__, **asdict(event)}
