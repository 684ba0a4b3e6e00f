"""``bringup``: the whole live system in one process (the embedded default).

Starts the simulator (``drillstring_sim``), the analysis (``drillstring_analysis``) and the
MCAP recorder (``drillstring_recorder``: every topic to ``runs/<start, UTC>.mcap``), each on
its own single-threaded executor and thread (:class:`drillstring_sim.ros.support.NodeThreads`). Parameters pass
through as for any ROS 2 process:

    ros2 run drillstring_vibration bringup --ros-args --params-file config/drillstring.yaml
    python -m drillstring_analysis.ros.bringup --ros-args -p real_time_factor:=10.0 -p rpm:=45.0
    python -m drillstring_analysis.ros.bringup --ros-args -p output:=runs/test.mcap -p compression:=lz4
    python -m drillstring_analysis.ros.bringup --ros-args -p record:=false     # no recorder, no file

A ``-p name:=value`` applies to every node of the process that declares ``name`` (the nodes
ignore overrides they do not declare); a ``--params-file`` keyed by node name targets one node.
``record`` belongs to bringup itself (also read from a params file under
``drillstring_bringup`` or ``/**``); the recorder's file is closed with its summary and index
on SIGINT/SIGTERM. Users with a system ROS 2 can start the same nodes as separate processes
with ``ros2 launch drillstring_vibration drillstring.launch.py [record:=false]``.
"""
from __future__ import annotations

import importlib
import sys
from typing import Iterator, Sequence

import rclpy

from drillstring_sim.parameters import ParameterSpec
from drillstring_sim.ros import support

from drillstring_analysis.recording.mcap import RecordingError

#: The nodes of the live system, as "module:Class", started in this order.
NODES = (
    "drillstring_sim.ros.sim_node:SimNode",
    "drillstring_analysis.ros.analysis_node:AnalysisNode",
)
#: Started last when recording, so it is also closed last (after the nodes it records).
RECORDER = "drillstring_analysis.ros.recorder_node:McapRecorder"
#: The name bringup's own arguments are read under (a node that lives only while they are read).
BRINGUP_NAME = "drillstring_bringup"
BRINGUP_PARAMETERS = (
    ParameterSpec("record", True, "record every topic to MCAP (the drillstring_recorder node)", read_only=True),
)


def node_class(spec: str):
    module, name = spec.split(":")
    return getattr(importlib.import_module(module), name)


def bringup_arguments() -> dict:
    """Bringup's own parameters from ``--ros-args`` (typed and checked like a node's). Raises
    ValueError naming the field. rclpy offers the overrides only through a node, so a node
    without services or rosout reads them and is destroyed at once."""
    node = rclpy.create_node(BRINGUP_NAME, start_parameter_services=False, enable_rosout=False)
    try:
        return support.declare_parameters(node, BRINGUP_PARAMETERS)
    finally:
        node.destroy_node()


def node_specs(record: bool) -> tuple:
    return NODES + ((RECORDER,) if record else ())


def make_nodes(specs: Sequence[str] | None = None) -> Iterator:
    """The nodes, one at a time (a signal during start-up still closes those already built)."""
    if specs is None:
        specs = node_specs(bringup_arguments()["record"])
    classes = [node_class(spec) for spec in specs]
    for cls in classes:
        yield cls()


def main(args=None) -> int:
    try:
        return support.spin_nodes(make_nodes, args)
    except RecordingError:
        return 1   # the recorder could not write: already in the log and on /diagnostics


if __name__ == "__main__":
    sys.exit(main())
