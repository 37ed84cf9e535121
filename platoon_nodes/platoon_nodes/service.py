"""service: call a ROS 2 service, and list the graph's services, as ros2cli's ``ros2 service`` does.

    service list [-t]                          the services on the graph (and their types)
    service call SERVICE TYPE ['YAML'] [-r HZ]  fill the request from YAML, call, print the response

ros2cli is not on PyPI; this is its output, so that the README's commands for the player (``/rosbag2_player/...``)
run here as they do on a real install.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import time
from collections.abc import Callable
from typing import Any

import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from platoon_core.cli.argtypes import positive
from platoon_nodes.message_text import is_message
from platoon_nodes.process import Stop, run_tool

#: A leading underscore hides the tool's own node, as ros2cli's are hidden.
TOOL_NODE = "_platoon_service"


class FieldError(ValueError):
    """A value the request has no field for, or one of the wrong type."""


def service_class(text: str) -> Any:
    """'pkg/srv/Name' (or 'pkg/Name') to the generated service class; ValueError if it is none."""
    parts = text.split("/")
    if len(parts) == 2:
        parts = [parts[0], "srv", parts[1]]
    try:
        kind = getattr(importlib.import_module(".".join(parts[:-1])), parts[-1])
        kind.Request, kind.Response  # noqa: B018 - a service has both
    except (AttributeError, ImportError, ValueError) as error:
        raise ValueError(f"{text!r} is not a service type that is installed ({error})") from error
    return kind


def fill(message: Any, values: Any, where: str = "", stamps: list[Callable[[Any], None]] | None = None) -> None:
    """Set ``message``'s fields from a YAML mapping, nested messages too, as rosidl_runtime_py's set_message_fields.

    With ``stamps`` (ros2 topic pub's expand_header_auto and expand_time_now), a Time field given as ``now`` or a
    Header given as ``auto`` is stamped at each publication: a setter of it goes to ``stamps``."""
    if values is None:
        return
    if not isinstance(values, dict):
        raise FieldError(f"{where or 'the request'}: expected a mapping of fields, got {values!r}")
    types = message.get_fields_and_field_types()
    for name, value in values.items():
        path = f"{where}.{name}" if where else str(name)
        if not isinstance(name, str) or name not in types:
            raise FieldError(f"{path}: {type(message).__name__} has no such field")
        current = getattr(message, name)
        if stamps is not None and (types[name], value) in (("builtin_interfaces/Time", "now"), ("std_msgs/Header", "auto")):
            stamps.append(functools.partial(_stamp, current if types[name] == "builtin_interfaces/Time" else current.stamp))
            continue
        if is_message(current):
            fill(current, value, path, stamps)
            continue
        kind = types[name]
        element = kind.removeprefix("sequence<").removesuffix(">").split("[")[0]
        try:
            converted = [_scalar(element, v) for v in value] if kind != element else _scalar(kind, value)
            setattr(message, name, converted)
        except (AssertionError, TypeError, ValueError) as error:
            raise FieldError(f"{path}: {value!r} does not fit the field of type {kind} ({error})") from error


#: The ROS field types of numbers, as get_fields_and_field_types names them.
FLOATS = ("float", "double")
INTEGERS = ("int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "byte", "octet", "char")


def _stamp(stamp: Any, now: Any) -> None:
    """Set a builtin_interfaces/Time field to ``now``."""
    stamp.sec, stamp.nanosec = now.sec, now.nanosec


def _scalar(kind: str, value: Any) -> Any:
    """A YAML value for a field of ``kind``, converted as set_message_fields converts it (2 for a double is 2.0)."""
    if kind in FLOATS + INTEGERS and (isinstance(value, bool) or not isinstance(value, int | float)):
        raise TypeError(f"a number is needed, got {type(value).__name__}")
    if kind in FLOATS:
        return float(value)
    if kind in INTEGERS:
        if not float(value).is_integer():
            raise ValueError("an integer is needed")
        return int(value)
    if kind == "boolean" and not isinstance(value, bool):
        raise TypeError(f"true or false is needed, got {type(value).__name__}")
    if kind.startswith("string") and not isinstance(value, str):
        raise TypeError(f"a string is needed, got {type(value).__name__}")
    return value


def command_call(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace, stop: Stop) -> int:
    kind = service_class(args.service_type)
    request = kind.Request()
    try:
        fill(request, yaml.safe_load(args.values))
    except (FieldError, yaml.YAMLError) as error:
        raise SystemExit(f"service: error: argument values: failed to populate field: {error}") from None
    client: Any = node.create_client(kind, args.service_name)
    if not client.service_is_ready():
        print("waiting for service to become available...", flush=True)
        while not client.wait_for_service(timeout_sec=0.1):
            if stop:
                return 130
    while not stop:
        print(f"requester: making request: {request!r}\n", flush=True)
        started = time.monotonic()
        future = client.call_async(request)
        while not (future.done() or stop):
            executor.spin_once(timeout_sec=0.1)
        if stop:
            break
        print(f"response:\n{future.result()!r}\n", flush=True)
        if args.rate is None:
            return 0
        time.sleep(max(started + 1.0 / args.rate - time.monotonic(), 0.0))
    return 130


def command_list(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace) -> int:
    end = time.monotonic() + args.spin_time
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    for name, types in sorted(node.get_service_names_and_types()):
        hidden = any(part.startswith("_") for part in name.split("/"))  # as ros2cli hides them (its own, here)
        if not hidden or args.include_hidden_services:
            print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="service", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    call = commands.add_parser("call", help="call a service")
    call.add_argument("service_name", help="name of the service (e.g. /rosbag2_player/pause)")
    call.add_argument("service_type", help="its type (e.g. rosbag2_interfaces/srv/Pause)")
    call.add_argument("values", nargs="?", default="{}", help="the request's fields in YAML (e.g. '{num_messages: 100}')")
    call.add_argument("-r", "--rate", type=positive(float), default=None, metavar="N", help="repeat the call at N Hz")
    listing = commands.add_parser("list", help="the services on the graph")
    listing.add_argument("-t", "--show-types", action="store_true")
    listing.add_argument("--include-hidden-services", action="store_true", help="hidden services (a leading underscore) too")
    listing.add_argument("--spin-time", type=positive(float), default=1.5, help="seconds to let discovery run (default 1.5)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "call":
        try:
            service_class(args.service_type)
        except ValueError as error:
            parser.error(f"argument service_type: {error}")

    def command(node: Node, executor: SingleThreadedExecutor, stop: Stop) -> int:
        return command_call(node, executor, args, stop) if args.command == "call" else command_list(node, executor, args)

    return run_tool("service.py", TOOL_NODE, command)
