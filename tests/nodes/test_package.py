"""platoon_nodes as a ROS 2 package: what it imports is declared, what it installs exists, and its launch plan runs.

ros2 launch and launch_ros are not on PyPI, so the launch file cannot run here; it is a thin loop over
``launch_plan``, and the test below starts that plan's processes exactly as ``ros2 run`` would start the
installed executables, from a params file that ``spawn_platoon.py --write-params`` wrote.
"""

from __future__ import annotations

import ast
import gzip
import os
import re
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import yaml

from platoon_core.graph.authentication import KEY_FILE_VARIABLE
from platoon_core.run.bagread import read_run
from platoon_nodes import middleware
from tests.helpers import ROOT, key_file, relative_error, run_script

NODES = ROOT / "platoon_nodes"
#: Import name -> its key in package.xml (rosdep's: a ROS package's name, python3-* for system Python packages);
#: None: a module with no rosdep key, installed by pip (said in a comment of the package.xml).
KEYS: dict[str, str | None] = {"numpy": "python3-numpy", "yaml": "python3-yaml", "foxglove": None}
#: The core's dependencies on PyPI -> their rosdep keys; None: rosdistro has none (pip installs it).
CORE_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "pyyaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "rich": "python3-rich",
    "rosbags": "python3-rosbags-pip",
    "mcap": None,
    "zstandard": None,
    "lz4": None,
    "distributed": None,
}
ROSDISTRO = ROOT / "tests" / "data" / "rosdistro"
WORKSPACE = ROOT / "ros_ws" / "src"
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
    keys = {KEYS.get(name, name) for name in used} - {None}
    assert keys <= declared, keys - declared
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
    """What ``ros2 launch platoon_nodes platoon.launch.py params_file:=FILE`` starts, started by hand: a platoon
    that changes too (vehicle 2 leaves, a fifth joins), whose vehicles are the params file's vehicle sections."""
    flags = ["--N", "4", "--hp", "0.4", "--disturbance", "pulse:vehicle=2,force=1,start=0.2,width=0.3", "--duration", "2"]
    flags += ["--manoeuvre", "leave:at=1,vehicle=2", "--manoeuvre", "join:at=1.5,gap=4"]
    params = tmp_path / "params.yaml"
    written = run_script("spawn_platoon.py", *flags, "--out", str(tmp_path), "--name", "installed", "--write-params", str(params))
    assert written.returncode == 0, written.stderr
    assert not (tmp_path / "installed").exists(), "--write-params starts nothing"
    sections = yaml.safe_load(params.read_text())
    from platoon_nodes.plan import launch_plan

    vehicles = [name for name in sections if name.startswith("/platoon/vehicle_")]  # as the launch file counts them
    assert vehicles == [f"/platoon/vehicle_{i}" for i in range(1, 6)]
    plan = launch_plan("/platoon", list(range(1, len(vehicles) + 1)), 2)
    # as the params file's header says: every node of the run reads the one key file
    env = {**os.environ, KEY_FILE_VARIABLE: key_file(tmp_path)}
    alone = [sys.executable, "-m", "platoon_nodes.supervisor", "--ros-args", "--params-file", str(params)]
    refused = subprocess.run(
        alone, capture_output=True, text=True, timeout=60, env={k: v for k, v in env.items() if k != KEY_FILE_VARIABLE}
    )
    assert refused.returncode == 2 and f"environment variable {KEY_FILE_VARIABLE}: is not set" in refused.stderr, refused.stderr
    processes = [
        subprocess.Popen(
            [sys.executable, "-m", f"platoon_nodes.{executable}", *arguments, "--ros-args", "--params-file", str(params)], env=env
        )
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
    assert installed.status == "completed" and (installed.counts == installed.expected).all()
    for field in installed.states:
        assert relative_error(installed.states[field], reference.states[field]) <= 1e-9, field


def depends(package_xml: Path) -> set[str]:
    """Every key a package.xml names: build, exec, test and buildtool dependencies."""
    tags = ("depend", "build_depend", "exec_depend", "test_depend", "buildtool_depend", "build_export_depend")
    root = ElementTree.parse(package_xml).getroot()
    return {element.text or "" for tag in tags for element in root.iter(tag)}


def rosdistro_keys() -> tuple[set[str], set[str]]:
    """(the packages released into kilted, the rosdep keys with a Debian rule) of the fetched rosdistro."""
    distribution = yaml.safe_load(gzip.decompress((ROSDISTRO / "kilted-distribution.yaml.gz").read_bytes()))
    released = {
        package
        for name, repository in distribution["repositories"].items()
        if "release" in repository
        for package in repository["release"].get("packages", [name])
    }
    keys = set()
    for file in ("rosdep-base.yaml.gz", "rosdep-python.yaml.gz"):
        for key, rules in yaml.safe_load(gzip.decompress((ROSDISTRO / file).read_bytes())).items():
            if isinstance(rules, dict) and ("debian" in rules or "pip" in rules):
                keys.add(key)
    return released, keys


def test_every_key_of_the_workspace_resolves_as_rosdep_would_on_debian() -> None:
    """``rosdep install --from-paths ros_ws/src``: each key a package of the workspace, a package released into
    kilted or a rosdep key with a Debian (or pip) rule, against a fetched copy of rosdistro."""
    workspace = {ElementTree.parse(path / "package.xml").getroot().findtext("name"): path for path in WORKSPACE.iterdir()}
    assert set(workspace) == {"platoon_core", "platoon_msgs", "platoon_nodes", "rosbag2_interfaces"}
    released, keys = rosdistro_keys()
    for name, path in workspace.items():
        unresolved = depends(path / "package.xml") - set(workspace) - released - keys
        assert not unresolved, f"{name}: {sorted(unresolved)}"


def test_the_core_declares_every_dependency_rosdistro_has_a_key_for() -> None:
    """What the core needs from PyPI is declared in its package.xml where rosdep knows it, and known to be missing
    from rosdistro where it is not (once rosdistro adds one, this fails until it is declared)."""
    dependencies = set(tomllib.loads((ROOT / "platoon_core" / "pyproject.toml").read_text())["project"]["dependencies"])
    assert dependencies == set(CORE_KEYS)
    _, keys = rosdistro_keys()
    declared = depends(ROOT / "platoon_core" / "package.xml")
    for dependency, key in CORE_KEYS.items():
        if key is None:
            assert not {f"python3-{dependency}", f"python3-{dependency}-pip"} & keys, f"{dependency} has a rosdep key now: declare it"
        else:
            assert key in keys and key in declared, dependency


def test_set_up_leaves_no_build_that_a_colcon_build_of_the_workspace_would_reuse() -> None:
    """make setup configures the interface packages for the venv in the venv's own build directory: a CMake cache
    under ros_ws/build naming .venv would be taken up by a later colcon build on a real install."""
    venv = (ROOT / ".venv").resolve()
    for package in ("platoon_msgs", "rosbag2_interfaces"):
        cache = (venv / "build" / package / "CMakeCache.txt").read_text()
        assert f"CMAKE_INSTALL_PREFIX:PATH={venv}" in cache, package
    for cache in (ROOT / "ros_ws" / "build").glob("*/CMakeCache.txt"):
        assert str(venv) not in cache.read_text(), cache


def test_the_launch_file_starts_its_nodes_with_the_platoon_s_middleware_profiles() -> None:
    """ros2 launch runs the nodes as spawn_platoon.py does: with the platoon's Fast DDS profiles (its lease and
    repair timing), unless the environment names its own."""
    assert middleware.added({}) == {middleware.PROFILES_VARIABLE: str(middleware.profiles_file())}
    assert middleware.added({middleware.PROFILES_VARIABLE: "/etc/mine.xml"}) == {}
    tree = ast.parse((NODES / "launch" / "platoon.launch.py").read_text())
    (node,) = (call for call in ast.walk(tree) if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node")
    (env,) = (keyword.value for keyword in node.keywords if keyword.arg == "additional_env")
    assigned = {target.id: value for statement in ast.walk(tree) if isinstance(statement, ast.Assign) for target in statement.targets
                if isinstance(target, ast.Name) for value in [statement.value]}  # fmt: skip
    assert isinstance(env, ast.Name) and ast.unparse(assigned[env.id]) == "middleware.added(os.environ)"
