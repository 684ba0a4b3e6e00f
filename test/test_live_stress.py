"""The live system under load (issue 17): it never stands still, sheds what it cannot carry,
says so, and recovers. Slow tier: each test runs the nodes for tens of seconds.

* the stall watchdog: the analysis node (a subprocess) fed by a probe whose modal-state stream
  stops while /clock goes on, then resumes;
* bringup (the embedded default, recorder on) at real_time_factor 20 for 45 s with rpm 45 -> 55,
  under the project's Fast DDS profile and under a UDP-only profile the test writes.
"""
from __future__ import annotations

import math
import signal
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

import live_monitor
from drillstring_sim import interface
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.ros.support import LATCHED_QOS, RELIABLE_STREAM_QOS
from drillstring_sim.ros.support import stamp

from drillstring_analysis import live
from ros_helpers import Probe, start, stop

NODE_ARGS = ["-m", "drillstring_analysis.ros.analysis_node", "--ros-args", "-p", "advice:=false",
             "-p", "forecast_worker:=none", "-p", "section_source:=modal", "-p", "settling_revolutions:=0.0",
             "-p", "diagnostics_period_s:=0.2", "-p", "stall_timeout_s:=1.0"]
RATE_HZ = 200.0


def modal_stream(seconds: float):
    """(t, names, position, velocity) at 200 Hz, 55 rpm, from the default model's rest state."""
    from test_live_overload import messages     # the sim node's layout of a simulate() record
    from drillstring_sim.integration import stepper
    from drillstring_sim.dynamics.modal_system import ModalSystem
    system = ModalSystem.from_config(ModelConfig())
    return list(messages(system, stepper.simulate(system, 55.0, duration_s=seconds, sample_rate_hz=RATE_HZ)))


def joint_state(t, names, position, velocity) -> JointState:
    msg = JointState(name=list(names), position=[float(v) for v in position], velocity=[float(v) for v in velocity])
    msg.header.stamp = stamp(t)
    return msg


def statuses(diagnostics) -> list[dict]:
    out = []
    for msg in list(diagnostics):
        values = live_monitor.status_values(msg, live.DIAGNOSTIC_NAME)
        if values is not None:
            out.append(values)
    return out


@pytest.mark.slow
def test_the_watchdog_reports_a_stall_and_the_node_recovers_when_the_stream_resumes():
    """Samples for 2 s, then 3 s of /clock alone (the stream stopped, the simulator going on):
    ERROR "no samples analysed for N s while the simulator advanced M s" and the subscriptions
    re-created; then the stream resumes and the analysis goes on (no longer stalled)."""
    stream = modal_stream(30.0)        # 7.5 s are played when the node keeps pace; more if it lags
    with start(NODE_ARGS) as proc, Probe() as probe:
        diagnostics = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)
        model = probe.node.create_publisher(String, interface.MODEL, LATCHED_QOS)
        modal = probe.node.create_publisher(JointState, interface.MODAL_STATE, RELIABLE_STREAM_QOS)
        clock = probe.node.create_publisher(Clock, interface.CLOCK, 10)
        assert probe.wait_for(lambda: modal.get_subscription_count() > 0 and model.get_subscription_count() > 0,
                              30, proc), proc.output()
        model.publish(String(data=ModelConfig().to_json()))
        assert probe.wait_for(lambda: statuses(diagnostics), 10, proc)
        t_wall0, i = time.monotonic(), 0

        def play(seconds: float, with_samples: bool) -> None:
            """Real time: /clock every 10 ms, and the samples that fell due when ``with_samples``."""
            nonlocal i
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                t_sim = stream[0][0] + (time.monotonic() - t_wall0)
                while i < len(stream) and stream[i][0] <= t_sim:
                    if with_samples:
                        modal.publish(joint_state(*stream[i]))
                    i += 1
                clock.publish(Clock(clock=stamp(t_sim)))
                time.sleep(0.01)

        def analysed_s() -> float:
            values = statuses(diagnostics)
            return float(values[-1]["analysed_time_s"]) if values and values[-1]["analysed_time_s"] != "n/a" else -1.0

        def play_until(condition, seconds: float, limit_s: float = 10.0) -> bool:
            """``seconds`` of stream, then more until ``condition`` (a loaded node may lag)."""
            play(seconds, True)
            deadline = time.monotonic() + limit_s
            while not condition() and time.monotonic() < deadline:
                play(0.2, True)
            return condition()

        assert play_until(lambda: analysed_s() > stream[0][0] + 1.0, 2.0), statuses(diagnostics)[-1:]
        analysed_before = analysed_s()
        del diagnostics[:]
        play(3.0, False)
        stalled = [v for v in statuses(diagnostics) if v["_level"] == interface.DiagnosticLevel.ERROR and v["stalled"] == "true"]
        assert stalled, statuses(diagnostics)[-3:]
        assert stalled[-1]["_message"].startswith("no samples analysed for ")
        assert "s while the simulator advanced " in stalled[-1]["_message"]
        assert int(stalled[-1]["stall_recoveries"]) >= 1
        assert "re-creating the stream subscriptions" in proc.output()
        del diagnostics[:]
        assert play_until(lambda: analysed_s() > analysed_before + 2.0, 2.5), statuses(diagnostics)[-1:]
        assert statuses(diagnostics)[-1]["stalled"] == "false"
        # 3 s without samples is a jump in time (longer than time_jump_s): the estimate restarts
        assert "estimate restarted (time_jump)" in proc.output()
        assert stop(proc)[0] == 0


#: Wall time of a stress run [s]: the 55 rpm forecast came 6 s after the change on an idle machine.
STRESS_S = 45.0


def stress(env: dict) -> live_monitor.LiveRun:
    """bringup at factor 20 (recorder on, to a temporary file) for STRESS_S, rpm 45 -> 55 after 10 s."""
    import tempfile
    output = tempfile.NamedTemporaryFile(prefix="stress-", suffix=".mcap", delete=False).name
    argv = live_monitor.bringup_command("rpm:=45.0", "real_time_factor:=20.0", f"output:={output}")
    return live_monitor.run_live(argv, STRESS_S, [(10.0, "drillstring_sim", {"rpm": 55.0})], env=env)


def assert_kept_going(run: live_monitor.LiveRun) -> None:
    analysed = run.analysed()
    assert analysed and analysed[0][0] < 5.0, run.log
    for start_s in range(0, int(STRESS_S) - 10, 10):      # every 10 s window of the run advances
        window = [t for w, t in analysed if start_s <= w <= start_s + 10.0]
        assert len(window) >= 2 and window[-1] > window[0], (start_s, window[:3], run.log)
    assert run.changes and run.changes[0][2], run.changes
    assert any(math.isfinite(lam) for _, lam in run.lyapunov), run.log
    rpm_55 = [v for _, v in run.analysis if v.get("forecast_rpm") == "55.000" and v.get("forecast_regime")
              not in ("starting", "running", "failed", interface.NOT_AVAILABLE)]
    assert rpm_55 and run.forecasts, run.log
    assert run.returncode == 0 and run.exit_s < 2.0, (run.returncode, run.exit_s)


@pytest.mark.slow
def test_bringup_at_factor_20_keeps_analysing_under_the_project_profile():
    assert_kept_going(stress(live_monitor.environment()))


@pytest.mark.slow
def test_bringup_at_factor_20_keeps_analysing_under_a_udp_only_profile(tmp_path):
    profile = live_monitor.write_udp_only_profile(tmp_path)
    assert_kept_going(stress(live_monitor.environment(profile)))
