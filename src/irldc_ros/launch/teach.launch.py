"""Start the IRLDC teaching graph on a full ROS 2 Jazzy install.

    ros2 launch irldc_ros teach.launch.py                         # learner + estimator; teach with teleop_key
    ros2 launch irldc_ros teach.launch.py teacher:=simulated      # headless, the scripted teacher
    ros2 launch irldc_ros teach.launch.py teacher:=web            # teach_web: the page on http://127.0.0.1:8080/
    ros2 launch irldc_ros teach.launch.py namespace:=robot1 domain_file:=/path/arena.yaml use_sim_time:=true

The keyboard teacher needs its own terminal:
``ros2 run irldc_ros teleop_key --ros-args -r __ns:=/robot1``.
Parameters come from ``config/<node>.yaml``; ``teacher:=simulated`` adds
``config/headless.yaml`` (a short critique window; the learner waits for each batch's fit,
``follow_fits``, and the estimator publishes final estimates only, ``publish_warm: false``).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node, PushRosNamespace


def generate_launch_description():
    config = os.path.join(get_package_share_directory("irldc_ros"), "config")
    common = {"domain_file": LaunchConfiguration("domain_file"), "use_sim_time": LaunchConfiguration("use_sim_time")}
    simulated = PythonExpression(["'", LaunchConfiguration("teacher"), "' == 'simulated'"])
    web = PythonExpression(["'", LaunchConfiguration("teacher"), "' == 'web'"])

    def node(executable, files, **kwargs):
        return Node(package="irldc_ros", executable=executable, name=executable, output="screen",
                    parameters=[os.path.join(config, f) for f in files] + [common], **kwargs)

    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="", description="namespace of this robot's graph"),
        DeclareLaunchArgument("domain_file", default_value="grid_10x10",
                              description="domain YAML file (or a shipped domain's name)"),
        DeclareLaunchArgument("use_sim_time", default_value="false", description="follow /clock"),
        DeclareLaunchArgument("teacher", default_value="keyboard",
                              description="keyboard (run teleop_key yourself), web (teach_web's page) or simulated"),
        GroupAction([
            PushRosNamespace(LaunchConfiguration("namespace")),
            node("reward_estimator", ["reward_estimator.yaml"], condition=UnlessCondition(simulated)),
            node("reward_estimator", ["reward_estimator.yaml", "headless.yaml"], condition=IfCondition(simulated)),
            node("learner", ["learner.yaml"], condition=UnlessCondition(simulated)),
            node("learner", ["learner.yaml", "headless.yaml"], condition=IfCondition(simulated)),
            node("simulated_teacher", ["simulated_teacher.yaml"], condition=IfCondition(simulated)),
            node("teach_web", [], condition=IfCondition(web)),
        ]),
    ])
