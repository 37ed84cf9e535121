from setuptools import setup

package_name = "platoon_nodes"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    package_data={package_name: ["fastdds_profiles.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", [package_name + "/fastdds_profiles.xml", "config/params.yaml", "config/topology.yaml"]),
        ("share/" + package_name + "/launch", ["launch/platoon.launch.py"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="platoon developers",
    maintainer_email="platoon@example.org",
    description="Vehicle and supervisor nodes of the platoon testbed.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "vehicle = platoon_nodes.vehicle:main",
            "supervisor = platoon_nodes.supervisor:main",
            "replay_bag = platoon_nodes.replay:main",
        ],
    },
)
