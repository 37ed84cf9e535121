"""Node construction shared by the platoon nodes.

The nodes are "lean": no parameter services, no rosout publisher, no type
description service. Each of those adds endpoints to discover; measured here,
they make the discovery of 60 processes ten times slower. Parameters still come
from ``--ros-args -p`` and params files.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter


def lean_node(name: str, namespace: str, **kwargs: Any) -> Node:
    overrides = [Parameter("start_type_description_service", value=False)]
    return Node(
        name,
        namespace=namespace,
        enable_rosout=False,
        start_parameter_services=False,
        parameter_overrides=overrides,
        automatically_declare_parameters_from_overrides=False,
        **kwargs,
    )


def declare(node: Node, values: dict[str, Any]) -> dict[str, Any]:
    """Declare parameters with defaults and return their values."""
    return {name: node.declare_parameter(name, default).value for name, default in values.items()}
