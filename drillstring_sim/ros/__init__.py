"""The simulator on ROS 2: the adapters between :mod:`drillstring_sim.realtime` and rclpy.

``support`` (what every node needs from rclpy: parameters with descriptors, QoS objects from
:mod:`drillstring_sim.interface`, diagnostics, ``spin_nodes``), ``joint_state_cdr`` (JointState
in its CDR wire form with numpy), ``sim_node`` (the ``drillstring_sim`` node, executable
``sim_node``) and ``sim_parameters`` (its parameter table, ROS-free).

The only folder of ``drillstring_sim`` that may import rclpy and message packages; it may
import the rest of ``drillstring_sim``.  This ``__init__`` imports nothing, so the parameter
table is read without ROS.
"""
