"""The demo (``make demo``): the live system, 45 rpm then 55 rpm, as an operator sees it.

Starts ``bringup`` (simulator and analysis in one process) at an accelerated real-time factor
and 45 rpm, watches the analysis topics as a rig-monitoring client would, and once the live
verdict at 45 rpm is in, changes the rpm to 55 through the parameter service exactly as
``ros2 param set /drillstring_sim rpm 55.0`` does (an ``AsyncParameterClient``). One line per
event, stamped with simulated time: rpm changes, forecasts, live flag transitions with the
running lambda_max, regime changes, and the rpm advice (the periodic rpm bands around 45 rpm,
computed in the background at the demo's coarser advice settings: 1 rpm steps, 1000 settling
revolutions per point). Ends by itself once the live flag says chaotic at 55 rpm (the thesis:
not chaotic at 45 rpm, chaotic at 55) and the advice is in, with status 0; status 1 if an
expectation failed or the time limit passed.

The run is recorded (bringup's recorder: every topic) to ``runs/<start, UTC>.mcap``; the demo
prints the path and replays the file through the analysis (``drillstring_analysis.recording.replay``, no
DDS) for a last line with the recorded flag transitions.

Nothing is fast-forwarded: the simulation runs at ``--factor`` x real time all along, and the
analysis settles for its full ``settling_revolutions`` after each change.

    python -m drillstring_analysis.ros.demo [--factor 8] [--rate 50] [--timeout 170] [--output FILE.mcap]

``--scenario stick-slip`` runs the second story, of the same shape, on the coupled
lateral-torsional model (the field preset: 2000 m of 5 in pipe over 150 m of collars): at
30 rpm and 150 kN on bit the bit sticks and slips, and the analysis raises its stick-slip flag
with the severity (SSI) and period; the (rpm, WOB) advice, computed in the background, says
what to do; the operator raises the rpm to the advised value through the parameter service;
the flag clears, and the advice at the new rpm says to keep it. The lateral word is printed as
it changes: at the field preset the advised point is free of stick-slip but whirls backward, as
the advice says. The recording's replay must reproduce the published severities; it shows the
lateral words' agreement as well (a node that thinned its lateral samples under load may have
reported a word a replay of every sample does not give, so that one is not a condition).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Float64, String

from drillstring_sim import interface
from drillstring_sim.ros.support import ANALYSIS_STREAM_QOS, DEFAULT_QOS, LATCHED_QOS

from drillstring_analysis.live import DIAGNOSTIC_NAME as ANALYSIS_STATUS
from drillstring_analysis.recording import replay
from drillstring_analysis.recording.replay.stick_slip import agreement_lines
from drillstring_analysis.recording.replay.whirl import agreement_lines as lateral_agreement_lines

from .recorder_node import default_output

START_RPM, NEW_RPM = 45.0, 55.0
#: The stick-slip scenario's operating point: the field preset at a low rpm and a high WOB
#: (stick-slip from 100 kN at 30 rpm: the coupled regime map, README "Coupled behaviour").
STICK_SLIP_START = {"preset": "field", "rpm": 30.0, "wob_n": 150_000.0}
#: Where the operator goes when the advice names no rpm-only move [rev/min].
STICK_SLIP_FALLBACK_RPM = 60.0
#: The demo's advice: rpm +-15 at 1 rpm, 1000 settling revolutions per point (the node's
#: default, 0.5 rpm and the thesis's 2000, takes about two minutes on two idle cores).
ADVICE = {"advice_step_rpm": 1.0, "advice_settle_revolutions": 1000.0}


class Operator:
    """Subscribes to what an operator watches and prints one line per event."""

    def __init__(self, node):
        self.node = node
        self.t = 0.0
        self.rpm = START_RPM
        self.lyapunov = None
        self.regime = None
        self.live = {}          # rpm -> last live flag at that rpm
        self.forecast = {}      # rpm -> forecast flag
        self._forecast_pair = [None, None]      # (flag, lambda) of the forecast arriving
        self.advice: dict | None = None         # the latest /drillstring/rpm_advice
        node.create_subscription(Clock, interface.CLOCK, self._clock, DEFAULT_QOS)
        node.create_subscription(Float64, interface.MAX_LYAPUNOV, self._lyapunov, ANALYSIS_STREAM_QOS)
        node.create_subscription(Bool, interface.CHAOTIC, self._live_flag, LATCHED_QOS)
        node.create_subscription(Float64, interface.FORECAST_LYAPUNOV, self._forecast_value, LATCHED_QOS)
        node.create_subscription(Bool, interface.FORECAST_CHAOTIC, self._forecast_flag, LATCHED_QOS)
        node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, self._diagnostics, DEFAULT_QOS)
        node.create_subscription(String, interface.RPM_ADVICE, self._advice, LATCHED_QOS)

    def say(self, text: str) -> None:
        print(f"t = {self.t:7.1f} s  rpm {self.rpm:5.1f}  {text}", flush=True)

    def _clock(self, msg):
        self.t = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _lyapunov(self, msg):
        self.lyapunov = msg.data

    def _lambda(self) -> str:
        text = interface.diagnostic_text(self.lyapunov, "+.3f")
        return text if text == interface.NOT_AVAILABLE else f"{text} 1/s"

    def _live_flag(self, msg):
        self.live[self.rpm] = msg.data
        self.say(f"live flag   -> {'CHAOTIC' if msg.data else 'not chaotic'} "
                 f"(running lambda_max {self._lambda()})")

    def _forecast_value(self, msg):
        self._forecast_pair[1] = msg.data
        self._forecast_done()

    def _forecast_flag(self, msg):
        self._forecast_pair[0] = msg.data
        self._forecast_done()

    def _forecast_done(self):
        """Print a forecast once both its flag and its lambda (two topics) have arrived."""
        chaotic, value = self._forecast_pair
        if chaotic is None or value is None:
            return
        self._forecast_pair = [None, None]
        self.forecast[self.rpm] = chaotic
        self.say(f"forecast    -> {'CHAOTIC' if chaotic else 'not chaotic'} (lambda_max {value:+.3f} 1/s)")

    def _advice(self, msg):
        self.advice = json.loads(msg.data)
        low, high = self.advice["scan_rpm"]
        self.say(f"rpm advice  -> periodic at {self.advice['safe_rpm_bands']} rpm (scan {low:g}-{high:g} rpm, "
                 f"{len(self.advice['points'])} points, {self.advice['wall_time_s']:.0f} s)")

    def _diagnostics(self, msg):
        for status in msg.status:
            if status.name == ANALYSIS_STATUS:
                regime = {kv.key: kv.value for kv in status.values}.get("regime")
                if regime and regime != self.regime:
                    self.regime = regime
                    self.say(f"regime      -> {regime} (running lambda_max {self._lambda()})")


class StickSlipOperator(Operator):
    """What an operator watches for stick-slip: the flag with its severity and period, the
    torsional and lateral regime words, and the (rpm, WOB) advice."""

    def __init__(self, node):
        super().__init__(node)
        self.rpm = STICK_SLIP_START["rpm"]
        self.severity = None
        self.sticking = {}          # rpm -> last stick-slip flag at that rpm
        self.torsional_regime = None
        self.lateral_regime = None
        self.advices = {}           # rpm the advice was computed for -> advice dict
        node.create_subscription(Bool, interface.STICK_SLIP, self._stick_slip, LATCHED_QOS)
        node.create_subscription(Float64, interface.STICK_SLIP_SEVERITY, self._severity, ANALYSIS_STREAM_QOS)

    def _severity(self, msg):
        self.severity = msg.data

    def _stick_slip(self, msg):
        self.sticking[self.rpm] = msg.data
        self.say(f"stick-slip  -> {'ON' if msg.data else 'off'} "
                 f"(severity {interface.diagnostic_text(self.severity, '.2f')})")

    def _advice(self, msg):
        advice = json.loads(msg.data)
        if advice.get("kind") != "operating_point":
            return
        self.advices[advice["rpm"]] = advice
        self.say(f"advice      -> {advice['advice']} (here: {advice['current_regime']}; "
                 f"{len(advice['points'])} points, {advice['wall_time_s']:.0f} s)")

    def _diagnostics(self, msg):
        super()._diagnostics(msg)
        for status in msg.status:
            if status.name != ANALYSIS_STATUS:
                continue
            values = {kv.key: kv.value for kv in status.values}
            word = values.get("torsional_regime")
            if word and word != self.torsional_regime:
                self.torsional_regime = word
                detail = "" if word == "waiting" else (
                    f" (severity {values.get('stick_slip_severity')}, period {values.get('stick_slip_period_s')} s, "
                    f"stuck {values.get('stick_fraction')} of the time)")
                self.say(f"torsional   -> {word}{detail}")
            self._lateral(values)

    def _lateral(self, values: dict) -> None:
        """The lateral word: stick-slip cleared may leave the collar whirling on the wall."""
        word = values.get("lateral_regime")
        if not word or word == self.lateral_regime:
            return
        self.lateral_regime = word
        detail = "" if word == "waiting" else (
            f" (midspan {values.get('whirl_direction')} at {values.get('whirl_frequency_hz')} Hz, lower "
            f"stabilizer in contact {values.get('stabilizer_contact_fraction')} of the time)")
        self.say(f"lateral     -> {word}{detail}")

    def advised_rpm(self) -> float:
        """The rpm-only move the advice at the start names (the fallback if it names none)."""
        advice = self.advices.get(STICK_SLIP_START["rpm"], {})
        same_wob = [o["rpm"] for o in advice.get("options", []) if o["wob_n"] == STICK_SLIP_START["wob_n"]]
        return same_wob[0] if same_wob else STICK_SLIP_FALLBACK_RPM


def start_bringup(parameters: dict, output: str, log_path: str) -> subprocess.Popen:
    """``bringup`` with ``parameters`` (name -> value, as ``-p name:=value``) and the recorder
    writing ``output``; its log goes to ``log_path``."""
    argv = [sys.executable, "-m", "drillstring_analysis.ros.bringup", "--ros-args"]
    for name, value in {**parameters, "output": output}.items():
        argv += ["-p", f"{name}:={value}"]
    log = open(log_path, "w", encoding="utf-8")  # noqa: SIM115  closed with the process
    return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT)


class Session:
    """The operator's own ROS node beside a running ``bringup``: spin until something is seen
    (within the demo's time limit), and set parameters as ``ros2 param set`` does."""

    def __init__(self, bringup: subprocess.Popen, timeout_s: float):
        self.bringup = bringup
        rclpy.init(args=[])
        self.node = rclpy.create_node("drillstring_operator")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.deadline = time.monotonic() + timeout_s
        self._params = AsyncParameterClient(self.node, "drillstring_sim")

    def spin_until(self, condition) -> bool:
        while time.monotonic() < self.deadline and self.bringup.poll() is None:
            self.executor.spin_once(timeout_sec=0.05)
            if condition():
                return True
        return False

    def parameters_ready(self) -> bool:
        return self.spin_until(self._params.services_are_ready)

    def set_parameter(self, name: str, value: float) -> tuple[bool, str]:
        """Set ``name`` on the simulator (printing the command): whether it was set, and the
        line ``ros2 param set`` prints."""
        print(f"$ ros2 param set /drillstring_sim {name} {value}", flush=True)
        future = self._params.set_parameters([Parameter(name, value=value)])
        result = future.result().results[0] if self.spin_until(future.done) else None
        if result is not None and result.successful:
            return True, "Set parameter successful"
        return False, f"Setting parameter failed: {result.reason if result else 'no answer'}"

    def close(self) -> None:
        """Stop bringup (SIGINT, as Ctrl-C: it closes its recording) and the operator node."""
        self.bringup.send_signal(signal.SIGINT)
        try:
            self.bringup.wait(10)
        except subprocess.TimeoutExpired:
            self.bringup.kill()
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown()


def run(args) -> int:
    log_path = os.path.join(tempfile.gettempdir(), f"drillstring-demo-{os.getpid()}.log")
    print(f"demo: bringup at {args.factor:g}x real time, {args.rate:g} samples/s, {START_RPM:g} rpm "
          f"(node log: {log_path})", flush=True)
    print(f"demo: recording every topic to {args.output}", flush=True)
    parameters = {"real_time_factor": args.factor, "sample_rate_hz": args.rate, "rpm": START_RPM, **ADVICE}
    session = Session(start_bringup(parameters, args.output, log_path), args.timeout)
    op = Operator(session.node)
    try:
        ok = session.parameters_ready() and session.spin_until(lambda: START_RPM in op.live)
        if ok:
            ok, answer = session.set_parameter("rpm", NEW_RPM)
            op.rpm = NEW_RPM if ok else op.rpm
            op.say(answer)
        ok = ok and session.spin_until(lambda: op.live.get(NEW_RPM) is True and NEW_RPM in op.forecast)
        ok = ok and session.spin_until(lambda: op.advice is not None)
    except KeyboardInterrupt:
        ok = False
    finally:
        session.close()
    status = summarize(op, ok, log_path)
    report_recording(args.output)
    return status


def run_stick_slip(args) -> int:
    log_path = os.path.join(tempfile.gettempdir(), f"drillstring-demo-{os.getpid()}.log")
    start = STICK_SLIP_START
    print(f"demo: stick-slip: bringup with the field preset at {start['rpm']:g} rpm and "
          f"{1e-3 * start['wob_n']:g} kN on bit, {args.factor:g}x real time, {args.rate:g} samples/s "
          f"(node log: {log_path})", flush=True)
    print(f"demo: recording every topic to {args.output}", flush=True)
    parameters = {**start, "real_time_factor": args.factor, "sample_rate_hz": args.rate}
    session = Session(start_bringup(parameters, args.output, log_path), args.timeout)
    op = StickSlipOperator(session.node)
    new_rpm = None
    try:
        ok = session.parameters_ready() and session.spin_until(
            lambda: op.sticking.get(start["rpm"]) is True and start["rpm"] in op.advices)
        if ok:
            new_rpm = op.advised_rpm()
            ok, answer = session.set_parameter("rpm", new_rpm)
            op.rpm = new_rpm if ok else op.rpm
            op.say(answer)
        ok = ok and session.spin_until(lambda: op.sticking.get(new_rpm) is False)
    except KeyboardInterrupt:
        ok = False
    finally:
        session.close()
    status = summarize_stick_slip(op, ok, new_rpm, log_path)
    return status if report_stick_slip_recording(args.output) else 1


def summarize_stick_slip(op: StickSlipOperator, ok: bool, new_rpm: float | None, log_path: str) -> int:
    start_rpm = STICK_SLIP_START["rpm"]
    advice = op.advices.get(start_rpm)
    checks = {
        f"stick-slip at {start_rpm:g} rpm": op.sticking.get(start_rpm) is True,
        f"cleared at {new_rpm} rpm": new_rpm is not None and op.sticking.get(new_rpm) is False,
        "advice agrees": advice is not None and advice["current_regime"] == "stick-slip"
        and _free_at(advice, new_rpm) is True,
    }
    for what, good in checks.items():
        print(f"demo: {what:22s} [{'ok' if good else 'UNEXPECTED'}]")
    print(f"demo: {'lateral at the end':22s} {op.lateral_regime} (the advice's scan: {_regime_at(advice, new_rpm)})")
    good = ok and all(checks.values())
    print(f"demo: done: stick-slip at {start_rpm:g} rpm cleared by raising the rpm to {new_rpm}, as advised"
          if good else f"demo: FAILED (see {log_path})", flush=True)
    return 0 if good else 1


def _point_at(advice: dict | None, rpm: float | None) -> dict:
    """The advice's scan point at (``rpm``, its WOB); {} when it has none."""
    here = [p for p in (advice or {}).get("points", []) if p["rpm"] == rpm and p["wob_n"] == advice["wob_n"]]
    return here[0] if here else {}


def _regime_at(advice: dict | None, rpm: float | None) -> str | None:
    """The advice's scan word at (``rpm``, its WOB)."""
    return _point_at(advice, rpm).get("regime")


def _free_at(advice: dict, rpm: float) -> bool | None:
    """Whether the advice's scan classified (rpm, its WOB) free of stick-slip and chaos."""
    return _point_at(advice, rpm).get("free")


def report_stick_slip_recording(path: str) -> bool:
    """The recorded file and whether its replay reproduces the published severities and flag."""
    if not os.path.isfile(path):
        print(f"demo: no recording at {path} (see the node log)", flush=True)
        return False
    result = replay.replay(path, forecaster="none")
    print(f"demo: recorded {sum(result.messages.values())} messages on {len(result.messages)} topics "
          f"to {path}" + ("" if result.report.complete else " (file incomplete)"), flush=True)
    if result.stick_slip is None:
        print("demo: replay: no /drillstring/torsional_state in the file", flush=True)
        return False
    agreement, lateral = result.stick_slip.agreement(), result.whirl.agreement()
    for line in agreement_lines(agreement) + lateral_agreement_lines(lateral):
        print(f"demo: replay (python -m drillstring_analysis.recording.replay {path}): {line}", flush=True)
    recorded = [(c["t"], c["flag"]) for c in agreement["recorded_changes"]]
    replayed = [(c["t"], c["flag"]) for c in agreement["replayed_changes"]]
    return (agreement["compared"] > 0 and agreement["equal"] == agreement["compared"]
            and recorded == replayed[len(replayed) - len(recorded):])


def summarize(op: Operator, ok: bool, log_path: str) -> int:
    expected = {"forecast at 45 rpm": (op.forecast.get(START_RPM), False),
                "forecast at 55 rpm": (op.forecast.get(NEW_RPM), True),
                "live flag at 45 rpm": (op.live.get(START_RPM), False),
                "live flag at 55 rpm": (op.live.get(NEW_RPM), True)}
    good = ok
    for what, (got, want) in expected.items():
        text = "no verdict" if got is None else ("chaotic" if got else "not chaotic")
        mark = "ok" if got is want else "UNEXPECTED"
        good = good and got is want
        print(f"demo: {what:20s} {text:12s} [{mark}]")
    advice_ok = op.advice is not None and advised_periodic(op.advice, START_RPM) is True \
        and advised_periodic(op.advice, NEW_RPM) is False
    good = good and advice_ok
    print(f"demo: {'rpm advice':20s} {op.advice['safe_rpm_bands'] if op.advice else 'none':12s} "
          f"[{'ok' if advice_ok else 'UNEXPECTED'}: {START_RPM:g} rpm inside a band, {NEW_RPM:g} outside]")
    print("demo: done: not chaotic at 45 rpm, chaotic at 55 rpm (thesis Fig. 4.9)" if good
          else f"demo: FAILED (see {log_path})", flush=True)
    return 0 if good else 1


def advised_periodic(advice: dict, rpm: float) -> bool | None:
    """Whether ``rpm`` lies in one of the advice's periodic bands (None: outside its scan)."""
    low, high = advice["scan_rpm"]
    if not low <= rpm <= high:
        return None
    return any(b["low_rpm"] <= rpm <= b["high_rpm"] for b in advice["bands"])


def report_recording(path: str) -> None:
    """The recorded file's path and what a replay of it says (the flag transitions)."""
    if not os.path.isfile(path):
        print(f"demo: no recording at {path} (see the node log)", flush=True)
        return
    result = replay.replay(path, forecaster="none")
    flags = ", ".join(f"{'CHAOTIC' if e.chaotic else 'not chaotic'} at t = {e.t:.1f} s "
                      f"(lambda_max {e.max_lyapunov:+.3f} 1/s)" for e in result.transitions) or "no flag"
    print(f"demo: recorded {sum(result.messages.values())} messages on {len(result.messages)} topics "
          f"to {path}" + ("" if result.report.complete else " (file incomplete)"), flush=True)
    print(f"demo: replay of the file (python -m drillstring_analysis.recording.replay {path}): {flags}; "
          f"analysed in {result.wall_time_s:.1f} s", flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=("lateral", "stick-slip"), default="lateral",
                        help="lateral: 45 -> 55 rpm on the thesis model (make demo); stick-slip: the field "
                             "preset at 30 rpm and 150 kN, then the advised rpm")
    parser.add_argument("--factor", type=float, default=8.0, help="real_time_factor of the simulation")
    parser.add_argument("--rate", type=float, default=50.0, help="sample_rate_hz of the simulation")
    parser.add_argument("--timeout", type=float, default=170.0, help="wall-clock limit [s]")
    parser.add_argument("--output", default=str(default_output(time.time())),
                        help="MCAP file the run is recorded to (default: runs/<start, UTC>.mcap)")
    args = parser.parse_args(argv)
    return run_stick_slip(args) if args.scenario == "stick-slip" else run(args)


if __name__ == "__main__":
    sys.exit(main())
