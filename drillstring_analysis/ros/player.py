"""The DDS player of ``replay --publish``: a recorded file onto DDS, like ``ros2 bag play``.

Kept apart from :mod:`drillstring_analysis.recording.replay` so that the offline replay does not
load rclpy; ``replay --publish`` imports this module when it is asked to publish.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import replace

import rclpy
from rosgraph_msgs.msg import Clock

from drillstring_sim import interface
from drillstring_sim.ros import support
from drillstring_sim.ros.support import stamp

from drillstring_analysis.recording.mcap import (cdr_stamp_ns, message_class, offered_profiles, qos_for_offers,
                                                 read_messages)


def publish(path, rate: float = 1.0, t_from=-math.inf, t_to=math.inf, delay_s: float = 1.0,
            out=sys.stdout) -> int:
    """Replay the file onto DDS at ``rate`` × recorded speed (log time), like ``ros2 bag play``.

    Every topic gets a publisher with the recorded offered QoS (reliability, durability). The
    recorded ``/clock`` (the simulator's) is replayed as it is; a file without one gets a
    ``/clock`` from the log time at 100 Hz. ``delay_s``: wait for subscribers to match before the
    first message (and for reliable deliveries after the last). Returns the messages published.
    """
    rclpy.init()
    node = rclpy.create_node('drillstring_replay')
    records = [r for r in read_messages(path) if r.type and _in_window(r, t_from, t_to)]
    publishers = {}
    for r in records:
        if r.topic not in publishers:
            publishers[r.topic] = _publisher(node, r)
    clock_pub = None if interface.CLOCK in publishers else node.create_publisher(Clock, interface.CLOCK, support.DEFAULT_QOS)
    time.sleep(delay_s)   # let subscribers match, or the first messages are lost
    sent = 0
    try:
        t0_log, t0_wall, last_clock = None, time.monotonic(), -math.inf
        for r in records:
            if publishers[r.topic] is None:
                continue
            t0_log = r.log_time_ns if t0_log is None else t0_log
            delay = t0_wall + (r.log_time_ns - t0_log) * 1e-9 / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if clock_pub is not None and r.log_time_ns * 1e-9 - last_clock >= 0.01:
                last_clock = r.log_time_ns * 1e-9
                clock_pub.publish(Clock(clock=stamp(last_clock)))
            publishers[r.topic].publish(r.data)
            sent += 1
        time.sleep(delay_s)   # reliable messages in flight reach their subscribers
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'published {sent} messages on {len(publishers)} topics', file=out)
    return sent


def _in_window(record, t_from, t_to) -> bool:
    """Messages with a header stamp outside [t_from, t_to] are not published (others are)."""
    if math.isinf(t_from) and math.isinf(t_to):
        return True
    if record.topic not in (interface.MODAL_STATE, interface.LATERAL_STATE, interface.CLOCK, interface.POINCARE):
        return True
    stamp_ns = cdr_stamp_ns(record.data)
    return stamp_ns is None or t_from <= stamp_ns * 1e-9 <= t_to


def _publisher(node, record):
    try:
        cls = message_class(record.type)
    except (ImportError, AttributeError, ValueError):
        return None
    spec = qos_for_offers(offered_profiles(record.channel.metadata), depth=1000)
    if spec.durability == 'transient_local':
        spec = replace(spec, depth=1)   # a late subscriber gets the last sample, as from the recorded one
    return node.create_publisher(cls, record.topic, support.qos_profile(spec))
