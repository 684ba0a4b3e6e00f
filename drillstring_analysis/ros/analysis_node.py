"""``analysis_node``: the live chaos verdict on ROS 2 (node ``drillstring_analysis``).

A thin adapter around :class:`drillstring_analysis.live.AnalysisCore`: messages become
arrays for the core, the core's events become messages.

Subscribes ``/drillstring/model`` (std_msgs/String, transient-local), ``/drillstring/modal_state``
and ``/drillstring/lateral_state`` (sensor_msgs/JointState, best effort) and ``/clock`` (for the lag).
Publishes ``/drillstring/chaotic`` and ``/drillstring/forecast_chaotic`` (std_msgs/Bool,
transient-local), ``/drillstring/max_lyapunov`` (std_msgs/Float64 [1/s], every interval),
``/drillstring/forecast_lyapunov`` (std_msgs/Float64 [1/s], transient-local),
``/drillstring/rpm_advice`` (std_msgs/String JSON, transient-local: periodic rpm bands around the
current rpm with lambda and regime per point, the model hash and when; also ``safe_rpm_bands`` in
/diagnostics; recomputed in the background on a model change, when the rpm leaves the scan, or on
the ``~/advise`` service, std_srvs/Trigger; :class:`drillstring_analysis.studies.advisor.AdviceProcess`, a
child process with the advice's dask client and embedded cluster),
``/drillstring/poincare`` (geometry_msgs/PointStamped: x = midspan x [m], y = its velocity
[m/s], z = 0, at each section crossing) and ``/diagnostics`` (``drillstring_analysis: lateral
vibration``). Parameters: :mod:`drillstring_analysis.ros.analysis_parameters`.

``source:=measured`` judges chaos from a measured signal instead (no model state needed):
``measured_topic`` of ``measured_type`` (std_msgs/Float64, sensor_msgs/Imu, sensor_msgs/JointState),
``measured_field`` (e.g. ``data``, ``linear_acceleration.x``, a JointState name; comma list =
channels), a ``window_s`` sliding window and every ``update_period_s`` the data-path verdict
(:class:`drillstring_analysis.live.measured.MeasuredChaosCore`) on ``/drillstring/chaotic``
(chaotic -> true, regular or noise -> false, undetermined: unchanged), ``/drillstring/max_lyapunov``
and ``/diagnostics`` (``source`` = measured).  ``source:=both`` keeps the model on the topics and
adds the measured figures and their ``agreement`` to ``/diagnostics``.  With ``measured_kind:=speed``
(measured or both) the first field is a speed: its stick-slip severity goes on
``/drillstring/stick_slip_severity`` (std_msgs/Float64, every second of sample time), the flag on
``/drillstring/stick_slip`` (std_msgs/Bool, transient-local), the torsional regime, severity,
stick fraction and period on /diagnostics (:class:`drillstring_analysis.live.stick_slip_monitor.SpeedStickSlip`).

Dysfunctions (:mod:`drillstring_analysis.live.dysfunctions`): with ``source:=model|both`` the node
also subscribes ``/drillstring/torsional_state`` (sensor_msgs/JointState of the coupled model,
best effort) and runs the same SpeedStickSlip on the ``bit`` joint's velocity: its severity and
flag go on the two stick-slip topics (under ``both`` the measured speed's go to /diagnostics
as ``measured_*`` with ``torsional_agreement``); a lateral-only model publishes no torsional
state, and then nothing goes on them.  The lateral_state samples also feed
:class:`drillstring_analysis.live.whirl_monitor.LateralWhirl`: whirl direction, frequency and
the lower stabilizer's contact, and with the chaos flag the ``lateral_regime`` on /diagnostics
(``whirl_window_s``, ``whirl_stick_slip_cycles``, ``whirl_hold_s``: during stick-slip the window spans
whole torsional cycles and a new word is held before it is reported).

Under load (README, "Under load"): the streams are read best effort; beyond ``max_backlog_s`` of lag
behind /clock the waiting samples are shed (counted as ``overload``; the lateral ones first) and the
estimate restarts at the newest; a watchdog (``stall_timeout_s``) reports a stall as ERROR on
/diagnostics and re-creates the stream subscriptions.

Run: ``ros2 run drillstring_vibration analysis_node`` or ``python -m drillstring_analysis.ros.analysis_node``.
"""
from __future__ import annotations

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import Trigger

from drillstring_sim import interface
from drillstring_sim.ros import support
from drillstring_sim.ros.joint_state_cdr import JointStateDecoder
from drillstring_sim.ros.support import stamp

from drillstring_analysis import live
from drillstring_analysis.live.measured import MeasuredChaosCore, MeasuredSettings
from drillstring_analysis.live.dysfunctions import Dysfunctions, dysfunction_status
from drillstring_analysis.live.stick_slip_monitor import MODEL_BIT_SPEED_FIELD, SpeedStickSlip
from drillstring_analysis.live.whirl_monitor import LateralWhirl
from drillstring_analysis.studies.advisor import AdviceProcess, AdviceProcessSettings

from .analysis_parameters import (MEASURED_TYPES, advice_settings, analysis_specs, measured_fields, settings_from,
                                  whirl_settings)

#: Shortest interval between two log lines about skipped messages [s].
DROP_LOG_PERIOD_S = 5.0
#: Period of collecting finished forecasts [s].
FORECAST_POLL_PERIOD_S = 0.1
#: Period of checking whether an rpm advice is due or finished [s].
ADVICE_POLL_PERIOD_S = 0.5
#: The message class of each of MEASURED_TYPES, in its order.
MEASURED_MSG_TYPES = dict(zip(MEASURED_TYPES, (Float64, Imu, JointState)))


class AnalysisNode(Node):
    def __init__(self, **kwargs):
        super().__init__(live.NODE_NAME, **kwargs)
        self.specs = analysis_specs()
        p = support.declare_parameters(self, self.specs.values())
        self.core = live.AnalysisCore(settings_from(p), forecaster=p["forecast_worker"])
        self.load = live.LoadShedder(self.core, p["max_lag_s"], p["max_backlog_s"])
        self.watchdog = live.StallWatchdog(p["stall_timeout_s"])
        latched = support.LATCHED_QOS
        self.pub_chaotic = self.create_publisher(Bool, interface.CHAOTIC, latched)
        self.pub_lyapunov = self.create_publisher(Float64, interface.MAX_LYAPUNOV, support.ANALYSIS_STREAM_QOS)
        self.pub_forecast_chaotic = self.create_publisher(Bool, interface.FORECAST_CHAOTIC, latched)
        self.pub_forecast_lyapunov = self.create_publisher(Float64, interface.FORECAST_LYAPUNOV, latched)
        self.pub_poincare = self.create_publisher(PointStamped, interface.POINCARE, support.ANALYSIS_STREAM_QOS)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, support.DEFAULT_QOS)
        self.source = p["source"]
        model = self.source != "measured"
        self.dysfunctions = Dysfunctions(SpeedStickSlip(MODEL_BIT_SPEED_FIELD) if model else None,
                                         whirl=LateralWhirl(whirl_settings(p)) if model else None,
                                         agreement_tol=p["stick_slip_agreement_tol"])
        self.measured = None if self.source == "model" else self._wire_measured(p)
        self._wire_stick_slip_topics()
        self.modal_sub = self.lateral_sub = self.torsional_sub = None
        # JointState streams arrive as CDR bytes, read with numpy (rclpy's conversion of a
        # 23-name message costs more than analysing the sample)
        self._decoders = {"modal_state": JointStateDecoder(), "lateral_state": JointStateDecoder()}
        if self.source != "measured":
            self.create_subscription(String, interface.MODEL, self._on_model, latched)
            self._subscribe_streams()
            self.create_timer(FORECAST_POLL_PERIOD_S, lambda: self._publish(self.core.poll()))
            self.get_logger().info(f"waiting for /drillstring/model; forecast worker: {p['forecast_worker']}")
        self.advice = self._wire_advice(p) if p["advice"] and self.source != "measured" else None
        self.create_subscription(Clock, interface.CLOCK, self._on_clock, support.NEWEST_ONLY_QOS)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self.create_timer(p["diagnostics_period_s"], self._publish_diagnostics)

    def _wire_measured(self, p) -> MeasuredChaosCore:
        """source:=measured|both: subscribe the configured topic, analyse every update_period_s."""
        core = MeasuredChaosCore(MeasuredSettings(p["window_s"], p["min_window_s"], measured_fields(p["measured_field"])))
        # Batched: the executor hands a subscription one message per wait, so with updates holding
        # the node for a second under load it would fall one sample per update behind until the
        # history overflowed; each call also takes what waits behind it (up to the history's depth).
        support.create_batched_subscription(self, MEASURED_MSG_TYPES[p["measured_type"]], p["measured_topic"],
                                            self._on_measured, support.ANALYSIS_STREAM_QOS,
                                            max_batch=interface.ANALYSIS_STREAM_QOS.depth)
        self.create_timer(p["update_period_s"], self._update_measured)
        self.measured_flag: bool | None = None
        self.get_logger().info(f"source {self.source}: {p['measured_type']} {p['measured_topic']} "
                               f"fields {', '.join(core.settings.fields)}, window {p['window_s']:g} s")
        if p["measured_kind"] == "speed":
            self.dysfunctions.measured_speed = SpeedStickSlip(core.settings.fields[0])
        return core

    def _wire_stick_slip_topics(self) -> None:
        """The severity and flag publishers, when a speed is followed (Dysfunctions.published_speed)."""
        if self.dysfunctions.published_speed is not None:
            self.pub_severity = self.create_publisher(Float64, interface.STICK_SLIP_SEVERITY,
                                                      support.ANALYSIS_STREAM_QOS)
            self.pub_stick_slip = self.create_publisher(Bool, interface.STICK_SLIP, support.LATCHED_QOS)

    def _wire_advice(self, p) -> AdviceProcess:
        """The rpm advisor: a background process, polled by a timer; ~/advise asks again now."""
        worker = AdviceProcess(AdviceProcessSettings(p["dask_scheduler"], p["advice_workers"], advice_settings(p),
                                                     p["advice_span_rpm"], p["advice_step_rpm"]))
        self.pub_advice = self.create_publisher(String, interface.RPM_ADVICE, support.LATCHED_QOS)
        self.create_service(Trigger, "~/advise", self._on_advise)
        self.create_timer(ADVICE_POLL_PERIOD_S, self._poll_advice)
        return worker

    def close(self) -> None:
        """Stop the forecast and advice workers (called by the runner before the node is destroyed)."""
        if self.advice is not None:
            self.advice.close()     # first: killing its processes frees the cores for the rest
        self.core.close()

    # ------------------------------------------------------------------ parameters
    def _settings_with(self, params):
        values = {name: self.get_parameter(name).value for name in self.specs}
        values.update({q.name: q.value for q in params if q.name in self.specs})
        return settings_from(values)

    def _validate(self, params) -> SetParametersResult:
        reason = support.check_values(self.specs, params)
        if reason is None:
            try:
                self._settings_with(params)
            except ValueError as err:
                reason = str(err)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply(self, params) -> None:
        self.load.max_lag_s = self.get_parameter("max_lag_s").value
        self.load.max_backlog_s = self.get_parameter("max_backlog_s").value
        self.watchdog.timeout_s = self.get_parameter("stall_timeout_s").value
        self._publish(self.core.configure(self._settings_with([])))
        self._follow_section_source()

    def _subscribe_streams(self) -> None:
        """(Re-)create the stream subscriptions (best effort: see support.BEST_EFFORT_STREAM_QOS)."""
        for sub in (self.modal_sub, self.lateral_sub, self.torsional_sub):
            if sub is not None:
                self.destroy_subscription(sub)
        self.modal_sub = self.lateral_sub = None
        self.modal_sub = support.create_batched_subscription(
            self, JointState, interface.MODAL_STATE, self._on_modal, support.BEST_EFFORT_STREAM_QOS, raw=True)
        self.torsional_sub = support.create_batched_subscription(
            self, JointState, interface.TORSIONAL_STATE, self._on_torsional, support.BEST_EFFORT_STREAM_QOS)
        self._follow_section_source()

    def _follow_section_source(self) -> None:
        """Subscribe /drillstring/lateral_state only while the section is taken from it."""
        wanted = self.source != "measured" and self.core.settings.section_source == "lateral"
        if wanted and self.lateral_sub is None:
            self.lateral_sub = support.create_batched_subscription(
                self, JointState, interface.LATERAL_STATE, self._on_lateral, support.BEST_EFFORT_STREAM_QOS,
                raw=True)
        elif not wanted and self.lateral_sub is not None:
            self.destroy_subscription(self.lateral_sub)
            self.lateral_sub = None

    # ------------------------------------------------------------------ inputs
    def _on_model(self, msg: String) -> None:
        previous = self.core.model
        self._publish(self.core.set_model(msg.data))
        if self.core.model is not previous:
            self.get_logger().info(f"model received ({self.core.model.modes} modes)")

    def _decode(self, source: str, data: bytes):
        """A received JointState's arrays, or None (counted as malformed) if unreadable."""
        try:
            return self._decoders[source].decode(data)
        except ValueError as err:
            self._publish(self.core.reject(source, "malformed", str(err)))
            return None

    def _on_modal(self, data: bytes) -> None:
        if self.load.backlog_due():
            data = self._shed_backlog(data)
        msg = self._decode("modal_state", data)
        if msg is not None:
            t = interface.stamp_seconds(msg.sec, msg.nanosec)
            self._publish(self.core.feed_modal_state(t, msg.name, msg.position, msg.velocity))

    def _shed_backlog(self, data: bytes) -> bytes:
        """Every modal and lateral state waiting is taken and shed but the newest modal state,
        which is returned (nothing newer waiting: the lag is elsewhere, ``data`` is analysed)."""
        count, newest = support.take_all_waiting(self.modal_sub)
        lateral = 0 if newest is None or self.lateral_sub is None else support.take_all_waiting(self.lateral_sub)[0]
        self._publish(self.load.shed_backlog(0 if newest is None else count, lateral))
        return data if newest is None else newest

    def _on_lateral(self, data: bytes) -> None:
        if self.load.thinning_due():
            self._publish(self.load.thin_lateral(1 + support.take_all_waiting(self.lateral_sub)[0]))
            return
        msg = self._decode("lateral_state", data)
        if msg is not None:
            t = interface.stamp_seconds(msg.sec, msg.nanosec)
            self._publish(self.core.feed_lateral_state(t, msg.name, msg.position, msg.velocity, msg.effort))
            self.dysfunctions.whirl.feed_state(t, msg.name, msg.position, msg.velocity, msg.effort)

    def _on_measured(self, msg) -> None:
        now_s = self.get_clock().now().nanoseconds * 1e-9
        reason = self.measured.feed_message(msg, now_s)
        if reason:
            self.get_logger().warning(f"skipped measured message ({reason}); {sum(self.measured.dropped.values())} "
                                      "skipped so far", throttle_duration_sec=DROP_LOG_PERIOD_S)
        speed = self.dysfunctions.measured_speed
        if speed is not None:
            self._publish_stick_slip(speed, speed.feed_message(msg, now_s))

    def _on_torsional(self, msg: JointState) -> None:
        """The model's bit speed (a message without the ``bit`` joint is counted and skipped)."""
        update = self.dysfunctions.feed_model_speed(msg, self.get_clock().now().nanoseconds * 1e-9)
        self._publish_stick_slip(self.dysfunctions.model_speed, update)

    def _publish_stick_slip(self, speed: SpeedStickSlip, update) -> None:
        """An update of ``speed`` onto the topics, if it is the published speed (source:=both:
        the model's; the measured one goes to /diagnostics only)."""
        if update is None or not update.estimate.ready or speed is not self.dysfunctions.published_speed:
            return
        self.pub_severity.publish(Float64(data=update.estimate.severity))
        if update.changed:
            self.pub_stick_slip.publish(Bool(data=update.flag))
            self.get_logger().info(f"t = {update.estimate.t:.2f} s: {speed.text()}")

    def _update_measured(self) -> None:
        v = self.measured.update()
        if v is None or self.source != "measured":
            return                      # source:=both: the topics carry the model, /diagnostics both
        if math.isfinite(v.max_lyapunov):
            self.pub_lyapunov.publish(Float64(data=v.max_lyapunov))
        if self.measured.flag is not None and self.measured.flag != self.measured_flag:
            self.measured_flag = self.measured.flag
            self.pub_chaotic.publish(Bool(data=self.measured_flag))
            self.get_logger().info(f"t = {v.t:.2f} s: measured signal {v.verdict}, max Lyapunov exponent "
                                   f"{v.max_lyapunov:+.3f} 1/s, K = {v.zero_one_K:.2f}")

    def _on_advise(self, request, response):
        if self.core.model is None or self.core.rpm is None:
            response.success, response.message = False, "no model or rpm yet"
        else:
            self.advice.submit(self.core.model, self.core.rpm)
            response.success, response.message = True, f"advising around {self.core.rpm:.2f} rpm"
        return response

    def _poll_advice(self) -> None:
        self.advice.update(self.core.model, self.core.rpm)
        done = self.advice.poll()
        if done is not None:
            self.pub_advice.publish(String(data=done.to_json()))
            self.get_logger().info(f"rpm advice around {done.rpm:.2f} rpm: periodic {done.text()} "
                                   f"({done.wall_time_s:.1f} s)")

    def _on_clock(self, msg: Clock) -> None:
        self.load.clock_t = interface.stamp_seconds(msg.clock.sec, msg.clock.nanosec)

    # ------------------------------------------------------------------ outputs
    def _publish(self, events) -> None:
        self.load.note(events)
        log = self.get_logger()
        for e in events:
            self._publish_event(e)
            severity, text = live.log_line(e, sum(self.core.dropped.values())) or (None, None)
            # one call per severity and filter: rclpy refuses a call site that changes either
            if isinstance(e, live.SampleDropped):
                log.warning(text, throttle_duration_sec=DROP_LOG_PERIOD_S)
            elif severity == "warning":
                log.warning(text)
            elif severity == "info":
                log.info(text)

    def _publish_event(self, e) -> None:
        if isinstance(e, live.LyapunovInterval):
            self.pub_lyapunov.publish(Float64(data=e.max_lyapunov))
        elif isinstance(e, live.PoincarePoint):
            point = PointStamped()
            point.header.stamp, point.header.frame_id = stamp(e.t), "midspan"
            point.point.x, point.point.y = e.x, e.vx
            self.pub_poincare.publish(point)
        elif isinstance(e, live.FlagTransition):
            self.pub_chaotic.publish(Bool(data=e.chaotic))
        elif isinstance(e, live.ForecastResult):
            self.pub_forecast_chaotic.publish(Bool(data=e.chaotic))
            self.pub_forecast_lyapunov.publish(Float64(data=e.max_lyapunov))

    def _publish_diagnostics(self) -> None:
        snap = self.core.diagnostics(lag_s=self.load.lag_s(), max_lag_s=self.load.max_lag_s)
        level, message, values = snap.level, snap.message, dict(snap.values, source="model")
        if self.source != "measured":
            level, message, values = self._watch(level, message, values)
        if self.source == "measured":
            level, message, values = self.measured.diagnostics()
        elif self.source == "both":
            level, message, values = self.measured.diagnostics((level, message, values, self.core.regime()))
        level, message, values = dysfunction_status(self.dysfunctions, level, message, values,
                                                    None if self.source == "measured" else self.core.flag.value)
        if self.advice is not None:
            values = dict(values, safe_rpm_bands=self.advice.text())
        status = support.diagnostic_status(live.NODE_NAME, live.DIAGNOSTIC_TASK, level, message, values)
        self.pub_diagnostics.publish(support.diagnostic_array(self.get_clock().now().to_msg(), status))

    def _watch(self, level, message: str, values: dict):
        """The watchdog: during a stall the status is ERROR with the reason, and the node tries
        to recover by re-creating its subscriptions (then every stall_timeout_s while it lasts)."""
        report = self.watchdog.watch(self.core.analysed_time, self.load.clock_t, time.monotonic())
        log = self.get_logger()
        if report.ended is not None:
            log.info(f"analysing again after {report.ended.text()}")
        if report.began:
            log.error(report.stall.text())
        if report.recover:
            log.warning("re-creating the stream subscriptions")
            self._subscribe_streams()
        return report.status(level, message, values)


def main(args=None) -> int:
    return support.spin_nodes(lambda: [AnalysisNode()], args)


if __name__ == "__main__":
    sys.exit(main())
