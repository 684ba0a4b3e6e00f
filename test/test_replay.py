"""replay: the analysis node's AnalysisCore over a recording reproduces the live run; tolerant input."""
import json
import signal
import subprocess
import sys
import time

import pytest

from drillstring_sim import interface

from drillstring_analysis import live
from drillstring_analysis.recording import replay
from drillstring_analysis.recording.mcap import BagWriter, qos_dict, read_messages

rclpy_serialization = pytest.importorskip('rclpy.serialization')
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool, Float64, String  # noqa: E402

from ros_helpers import REPO_ROOT, Probe, start, stop  # noqa: E402

#: Live runs over DDS, executables in subprocesses, a Lorenz recording: seconds to a minute each, the full tier.
pytestmark = pytest.mark.slow

# A short live run: settling and judging scaled down so both verdicts come within seconds.
ANALYSIS = {'settling_revolutions': 10.0, 'judge_after_intervals': 20, 'flag_hold_intervals': 10,
            'forecast': False}
RTF = 1.0
#: The wait for the first lambda [s]: with an empty numba cache every node compiles its kernels
#: first, about a minute each, longer beside another test worker (the rest is timed from there).
COLD_START_S = 300


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """sim_node + analysis_node + mcap_recorder over DDS: 45 rpm, then 55 rpm; returns the file."""
    out = tmp_path_factory.mktemp('live') / 'live.mcap'
    analysis_args = [f'{k}:={str(v).lower() if isinstance(v, bool) else v}' for k, v in ANALYSIS.items()]
    with Probe('operator') as probe:
        with start(['-m', 'drillstring_analysis.ros.recorder_node', '--ros-args', '-p', f'output:={out}',
                    '-p', 'discovery_period_s:=0.1']) as rec, \
                start(['-m', 'drillstring_analysis.ros.analysis_node', '--ros-args', '-p', 'forecast_worker:=none',
                       *sum((['-p', a] for a in analysis_args), [])]) as ana:
            probe.parameters('drillstring_analysis', timeout=30)
            with start(['-m', 'drillstring_sim.ros.sim_node', '--ros-args', '-p', f'real_time_factor:={RTF}',
                        '-p', 'rpm:=45.0']) as sim:
                lams = probe.collect(interface.MAX_LYAPUNOV, Float64, 1000)
                assert probe.wait_for(lambda: len(lams) > 0, COLD_START_S, sim), ana.output()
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


@pytest.fixture(scope='module')
def model_replay(live_run):
    """The model path's replay of the live run at the run's settings (read only: shared by the tests)."""
    return replay.replay(live_run, replay.parse_settings([json.dumps(ANALYSIS)]), forecaster='none')


def _decoded(path, topic, cls):
    return [rclpy_serialization.deserialize_message(m.data, cls) for m in read_messages(path) if m.topic == topic]


def test_replay_reproduces_the_live_lambda_and_flags(live_run, model_replay):
    """Same samples, same λ (1e-9) and flag transitions as the live node published.

    The live node's first segment starts at the first sample *it* received; the recorder may
    have subscribed a moment later (discovery), so that segment is compared only when both
    start together. After the rpm change both restart at the same sample: that segment, and
    everything after it, must agree.
    """
    result = model_replay
    live_lams = [m.data for m in _decoded(live_run, interface.MAX_LYAPUNOV, Float64)]
    live_flags = [m.data for m in _decoded(live_run, interface.CHAOTIC, Bool)]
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
    head = result.history[:len(result.history) - len(tail)]
    if abs(head[0].max_lyapunov - live_lams[0]) <= 1e-9:   # the recording has the node's first sample
        assert abs(len(result.history) - len(live_lams)) <= 2
        assert max(abs(h.max_lyapunov - lam) for h, lam in zip(result.history, live_lams)) <= 1e-9
    else:
        # Recorder and node started on different samples (discovery order; measured 0 and 9
        # intervals apart): two estimates from different starts, not comparable.  Both exist,
        # and everything from the rpm change on is compared above.
        assert head and start > 0
    for e in result.transitions:   # at simulated times after the settling of their segment
        seg = max((r for r in result.restarts if r.t <= e.t), key=lambda r: r.t)
        assert e.t >= seg.settle_until and e.rpm == seg.rpm
    summary = result.summary()
    assert [s['rpm'] for s in summary['segments']] == pytest.approx([45.0, 55.0])
    assert summary['messages'][interface.MODAL_STATE] > 1000


def test_replay_matches_the_core_driven_directly(live_run, model_replay):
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
    assert lams == [h.max_lyapunov for h in model_replay.history]


def test_cli_json_plot_csv_from_to_and_settings(live_run, tmp_path):
    out_json, png, tables = tmp_path / 'r.json', tmp_path / 'r.png', tmp_path / 'csv'
    settings = [f'{k}={str(v).lower() if isinstance(v, bool) else v}' for k, v in ANALYSIS.items()]
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', str(live_run), '--json', str(out_json),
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
    assert len(modal) - 1 == data['messages'][interface.MODAL_STATE]
    assert (tables / 'replay_history.csv').exists()
    lateral = (tables / 'replay_lateral_history.csv').read_text().splitlines()
    assert lateral[0].startswith('t,lateral_regime,') and len(lateral) - 1 == len(data['lateral_history']) > 10
    # --from/--to: only that simulated window; --settings changes the verdict's inputs
    t_mid = data['segments'][1]['t_start']
    part = replay.replay(live_run, replay.parse_settings(settings), t_from=t_mid, forecaster='none')
    assert part.restarts[0].t >= t_mid and [r.rpm for r in part.restarts] == pytest.approx([55.0])
    longer = replay.replay(live_run, replay.parse_settings(settings + ['settling_revolutions=20']),
                           forecaster='none')
    assert longer.restarts[0].settle_until - longer.restarts[0].t == pytest.approx(
        2 * (data['segments'][0]['settle_until'] - data['segments'][0]['t_start']))
    assert len(longer.history) < len(data['history'])


def test_replay_reports_the_lateral_words_the_node_put_on_diagnostics(model_replay):
    """The live run's lateral words (key lateral_regime of its /diagnostics) come out of the
    replay's whirl monitor in the same order; at 55 rpm, once the chaos flag is set, the word is
    chaotic lateral."""
    a = model_replay.whirl.agreement()
    assert a['recorded_statuses'] > 10 and a['recorded_words'] and a['same_order'], a
    assert model_replay.transitions[-1].chaotic and a['replayed_words'][-1] == 'chaotic lateral'
    assert model_replay.summary()['lateral_agreement'] == a


def test_bad_settings_are_refused_naming_the_field():
    with pytest.raises(ValueError, match='whirl_hold_s'):
        replay.parse_whirl(['whirl_hold_s=-1'])
    assert replay.parse_whirl(['whirl_window_s=4', 'window_s=60']).window_s == 4.0
    with pytest.raises(ValueError, match='settling_revolutions'):
        replay.parse_settings(['settling_revolutions=-3'])
    with pytest.raises(ValueError, match="unknown setting 'nope'"):
        replay.parse_settings(['nope=1'])
    assert replay.parse_settings(['{"lyapunov_threshold": 1}']).lyapunov_threshold == 1.0


def test_truncated_and_corrupt_files_are_analysed_as_far_as_readable(live_run, model_replay, tmp_path):
    data = live_run.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    full = model_replay
    part = replay.replay(cut, replay.parse_settings([json.dumps(ANALYSIS)]), forecaster='none')
    assert not part.report.complete and any('footer' in p or 'truncated' in p for p in part.problems)
    assert 0 < len(part.history) < len(full.history)
    assert [h.max_lyapunov for h in part.history] == [h.max_lyapunov for h in full.history[:len(part.history)]]
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', str(cut), '--no-forecast'],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and 'warning:' in proc.stdout and 'file incomplete' in proc.stdout
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'\x89MCAP0\r\n' + b'\x00' * 5)
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', str(garbage)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and 'nothing could be read' in proc.stderr
    missing = subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', str(tmp_path / 'nope.mcap')],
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
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', str(path), '--csv', str(tmp_path / 't')],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and 'nothing to analyse' in proc.stdout
    rows = (tmp_path / 't' / 'rig__hookload.csv').read_text().splitlines()
    assert rows[0] == 'log_time_ns,data' and rows[-1] == f'{19 * 10**8},{1.0e6 + 19}'


def test_publish_replays_onto_dds_with_the_recorded_qos(tmp_path):
    path = tmp_path / 'p.mcap'
    latched = qos_dict('unknown', 0, 'reliable', 'transient_local')
    with BagWriter(path) as w:
        w.add_topic(interface.MODEL, 'std_msgs/msg/String', [latched])
        w.add_topic('/rig/hookload', 'std_msgs/msg/Float64', [qos_dict('unknown', 0, 'reliable', 'volatile')])
        w.write(interface.MODEL, rclpy_serialization.serialize_message(String(data='{}')), 10**9)
        for i in range(40):
            w.write('/rig/hookload', rclpy_serialization.serialize_message(Float64(data=float(i))),
                    2 * 10**9 + i * 25_000_000)
    from rosgraph_msgs.msg import Clock
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    with Probe('listener') as probe:
        hook = probe.collect('/rig/hookload', Float64, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        clocks = probe.collect(interface.CLOCK, Clock, 100)
        with start(['-m', 'drillstring_analysis.recording.replay', str(path), '--publish', '--rate', '1.0', '--delay', '6']) as proc:
            t0 = time.monotonic()
            proc.popen.wait(60)
            elapsed = time.monotonic() - t0
            assert proc.popen.returncode == 0, proc.output()
        assert probe.wait_for(lambda: len(hook) == 40, 5), f'{len(hook)} of 40 received'
        assert [m.data for m in hook] == [float(i) for i in range(40)]
        assert elapsed >= 7.0   # 1 s of recording at rate 1 after the 6 s discovery delay (a loaded machine's)
        # no /clock in the file: one from the log time (last message at 2.975 s)
        assert clocks and clocks[-1].clock.sec == 2


# --- the measured-signal path (source measured / both) ----------------------------------------

#: Lorenz x (chaotic, lambda 0.906 1/s) for 90 s, then a two-tone periodic signal for 95 s, at
#: 100 Hz with 1 % sensor noise; an 85 s window judged every 45 s of sample time. (The 0-1 test
#: wants about 17 median periods of Lorenz x: 60 s is not always enough.)  The Lorenz part is the
#: shipped record (test/data/lorenz_xy.npz): an orbit integrated here would differ per machine.
RIG_DT, RIG_CHAOTIC, RIG_PERIODIC, RIG_T0 = 0.01, 9000, 9500, 1.7e9
RIG_SETTINGS = ['window_s=85', 'min_window_s=80', 'update_period_s=45']


def _lorenz_then_periodic():
    import numpy as np
    from test_data_chaos import lorenz_record
    chaotic = lorenz_record(RIG_CHAOTIC)
    tp = np.arange(RIG_PERIODIC) * RIG_DT
    periodic = 8.0 * (np.sin(2 * np.pi * 1.3 * tp) + 0.3 * np.sin(2 * np.pi * 3.1 * tp))
    x = np.concatenate([chaotic, periodic])
    return x + 0.01 * np.std(x) * np.random.default_rng(7).standard_normal(len(x))


@pytest.fixture(scope='module')
def rig_recording(tmp_path_factory):
    """A rig's std_msgs/Float64 accelerometer channel (no header: times are the log times), no
    model or modal state, written by the independent mcap_ros2 writer, beside a hookload topic."""
    from mcap_ros2.writer import Writer
    path = tmp_path_factory.mktemp('rig') / 'rig.mcap'
    with open(path, 'wb') as f:
        writer = Writer(f)
        schema = writer.register_msgdef('std_msgs/msg/Float64', 'float64 data\n')
        for i, x in enumerate(_lorenz_then_periodic()):
            t_ns = int(round((RIG_T0 + i * RIG_DT) * 1e9))
            writer.write_message('/rig/accel', schema, {'data': float(x)}, log_time=t_ns, publish_time=t_ns)
            if i % 100 == 0:
                writer.write_message('/rig/hookload', schema, {'data': 1.0e6}, log_time=t_ns, publish_time=t_ns)
        writer.finish()
    return path


def test_measured_replay_of_a_rig_recording_without_model(rig_recording, tmp_path):
    """The node's MeasuredChaosCore over the recording: chaotic on the Lorenz half, regular on the
    periodic half, at the node's update instants (every 45 s of sample time from the first sample)."""
    out, png = tmp_path / 'm.json', tmp_path / 'm.png'
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', str(rig_recording), '--source',
                           'measured', '--topic', '/rig/accel', '--field', 'data', '--json', str(out), '--plot', str(png),
                           '--settings', *RIG_SETTINGS], cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    history = data['measured_history']
    rel = [round(e['t'] - RIG_T0) for e in history]
    assert rel == [90, 135, 180]   # t: the newest sample in the window at each update (none at 45 s)
    assert history[0]['verdict'] == 'chaotic' and history[2]['verdict'] == 'regular'
    assert 0.7 < history[0]['max_lyapunov'] < 1.2 and history[0]['zero_one_K'] > 0.9   # Lorenz: 0.906 1/s
    assert all(lo <= e['max_lyapunov'] <= hi for e in history for lo, hi in [e['max_lyapunov_range']])
    assert abs(history[-1]['max_lyapunov']) < 0.1 and history[-1]['zero_one_K'] < 0.1
    assert data['source'] == 'measured' and data['history'] == [] and data['measured']['messages'] == RIG_CHAOTIC + RIG_PERIODIC
    assert data['measured']['window_s'] == 85.0
    assert data['messages']['/rig/hookload'] == (RIG_CHAOTIC + RIG_PERIODIC) // 100
    assert 'measured: chaotic' in proc.stdout and 'measured: regular' in proc.stdout
    assert 'nothing to analyse' not in proc.stdout   # no modal state is expected in measured mode
    assert png.stat().st_size > 20_000


def test_measured_replay_is_the_node_core_fed_directly(rig_recording):
    """No copy: MeasuredChaosCore fed by hand, updated at the same instants, gives the same verdicts."""
    from drillstring_analysis.live.measured import MeasuredChaosCore, MeasuredSettings
    spec = replay.parse_measured(RIG_SETTINGS, '/rig/accel', 'data')
    result = replay.replay(rig_recording, source='measured', measured=spec, t_to=RIG_T0 + 95)
    core = MeasuredChaosCore(MeasuredSettings(85.0, 80.0, ('data',)))
    direct = []
    for m in read_messages(rig_recording):
        t = m.log_time_ns * 1e-9
        if m.topic == '/rig/accel' and t <= RIG_T0 + 95:
            if t > RIG_T0 + 45 * (len(direct) + 1):   # the node's timer, every 45 s from the first sample
                direct.append(core.update())
            core.feed_message(rclpy_serialization.deserialize_message(m.data, Float64), t)
    assert direct[0] is None   # 45 s of signal: shorter than min_window_s
    direct = [v for v in direct if v is not None]
    assert [(v.t, v.verdict, v.max_lyapunov, v.zero_one_K) for v in result.measured.verdicts] == \
        [(v.t, v.verdict, v.max_lyapunov, v.zero_one_K) for v in direct]
    assert len(direct) == 1


def test_measured_replay_without_the_topic_or_field(rig_recording, tmp_path):
    run = lambda *a: subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', *a],  # noqa: E731
                                    cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    proc = run(str(rig_recording), '--source', 'measured', '--topic', '/rig/none', '--field', 'data',
               '--to', str(RIG_T0 + 1))
    assert proc.returncode == 0, proc.stderr   # the file was read: a clear message, not a failure
    assert 'no messages on /rig/none (topics: /rig/accel, /rig/hookload)' in proc.stdout
    proc = run(str(rig_recording), '--source', 'measured', '--topic', '/rig/accel', '--field', 'linear_acceleration.x',
               '--to', str(RIG_T0 + 1))
    assert proc.returncode == 0 and "--field linear_acceleration.x: not a numeric field" in proc.stdout
    assert '(fields: data)' in proc.stdout
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'\x89MCAP0\r\n' + b'\x00' * 5)
    proc = run(str(garbage), '--source', 'measured', '--topic', '/rig/accel', '--field', 'data')
    assert proc.returncode == 1 and 'nothing could be read' in proc.stderr
    proc = run(str(rig_recording), '--source', 'measured', '--settings', 'window_s=20', 'min_window_s=30')
    assert proc.returncode == 2 and 'min_window_s' in proc.stderr
    with pytest.raises(ValueError, match='update_period_s'):
        replay.parse_measured(['update_period_s=0'])


def test_both_sources_over_a_live_run_agree_per_segment(live_run, model_replay):
    """--source both: the model path exactly as --source model, plus the measured path on the
    recorded midspan displacement (the node's default topic and fields) and their agreement."""
    settings = replay.parse_settings([json.dumps(ANALYSIS)])
    spec = replay.parse_measured(['window_s=30', 'min_window_s=25', 'update_period_s=5'])
    assert (spec.topic, spec.fields) == (interface.LATERAL_STATE, ('midspan_x', 'midspan_y'))
    model = model_replay
    both = replay.replay(live_run, settings, forecaster='none', source='both', measured=spec)
    assert [h.max_lyapunov for h in both.history] == [h.max_lyapunov for h in model.history]
    verdicts = both.measured.verdicts
    assert len(verdicts) >= 2 and both.measured.messages == model.messages[interface.LATERAL_STATE]
    # one update_period_s of sample time apart (t: the newest sample in the window, 200 Hz)
    assert all(b.t - a.t >= 5.0 - 0.006 for a, b in zip(verdicts, verdicts[1:]))
    history = both.measured_history()
    for e in history:   # the model's regime at that time: its latest interval since the last restart
        start = max(r.t for r in both.restarts if r.t <= e['t'])
        latest = [h for h in both.history if start <= h.t <= e['t']]
        assert e['model_regime'] == (latest[-1].regime if latest else 'settling')
        decisive = e['verdict'] in ('chaotic', 'regular') and e['model_regime'] in ('chaotic', 'periodic',
                                                                                     'quasi-periodic')
        assert (e['agreement'] != 'unknown') == decisive
    summary = both.summary()
    rows = summary['agreement']
    assert [r['rpm'] for r in rows] == pytest.approx([45.0, 55.0])
    assert sum(r['verdicts'] for r in rows) == len(history)
    assert all(r['agree'] + r['disagree'] + r['unknown'] == r['verdicts'] for r in rows)
    assert rows[0]['model_regime'] == 'periodic' and rows[0]['disagree'] == 0   # 45 rpm: periodic either way
    assert summary['source'] == 'both' and summary['measured_history'] == history
    assert model.summary()['source'] == 'model' and 'measured_history' not in model.summary()
