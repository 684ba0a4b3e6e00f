"""Recorded runs: MCAP files and the offline replay (no ROS import at import time).

``mcap/`` (rosbag2's MCAP layout: message definitions, metadata, a crash-tolerant writer, the
one tolerant reader and its :class:`~.mcap.Decoder`), ``replay/`` (a recording through the
analysis node's own :class:`~drillstring_analysis.live.AnalysisCore`; executable ``replay``).
Decoding a recorded message needs its message class and rclpy's deserializer, imported on
first use; ``replay --publish`` loads :mod:`drillstring_analysis.ros.player`, ``replay --plot``
:mod:`drillstring_analysis.plots.replay`.

May import: ``drillstring_sim`` (its ``interface``), ``drillstring_analysis.live``,
``.chaos.values``, the ROS-free ``drillstring_analysis.ros.analysis_parameters`` and this
folder.

Public names: the subpackages ``mcap`` and ``replay`` (see their docstrings); nothing is
imported here, so ``import drillstring_analysis.recording.mcap`` does not load the analysis.
"""
