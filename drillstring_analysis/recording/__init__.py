"""Recorded runs: MCAP files and the offline replay (no ROS import at import time).

``mcap_io`` (rosbag2's MCAP layout: a crash-tolerant writer, a tolerant reader), ``replay`` (a
recording through the analysis node's own :class:`~drillstring_analysis.live.AnalysisCore`;
executable ``replay``).  Decoding a recorded message needs its message class and rclpy's
deserializer, imported on first use; ``replay --publish`` loads
:mod:`drillstring_analysis.ros.player`.

May import: ``drillstring_sim`` (its ``interface``, ``parameters``), ``drillstring_analysis.live``,
the ROS-free ``drillstring_analysis.ros.analysis_parameters``, ``data_chaos`` and this folder.
"""
