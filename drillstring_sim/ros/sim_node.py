"""``sim_node``: the modal model in real-time steps on ROS 2 (node ``drillstring_sim``).

A thin adapter around :class:`drillstring_sim.realtime.SimulationCore`: a wall-clock timer
(``tick_rate_hz``) ticks the core and publishes every sample that fell due, stamped with
simulated time:

* ``/clock`` (rosgraph_msgs/Clock), each tick;
* ``/drillstring/lateral_state`` (sensor_msgs/JointState): midspan and stabilizer x/y position
  [m], velocity [m/s], effort = wellbore contact force [N] (0 at midspan);
* ``/drillstring/modal_state`` (sensor_msgs/JointState): ``mode_1..mode_N`` (coordinate
  [sqrt(kg) m], rate), ``spindle`` (angle [rad], speed [rad/s]), ``contact_top`` and
  ``contact_bottom`` (position 0/1): the flow state the tangent-space estimator needs;
* ``/drillstring/torsional_state`` (sensor_msgs/JointState; coupled model only, ``torsional_modes``
  > 0): ``top_drive``, ``stabilizer_top``, ``stabilizer_bottom``, ``bit``: angle [rad], speed
  [rad/s], effort = torque [N m] -- the drive torque at the top drive (PI output with an inertia
  top; with a kinematic top the torque that imposes the speed, from the string's momentum
  balance), the wall-friction moment on the string at each stabilizer, the torque on bit at the
  bit (friction law slipping, stuck reaction stuck);  ``/drillstring/modal_state`` then also
  carries ``torsion_1..n`` and ``bit_mode`` (:func:`drillstring_sim.interface.coupled_modal_names`);
* ``/drillstring/model`` (std_msgs/String, ModelConfig JSON, transient-local, reliable),
  republished on every model change;
* ``/diagnostics``: ``drillstring_sim: simulation``, OK / WARN (falling behind, with the
  achieved factor) / ERROR (non-finite state held).

Parameters: see :mod:`drillstring_sim.ros.sim_parameters` (``ros2 param describe`` shows unit,
range and read-only flag); ``preset`` (read-only: ``thesis`` or ``field``) chooses the defaults
of the model fields, explicit ``-p`` values override them. Run: ``ros2 run drillstring_vibration
sim_node --ros-args -p rpm:=50.0``, ``... -p preset:=field -p rpm:=30.0 -p wob_n:=150000.0`` or
``python -m drillstring_sim.ros.sim_node``.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from drillstring_sim import interface
from drillstring_sim.integration.stepper import check_rpm
from drillstring_sim.model.config import ModelConfig, field_names
from drillstring_sim.realtime import Samples, SimulationCore, load_kernels

from . import support
from .joint_state_cdr import JointStateEncoder
from .sim_parameters import PRESET_SPEC, STRUCTURE_FIELD, preset_config, sim_specs

NODE_NAME = "drillstring_sim"
#: Fraction of a tick period the core may compute for: the rest is left to publishing and
#: the other callbacks of the executor.
TICK_BUDGET_FRACTION = 0.7


class SimNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.specs, p = self._declare()
        cfg = ModelConfig.from_dict({name: p[name] for name in field_names()})
        self.core = SimulationCore(cfg, p["rpm"], p["sample_rate_hz"], p["rpm_ramp_rate"],
                                   p["real_time_factor"])
        load_kernels(cfg, p["rpm"], p["sample_rate_hz"])   # not in the first tick
        n = self.core.lateral.n_modes
        n_t = self.core.system.n_torsion if self.core.coupled else 0
        self.modal_names = list(interface.modal_state_names(n, n_t))
        width = len(self.modal_names)
        self._modal_cdr = JointStateEncoder(self.modal_names, width, width, 0)
        self._lateral_cdr = JointStateEncoder(interface.LATERAL_NAMES, 6, 6, 6)
        self._torsional_cdr = JointStateEncoder(interface.TORSIONAL_NAMES, 4, 4, 4)
        self.torsional_pub = (self.create_publisher(JointState, interface.TORSIONAL_STATE, support.RELIABLE_STREAM_QOS)
                              if n_t else None)
        self.clock_pub = self.create_publisher(Clock, interface.CLOCK, support.DEFAULT_QOS)
        self.lateral_pub = self.create_publisher(JointState, interface.LATERAL_STATE,
                                                 support.RELIABLE_STREAM_QOS)
        self.modal_pub = self.create_publisher(JointState, interface.MODAL_STATE,
                                               support.RELIABLE_STREAM_QOS)
        self.model_pub = self.create_publisher(String, interface.MODEL, support.LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, support.DEFAULT_QOS)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self._reported_fault = None
        self._publish_model()
        self._tick_guarded = support.unless_shutting_down(self, self._tick)
        self._timer = self.create_timer(1.0 / p["tick_rate_hz"], self._tick_guarded)
        self.create_timer(1.0, support.unless_shutting_down(self, self._publish_diagnostics))
        self.get_logger().info(f"simulating at {self.core.rpm:g} rpm, {self.core.real_time_factor:g}x "
                               f"real time, {self.core.sample_rate_hz:g} samples/s")

    # ------------------------------------------------------------------ parameters
    def _declare(self) -> tuple[dict, dict]:
        """Declare the parameters (at once: rclpy concatenates what several pre-set callbacks
        return).  Their defaults come from ``preset`` and which model fields are live from
        ``torsional_modes``, so those two are read from the overrides first; a bad value of
        either is refused by name when declared."""
        defaults = preset_config(self._override(PRESET_SPEC.name, PRESET_SPEC.default))
        structure = self._override(STRUCTURE_FIELD, getattr(defaults, STRUCTURE_FIELD))
        if isinstance(structure, int) and not isinstance(structure, bool) and structure >= 0:
            defaults = defaults.replace(**{STRUCTURE_FIELD: structure})
        specs = sim_specs(defaults)
        return specs, support.declare_parameters(self, specs.values())

    def _override(self, name: str, default):
        """The ``-p`` / ``--params-file`` value of ``name``, or ``default`` (rclpy has no public
        API for the overrides: the dict support.declare_parameters reads too)."""
        override = self._parameter_overrides.get(name)  # noqa: SLF001
        return default if override is None else override.value

    def _model_changes(self, params) -> dict:
        names = set(field_names())
        return {q.name: q.value for q in params if q.name in names}

    def _validate(self, params) -> SetParametersResult:
        """Refuse the whole set (nothing is applied) when any owned value is refused."""
        reason = support.check_values(self.specs, params)
        if reason is None:
            try:
                for q in params:
                    if q.name == "rpm":
                        check_rpm(q.value)
                changes = self._model_changes(params)
                if changes:
                    self.core.check_model(self.core.cfg.replace(**changes))
            except ValueError as err:
                reason = str(err)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply(self, params) -> None:
        """Called after a set succeeded: hand the new values to the core."""
        values = {q.name: q.value for q in params}
        changes = self._model_changes(params)
        if changes:
            self.core.set_model(self.core.cfg.replace(**changes))
            self._publish_model()
            self.get_logger().info(f"model changed: {changes}")
        if "rpm_ramp_rate" in values:
            self.core.set_rpm_ramp_rate(values["rpm_ramp_rate"])
        if "rpm" in values:
            self.core.set_rpm(values["rpm"])
            self.get_logger().info(f"rpm -> {values['rpm']:g} at t = {self.core.t:.3f} s")
        if "real_time_factor" in values:
            self.core.set_real_time_factor(values["real_time_factor"])
        if "sample_rate_hz" in values:
            self.core.set_sample_rate(values["sample_rate_hz"])
        if "tick_rate_hz" in values:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / values["tick_rate_hz"], self._tick_guarded)

    # ------------------------------------------------------------------ publishing
    def _tick(self) -> None:
        budget = TICK_BUDGET_FRACTION * self._timer.timer_period_ns * 1e-9
        samples = self.core.tick(time.monotonic(), budget)
        self._publish_samples(samples)
        self.clock_pub.publish(Clock(clock=support.stamp(self.core.t)))
        if self.core.fault and self.core.fault != self._reported_fault:
            self.get_logger().error(f"holding the last good state: {self.core.fault}")
            self._publish_diagnostics()
        self._reported_fault = self.core.fault

    def _publish_samples(self, samples: Samples) -> None:
        messages = self.messages(samples)
        publishers = (self.modal_pub, self.lateral_pub, self.torsional_pub)
        for batch in zip(*messages):
            for publisher, message in zip(publishers, batch):
                publisher.publish(message)

    def messages(self, samples: Samples) -> tuple[list[bytes], ...]:
        """The modal_state, lateral_state (and, coupled, torsional_state) messages of
        ``samples``, serialised (CDR bytes, built for the whole tick at once:
        :mod:`drillstring_sim.ros.joint_state_cdr`)."""
        k, n = len(samples), self.core.lateral.n_modes
        if not k:
            return [], []
        z, pts, contact = samples.z, self.core.point_states(samples), self.core.contact_forces(samples)
        zeros = np.zeros((k, 2))
        sec, nanosec = interface.split_stamps(samples.t)
        position = [z[:, :n], z[:, -1:], samples.flags[:, :2]]
        velocity = [z[:, n:2 * n], samples.omega[:, None], zeros]
        if self.core.coupled:       # torsion_1..n and bit_mode after the lateral joints
            position += [z[:, 2 * n:-1], samples.flags[:, 2:]]
            velocity.append(np.zeros((k, z.shape[1] - 2 * n)))
        modal = self._modal_cdr.encode(sec, nanosec, np.hstack(position), np.hstack(velocity), zeros[:, :0])
        places = ("midspan", "upper_stabilizer", "lower_stabilizer")
        lateral = self._lateral_cdr.encode(sec, nanosec, np.hstack([pts[f"{p}_displacement"] for p in places]),
                                           np.hstack([pts[f"{p}_velocity"] for p in places]),
                                           np.hstack([zeros, contact.reshape(k, 4)]))
        if not self.core.coupled:
            return modal, lateral
        return modal, lateral, self._torsional_cdr.encode(sec, nanosec, *self.core.torsional_state(samples))

    def _publish_model(self) -> None:
        self.model_pub.publish(String(data=self.core.cfg.to_json()))

    def _publish_diagnostics(self) -> None:
        s = self.core.status()
        if s.fault:
            level, message = support.ERROR, f"non-finite state, holding t = {s.t:.3f} s: {s.fault}"
        elif s.behind:
            level, message = support.WARN, (f"falling behind: {_factor_text(s.achieved_factor)} of "
                                                f"{s.requested_factor:g}x real time")
        else:
            level, message = support.OK, f"running at {_factor_text(s.achieved_factor)} real time"
        values = {"sim_time": s.t, "rpm": s.rpm, "target_rpm": s.target_rpm,
                  "requested_factor": s.requested_factor, "achieved_factor": s.achieved_factor,
                  "lag_s": s.lag_s, "samples_published": s.samples, "model_version": s.model_version,
                  "sample_rate_hz": self.core.sample_rate_hz}
        status = support.diagnostic_status(NODE_NAME, "simulation", level, message, values)
        self.diag_pub.publish(support.diagnostic_array(self.get_clock().now().to_msg(), status))


def _factor_text(factor: float) -> str:
    """The achieved real-time factor, or "n/a" before a second of history."""
    return f"{factor:.3g}x" if math.isfinite(factor) else interface.NOT_AVAILABLE


def main(args=None) -> int:
    return support.spin_nodes(lambda: [SimNode()], args)


if __name__ == "__main__":
    sys.exit(main())
