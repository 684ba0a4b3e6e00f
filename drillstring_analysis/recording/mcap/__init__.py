"""MCAP files in rosbag2's layout: message definitions, metadata, a crash-tolerant writer, one reader.

The layout is Jazzy's ``rosbag2_storage_mcap`` (checked against its ``mcap_storage.cpp``,
``rosbag2_storage/yaml.hpp``, ``qos.cpp`` and ``rosbag2_cpp``'s
``local_message_definition_source.cpp``), so ``ros2 bag info`` / ``ros2 bag play``,
Foxglove / Lichtblick and the ``mcap`` libraries open the files directly.

Modules: ``definitions`` (schema texts from the ``.msg`` files, the stamp at the start of a
payload), ``metadata`` (offered QoS and bag metadata YAML), ``writer`` (:class:`BagWriter`),
``reader`` (:func:`read_messages`, :class:`Decoder`).

May import: the ``mcap`` library, ``yaml``, ``drillstring_sim.interface`` and this folder; rclpy only inside
:class:`Decoder` (on first use), so the replay and tests use it without ROS.

Public names: BagWriter, RecordingError, COMPRESSION, MessageDefinitions, DefinitionNotFound,
package_share, TopicInfo, qos_dict, qos_yaml, offered_profiles, qos_for_offers, bag_metadata,
cdr_stamp_ns,
stamp_kind, read_messages, ReadReport, RecordedMessage, Decoder, message_class.
"""
from .definitions import DefinitionNotFound, MessageDefinitions, cdr_stamp_ns, package_share, stamp_kind
from .metadata import TopicInfo, bag_metadata, offered_profiles, qos_dict, qos_for_offers, qos_yaml
from .reader import Decoder, ReadReport, RecordedMessage, SchemaDecoder, message_class, read_messages
from .writer import COMPRESSION, BagWriter, RecordingError

__all__ = ['BagWriter', 'RecordingError', 'COMPRESSION', 'MessageDefinitions', 'DefinitionNotFound',
           'package_share', 'TopicInfo', 'qos_dict', 'qos_yaml', 'offered_profiles', 'qos_for_offers', 'bag_metadata',
           'cdr_stamp_ns', 'stamp_kind', 'read_messages', 'ReadReport', 'RecordedMessage', 'Decoder', 'SchemaDecoder',
           'message_class']
