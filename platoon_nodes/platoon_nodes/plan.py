"""The plan of a run's processes and the parameters of its nodes: one for this launcher, ``--write-params`` and
the launch file of a ROS 2 install (``launch/platoon.launch.py``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

from platoon_core.common.run_rules import Mode
from platoon_core.protocol.vehicle_stepper import vehicle_parameters
from platoon_core.run.config import RunConfig
from platoon_nodes.process import DEFAULT_THREAD_PRIORITY, fifo_scheduling_refused


def node_parameters(config: RunConfig, bag: Path, namespace: str) -> dict[str, Any]:
    """The params file: one section per node, keyed by its fully qualified name."""
    fields = config.to_message_fields()
    sections: dict[str, Any] = {
        f"{namespace}/supervisor": {"ros__parameters": {**fields, "num_vehicles": config.params.N, "bag": str(bag)}}
    }
    for index, parameters in enumerate(vehicle_parameters(config), start=1):
        sections[f"{namespace}/vehicle_{index}"] = {"ros__parameters": parameters}
    return sections


def run_parameters(args: argparse.Namespace, config: RunConfig, bag: Path) -> dict[str, Any]:
    """Every node's parameters for a run started with ``args``: the config's, and the supervisor's watch settings."""
    sections = node_parameters(config, bag, args.namespace)
    supervisor = sections[f"{args.namespace}/supervisor"]["ros__parameters"]
    supervisor.update(liveness_timeout=args.liveness_timeout, startup_timeout=args.startup_timeout)
    if args.foxglove:
        supervisor["foxglove_port"] = args.foxglove
    return sections


class _ParamsDumper(yaml.SafeDumper):
    """Quotes every string: rcl's params parser would read an unquoted ``6953719e167`` (a run ID) as a double. Writes
    a value that several nodes share in full for each: rcl's parser refuses YAML aliases."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _quoted(dumper: yaml.SafeDumper, value: str) -> yaml.ScalarNode:
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style='"')


_ParamsDumper.add_representer(str, _quoted)


def params_yaml(sections: dict[str, Any]) -> str:
    """The params file's text, with types that rcl reads back as they were written."""
    return yaml.dump(sections, Dumper=_ParamsDumper, sort_keys=False)


def launch_plan(
    namespace: str, indices: list[int], processes: int, supervisor: bool = True, thread_priority: int = DEFAULT_THREAD_PRIORITY
) -> list[tuple[str, list[str]]]:
    """The processes of a platoon: (executable of platoon_nodes, its arguments before ``--ros-args``).

    One plan for both ways to start a run: this launcher (``python -m platoon_nodes.<executable>``) and, on a
    ROS 2 install, ``launch/platoon.launch.py`` (launch_ros Nodes of the same executables).
    """
    plan = [("supervisor", ["--namespace", namespace])] if supervisor else []
    vehicle = ["--namespace", namespace, "--thread-priority", str(thread_priority)]
    plan += [("vehicle", ["--indices", f"{group[0]}-{group[-1]}", *vehicle]) for group in split(indices, processes)]
    return plan


def realtime_priority(args: argparse.Namespace, config: RunConfig) -> int:
    """The vehicles' SCHED_FIFO priority: the flag's in realtime mode where permitted (else 0, said once), 0 in lockstep."""
    if config.mode != Mode.REALTIME or not args.thread_priority:
        return 0
    refused = fifo_scheduling_refused(args.thread_priority)
    if refused is not None:
        print(f"spawn_platoon.py: warning: {refused}; the vehicles run under the default scheduler", file=sys.stderr)
        return 0
    return int(args.thread_priority)


def split(indices: list[int], parts: int) -> list[list[int]]:
    """Contiguous, nearly equal groups (neighbours share a process where possible)."""
    size, extra = divmod(len(indices), parts)
    groups, start = [], 0
    for part in range(parts):
        end = start + size + (1 if part < extra else 0)
        groups.append(indices[start:end])
        start = end
    return groups
