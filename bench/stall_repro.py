"""Minimal reproduction of the live analysis's freeze (issue 17), outside the nodes.

A plain rclpy publisher sends JointState-sized raw CDR messages at ``--rate`` per second on a
topic with the given QoS; a subscriber takes them like the analysis node does (the batched
raw take of ``support.create_batched_subscription``, or one message per executor round
with ``--take plain``) and spends ``--cost-us`` of CPU on each, so it is slower than the
stream. Every second it prints what it received; a stall is ``--stall-s`` seconds with
nothing received while the publisher still publishes.

    python bench/stall_repro.py --processes 1 --seconds 60
    python bench/stall_repro.py --processes 2 --profile udp --take plain --qos reliable
    python bench/stall_repro.py --qos newest      # the analysis's QoS since (best effort, depth 10,000)

``--profile project`` keeps the caller's Fast DDS profile (tools/env.sh); ``udp`` writes a
UDP-only loopback profile (default socket buffers, no shared memory) to a temporary file.
"""
from __future__ import annotations

import argparse
import os
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "test"))

from live_monitor import write_udp_only_profile  # noqa: E402

TOPIC = "/repro/stream"


def use_profile(path: str) -> None:
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = path
    os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = path


def qos_of(name: str, depth: int | None = None):
    from drillstring_sim.ros import support
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    if name == "reliable":
        if depth:
            return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        return support.RELIABLE_STREAM_QOS
    if name == "newest":
        return QoSProfile(depth=depth or 10000, reliability=ReliabilityPolicy.BEST_EFFORT)
    raise ValueError(name)


def message(seq: int) -> bytes:
    """A 360-byte CDR blob (the modal state's size) whose first payload word is ``seq``."""
    return b"\x00\x01\x00\x00" + struct.pack("<Q", seq) + b"\x00" * 352


def make_publisher(rate: float, qos, pub_qos_name: str):
    import rclpy
    from sensor_msgs.msg import JointState
    node = rclpy.create_node("repro_publisher")
    pub = node.create_publisher(JointState, TOPIC, qos_of(pub_qos_name))
    state = {"seq": 0, "t0": time.monotonic()}
    tick = 0.01

    def on_tick():
        due = int((time.monotonic() - state["t0"]) * rate)
        while state["seq"] < due:
            pub.publish(message(state["seq"]))
            state["seq"] += 1
    node.create_timer(tick, on_tick)
    return node, state


def make_subscriber(qos, take: str, cost_s: float, probe_enabled: bool):
    import rclpy
    from drillstring_sim.ros import support
    from sensor_msgs.msg import JointState
    node = rclpy.create_node("repro_subscriber")
    stats = {"received": 0, "last_seq": -1, "gaps": 0, "lost": 0, "callbacks": 0}

    def on_message(data: bytes) -> None:
        seq = struct.unpack_from("<Q", data, 4)[0]
        if stats["last_seq"] >= 0 and seq != stats["last_seq"] + 1:
            stats["gaps"] += 1
            stats["lost"] += max(0, seq - stats["last_seq"] - 1)
        stats["last_seq"] = seq
        stats["received"] += 1
        end = time.perf_counter() + cost_s
        while time.perf_counter() < end:
            pass
    if take == "batched":
        sub = support.create_batched_subscription(node, JointState, TOPIC, on_message, qos, raw=True)
    else:
        sub = node.create_subscription(JointState, TOPIC, on_message, qos, raw=True)
    stats["probe_taken"] = 0
    last = {"received": -1}

    def probe() -> None:
        """While nothing arrives, take straight from the reader: data waiting that the wait
        set does not report shows here."""
        if stats["received"] == last["received"]:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is not None:
                stats["probe_taken"] += 1
                on_message(taken[0])
        last["received"] = stats["received"]
    if probe_enabled:
        node.create_timer(1.0, probe)
    return node, stats


def spin_in_thread(node):
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    return executor


def run_publisher_process(args) -> int:
    import rclpy
    rclpy.init()
    node, state = make_publisher(args.rate, None, "reliable")
    executor = spin_in_thread(node)
    try:
        while True:
            time.sleep(1.0)
            print(f"published {state['seq']}", flush=True)
    except KeyboardInterrupt:
        pass
    executor.shutdown(0.0)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--processes", type=int, choices=(1, 2), default=1)
    ap.add_argument("--profile", choices=("project", "udp"), default="project")
    ap.add_argument("--qos", choices=("reliable", "newest"), default="reliable")
    ap.add_argument("--take", choices=("batched", "plain"), default="batched")
    ap.add_argument("--rate", type=float, default=4000.0, help="messages/s published")
    ap.add_argument("--cost-us", type=float, default=400.0, help="CPU per received message [us]")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--stall-s", type=float, default=5.0)
    ap.add_argument("--depth", type=int, default=0, help="reader history depth (reliable; 0: the project's)")
    ap.add_argument("--probe", action="store_true", help="a 1 s timer takes directly while nothing arrives")
    ap.add_argument("--publisher-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.publisher_only:
        return run_publisher_process(args)
    tmp = tempfile.mkdtemp(prefix="stall_repro_")
    if args.profile == "udp":
        use_profile(str(write_udp_only_profile(tmp)))
    import rclpy
    rclpy.init()
    sub_node, stats = make_subscriber(qos_of(args.qos, args.depth), args.take, args.cost_us * 1e-6, args.probe)
    executors = [spin_in_thread(sub_node)]
    proc = None
    if args.processes == 1:
        pub_node, pub_state = make_publisher(args.rate, None, "reliable")
        executors.append(spin_in_thread(pub_node))
        published = lambda: pub_state["seq"]  # noqa: E731
    else:
        proc = subprocess.Popen([sys.executable, __file__, "--publisher-only", "--rate", str(args.rate),
                                 "--qos", "reliable"], stdout=subprocess.PIPE, text=True, env=os.environ)
        last_line = {"n": 0}

        def read_pub():
            for line in proc.stdout:
                last_line["n"] = int(line.split()[1])
        threading.Thread(target=read_pub, daemon=True).start()
        published = lambda: last_line["n"]  # noqa: E731
    print(f"# processes={args.processes} profile={args.profile} qos={args.qos} take={args.take} "
          f"rate={args.rate:g}/s cost={args.cost_us:g} us", flush=True)
    t0 = time.monotonic()
    last_received, last_change, longest_stall = 0, t0, 0.0
    try:
        while time.monotonic() - t0 < args.seconds:
            time.sleep(1.0)
            now = time.monotonic()
            if stats["received"] != last_received:
                last_received, last_change = stats["received"], now
            longest_stall = max(longest_stall, now - last_change)
            print(f"{now - t0:5.0f} s published {published():8d} received {stats['received']:8d} "
                  f"last_seq {stats['last_seq']:8d} behind {published() - 1 - stats['last_seq']:7d} "
                  f"lost {stats['lost']:8d} in {stats['gaps']} gaps probe {stats['probe_taken']}"
                  + ("  STALLED" if now - last_change >= args.stall_s else ""), flush=True)
    finally:
        if proc is not None:
            proc.send_signal(2)
            proc.wait(5)
        for e in executors:
            e.shutdown(0.0)
    print(f"# longest stall {longest_stall:.0f} s; received {stats['received']}, lost {stats['lost']} "
          f"in {stats['gaps']} gaps", flush=True)
    return 1 if longest_stall >= args.stall_s else 0


if __name__ == "__main__":
    sys.exit(main())
