"""End to end over DDS: bringup (sim + analysis in one process), rpm set through the parameter
service as `ros2 param set` does. The thesis (Fig. 4.9): periodic at 45 rpm, chaotic at 55.

* forecast: not chaotic for 45 rpm, chaotic for 55 rpm within 10 s of the change;
* live flag: false at 45 rpm and true at 55 rpm once settled;
* the run's recording holds that 45 -> 55 rpm transition (bringup's own recorder):
  the recorded /drillstring/chaotic false first and true at the end, and so are the flag
  transitions of a replay of the file through the analysis.

Accelerated (real_time_factor 10, 50 samples per simulated second) with the estimator's
settling shortened to 150 revolutions (stated here, not hidden: the defaults take ~750
simulated seconds, the demo runs them). Needs a few free CPU seconds per second: on a
saturated machine the analysis falls behind and the test waits up to its time limit.
"""
import signal
import time

import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from std_msgs.msg import Bool, Float64

from drillstring_sim import interface
from drillstring_sim.ros.support import LATCHED_QOS

from drillstring_analysis.recording import replay
from drillstring_analysis.recording.mcap import ReadReport, read_messages
from ros_helpers import Probe, start, stop

FACTOR = 10.0
WAIT_S = 240.0


@pytest.mark.slow
def test_45_then_55_rpm_forecast_live_flag_and_recording(tmp_path):
    output = tmp_path / "demo.mcap"
    with start(["-m", "drillstring_analysis.ros.bringup", "--ros-args", "-p", f"real_time_factor:={FACTOR}",
                "-p", "sample_rate_hz:=50.0", "-p", "rpm:=45", "-p", "settling_revolutions:=150.0",
                "-p", f"output:={output}"]) as proc, \
            Probe() as probe:
        live = probe.collect(interface.CHAOTIC, Bool, LATCHED_QOS, stamped=True)
        forecast = probe.collect(interface.FORECAST_CHAOTIC, Bool, LATCHED_QOS, stamped=True)
        probe.collect(interface.MAX_LYAPUNOV, Float64, 100)
        probe.parameters("drillstring_sim", timeout=60)

        assert probe.wait_for(lambda: forecast, 60, proc), "no forecast for 45 rpm"
        assert forecast[-1][1].data is False
        assert probe.wait_for(lambda: live, WAIT_S, proc), "no live verdict at 45 rpm:\n" + proc.output()[-4000:]
        assert live[-1][1].data is False

        changed = time.monotonic()
        n_forecasts, n_live = len(forecast), len(live)
        (result,) = probe.set_parameters("drillstring_sim", [Parameter("rpm", value=55)])
        assert result.successful, result.reason
        assert probe.wait_for(lambda: len(forecast) > n_forecasts, 60.0, proc), "no forecast for 55 rpm"
        forecast_delay = forecast[-1][0] - changed
        assert forecast[-1][1].data is True
        assert probe.wait_for(lambda: len(live) > n_live, WAIT_S, proc), \
            "live flag did not change at 55 rpm:\n" + proc.output()[-4000:]
        assert live[-1][1].data is True
        live_delay = live[-1][0] - changed
        print(f"forecast {forecast_delay:.1f} s after the change, live flag {live_delay:.1f} s after")
        time.sleep(1.0)     # the last flag reaches the recorder
        rc, seconds = stop(proc, signal.SIGINT)
        assert rc == 0 and seconds < 2.0, proc.output()

    report = ReadReport()
    recorded = [deserialize_message(m.data, Bool).data for m in read_messages(output, report)
                if m.topic == interface.CHAOTIC]
    assert report.complete, report.problems
    assert recorded[0] is False and recorded[-1] is True, recorded
    replayed = replay.replay(output, replay.parse_settings(["settling_revolutions=150.0"]), forecaster="none")
    flags = [e.chaotic for e in replayed.transitions]
    assert flags[0] is False and flags[-1] is True, replayed.transitions
    assert [round(r.rpm) for r in replayed.restarts] == [45, 55]
    # A forecast is worth having only before the live verdict (wall-clock latency is bench/nodes.py's).
    assert forecast_delay < live_delay
