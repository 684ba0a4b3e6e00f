"""The analysis on ROS 2 and the whole live system: the nodes and their parameter tables.

``analysis_node`` (the ``drillstring_analysis`` node, executable ``analysis_node``),
``analysis_parameters`` (its parameter table, ROS-free), ``recorder_node`` (executable
``mcap_recorder``), ``player`` (``replay --publish``), ``bringup`` (simulator, analysis and
recorder in one process, executable ``bringup``), ``demo`` (``make demo``).

May import rclpy, message packages, ``drillstring_sim`` (with its ``ros/``) and the rest of
``drillstring_analysis``.  This ``__init__`` imports nothing, so the parameter table is read
without ROS.
"""
