"""The live system as separate processes, for users with a system ROS 2 (``ros2 launch``).

    ros2 launch drillstring_vibration drillstring.launch.py
    ros2 launch drillstring_vibration drillstring.launch.py rpm:=55.0 real_time_factor:=5.0
    ros2 launch drillstring_vibration drillstring.launch.py params_file:=/path/to/my.yaml
    ros2 launch drillstring_vibration drillstring.launch.py record:=false

Every node reads ``params_file`` (default: the installed ``config/drillstring.yaml``, every
parameter at its default); ``rpm`` and ``real_time_factor`` override it for the simulator.
``record`` (default true) starts the MCAP recorder (``drillstring_recorder``, every topic to
``runs/<start, UTC>.mcap`` unless the file's ``output`` says otherwise).
The same system in one process, without launch: ``ros2 run drillstring_vibration bringup``.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = "drillstring_vibration"


def generate_launch_description():
    params_file = LaunchConfiguration("params_file")
    sim_overrides = {
        "rpm": ParameterValue(LaunchConfiguration("rpm"), value_type=float),
        "real_time_factor": ParameterValue(LaunchConfiguration("real_time_factor"), value_type=float),
    }
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file", description="parameters of every node (node-name keyed YAML)",
            default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "drillstring.yaml"])),
        DeclareLaunchArgument("rpm", default_value="45.0", description="spindle speed [rpm]"),
        DeclareLaunchArgument("real_time_factor", default_value="1.0",
                              description="simulated seconds per wall-clock second"),
        DeclareLaunchArgument("record", default_value="true", choices=["true", "false"],
                              description="record every topic to MCAP (the mcap_recorder node)"),
        Node(package=PACKAGE, executable="sim_node", name="drillstring_sim", output="screen",
             parameters=[params_file, sim_overrides]),
        Node(package=PACKAGE, executable="analysis_node", name="drillstring_analysis", output="screen",
             parameters=[params_file]),
        Node(package=PACKAGE, executable="mcap_recorder", name="drillstring_recorder", output="screen",
             parameters=[params_file], condition=IfCondition(LaunchConfiguration("record"))),
    ])
