"""platoon_nodes as a ROS 2 package: what it imports is declared, what it installs exists, and its launch plan runs.

ros2 launch and launch_ros are not on PyPI, so the launch file cannot run here; it is a thin loop over
``launch_plan``, and the test below starts that plan's processes exactly as ``ros2 run`` would start the
installed executables, from a params file that ``spawn_platoon.py --write-params`` wrote.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import yaml

from platoon_core.run.bagread import read_run
from tests.helpers import ROOT, relative_error, run_script

NODES = ROOT / "platoon_nodes"
#: Import name -> its key in package.xml (rosdep's: a ROS package's name, python3-* for system Python packages).
KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml", "foxglove": "python3-foxglove-sdk-pip"}
#: Import name -> its name on PyPI, for the core's pyproject.toml.
PYPI = {"yaml": "pyyaml"}


def imports(paths: list[Path]) -> set[str]:
    """Top-level modules imported anywhere in ``paths`` (in functions too), the standard library left out."""
    found: set[str] = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return {name for name in found if name not in sys.stdlib_module_names}


def test_every_import_of_the_nodes_and_the_launch_file_is_an_exec_depend() -> None:
    declared = {e.text for e in ElementTree.parse(NODES / "package.xml").getroot().iter("exec_depend")}
    used = imports([*(NODES / "platoon_nodes").glob("*.py"), *(NODES / "launch").glob("*.py")]) - {"platoon_nodes"}
    assert {KEYS.get(name, name) for name in used} <= declared, {KEYS.get(name, name) for name in used} - declared
    assert {"launch", "launch_ros", "rcl_interfaces", "platoon_msgs", "platoon_core"} <= used, "the check sees the imports"


def test_every_import_of_the_core_is_a_dependency_of_its_python_package() -> None:
    dependencies = set(tomllib.loads((ROOT / "platoon_core" / "pyproject.toml").read_text())["project"]["dependencies"])
    used = imports(list((ROOT / "platoon_core" / "platoon_core").rglob("*.py"))) - {"platoon_core"}
    assert {PYPI.get(name, name) for name in used} <= dependencies
    assert not used & {"rclpy", "platoon_msgs", "platoon_nodes"}, "the core is ROS-free"


def test_what_setup_py_installs_exists_and_the_entry_points_are_the_launch_plan_executables() -> None:
    setup = (NODES / "setup.py").read_text()
    for path in re.findall(r'"((?:launch|config|resource)/[^"]+)"', setup):
        assert (NODES / path).is_file(), path
    assert {"launch/platoon.launch.py", "config/params.yaml"} <= set(re.findall(r'"((?:launch|config)/[^"]+)"', setup))
    entry_points = dict(re.findall(r'"(\w+) = (platoon_nodes\.\w+):main"', setup))
    from platoon_nodes.plan import launch_plan

    for executable, _ in launch_plan("/platoon", [1, 2, 3], 2):
        assert entry_points[executable] == f"platoon_nodes.{executable}"


def test_the_example_params_file_is_what_write_params_writes(tmp_path: Path) -> None:
    flags = ["--N", "5", "--hp", "0.5", "--run-id", "example", "--out", "runs", "--name", "example", "--quiet"]
    result = run_script("spawn_platoon.py", *flags, "--write-params", str(tmp_path / "params.yaml"))
    assert result.returncode == 0, result.stderr
    body = [line for line in (tmp_path / "params.yaml").read_text().splitlines() if not line.startswith("#")]
    example = [line for line in (NODES / "config" / "params.yaml").read_text().splitlines() if not line.startswith("#")]
    assert body == example, "regenerate config/params.yaml with the command in its first line"


def test_a_run_started_node_by_node_from_a_written_params_file_equals_the_reference(tmp_path: Path) -> None:
    """What ``ros2 launch platoon_nodes platoon.launch.py params_file:=FILE`` starts, started by hand."""
    flags = ["--N", "4", "--hp", "0.4", "--disturbance", "pulse:vehicle=2,force=1,start=0.2,width=0.3", "--duration", "2"]
    params = tmp_path / "params.yaml"
    written = run_script("spawn_platoon.py", *flags, "--out", str(tmp_path), "--name", "installed", "--write-params", str(params))
    assert written.returncode == 0, written.stderr
    assert not (tmp_path / "installed").exists(), "--write-params starts nothing"
    sections = yaml.safe_load(params.read_text())
    from platoon_nodes.plan import launch_plan

    plan = launch_plan("/platoon", list(range(1, sections["/platoon/supervisor"]["ros__parameters"]["num_vehicles"] + 1)), 2)
    processes = [
        subprocess.Popen([sys.executable, "-m", f"platoon_nodes.{executable}", *arguments, "--ros-args", "--params-file", str(params)])
        for executable, arguments in plan
    ]
    try:
        assert processes[0].wait(timeout=120) == 0, "the supervisor: run completed"
        for process in processes[1:]:
            assert process.wait(timeout=30) == 0
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.wait()
    assert run_script("simulate.py", *flags, "--out", str(tmp_path), "--name", "ref").returncode == 0
    installed, reference = read_run(tmp_path / "installed"), read_run(tmp_path / "ref")
    assert installed.status == "completed" and (installed.counts == 1).all()
    for field in installed.states:
        assert relative_error(installed.states[field], reference.states[field]) <= 1e-9, field
