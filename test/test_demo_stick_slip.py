"""The stick-slip demo (``python -m drillstring_analysis.ros.demo --scenario stick-slip``) end to
end: bringup with the coupled field preset at 30 rpm and 150 kN, the stick-slip flag, the (rpm,
WOB) advice, the rpm raised through the parameter service, the flag cleared. The demo checks
its own verdicts (exit 0 only when they are right); this test also reads its recording with the
independent mcap-ros2-support decoder: the severities published live are in the file, above
the on-threshold while the bit sticks and below the off-threshold after the rpm change.

Slow: about 100 s of wall time on two idle cores (factor 5, the advice computed beside it).
"""
import json
import subprocess
import sys

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from drillstring_sim import interface

from drillstring_analysis.drillstring.stick_slip import StickSlipSettings

pytest.importorskip("rclpy")
from ros_helpers import REPO_ROOT  # noqa: E402


def _decoded(path, topics):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(c.topic, m.log_time, d) for _, c, m, d in reader.iter_decoded_messages() if c.topic in topics]


@pytest.mark.slow
@pytest.mark.chaotic
def test_the_stick_slip_demo_clears_stick_slip_as_advised(tmp_path):
    output = tmp_path / "stick_slip.mcap"
    run = subprocess.run([sys.executable, "-m", "drillstring_analysis.ros.demo", "--scenario", "stick-slip",
                          "--factor", "5", "--timeout", "400", "--output", str(output)],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=480)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-4000:]
    assert "Set parameter successful" in run.stdout and "flag changes at the same sample times" in run.stdout
    # the advised point clears stick-slip but whirls backward: the advice says so, the live word follows
    assert "raise rpm to 40 (backward whirl there)" in run.stdout, run.stdout[-4000:]
    assert "lateral     -> backward whirl" in run.stdout and "lateral: recorded stable -> backward whirl" in run.stdout
    messages = _decoded(output, {interface.STICK_SLIP_SEVERITY, interface.STICK_SLIP, interface.RPM_ADVICE,
                                 interface.TORSIONAL_STATE})
    flags = [d.data for topic, _, d in messages if topic == interface.STICK_SLIP]
    assert flags[0] is True and flags[-1] is False
    severities = [(t, d.data) for topic, t, d in messages if topic == interface.STICK_SLIP_SEVERITY]
    on, off = StickSlipSettings().on_threshold, StickSlipSettings().off_threshold
    assert max(v for _, v in severities) > on and severities[-1][1] < off
    advice = [json.loads(d.data) for topic, _, d in messages if topic == interface.RPM_ADVICE]
    assert advice and advice[0]["kind"] == "operating_point" and advice[0]["current_regime"] == "stick-slip"
    bit = [d.velocity[d.name.index(interface.BIT_NAME)] for topic, _, d in messages
           if topic == interface.TORSIONAL_STATE]
    assert len(bit) > 1000 and min(bit) < 0.1 < max(bit)
