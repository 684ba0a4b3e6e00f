"""What the analysis node does with its samples, as a plain class: :class:`AnalysisCore`.

No rclpy and no message types here: the node (``analysis_node``), the MCAP replay, the tests
and the benchmarks all drive this one class with numpy arrays and read plain dataclasses back,
so the replay gets exactly what the node published.  ``from drillstring_analysis import live``
is the entry; its parts:

* :mod:`.settings` -- :class:`LiveSettings`, validated once;
* :mod:`.samples` -- :class:`ModalSample`, :class:`LateralSample`, their parsing (:class:`SampleError`);
* :mod:`.timeline` -- duplicates, out-of-order samples, time jumps and lost samples;
* :mod:`.events` -- the event dataclasses, :class:`DiagnosticsSnapshot`, :func:`event_dict`;
* :mod:`.flag` -- :class:`ChaosFlag`; :mod:`.section` -- spindle phase, Poincare section, spectrum;
* :mod:`.forecaster` -- :class:`Forecaster`, the worker-process lifecycle, :class:`ForecastBook`;
* :mod:`.core` -- :class:`AnalysisCore`; :mod:`.diagnostics` -- its /diagnostics status;
* :mod:`.load` -- :class:`LoadShedder` and :class:`StallWatchdog`, the node's pace keeping;
* :mod:`.measured` -- :class:`~.measured.MeasuredChaosCore` (``source:=measured``).
* :mod:`.stick_slip_monitor` -- :class:`~.stick_slip_monitor.SpeedStickSlip` (``measured_kind:=speed``).

May import: ``drillstring_sim`` (model, integration, interface; not ``ros/``),
``drillstring_analysis.chaos`` and ``.drillstring``; no rclpy.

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
* lateral state: names :data:`drillstring_sim.interface.LATERAL_NAMES`, position [m], velocity [m/s], effort [N] (the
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

No event carries a non-finite number.  Regimes (the words of :mod:`drillstring_analysis.chaos.regimes`):
waiting (no model or sample yet), settling, undetermined (settled, lambda not held beyond the
threshold or its interval containing zero), periodic, quasi-periodic (not chaotic and the
section is a closed curve), chaotic.  A live parameter change reaches
the core through :meth:`configure`, not through the samples: a replay of a recording made
with changed settings needs the same settings to reproduce it.

Behaviour
---------
* The rpm is the spindle speed of the modal state (rpm = speed * 60 / 2 pi).  A change of it
  (relative 1e-9), a new model, or a jump in time (forward or confirmed backward by more
  than ``time_jump_s``) restarts the estimator: ``settling`` for ``settling_revolutions``,
  then lambda accumulates from there (:class:`StreamingLyapunov`, shadowing the received
  states, interval ``interval_revolutions`` of a revolution).
* Samples missing from the stream: a step in time longer than :data:`~.timeline.GAP_SPACING_RATIO` times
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
  :data:`~.core.CI_EVERY_INTERVALS` intervals and when the flag's hold is complete and only the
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
from .core import AnalysisCore, Segment
from .diagnostics import forecast_interval_text, log_line
from .events import (DIAGNOSTIC_NAME, DIAGNOSTIC_TASK, NODE_NAME, DiagnosticsSnapshot, Event, FlagTransition,
                     ForecastFailed, ForecastRequested, ForecastResult, LyapunovInterval, PoincarePoint, Restart,
                     SampleDropped, event_dict)
from .flag import ChaosFlag
from .forecaster import (ForecastBook, Forecaster, ForecastRequest, die_with_parent, run_forecast, serve_forecasts,
                         stop_process)
from .load import LoadShedder, Stall, StallWatchdog, WatchReport
from .samples import LateralSample, ModalSample, NameMap, SampleError, parse_lateral_state, parse_modal_state
from .settings import SECTION_SOURCES, LiveSettings

__all__ = [
    "AnalysisCore", "ChaosFlag", "DIAGNOSTIC_NAME", "DIAGNOSTIC_TASK", "DiagnosticsSnapshot", "Event",
    "FlagTransition", "ForecastBook", "ForecastFailed", "ForecastRequest", "ForecastRequested", "ForecastResult",
    "Forecaster", "LateralSample", "LiveSettings", "LoadShedder", "LyapunovInterval", "ModalSample", "NODE_NAME",
    "NameMap", "PoincarePoint", "Restart", "SECTION_SOURCES", "SampleDropped", "SampleError", "Segment", "Stall",
    "StallWatchdog", "WatchReport", "die_with_parent", "event_dict", "forecast_interval_text", "log_line",
    "parse_lateral_state", "parse_modal_state", "run_forecast", "serve_forecasts", "stop_process"
]
