"""rosbag2's metadata in an MCAP file: offered QoS profiles and the bag metadata YAML.

Checked against Jazzy's ``rosbag2_storage/qos.cpp`` and ``yaml.hpp``: channels carry
``offered_qos_profiles`` (rosbag2's YAML, Jazzy's string enums) and ``topic_type_hash``; a
metadata record ``rosbag2`` holds ``serialized_metadata`` (the bag metadata YAML, version 9).
QoS profiles are plain dicts (see :func:`qos_dict`), so no rclpy import.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import yaml

from drillstring_sim.interface import QosSpec

MESSAGE_ENCODING = 'cdr'
METADATA_NAME = 'rosbag2'
BAG_METADATA_VERSION = 9  # rosbag2_storage/bag_metadata.hpp, Jazzy


def _rmw_time(nanoseconds: int) -> dict:
    return {'sec': int(nanoseconds) // 1_000_000_000, 'nsec': int(nanoseconds) % 1_000_000_000}


def qos_dict(history: str, depth: int, reliability: str, durability: str, *,
             deadline_ns: int = 0, lifespan_ns: int = 0, liveliness: str = 'automatic',
             liveliness_lease_ns: int = 0, avoid_ros_namespace_conventions: bool = False) -> dict:
    """One offered QoS profile in rosbag2's version-9 form (string enums, {sec, nsec} times)."""
    return {'history': history, 'depth': int(depth), 'reliability': reliability,
            'durability': durability, 'deadline': _rmw_time(deadline_ns),
            'lifespan': _rmw_time(lifespan_ns), 'liveliness': liveliness,
            'liveliness_lease_duration': _rmw_time(liveliness_lease_ns),
            'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}


class _Dumper(yaml.SafeDumper):
    """Block style, no anchors/aliases (yaml-cpp's YAML::Dump writes none either)."""

    def ignore_aliases(self, data):
        return True


def dump_yaml(node) -> str:
    return yaml.dump(node, Dumper=_Dumper, sort_keys=False, default_flow_style=False)


def qos_yaml(profiles: list[dict]) -> str:
    """``offered_qos_profiles`` channel metadata: the YAML sequence rosbag2 writes."""
    return dump_yaml(list(profiles)) if profiles else '[]\n'


@dataclass
class TopicInfo:
    """A recorded topic as rosbag2 describes it (``TopicMetadata`` plus its message count)."""
    name: str
    type: str
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ''
    message_count: int = 0
    channel_id: int = 0
    stamp_kind: str = ''   # 'header' / 'time' when the first field is a stamp (publish time)


def bag_metadata(topics: list[TopicInfo], start_ns: int, end_ns: int, relative_path: str) -> dict:
    """rosbag2 ``BagMetadata`` (version 9) as the node ``serialized_metadata`` holds."""
    count = sum(t.message_count for t in topics)
    duration = {'nanoseconds': max(0, end_ns - start_ns)}
    starting = {'nanoseconds_since_epoch': int(start_ns)}
    return {
        'version': BAG_METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': duration,
        'starting_time': starting,
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.type, 'serialization_format': MESSAGE_ENCODING,
                                'offered_qos_profiles': list(t.offered_qos_profiles),
                                'type_description_hash': t.type_description_hash},
             'message_count': t.message_count} for t in topics],
        # rosbag2's file/message compression: MCAP chunk compression is a storage setting.
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [relative_path],
        'files': [{'path': relative_path, 'starting_time': starting, 'duration': duration,
                   'message_count': count}],
        'custom_data': {},
        'ros_distro': os.environ.get('ROS_DISTRO', 'jazzy'),
    }


def offered_profiles(channel_metadata: dict) -> list[dict]:
    """The offered QoS profiles a channel records (empty when it records none)."""
    return yaml.safe_load(channel_metadata.get('offered_qos_profiles', '') or '[]') or []


def qos_for_offers(offers: list[dict], depth: int) -> QosSpec:
    """rosbag2's ``adapt_request_to_offers`` over offered profiles in rosbag2's form: reliable
    unless an offer is best effort (none recorded: reliable), transient-local only when every
    offer is (none recorded: volatile); keep-last ``depth``."""
    reliable = all(q.get('reliability') == 'reliable' for q in offers)
    latched = bool(offers) and all(q.get('durability') == 'transient_local' for q in offers)
    return QosSpec(depth=depth, reliability='reliable' if reliable else 'best_effort',
                   durability='transient_local' if latched else 'volatile')
