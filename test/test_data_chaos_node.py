"""analysis_node with source:=measured / both over DDS (a subprocess, loopback only): a configured
topic and field, a sliding window and a periodic data-path verdict on the model path's topics and
/diagnostics (with a ``source`` key); bad configuration exits 2 naming the parameter."""
from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64

from drillstring_sim import interface
from drillstring_sim.ros.support import LATCHED_QOS, RELIABLE_STREAM_QOS

from drillstring_analysis import live

from ros_helpers import Probe, start, stop
from test_data_chaos_cli import henon_x

STATUS = live.DIAGNOSTIC_NAME
DT = 0.25                                       # s between the rig samples (header stamps)
CHUNK = 40                                      # messages published before the node confirms them


def latest(diagnostics):
    statuses = [s for d in diagnostics for s in d.status if s.name == STATUS]
    return ({kv.key: kv.value for kv in statuses[-1].values}, statuses[-1]) if statuses else (None, None)


def counts(values):
    """The sample counts and window of a measured status (what a failed wait shows)."""
    return {k: v for k, v in (values or {}).items() if k.startswith(("samples", "dropped", "window"))}


def joint_msg(i, value):
    msg = JointState()
    t_ns = int(round(i * DT * 1e9))
    msg.header.stamp.sec, msg.header.stamp.nanosec = t_ns // 1_000_000_000, t_ns % 1_000_000_000
    msg.name, msg.position = ["torque", "accel_x"], [0.0, float(value)]
    return msg


def node_args(source, *extra):
    return ["-m", "drillstring_analysis.ros.analysis_node", "--ros-args", "-p", f"source:={source}",
            "-p", "measured_topic:=/rig/joints", "-p", "measured_type:=sensor_msgs/JointState",
            "-p", "measured_field:=accel_x", "-p", "window_s:=200.0", "-p", "min_window_s:=100.0",
            "-p", "update_period_s:=1.0", "-p", "diagnostics_period_s:=0.2", "-p", "forecast_worker:=none",
            "-p", "advice:=false", *extra]


def test_measured_source_publishes_the_data_verdict():
    x = henon_x(800)
    with start(node_args("measured")) as proc, Probe() as probe:
        chaotic = probe.collect(interface.CHAOTIC, Bool, LATCHED_QOS)
        lyapunov = probe.collect(interface.MAX_LYAPUNOV, Float64, 100)
        diagnostics = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)
        pub = probe.node.create_publisher(JointState, "/rig/joints", RELIABLE_STREAM_QOS)
        # (the node's start under load: discovery took > 30 s once with 4 busy processes on 2 cores)
        assert probe.wait_for(lambda: pub.get_subscription_count() > 0, 60, proc), proc.output()
        assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get("verdict") == "waiting", 10, proc)
        # Paced by the node: at most CHUNK messages in flight, well inside the subscription's
        # KEEP_LAST depth, however long an update holds the node under load (a lost sample would
        # restart the window -- counted, not interpolated -- and this test wants the whole record).
        for start_i in range(0, len(x), CHUNK):
            for i in range(start_i, min(start_i + CHUNK, len(x))):
                pub.publish(joint_msg(i, x[i]))
            received = str(min(start_i + CHUNK, len(x)))
            assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get("samples_received") == received, 30, proc), \
                (received, counts(latest(diagnostics)[0]))
        bad = JointState()
        bad.name, bad.position = ["torque"], [1.0]          # no accel_x: counted and skipped
        pub.publish(bad)
        assert probe.wait_for(lambda: chaotic and chaotic[-1].data is True, 30, proc), \
            f"{latest(diagnostics)[0]}\n{proc.output()}"
        # once the whole record is in the window (800 samples), lambda from all of it
        assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get("window_samples") == "800", 20, proc), \
            latest(diagnostics)[0]
        # the first update after that may have started on a shorter window: take the second
        n = len(lyapunov)
        assert probe.wait_for(lambda: len(lyapunov) > n + 1, 15, proc)
        assert lyapunov[-1].data == pytest.approx(0.419 / DT, rel=0.15)      # Henon: 0.419 per step
        assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get("dropped_measured.field not in message") == "1",
                              10, proc)
        values, status = latest(diagnostics)
        assert values["source"] == "measured" and values["verdict"] == "chaotic"
        assert status.level == bytes([2])
        assert float(values["update_cpu_s"]) < 1.0
        assert values["samples_received"] == "800" and "dropped_measured.lost" not in values
        assert "rpm" not in values                       # no model path in this mode
        rc, took = stop(proc, signal.SIGINT)
        assert rc == 0 and took < 2.0


def test_both_sources_report_agreement_in_diagnostics():
    with start(node_args("both")) as proc, Probe() as probe:
        diagnostics = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)
        pub = probe.node.create_publisher(JointState, "/rig/joints", RELIABLE_STREAM_QOS)
        assert probe.wait_for(lambda: pub.get_subscription_count() > 0, 30, proc), proc.output()
        for i, v in enumerate(henon_x(800)):
            pub.publish(joint_msg(i, v))
            if i % 5 == 0:
                time.sleep(0.005)        # ~1000 messages/s: a KEEP_LAST writer outrun would drop some
        assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get("measured_verdict") == "chaotic", 30, proc)
        values, _ = latest(diagnostics)
        assert values["source"] == "both" and values["model_regime"] == "waiting"
        assert values["agreement"] == "unknown"           # no model state was sent
        assert "rpm" in values and "forecast_regime" in values


@pytest.mark.parametrize("param, value", [("source", "rig"), ("measured_type", "std_msgs/String"),
                                          ("window_s", "1.0"), ("measured_field", '","')])
def test_bad_measured_configuration_exits_2_naming_the_parameter(param, value):
    args = node_args("measured", "-p", f"{param}:={value}")
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert param in proc.stderr.strip().splitlines()[-1]
