"""The analysis node over DDS (a subprocess, loopback only), fed by a probe that publishes the
sim node's message layouts: malformed input counted and skipped, no NaN published, the
forecast at 45 and 55 rpm, parameters with descriptors, clean exit on SIGINT/SIGTERM."""
from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import Trigger

from drillstring_sim import interface
from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.ros.support import LATCHED_QOS, RELIABLE_STREAM_QOS
from drillstring_sim.ros.support import stamp

from drillstring_analysis import live
from drillstring_analysis.studies.engine import config_hash
from ros_helpers import Probe, start, stop

#: Every test here starts node processes over DDS (seconds each): the full tier.
pytestmark = pytest.mark.slow

NODE = live.NODE_NAME
STATUS = live.DIAGNOSTIC_NAME
NODE_ARGS = ["-m", "drillstring_analysis.ros.analysis_node", "--ros-args"]


def children(pid: int) -> set[int]:
    """Direct child processes of ``pid`` (the forecast worker)."""
    out = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return out


def descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (the advice process and its dask workers)."""
    found, todo = set(), [pid]
    while todo:
        new = children(todo.pop()) - found
        found |= new
        todo.extend(new)
    return found


def niceness(pid: int) -> int | None:
    """The process's nice value (field 19 of /proc/PID/stat), None once it is gone."""
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[16])
    except (OSError, IndexError, ValueError):
        return None


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def modal_msg(t: float, names, position, velocity) -> JointState:
    msg = JointState(name=list(names), position=[float(v) for v in position],
                     velocity=[float(v) for v in velocity])
    msg.header.stamp = stamp(t)
    return msg


def modal_record(rpm: float, duration_s: float, state=None):
    """(t, position, velocity) of a 200-Hz modal_state stream of the default model."""
    system = ModalSystem.from_config(ModelConfig())
    n = system.n_modes
    run = stepper.simulate(system, rpm, duration_s=duration_s, state=state, sampling="rate",
                              sample_rate_hz=200.0)
    omega = stepper.rpm_to_rad_s(rpm)
    position = np.hstack([run.states[:, :n], run.states[:, 2 * n:], run.contact_flags])
    velocity = np.hstack([run.states[:, n:2 * n], np.full((len(run.t), 1), omega), np.zeros((len(run.t), 2))])
    return run, list(zip(run.t, position, velocity))


def latest_status(diagnostics):
    statuses = [s for d in diagnostics for s in d.status if s.name == STATUS]
    return ({kv.key: kv.value for kv in statuses[-1].values}, statuses[-1]) if statuses else (None, None)


class Publishers:
    def __init__(self, probe: Probe):
        self.model = probe.node.create_publisher(String, interface.MODEL, LATCHED_QOS)
        self.modal = probe.node.create_publisher(JointState, interface.MODAL_STATE, RELIABLE_STREAM_QOS)
        self.lateral = probe.node.create_publisher(JointState, interface.LATERAL_STATE, RELIABLE_STREAM_QOS)

    def connected(self) -> bool:
        return all(p.get_subscription_count() > 0 for p in (self.model, self.modal, self.lateral))


def test_malformed_and_out_of_order_messages_are_counted_and_skipped():
    names = list(interface.modal_names(ModelConfig().modes))
    _, record = modal_record(45.0, 7.0)
    args = NODE_ARGS + ["-p", "advice:=false", "-p", "forecast_worker:=none", "-p", "settling_revolutions:=1.0",
                        "-p", "diagnostics_period_s:=0.2"]
    with start(args) as proc, Probe() as probe:
        lyapunov = probe.collect(interface.MAX_LYAPUNOV, Float64, 1000)
        diagnostics = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)
        pubs = Publishers(probe)
        assert probe.wait_for(pubs.connected, 30, proc), proc.output()
        # a depth-1 latched writer keeps only its newest sample: each one must be taken before the next
        pubs.model.publish(String(data=ModelConfig().to_json()))
        assert probe.wait_for(lambda: "model received" in proc.output(), 30, proc), proc.output()
        for k, text in enumerate(("{not json", '{"clearance": -0.01}', '{"modes": "ten"}'), 1):
            pubs.model.publish(String(data=text))
            assert probe.wait_for(lambda: (latest_status(diagnostics)[0] or {}).get("dropped_model.invalid_model")
                                  == str(k), 30, proc), latest_status(diagnostics)[0]
        injected = {"wrong_names": 0, "wrong_length": 0, "non_finite": 0, "duplicate": 0,
                    "out_of_order": 0, "invalid_value": 0}
        for i, (t, pos, vel) in enumerate(record):
            pubs.modal.publish(modal_msg(t, names, pos, vel))
            if i % 5 == 0:
                time.sleep(0.005)   # ~1000 messages/s: a KEEP_LAST writer outrun would drop some
            if i % 100 != 50:
                continue
            bad_pos = pos.copy()
            bad_pos[1] = math.nan
            flag = pos.copy()
            flag[-1] = 2.0
            for reason, msg in [("wrong_names", modal_msg(t + 1e-4, ["x"] + names[1:], pos, vel)),
                                ("wrong_length", modal_msg(t + 1e-4, names, pos[:-1], vel)),
                                ("wrong_length", modal_msg(t + 1e-4, names, pos, [])),
                                ("non_finite", modal_msg(t + 1e-4, names, bad_pos, vel)),
                                ("duplicate", modal_msg(t, names, pos, vel)),
                                ("out_of_order", modal_msg(t - 2e-3, names, pos, vel)),
                                ("invalid_value", modal_msg(t + 1e-4, names, flag, vel))]:
                pubs.modal.publish(msg)
                injected[reason] += 1
        expected = {f"dropped_modal_state.{k}": str(v) for k, v in injected.items()}
        expected["dropped_model.invalid_model"] = "3"
        expected["analysed_time_s"] = f"{record[-1][0]:.3f}"

        def counted():
            values, _ = latest_status(diagnostics)
            return values is not None and all(values.get(k) == v for k, v in expected.items())

        assert probe.wait_for(counted, 30, proc), f"{latest_status(diagnostics)[0]} {expected}"
        values, status = latest_status(diagnostics)
        assert values["samples_dropped"] == str(sum(injected.values()) + 3)
        assert values["rpm"] == "45.000"
        # 1 settling revolution (1.33 s) then 0.133-s intervals: ~42 intervals in 7 s.
        assert probe.wait_for(lambda: len(lyapunov) >= 40, 10, proc)
        assert all(math.isfinite(m.data) for m in lyapunov)
        # lambda's interval (defined from 30 intervals, evaluated every 10): a Student t at
        # ~10 degrees of freedom, so about 2.2 standard errors either side.
        low, high = float(values["max_lyapunov_ci_low"]), float(values["max_lyapunov_ci_high"])
        stderr = float(values["max_lyapunov_stderr"])
        assert low < high and stderr > 0.0 and 1.9 < (high - low) / (2.0 * stderr) < 2.7
        assert values["ci_level"] == "0.95" and values["verdict_reason"]
        # Logged, throttled to one line per 5 s (the first was the bad model JSON).
        assert "skipped model message (invalid_model" in proc.output()
        assert 1 <= proc.output().count("skipped ") <= 2
        assert proc.running()


def test_forecast_false_at_45_and_true_at_55_rpm_and_parameters():
    names = list(interface.modal_names(ModelConfig().modes))
    run_45, record_45 = modal_record(45.0, 1.0)
    _, record_55 = modal_record(55.0, 1.0, state=run_45.final.copy())
    with start(NODE_ARGS + ["-p", "rpm_steady_s:=0.2", "-p", "advice:=false"]) as proc, Probe() as probe:
        forecast = probe.collect(interface.FORECAST_CHAOTIC, Bool, LATCHED_QOS, stamped=True)
        forecast_lambda = probe.collect(interface.FORECAST_LYAPUNOV, Float64, LATCHED_QOS)
        diagnostics = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)
        pubs = Publishers(probe)
        assert probe.wait_for(pubs.connected, 30, proc), proc.output()
        # Descriptors: units in the description, ranges, read-only flags.
        described = probe.describe(NODE, ["lyapunov_threshold", "forecast_worker", "flag_hold_intervals"])
        assert "[1/s]" in described["lyapunov_threshold"].description
        assert described["lyapunov_threshold"].floating_point_range[0].to_value == 100.0
        assert described["flag_hold_intervals"].integer_range[0].from_value == 1
        assert described["forecast_worker"].read_only
        result = probe.set_parameters(NODE, [Parameter("lyapunov_threshold", value=-1.0)])[0]
        assert not result.successful
        assert probe.get(NODE, ["lyapunov_threshold"]) == [0.05]
        result = probe.set_parameters(NODE, [Parameter("lyapunov_threshold", value=0.1)])[0]
        assert result.successful, result.reason
        assert probe.get(NODE, ["lyapunov_threshold"]) == [0.1]
        pubs.model.publish(String(data=ModelConfig().to_json()))
        assert probe.wait_for(lambda: "model received" in proc.output(), 30, proc), proc.output()
        for t, pos, vel in record_45:
            pubs.modal.publish(modal_msg(t, names, pos, vel))
        # The first forecast includes the worker's start (kernels loaded from the cache).
        # (Bool and Float64 arrive on two topics: wait for both.)
        assert probe.wait_for(lambda: len(forecast) >= 1 and len(forecast_lambda) >= 1, 60, proc), proc.output()
        assert forecast[0][1].data is False and forecast_lambda[0].data < -0.3
        changed = time.monotonic()
        for t, pos, vel in record_55:
            pubs.modal.publish(modal_msg(t, names, pos, vel))
        assert probe.wait_for(lambda: len(forecast) >= 2 and len(forecast_lambda) >= 2, 60, proc), proc.output()
        took = forecast[1][0] - changed
        # Thesis (Fig. 4.4) states the sign: negative at 45 rpm, positive at 55 rpm.  The value at
        # 55 rpm belongs to this one orbit (its band over several starts: test_live_analysis.py).
        assert forecast[1][1].data is True and forecast_lambda[1].data > 0.0
        print(f"forecast at 55 rpm: lambda = {forecast_lambda[1].data:+.3f} 1/s, {took:.1f} s after the change")
        assert probe.wait_for(lambda: (latest_status(diagnostics)[0] or {}).get("forecast_regime") == "chaotic",
                              15, proc)
        values, status = latest_status(diagnostics)
        assert status.level == bytes([1])      # WARN: settling
        low, high = json.loads(values["forecast_lyapunov_ci"])       # the batch interval (500 intervals)
        assert 0.0 < low < forecast_lambda[1].data < high
        assert values["max_lyapunov_ci_low"] == "n/a"                 # settling: no live interval yet


def test_rpm_advice_topic_and_diagnostics_with_small_settings():
    """Around 45 rpm (+-1 at 1 rpm, 100 settling revolutions, 40 intervals) on the embedded
    LocalCluster: latched bands JSON with lambda and regime per point, the model hash, the
    diagnostics key, and ~/advise asking again."""
    args = NODE_ARGS + ["-p", "advice:=true", "-p", "forecast_worker:=none", "-p", "advice_span_rpm:=1.0", "-p", "advice_step_rpm:=1.0",
                        "-p", "advice_settle_revolutions:=100.0", "-p", "forecast_intervals:=40",
                        "-p", "diagnostics_period_s:=0.2"]
    with start(args) as proc, Probe() as probe:
        advice = probe.collect(interface.RPM_ADVICE, String, LATCHED_QOS)
        diagnostics = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)
        feed_the_default_model(probe, proc, 45.0, 0.5)
        assert probe.wait_for(lambda: len(advice) >= 1, 120, proc), proc.output()
        data = json.loads(advice[0].data)
        assert [p["rpm"] for p in data["points"]] == [44.0, 45.0, 46.0]
        assert data["config_hash"] == config_hash(ModelConfig()) and abs(data["computed_at"] - time.time()) < 120
        lam = {p["rpm"]: p["max_lyapunov"] for p in data["points"]}
        assert all(lam[r] < 0 and p["regime"] != "chaotic" for r, p in zip(lam, data["points"]))
        # 44..46 rpm is period-1 below the onset (~49.5 rpm, Fig. 4.9d): one band, the whole scan.
        assert data["bands"] == [{"low_rpm": 44.0, "high_rpm": 46.0}]
        assert data["safe_rpm_bands"] == "44.0-46.0 (whole scan)"
        assert probe.wait_for(lambda: (latest_status(diagnostics)[0] or {}).get("safe_rpm_bands")
                              == data["safe_rpm_bands"], 5, proc)
        client = probe.node.create_client(Trigger, f"/{NODE}/advise")
        assert client.wait_for_service(10)
        future = client.call_async(Trigger.Request())
        assert probe.wait_for(future.done, 10, proc) and future.result().success, future.result()
        assert probe.wait_for(lambda: len(advice) >= 2, 60, proc), proc.output()   # the points come from
        assert json.loads(advice[1].data)["points"] == data["points"]            # the same deterministic runs


def feed_the_default_model(probe, proc, rpm: float = 55.0, duration_s: float = 0.2) -> None:
    """The model, then ``duration_s`` of its modal state at ``rpm`` (the node then forecasts
    and advises)."""
    names = list(interface.modal_names(ModelConfig().modes))
    _, record = modal_record(rpm, duration_s)
    pubs = Publishers(probe)
    assert probe.wait_for(pubs.connected, 30, proc), proc.output()
    pubs.model.publish(String(data=ModelConfig().to_json()))
    assert probe.wait_for(lambda: "model received" in proc.output(), 30, proc), proc.output()
    for t, pos, vel in record:
        pubs.modal.publish(modal_msg(t, names, pos, vel))


def assert_exit_within_2_s(proc, sig, processes) -> None:
    """``sig`` -> status 0 within 2 s, no traceback, ``processes`` gone within 1 s more, and no
    semaphore left for multiprocessing's resource tracker to report (it warns as it exits)."""
    rc, took = stop(proc, sig)
    assert rc == 0, proc.output()
    assert took < 2.0, f"exit took {took:.2f} s\n{proc.output()}"
    deadline = time.monotonic() + 1.0
    while any(alive(p) for p in processes) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in processes)
    assert "Traceback" not in proc.output() and "leaked semaphore" not in proc.output(), proc.output()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("phase", ["cluster_starting", "advice_running"])
def test_exits_within_2_s_with_status_0_during_an_advice(sig, phase):
    """The advice at its default settings (thesis settings, embedded LocalCluster) stopped while its cluster
    starts (the signal as soon as the advice is asked for) or while its workers compute (they
    run at nice 19 and are killed)."""
    with start(NODE_ARGS + ["-p", "advice:=true", "-p", "forecast_worker:=none", "-p", "diagnostics_period_s:=0.05"]) as proc, \
            Probe() as probe:
        diagnostics = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)
        feed_the_default_model(probe, proc)
        assert probe.wait_for(lambda: (latest_status(diagnostics)[0] or {}).get("safe_rpm_bands") == "computing",
                              20, proc), proc.output()
        workers: set[int] = set()
        if phase == "advice_running":
            def niced_workers():
                workers.update(p for p in descendants(proc.pid) if niceness(p) == 19)
                return len(workers) >= 1 + len(os.sched_getaffinity(0))   # the advice process, a worker per core
            assert probe.wait_for(niced_workers, 60, proc), proc.output()
            time.sleep(1.0)   # points under way (a point at the thesis's settings is seconds)
            assert (latest_status(diagnostics)[0] or {}).get("safe_rpm_bands") == "computing"
        assert_exit_within_2_s(proc, sig, workers | descendants(proc.pid))


@contextlib.contextmanager
def forecasting_node():
    """A node whose forecast is under way: (the node, its worker processes)."""
    with start(NODE_ARGS + ["-p", "rpm_steady_s:=0.0", "-p", "advice:=false"]) as proc, Probe() as probe:
        diagnostics = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)
        feed_the_default_model(probe, proc)
        assert probe.wait_for(lambda: (latest_status(diagnostics)[0] or {}).get("forecast_regime") == "running",
                              20, proc), proc.output()
        workers = children(proc.pid)
        assert workers
        yield proc, workers


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_exits_within_2_s_with_status_0_while_a_forecast_runs(sig):
    with forecasting_node() as (proc, workers):
        assert_exit_within_2_s(proc, sig, workers)


def test_forecast_worker_dies_with_a_node_killed_by_sigkill():
    """The worker process asks the kernel for SIGKILL at its parent's death (prctl), so a
    killed node leaves no forecast process behind."""
    # A worker still importing when its parent dies exits only once its imports are done
    # (it then sees the new parent); the kernel's signal is for a worker that runs.
    with forecasting_node() as (proc, workers):
        proc.popen.kill()
        proc.popen.wait(5)
        deadline = time.monotonic() + 2.0
        while any(alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(alive(p) for p in workers)
