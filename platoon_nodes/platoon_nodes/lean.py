"""Node construction shared by the platoon nodes.

The nodes are "lean": no parameter services, no rosout publisher, no type
description service. Each of those adds endpoints to discover; measured here,
they make the discovery of 60 processes ten times slower. Parameters still come
from ``--ros-args -p`` and params files.

``PLATOON_FULL_NODES=1`` (or true, yes, on) in the environment
(``spawn_platoon.py --full-nodes``) makes them full nodes, for ``ros2 param``,
``ros2 interface`` and rqt_console.
"""

from __future__ import annotations

import os
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from platoon_core.common.errors import ParameterError
from platoon_nodes.environment import full_nodes


def lean_node(name: str, namespace: str, **kwargs: Any) -> Node:
    full = full_nodes(os.environ)  # checked before any node starts (environment.ros_environment)
    overrides = [Parameter("start_type_description_service", value=full)]
    return Node(
        name,
        namespace=namespace,
        enable_rosout=full,
        start_parameter_services=full,
        parameter_overrides=overrides,
        automatically_declare_parameters_from_overrides=False,
        **kwargs,
    )


def _coerce(name: str, value: Any, default: Any) -> Any:
    """The value in the default's type; an integer is a valid float (``-p hp:=1``)."""
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, list) and isinstance(value, list):
        return [_coerce(name, item, default[0]) for item in value] if default else value
    if type(value) is not type(default):
        raise ParameterError(name, f"must be of type {type(default).__name__}, got {value!r}")
    return value


def declare(node: Node, values: dict[str, Any]) -> dict[str, Any]:
    """Declare parameters with defaults and return their values, checked against the defaults' types.

    Dynamic typing lets a params file say ``hp: 1`` for a float; anything else of
    the wrong type is a ParameterError that names the parameter, not a traceback.
    """
    dynamic = ParameterDescriptor(dynamic_typing=True)
    return {name: _coerce(name, node.declare_parameter(name, default, dynamic).value, default) for name, default in values.items()}
