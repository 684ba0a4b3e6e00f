"""The sim node over DDS (a subprocess, loopback only): topics, parameters as `ros2 param`
sets them (AsyncParameterClient), rejected values, atomic sets, descriptors, diagnostics."""
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from drillstring_sim import interface
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.ros.support import LATCHED_QOS, RELIABLE_STREAM_QOS
from ros_helpers import Probe, start

#: Every test here starts node processes over DDS (seconds each): the full tier.
pytestmark = pytest.mark.slow

NODE = "drillstring_sim"
RAD_S_PER_RPM = 2 * math.pi / 60


@pytest.fixture(scope="module")
def sim():
    with start(["-m", "drillstring_sim.ros.sim_node", "--ros-args", "-p", "real_time_factor:=2.0",
                "-p", "rpm:=45"]) as proc, Probe() as probe:
        streams = {
            "modal": probe.collect(interface.MODAL_STATE, JointState, RELIABLE_STREAM_QOS),
            "lateral": probe.collect(interface.LATERAL_STATE, JointState, RELIABLE_STREAM_QOS),
            "model": probe.collect(interface.MODEL, String, LATCHED_QOS),
            "diagnostics": probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 10),
        }
        assert probe.wait_for(lambda: len(streams["modal"]) > 20 and streams["model"], 60, proc), proc.output()
        probe.parameters(NODE)
        yield proc, probe, streams
        assert proc.running(), proc.output()


def _spindle_speed(msg):
    return msg.velocity[msg.name.index("spindle")]


def test_streams(sim):
    proc, probe, streams = sim
    modal = streams["modal"][-1]
    n = ModelConfig().modes
    assert modal.name == [f"mode_{i + 1}" for i in range(n)] + ["spindle", "contact_top", "contact_bottom"]
    assert len(modal.position) == len(modal.velocity) == n + 3
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in streams["modal"][-20:]]
    assert all(b - a == pytest.approx(1 / 200, abs=1e-8) for a, b in zip(stamps, stamps[1:]))
    lateral = streams["lateral"][-1]
    assert lateral.name[:2] == ["midspan_x", "midspan_y"] and len(lateral.effort) == 6
    assert lateral.effort[0] == lateral.effort[1] == 0.0
    assert all(math.isfinite(v) for v in list(lateral.position) + list(modal.position))
    cfg = ModelConfig.from_json(streams["model"][-1].data)
    assert cfg == ModelConfig()


def test_diagnostics(sim):
    proc, probe, streams = sim
    assert probe.wait_for(lambda: any(s.name == "drillstring_sim: simulation"
                                      for d in streams["diagnostics"] for s in d.status), 10, proc)
    status = [s for d in streams["diagnostics"] for s in d.status if s.name == "drillstring_sim: simulation"][-1]
    values = {kv.key: kv.value for kv in status.values}
    assert {"achieved_factor", "requested_factor", "lag_s", "sim_time", "rpm"} <= set(values)
    assert float(values["requested_factor"]) == 2.0


def test_integer_rpm_taken_as_float(sim):
    proc, probe, streams = sim
    (result,) = probe.set_parameters(NODE, [Parameter("rpm", value=50)])
    assert result.successful, result.reason
    assert probe.get(NODE, ["rpm"]) == [50.0]
    assert probe.wait_for(lambda: _spindle_speed(streams["modal"][-1]) == pytest.approx(50 * RAD_S_PER_RPM), 10)
    (result,) = probe.set_parameters(NODE, [Parameter("rpm", value=45.0)])
    assert result.successful


BAD = [  # (parameter, value, words the reason must contain)
    ("rpm", math.nan, ["rpm", "Max: 300.0"]),
    ("rpm", math.inf, ["rpm", "Max: 300.0"]),
    ("rpm", -5.0, ["rpm", "Min: 1.0"]),
    ("rpm", 301.0, ["rpm", "Max: 300.0"]),
    ("rpm", "fast", ["Wrong parameter type", "DOUBLE"]),      # rclpy's reason: no name
    ("rpm", True, ["Wrong parameter type", "DOUBLE"]),
    ("real_time_factor", 0.0, ["real_time_factor", "Min: 0.01"]),
    ("clearance", math.nan, ["clearance", "Max: 1.0"]),
    ("clearance", -0.01, ["clearance", "Min: 0.0"]),
    ("clearance", 0.0, ["clearance", "must be > 0"]),           # ModelConfig refuses it
    ("wellbore_stiffness", 0.0, ["wellbore_stiffness", "must be > 0"]),
    ("friction_coefficient", 2.5, ["friction_coefficient", "Max: 2.0"]),
    ("drag_law", "linear", ["drag_law", "printed"]),
    ("steps_per_revolution", 2.5, ["Wrong parameter type", "INTEGER"]),
    ("steps_per_revolution", 0, ["steps_per_revolution", "Min: 1"]),
    ("elements", 12, ["read-only", "elements"]),
    ("collar_length", 20.0, ["read-only", "collar_length"]),
    ("modes", 8, ["read-only", "modes"]),
]


@pytest.mark.parametrize("name, value, words", BAD, ids=[f"{n}={v!r}" for n, v, _ in BAD])
def test_bad_value_rejected_and_nothing_changed(sim, name, value, words):
    proc, probe, streams = sim
    before = probe.get(NODE, [name, "rpm", "clearance"])
    count = len(streams["modal"])
    (result,) = probe.set_parameters(NODE, [Parameter(name, value=value)])
    assert not result.successful
    for word in words:
        assert word in result.reason, result.reason
    assert probe.get(NODE, [name, "rpm", "clearance"]) == before
    assert probe.wait_for(lambda: len(streams["modal"]) > count + 10, 10, proc)   # still publishing
    assert ModelConfig.from_json(streams["model"][-1].data) == ModelConfig()


def test_rejected_atomic_set_changes_none(sim):
    proc, probe, streams = sim
    models = len(streams["model"])
    result = probe.set_atomically(NODE, [Parameter("rpm", value=60.0),
                                         Parameter("friction_coefficient", value=0.3),
                                         Parameter("clearance", value=0.0)])
    assert not result.successful and "clearance" in result.reason
    assert probe.get(NODE, ["rpm", "friction_coefficient", "clearance"]) == [45.0, 0.2, 0.0254]
    assert len(streams["model"]) == models
    assert _spindle_speed(streams["modal"][-1]) == pytest.approx(45 * RAD_S_PER_RPM)


def test_atomic_set_applies_together_and_republishes_the_model(sim):
    proc, probe, streams = sim
    models = len(streams["model"])
    result = probe.set_atomically(NODE, [Parameter("friction_coefficient", value=0.25),
                                         Parameter("clearance", value=0.026)])
    assert result.successful, result.reason
    assert probe.wait_for(lambda: len(streams["model"]) == models + 1, 10, proc)
    cfg = ModelConfig.from_json(streams["model"][-1].data)
    assert (cfg.friction_coefficient, cfg.clearance) == (0.25, 0.026)
    result = probe.set_atomically(NODE, [Parameter("friction_coefficient", value=0.2),
                                         Parameter("clearance", value=0.0254)])
    assert result.successful
    assert probe.wait_for(lambda: ModelConfig.from_json(streams["model"][-1].data) == ModelConfig(), 10)


def test_describe_reports_ranges_units_and_read_only(sim):
    proc, probe, streams = sim
    d = probe.describe(NODE, ["rpm", "collar_length", "clearance", "elements", "drag_law"])
    rng = d["rpm"].floating_point_range[0]
    assert (rng.from_value, rng.to_value) == (1.0, 300.0) and "[rpm]" in d["rpm"].description
    assert d["collar_length"].read_only and "modal basis" in d["collar_length"].additional_constraints
    assert "[m]" in d["collar_length"].description
    assert not d["clearance"].read_only
    assert d["elements"].read_only and d["elements"].integer_range[0].to_value == 200
    assert "velocity_squared" in d["drag_law"].additional_constraints


def test_foreign_parameter_not_rejected(sim):
    proc, probe, streams = sim
    (result,) = probe.set_parameters(NODE, [Parameter("use_sim_time", value=False)])
    assert result.successful, result.reason


@pytest.mark.parametrize("args, needle", [(["-p", "clearance:=0.0"], "clearance"),
                                          (["-p", "rpm:=[1,"], "rpm:=[1,"),       # YAML rcl cannot parse
                                          (["--params-file", "/nonexistent/p.yaml"], "/nonexistent/p.yaml")])
def test_bad_start_parameter_exits_2_naming_it(args, needle):
    with start(["-m", "drillstring_sim.ros.sim_node", "--ros-args", *args]) as proc:
        rc = proc.popen.wait(60)
        assert rc == 2
        assert needle in proc.output() and "Traceback" not in proc.output()


def test_live_sample_rate_and_ramp(sim):
    proc, probe, streams = sim
    count = len(streams["modal"])
    (result,) = probe.set_parameters(NODE, [Parameter("sample_rate_hz", value=100.0)])
    assert result.successful, result.reason
    # The probe may lag the stream by seconds on a loaded machine (800 messages/s at factor 2):
    # look for 20 new-rate steps in a row anywhere after the change, not at the end of the list.
    def new_rate_run() -> bool:
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in streams["modal"][count:]]
        run = 0
        for step in np.diff(stamps):
            run = run + 1 if abs(step - 0.01) < 1e-8 else 0
            if run >= 20:
                return True
        return False
    assert probe.wait_for(new_rate_run, 60, proc)
    # a ramp at 10 rpm/s: the spindle passes through intermediate speeds to 50 rpm
    results = probe.set_parameters(NODE, [Parameter("rpm_ramp_rate", value=10.0), Parameter("rpm", value=50.0)])
    assert all(r.successful for r in results)
    start = len(streams["modal"])
    assert probe.wait_for(lambda: _spindle_speed(streams["modal"][-1]) == pytest.approx(50 * RAD_S_PER_RPM), 60)
    speeds = [_spindle_speed(m) / RAD_S_PER_RPM for m in streams["modal"][start:]]
    assert any(46.0 < s < 49.0 for s in speeds)
    assert all(b >= a - 1e-9 for a, b in zip(speeds, speeds[1:]))      # monotonic ramp
    results = probe.set_parameters(NODE, [Parameter("rpm_ramp_rate", value=0.0), Parameter("rpm", value=45.0),
                                          Parameter("sample_rate_hz", value=200.0)])
    assert all(r.successful for r in results)
