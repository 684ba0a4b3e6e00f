"""``bringup``: the whole live system in one process (the embedded default).

Starts the simulator (``drillstring_sim``) and the analysis (``drillstring_analysis``) nodes
on one multi-threaded executor, so each node's callbacks run on their own thread. Parameters
pass through as for any ROS 2 process:

    ros2 run drillstring_vibration bringup --ros-args --params-file config/drillstring.yaml
    python -m drillstring_sim.bringup --ros-args -p real_time_factor:=10.0 -p rpm:=45.0

A ``-p name:=value`` applies to every node of the process that declares ``name`` (the nodes
ignore overrides they do not declare); a ``--params-file`` keyed by node name targets one node.
Users with a system ROS 2 can start the same nodes as separate processes with
``ros2 launch drillstring_vibration drillstring.launch.py``.
"""
from __future__ import annotations

import importlib
import sys
from typing import Sequence

from . import ros_support

#: The nodes of the live system, as "module:Class", started in this order.
NODES = (
    "drillstring_sim.sim_node:SimNode",
    "drillstring_analysis.analysis_node:AnalysisNode",
)


def node_class(spec: str):
    module, name = spec.split(":")
    return getattr(importlib.import_module(module), name)


def make_nodes(specs: Sequence[str] = NODES) -> list:
    classes = [node_class(spec) for spec in specs]
    return [cls() for cls in classes]


def main(args=None) -> int:
    return ros_support.spin_nodes(make_nodes, args)


if __name__ == "__main__":
    sys.exit(main())
