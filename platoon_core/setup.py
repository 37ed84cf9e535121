"""colcon's ament_python build of the core (its metadata and dependencies are pyproject.toml's): the package index
entry and package.xml, so that a ROS workspace finds it as the package its nodes depend on."""

from setuptools import setup

package_name = "platoon_core"

setup(
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
)
