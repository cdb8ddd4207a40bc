"""Launch the avatarpose refiner node with its parameters file (config/refiner.yaml by default).

    ros2 launch avatarpose_ros refiner.launch.py
    ros2 launch avatarpose_ros refiner.launch.py params_file:=/path/my.yaml namespace:=studio
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    params_file = DeclareLaunchArgument(
        "params_file", default_value=PathJoinSubstitution([FindPackageShare("avatarpose_ros"), "config", "refiner.yaml"]),
        description="YAML parameters of the refiner (node name avatarpose_refiner)")
    namespace = DeclareLaunchArgument("namespace", default_value="", description="namespace of the node and its topics")
    log_level = DeclareLaunchArgument("log_level", default_value="info")
    refiner = Node(
        package="avatarpose_ros", executable="refiner", name="avatarpose_refiner",
        namespace=LaunchConfiguration("namespace"), parameters=[LaunchConfiguration("params_file")],
        ros_arguments=["--log-level", LaunchConfiguration("log_level")], output="screen")
    return LaunchDescription([params_file, namespace, log_level, refiner])
