"""replay: the analysis node's AnalysisCore over a recording reproduces the live run; tolerant input."""
import json
import signal
import subprocess
import sys
import time

import pytest

from drillstring_analysis import live, replay
from drillstring_analysis.mcap_io import BagWriter, ReadReport, qos_dict, read_messages

rclpy_serialization = pytest.importorskip('rclpy.serialization')
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool, Float64, String  # noqa: E402

from ros_helpers import REPO_ROOT, Probe, start, stop  # noqa: E402

# A short live run: settling and judging scaled down so both verdicts come within seconds.
ANALYSIS = {'settling_revolutions': 10.0, 'judge_after_intervals': 20, 'flag_hold_intervals': 10,
            'forecast': False}
RTF = 1.0


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """sim_node + analysis_node + mcap_recorder over DDS: 45 rpm, then 55 rpm; returns the file."""
    out = tmp_path_factory.mktemp('live') / 'live.mcap'
    analysis_args = [f'{k}:={str(v).lower() if isinstance(v, bool) else v}' for k, v in ANALYSIS.items()]
    with Probe('operator') as probe:
        with start(['-m', 'drillstring_analysis.mcap_recorder', '--ros-args', '-p', f'output:={out}',
                    '-p', 'discovery_period_s:=0.1']) as rec, \
                start(['-m', 'drillstring_analysis.analysis_node', '--ros-args', '-p', 'forecast_worker:=none',
                       *sum((['-p', a] for a in analysis_args), [])]) as ana:
            probe.parameters('drillstring_analysis', timeout=30)
            with start(['-m', 'drillstring_sim.sim_node', '--ros-args', '-p', f'real_time_factor:={RTF}',
                        '-p', 'rpm:=45.0']) as sim:
                lams = probe.collect('/drillstring/max_lyapunov', Float64, 1000)
                assert probe.wait_for(lambda: len(lams) > 150, 120, sim), ana.output()
                result = probe.set_parameters('drillstring_sim', [Parameter('rpm', value=55.0)])[0]
                assert result.successful
                n_before = len(lams)
                assert probe.wait_for(lambda: len(lams) > n_before + 150, 120, sim), ana.output()
                time.sleep(1.0)   # the last λ reach the recorder
                assert stop(sim, signal.SIGINT)[0] == 0
            assert stop(ana, signal.SIGINT)[0] == 0
            time.sleep(0.5)
            rc, seconds = stop(rec, signal.SIGINT)
            assert rc == 0 and seconds < 2.0, rec.output()
    return out


def _decoded(path, topic, cls):
    return [rclpy_serialization.deserialize_message(m.data, cls) for m in read_messages(path) if m.topic == topic]


def test_replay_reproduces_the_live_lambda_and_flags(live_run):
    """Same samples, same λ (1e-9) and flag transitions as the live node published.

    The live node's first segment starts at the first sample *it* received; the recorder may
    have subscribed a moment later (discovery), so that segment is compared only when both
    start together. After the rpm change both restart at the same sample: that segment, and
    everything after it, must agree.
    """
    settings = replay.parse_settings([json.dumps(ANALYSIS)])
    result = replay.replay(live_run, settings, forecaster='none')
    live_lams = [m.data for m in _decoded(live_run, '/drillstring/max_lyapunov', Float64)]
    live_flags = [m.data for m in _decoded(live_run, '/drillstring/chaotic', Bool)]
    assert [r.reason for r in result.restarts] == ['start', 'rpm']
    assert [round(r.rpm, 6) for r in result.restarts] == [45.0, 55.0]
    rpm_change = result.restarts[1]
    tail = [h for h in result.history if h.t >= rpm_change.t]
    assert len(tail) > 100
    # where the live node's 55 rpm segment begins in its λ stream (the first value agrees)
    start = next(i for i, lam in enumerate(live_lams) if abs(lam - tail[0].max_lyapunov) <= 1e-9)
    live_tail = live_lams[start:]
    assert len(live_tail) >= len(tail) - 2   # at most the last samples in flight at the stop
    n = min(len(tail), len(live_tail))
    assert max(abs(h.max_lyapunov - lam) for h, lam in zip(tail[:n], live_tail[:n])) <= 1e-9
    tail_transitions = [e for e in result.transitions if e.t >= rpm_change.t]
    assert [e.chaotic for e in tail_transitions] == live_flags[len(live_flags) - len(tail_transitions):]
    if abs(result.history[0].max_lyapunov - live_lams[0]) <= 1e-9:   # same first sample
        assert abs(len(result.history) - len(live_lams)) <= 2
        assert max(abs(h.max_lyapunov - lam) for h, lam in zip(result.history, live_lams)) <= 1e-9
    for e in result.transitions:   # at simulated times after the settling of their segment
        seg = max((r for r in result.restarts if r.t <= e.t), key=lambda r: r.t)
        assert e.t >= seg.settle_until and e.rpm == seg.rpm
    summary = result.summary()
    assert [s['rpm'] for s in summary['segments']] == pytest.approx([45.0, 55.0])
    assert summary['messages']['/drillstring/modal_state'] > 1000


def test_replay_matches_the_core_driven_directly(live_run):
    """The same samples fed by hand to AnalysisCore give the same events (no copy in replay)."""
    settings = replay.parse_settings([json.dumps(ANALYSIS)])
    core = live.AnalysisCore(settings, forecaster='none')
    direct = []
    records = [m for m in read_messages(live_run) if m.topic in replay.ANALYSED]
    model = next(m for m in records if m.topic == replay.MODEL)
    direct += core.set_model(rclpy_serialization.deserialize_message(model.data, String).data)
    for m in records:
        if m.topic == replay.MODAL:
            msg = rclpy_serialization.deserialize_message(m.data, JointState)
            direct += core.feed_modal_state(replay.header_seconds(msg), msg.name, msg.position, msg.velocity)
    lams = [e.max_lyapunov for e in direct if isinstance(e, live.LyapunovInterval)]
    result = replay.replay(live_run, settings, forecaster='none')
    assert lams == [h.max_lyapunov for h in result.history]


def test_cli_json_plot_csv_from_to_and_settings(live_run, tmp_path):
    out_json, png, tables = tmp_path / 'r.json', tmp_path / 'r.png', tmp_path / 'csv'
    settings = [f'{k}={str(v).lower() if isinstance(v, bool) else v}' for k, v in ANALYSIS.items()]
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.replay', str(live_run), '--json', str(out_json),
                           '--plot', str(png), '--csv', str(tables), '--settings', *settings],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert 'live flag ->' in proc.stdout and 'restart (rpm)' in proc.stdout
    data = json.loads(out_json.read_text())
    assert set(data) >= {'history', 'transitions', 'segments', 'messages'}
    assert set(data['history'][0]) == {'t', 'rpm', 'max_lyapunov', 'chaotic', 'regime'}
    assert png.stat().st_size > 20_000
    modal = (tables / 'drillstring__modal_state.csv').read_text().splitlines()
    assert modal[0].split(',')[:4] == ['log_time_ns', 't', 'mode_1.position', 'mode_2.position']
    assert len(modal) - 1 == data['messages']['/drillstring/modal_state']
    assert (tables / 'replay_history.csv').exists()
    # --from/--to: only that simulated window; --settings changes the verdict's inputs
    t_mid = data['segments'][1]['t_start']
    part = replay.replay(live_run, replay.parse_settings(settings), t_from=t_mid, forecaster='none')
    assert part.restarts[0].t >= t_mid and [r.rpm for r in part.restarts] == pytest.approx([55.0])
    longer = replay.replay(live_run, replay.parse_settings(settings + ['settling_revolutions=20']),
                           forecaster='none')
    assert longer.restarts[0].settle_until - longer.restarts[0].t == pytest.approx(
        2 * (data['segments'][0]['settle_until'] - data['segments'][0]['t_start']))
    assert len(longer.history) < len(data['history'])


def test_bad_settings_are_refused_naming_the_field():
    with pytest.raises(ValueError, match='settling_revolutions'):
        replay.parse_settings(['settling_revolutions=-3'])
    with pytest.raises(ValueError, match="unknown setting 'nope'"):
        replay.parse_settings(['nope=1'])
    assert replay.parse_settings(['{"lyapunov_threshold": 1}']).lyapunov_threshold == 1.0


def test_truncated_and_corrupt_files_are_analysed_as_far_as_readable(live_run, tmp_path):
    data = live_run.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    full = replay.replay(live_run, replay.parse_settings([json.dumps(ANALYSIS)]), forecaster='none')
    part = replay.replay(cut, replay.parse_settings([json.dumps(ANALYSIS)]), forecaster='none')
    assert not part.report.complete and any('footer' in p or 'truncated' in p for p in part.problems)
    assert 0 < len(part.history) < len(full.history)
    assert [h.max_lyapunov for h in part.history] == [h.max_lyapunov for h in full.history[:len(part.history)]]
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.replay', str(cut), '--no-forecast'],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and 'warning:' in proc.stdout and 'file incomplete' in proc.stdout
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'\x89MCAP0\r\n' + b'\x00' * 5)
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.replay', str(garbage)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and 'nothing could be read' in proc.stderr
    missing = subprocess.run([sys.executable, '-m', 'drillstring_analysis.replay', str(tmp_path / 'nope.mcap')],
                             cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and 'no such file' in missing.stderr


def test_file_without_drillstring_topics_and_rosbag2_style_writer(tmp_path):
    """A file from the independent mcap_ros2 writer (rosbag2's layout), with no topic of ours."""
    from mcap_ros2.writer import Writer
    path = tmp_path / 'rig.mcap'
    with open(path, 'wb') as f:
        writer = Writer(f)
        schema = writer.register_msgdef('std_msgs/msg/Float64', 'float64 data\n')
        for i in range(20):
            writer.write_message('/rig/hookload', schema, {'data': 1.0e6 + i}, log_time=i * 10**8)
        writer.finish()
    result = replay.replay(path)
    assert result.messages == {'/rig/hookload': 20} and result.history == []
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.replay', str(path), '--csv', str(tmp_path / 't')],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and 'nothing to analyse' in proc.stdout
    rows = (tmp_path / 't' / 'rig__hookload.csv').read_text().splitlines()
    assert rows[0] == 'log_time_ns,data' and rows[-1] == f'{19 * 10**8},{1.0e6 + 19}'


def test_publish_replays_onto_dds_with_the_recorded_qos(tmp_path):
    path = tmp_path / 'p.mcap'
    latched = qos_dict('unknown', 0, 'reliable', 'transient_local')
    with BagWriter(path) as w:
        w.add_topic('/drillstring/model', 'std_msgs/msg/String', [latched])
        w.add_topic('/rig/hookload', 'std_msgs/msg/Float64', [qos_dict('unknown', 0, 'reliable', 'volatile')])
        w.write('/drillstring/model', rclpy_serialization.serialize_message(String(data='{}')), 10**9)
        for i in range(40):
            w.write('/rig/hookload', rclpy_serialization.serialize_message(Float64(data=float(i))),
                    2 * 10**9 + i * 25_000_000)
    from rosgraph_msgs.msg import Clock
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    with Probe('listener') as probe:
        hook = probe.collect('/rig/hookload', Float64, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        clocks = probe.collect('/clock', Clock, 100)
        with start(['-m', 'drillstring_analysis.replay', str(path), '--publish', '--rate', '1.0', '--delay', '3']) as proc:
            t0 = time.monotonic()
            proc.popen.wait(30)
            elapsed = time.monotonic() - t0
            assert proc.popen.returncode == 0, proc.output()
        assert probe.wait_for(lambda: len(hook) == 40, 5), f'{len(hook)} of 40 received'
        assert [m.data for m in hook] == [float(i) for i in range(40)]
        assert elapsed >= 4.0   # 1 s of recording at rate 1 after the 3 s discovery delay
        # no /clock in the file: one from the log time (last message at 2.975 s)
        assert clocks and clocks[-1].clock.sec == 2
