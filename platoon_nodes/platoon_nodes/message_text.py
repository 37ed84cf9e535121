"""Messages as ``ros2 topic echo`` prints them: YAML (block style by default) or comma-separated values.

rosidl_runtime_py, whose message_to_yaml and message_to_csv ros2cli uses, is not on PyPI; these follow its rules
(rosidl_runtime_py/convert.py): fields in declaration order, strings, bytes and sequences longer than
``truncate_length`` cut with ``'...'``, ``no_arr`` and ``no_str`` replace arrays and strings by a description,
and the YAML comes from PyYAML with ``width=sys.maxsize`` and ``default_flow_style=flow_style``.
"""

from __future__ import annotations

import array
import sys
from collections import OrderedDict
from typing import Any

import numpy as np
import yaml
from rosidl_parser import definition

#: ros2 topic echo's --truncate-length default.
DEFAULT_TRUNCATE_LENGTH = 128
_SEQUENCES = (list, tuple, array.array, np.ndarray)


class _Dumper(yaml.Dumper):
    """PyYAML's Dumper with OrderedDict as a plain mapping, as rosidl_runtime_py registers it."""


_Dumper.add_representer(
    OrderedDict, lambda dumper, data: dumper.represent_mapping("tag:yaml.org,2002:map", list(data.items()), flow_style=None)
)


def is_message(value: Any) -> bool:
    return hasattr(value, "get_fields_and_field_types") and hasattr(value, "SLOT_TYPES")


def _type_name(value_type: Any) -> str:
    if isinstance(value_type, definition.BasicType):
        return str(value_type.typename)
    if isinstance(value_type, definition.AbstractString):
        return "string"
    if isinstance(value_type, definition.AbstractWString):
        return "wstring"
    if isinstance(value_type, definition.NamedType):
        return str(value_type.name)
    if isinstance(value_type, definition.NamespacedType):
        return "/".join(value_type.namespaced_name())
    return "unknown"


def _array_info(value: Any, field_type: Any) -> str:
    name = _type_name(field_type.value_type)
    if isinstance(field_type, definition.Array):
        return f"<array type: {name}[{field_type.size}]>"
    if isinstance(field_type, definition.BoundedSequence):
        return f"<sequence type: {name}[{field_type.maximum_size}], length: {len(value)}>"
    if isinstance(field_type, definition.UnboundedSequence):
        return f"<sequence type: {name}, length: {len(value)}>"
    return "unknown"


def _fields(message: Any) -> list[tuple[str, Any]]:
    return list(zip(message.get_fields_and_field_types(), message.SLOT_TYPES))


def _value(value: Any, field_type: Any, truncate_length: int | None, no_arr: bool, no_str: bool) -> Any:
    if isinstance(value, bytes):
        cut = truncate_length is not None and len(value) > truncate_length
        return "".join(chr(c) for c in (value[:truncate_length] if cut else value)) + ("..." if cut else "")
    if isinstance(value, str):
        if no_str:
            return f"<string length: <{len(value)}>>"
        return value[:truncate_length] + "..." if truncate_length is not None and len(value) > truncate_length else value
    if isinstance(value, _SEQUENCES):
        kind = tuple if isinstance(value, tuple) else list
        if no_arr and field_type is not None:
            return _array_info(value, field_type)
        cut = truncate_length is not None and len(value) > truncate_length
        items = [_value(v, None, truncate_length, no_arr, no_str) for v in (value[:truncate_length] if cut else value)]
        return kind([*items, "..."] if cut else items)
    if isinstance(value, np.number):
        return value.item()
    if isinstance(value, (bool, float, int)):
        return value
    return message_to_ordereddict(value, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)


def message_to_ordereddict(
    message: Any, *, truncate_length: int | None = None, no_arr: bool = False, no_str: bool = False
) -> OrderedDict[str, Any]:
    """The message's fields, in order, as plain values."""
    return OrderedDict(
        (name, _value(getattr(message, name, None), field_type, truncate_length, no_arr, no_str)) for name, field_type in _fields(message)
    )


def message_to_yaml(
    message: Any, *, truncate_length: int | None = None, no_arr: bool = False, no_str: bool = False, flow_style: bool = False
) -> str:
    """The YAML document ros2 topic echo prints for ``message`` (without the ``---`` after it)."""
    data = message_to_ordereddict(message, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
    return str(yaml.dump(data, Dumper=_Dumper, allow_unicode=True, width=sys.maxsize, default_flow_style=flow_style))


def message_to_csv(message: Any, *, truncate_length: int | None = None, no_arr: bool = False, no_str: bool = False) -> str:
    """Every leaf field, depth first, separated by commas (ros2 topic echo --csv)."""

    def text(value: Any, field_type: Any = None) -> str:
        if isinstance(value, _SEQUENCES):
            if no_arr and field_type is not None:
                return _array_info(value, field_type)
            parts = []
            for i, item in enumerate(value):
                if truncate_length is not None and i >= truncate_length:
                    parts.append("...")
                    break
                parts.append(text(item))
            return ",".join(parts)
        if isinstance(value, (bool, bytes, float, int, str, np.number)):
            if no_str and isinstance(value, str):
                return f"<string length: <{len(value)}>>"
            if isinstance(value, bytes) and truncate_length is not None and len(value) > truncate_length:
                value = value[:truncate_length] + b"..."
            elif isinstance(value, str) and truncate_length is not None and len(value) > truncate_length:
                value = value[:truncate_length] + "..."
            return str(value)
        return message_to_csv(value, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)

    return ",".join(text(getattr(message, name), field_type) for name, field_type in _fields(message))
