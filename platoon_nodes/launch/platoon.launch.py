"""Launch one platoon run on a ROS 2 install: ``ros2 launch platoon_nodes platoon.launch.py params_file:=FILE``.

FILE holds every node's parameters, as ``spawn_platoon.py ... --write-params FILE`` writes them (the installed
``config/params.yaml`` is an example for 5 vehicles). The processes are those spawn_platoon.py starts
(platoon_nodes.plan.launch_plan): the supervisor, and the vehicles spread over ``processes`` processes. They share
the run's key: ``run_key:=FILE`` (mode 0600, as for ``spawn_platoon.py --run-key``), or a key drawn for this launch
in a private temporary directory, removed when the launch ends.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from platoon_core.common.yamltext import load_yaml
from platoon_core.graph.authentication import KEY_FILE_VARIABLE, RunKey, read_key
from platoon_nodes import middleware
from platoon_nodes.plan import launch_plan


def nodes(context: LaunchContext) -> list[Node]:
    params_file = Path(LaunchConfiguration("params_file").perform(context)).expanduser()
    namespace = LaunchConfiguration("namespace").perform(context)
    processes = int(LaunchConfiguration("processes").perform(context))
    sections = load_yaml(params_file.read_text())  # a key given twice is refused, as by the other tools
    # a node section per vehicle of the run: the N it starts with, and those that enter (--manoeuvre)
    num_vehicles = sum(1 for name in sections if name.startswith(f"{namespace}/vehicle_"))
    plan = launch_plan(namespace, list(range(1, num_vehicles + 1)), min(processes, num_vehicles))
    middleware_env = middleware.added(os.environ)  # the platoon's Fast DDS profiles, unless the environment names some
    middleware_env[KEY_FILE_VARIABLE] = str(key_file(LaunchConfiguration("run_key").perform(context)))
    return [
        Node(
            package="platoon_nodes",
            executable=executable,
            arguments=arguments,
            parameters=[str(params_file)],
            additional_env=middleware_env,
            output="screen",
        )
        for executable, arguments in plan
    ]


def key_file(given: str) -> Path:
    """``run_key``'s file (checked), or a new key's file that lives as long as the launch."""
    if given:
        read_key(given)  # a RunKeyError names the file and what is wrong with it
        return Path(given).expanduser().resolve()
    directory = tempfile.mkdtemp(prefix="platoon-key-")  # mode 0700
    atexit.register(shutil.rmtree, directory, ignore_errors=True)
    path = Path(directory) / "run.key"
    RunKey.generate().write(path)
    return path


def generate_launch_description() -> LaunchDescription:
    example = Path(get_package_share_directory("platoon_nodes")) / "config" / "params.yaml"
    return LaunchDescription(
        [
            DeclareLaunchArgument("params_file", default_value=str(example), description="every node's parameters"),
            DeclareLaunchArgument("namespace", default_value="/platoon", description="the namespace of the params file"),
            DeclareLaunchArgument("processes", default_value="2", description="processes the vehicles are spread over"),
            DeclareLaunchArgument("run_key", default_value="", description="the run's key file, mode 0600 (default: a new key)"),
            OpaqueFunction(function=nodes),
        ]
    )
