"""Run the live system as an operator would and watch it through rclpy (tests and bench/nodes.py).

* :func:`write_udp_only_profile`: a Fast DDS profile with one UDPv4 transport on 127.0.0.1,
  the default socket buffers and no shared memory (what two machines on a rig network use).
* :class:`LiveMonitor`: a :class:`ros_helpers.Probe` recording ``/diagnostics`` (both nodes),
  ``/drillstring/max_lyapunov`` and ``/drillstring/forecast_lyapunov`` with their wall
  times, and setting parameters with ``AsyncParameterClient`` (``ros2 param set``).
* :func:`run_live`: start an executable (``bringup`` or the nodes), apply a schedule of
  parameter changes, watch for ``seconds``, end it with SIGINT; a :class:`LiveRun` back.
"""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from drillstring_sim import interface
from drillstring_sim.ros.support import LATCHED_QOS

from drillstring_analysis import live

from ros_helpers import Probe

REPO = Path(__file__).resolve().parent.parent
ANALYSIS_STATUS = live.DIAGNOSTIC_NAME
SIM_STATUS = "drillstring_sim: simulation"
RECORDER_STATUS = "drillstring_recorder: recording"

UDP_ONLY_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- UDPv4 on 127.0.0.1 only, default socket buffers, no shared memory (written by the test) -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_loopback_only</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="udp_loopback_only" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports><transport_id>udp_loopback_only</transport_id></userTransports>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def write_udp_only_profile(directory: str | Path) -> Path:
    path = Path(directory) / "fastdds_udp_only.xml"
    path.write_text(UDP_ONLY_PROFILE)
    return path


def environment(profile: str | Path | None = None) -> dict:
    """os.environ with ``profile`` as the Fast DDS profile (None: the caller's, the project's)."""
    env = dict(os.environ)
    if profile is not None:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(profile)
    return env


def status_values(msg: DiagnosticArray, name: str) -> dict | None:
    """The key/values of status ``name`` with ``_level`` and ``_message``, or None."""
    for status in msg.status:
        if status.name == name:
            values = {kv.key: kv.value for kv in status.values}
            values["_level"] = status.level[0] if isinstance(status.level, bytes) else status.level
            values["_message"] = status.message
            return values
    return None


def number(values: dict | None, key: str) -> float:
    try:
        return float(values[key])
    except (TypeError, KeyError, ValueError):
        return math.nan


class LiveMonitor(Probe):
    """What an operator sees of the live system, recorded with monotonic wall times [s]."""

    def __init__(self, name: str = "live_monitor"):
        super().__init__(name)
        self.analysis: list[tuple[float, dict]] = []
        self.sim: list[tuple[float, dict]] = []
        self.recorder: list[tuple[float, dict]] = []
        self.lyapunov = self.collect(interface.MAX_LYAPUNOV, Float64, 100, stamped=True)
        self.forecasts = self.collect(interface.FORECAST_LYAPUNOV, Float64, LATCHED_QOS, stamped=True)
        self.node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, self._on_diagnostics, 50)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for name, log in ((ANALYSIS_STATUS, self.analysis), (SIM_STATUS, self.sim), (RECORDER_STATUS, self.recorder)):
            values = status_values(msg, name)
            if values is not None:
                log.append((now, values))

    def try_set(self, node_name: str, values: dict) -> bool:
        """``ros2 param set`` of ``values``; True when every one was accepted."""
        try:
            results = self.set_parameters(node_name, [Parameter(k, value=v) for k, v in values.items()], 20.0)
        except AssertionError:          # the node's services not found or no answer
            return False
        return all(r.successful for r in results)


@dataclass
class LiveRun:
    analysis: list = field(default_factory=list)     # (wall s from start, values)
    sim: list = field(default_factory=list)
    recorder: list = field(default_factory=list)
    lyapunov: list = field(default_factory=list)     # (wall s from start, lambda)
    forecasts: list = field(default_factory=list)
    changes: list = field(default_factory=list)      # (wall s, {name: value}, accepted)
    returncode: int | None = None
    exit_s: float = math.nan                         # wall time from SIGINT to exit
    log: str = ""

    def analysed(self) -> list[tuple[float, float]]:
        rows = [(w, number(v, "analysed_time_s")) for w, v in self.analysis]
        return [(w, t) for w, t in rows if math.isfinite(t)]

    def longest_standstill(self) -> float:
        """Longest wall time [s] in which the analysed time did not advance (from its first value)."""
        rows = self.analysed()
        longest, since, last = 0.0, None, None
        for w, t in rows:
            if last is None or t > last:
                since, last = w, t
            longest = max(longest, w - since)
        return longest

    def last(self, key: str) -> float:
        return number(self.analysis[-1][1], key) if self.analysis else math.nan


def run_live(argv: Sequence[str], seconds: float, schedule: Sequence[tuple[float, str, dict]] = (),
             env: dict | None = None, start_timeout_s: float = 60.0, also: Sequence[Sequence[str]] = ()) -> LiveRun:
    """Start ``argv`` (a python -m command line; and each of ``also``, ended after it), wait for
    the analysis's first status (at most ``start_timeout_s``), then watch for ``seconds``
    applying ``schedule`` ((wall s after that first status, node name, {parameter: value})),
    and end it with SIGINT (the exit time is that of ``argv``)."""
    log = tempfile.NamedTemporaryFile(prefix="live-run-", suffix=".log", delete=False)
    env = env if env is not None else dict(os.environ)
    proc = subprocess.Popen(list(argv), stdout=log, stderr=subprocess.STDOUT, cwd=REPO, env=env)
    others = [subprocess.Popen(list(a), stdout=log, stderr=subprocess.STDOUT, cwd=REPO, env=env) for a in also]
    monitor = LiveMonitor()
    run = LiveRun(log=log.name)
    try:
        deadline = time.monotonic() + start_timeout_s
        while not monitor.analysis and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        t0 = time.monotonic()
        pending = sorted(schedule, key=lambda s: s[0])
        while time.monotonic() - t0 < seconds and proc.poll() is None:
            if pending and time.monotonic() - t0 >= pending[0][0]:
                at, node, values = pending.pop(0)
                run.changes.append((time.monotonic() - t0, values, monitor.try_set(node, values)))
            time.sleep(0.1)
        for src, dst in ((monitor.analysis, run.analysis), (monitor.sim, run.sim), (monitor.recorder, run.recorder),
                         (monitor.lyapunov, run.lyapunov), (monitor.forecasts, run.forecasts)):
            dst.extend((w - t0, v if isinstance(v, dict) else getattr(v, "data", v)) for w, v in list(src))
    finally:
        monitor.close()
        run.exit_s = interrupt(proc)
        run.returncode = proc.returncode
        for other in others:
            interrupt(other)
    return run


def interrupt(proc: subprocess.Popen) -> float:
    """SIGINT (SIGKILL after 10 s); the seconds it took to exit (NaN if it had exited already)."""
    if proc.poll() is not None:
        return math.nan
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    return time.monotonic() - sent


def bringup_command(*parameters: str, module: str = "drillstring_analysis.ros.bringup") -> list[str]:
    """``python -m drillstring_analysis.ros.bringup --ros-args -p a:=b ...`` (or another ``module``)."""
    argv = [sys.executable, "-m", module, "--ros-args"]
    for p in parameters:
        argv += ["-p", p]
    return argv
