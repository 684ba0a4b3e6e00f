"""Cost of ``mcap_recorder`` at a high message rate (a benchmark, not a test).

    python bench/recorder.py                       # 5,000 messages/s for 60 s, zstd
    python bench/recorder.py --duration 10 --rate 2000 --compression lz4

A publisher process sends modal-state-sized ``sensor_msgs/JointState`` messages (the sim
node's 12 joints) on ``--topics`` topics, ``--rate`` messages/s in total, reliable. Two runs
against the same publisher:

* baseline: a subscriber process that takes the same raw messages (KEEP_ALL, as the
  recorder) and discards them: the cost of rclpy/DDS alone;
* recorder: ``mcap_recorder`` recording everything to a temporary file.

Printed: messages lost per topic (publisher's count minus received/recorded), CPU share of
each subscriber process (user+system time / wall time, 100 % = one core), the recorder's
CPU as a ratio to the baseline's, and bytes per message in the file. Run under shared load:
the ratio is the figure to compare between machines.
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
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
TOPIC = '/bench/modal_state_{}'
JOINTS = [f'mode_{i}' for i in range(1, 10)] + ['spindle', 'contact_top', 'contact_bottom']


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


# --- the child processes ----------------------------------------------------------------------

def run_publisher(rate: float, duration: float, topics: int) -> None:
    """Wait for a subscriber on every topic, publish for ``duration``, print the counts (JSON)."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(JointState, TOPIC.format(i), qos) for i in range(topics)]
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    msg = JointState(name=JOINTS, position=[0.001] * 12, velocity=[0.002] * 12)
    counts = [0] * topics
    start = time.monotonic()
    print(json.dumps({'event': 'start'}), flush=True)
    n = 0
    while (now := time.monotonic()) - start < duration:
        due = int((now - start) * rate)
        while n < due:
            t = n / rate * 4.0      # simulated time at a real-time factor of 4
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
            msg.position[0] = float(n)
            pubs[n % topics].publish(msg)
            counts[n % topics] += 1
            n += 1
        time.sleep(0.002)
    elapsed = time.monotonic() - start
    time.sleep(1.0)   # reliable deliveries in flight
    print(json.dumps({'event': 'done', 'counts': {TOPIC.format(i): c for i, c in enumerate(counts)},
                      'elapsed_s': elapsed}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def run_sink(topics: int) -> None:
    """Raw KEEP_ALL subscriptions that count and discard; prints the counts at SIGINT."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('bench_sink')
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    counts = {}
    for i in range(topics):
        name = TOPIC.format(i)
        counts[name] = 0
        node.create_subscription(JointState, name, lambda data, info, n=name: counts.__setitem__(n, counts[n] + 1),
                                 qos, raw=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(json.dumps(counts), flush=True)
    rclpy.try_shutdown()


# --- the measurement --------------------------------------------------------------------------

def measure(subscriber_argv, args) -> dict:
    """Start the subscriber, then the publisher; CPU of the subscriber over the publishing."""
    sub = subprocess.Popen(subscriber_argv, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    time.sleep(1.0)
    pub = subprocess.Popen([sys.executable, __file__, '--child', 'publisher', '--rate', str(args.rate),
                            '--duration', str(args.duration), '--topics', str(args.topics)],
                           cwd=REPO, stdout=subprocess.PIPE, text=True)
    json.loads(pub.stdout.readline())          # publishing starts
    wall0, cpu0 = time.monotonic(), cpu_seconds(sub.pid)
    done = json.loads(pub.stdout.readline())   # publishing ended (+1 s for deliveries)
    wall, cpu = time.monotonic() - wall0, cpu_seconds(sub.pid) - cpu0
    pub.wait(30)
    time.sleep(1.0)
    sub.send_signal(signal.SIGINT)
    out, _ = sub.communicate(timeout=30)
    return {'published': done['counts'], 'elapsed_s': done['elapsed_s'], 'cpu_share': cpu / wall,
            'exit': sub.returncode, 'stdout': out}


def recorded_counts(path) -> dict:
    from drillstring_analysis.recording.mcap import read_messages
    counts = {}
    for m in read_messages(path):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts


def report(name, run, received) -> None:
    published = run['published']
    total = sum(published.values())
    print(f'{name}: {total} messages in {run["elapsed_s"]:.1f} s ({total / run["elapsed_s"]:.0f}/s), '
          f'CPU {100 * run["cpu_share"]:.1f} % of a core')
    for topic, n in published.items():
        print(f'  {topic}: published {n}, received {received.get(topic, 0)}, lost {n - received.get(topic, 0)}')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rate', type=float, default=5000.0, help='messages per second, all topics [1/s]')
    parser.add_argument('--duration', type=float, default=60.0, help='publishing time [s]')
    parser.add_argument('--topics', type=int, default=2, help='topics the rate is spread over')
    parser.add_argument('--compression', default='zstd', choices=('zstd', 'lz4', 'none'))
    parser.add_argument('--child', choices=('publisher', 'sink'), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child == 'publisher':
        run_publisher(args.rate, args.duration, args.topics)
        return 0
    if args.child == 'sink':
        run_sink(args.topics)
        return 0

    print(f'{args.rate:.0f} messages/s on {args.topics} topics for {args.duration:.0f} s '
          f'(ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID")}, load average {os.getloadavg()[0]:.1f})')
    baseline = measure([sys.executable, __file__, '--child', 'sink', '--topics', str(args.topics)], args)
    report('baseline (raw subscriber, discards)', baseline, json.loads(baseline['stdout'].strip().splitlines()[-1]))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'bench.mcap'
        rec = measure([sys.executable, '-m', 'drillstring_analysis.ros.recorder_node', '--ros-args',
                       '-p', f'output:={path}', '-p', f'compression:={args.compression}',
                       '-p', 'discovery_period_s:=0.2'], args)
        counts = recorded_counts(path)
        report(f'mcap_recorder ({args.compression}), exit status {rec["exit"]}', rec, counts)
        bench_msgs = sum(counts.get(t, 0) for t in rec['published'])
        size = path.stat().st_size
        print(f'  file: {size / 1e6:.2f} MB, {size / max(1, sum(counts.values())):.1f} bytes/message '
              f'(payload {len(_payload())} bytes CDR); {bench_msgs} bench messages')
    print(f'recorder CPU / baseline CPU: {rec["cpu_share"] / max(baseline["cpu_share"], 1e-9):.2f}')
    return 0


def _payload() -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    return serialize_message(JointState(name=JOINTS, position=[0.001] * 12, velocity=[0.002] * 12))


if __name__ == '__main__':
    sys.exit(main())
