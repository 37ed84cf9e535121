"""The one YAML loader of every file the tools read (metadata.yaml, params files, QoS override files), and the
one writer of the YAML a bag holds.

Safe types only, and a mapping that gives a key twice is refused (PyYAML keeps the last value silently, so a
params file saying ``hp`` twice would run with whichever came last). What is written has no anchors and aliases
(``&id001``, ``*id001``): rosbag2 writes each value out, and a reader that is not PyYAML need not resolve them.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from platoon_core.common.errors import ParameterError

#: libyaml's parser where PyYAML has it: the metadata of a 100-vehicle bag took 2 s to read with the pure Python one.
_LOADER: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: libyaml's emitter where PyYAML has it: the supervisor rewrites metadata.yaml every second, and the pure
#: Python emitter took a tenth of its time with 100 topics.
_DUMPER: type[yaml.SafeDumper] = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping of YAML text that gives one key twice: which value was meant is not known."""

    def __init__(self, key: object, node: yaml.Node, first: yaml.Node) -> None:
        super().__init__(None, None, f"found duplicate key {key!r}", node.start_mark)
        self.key = key
        self.line = node.start_mark.line + 1
        self.first_line = first.start_mark.line + 1

    def __str__(self) -> str:
        return f"the key {self.key!r} is given twice, at line {self.first_line} and at line {self.line}"


class _UniqueKeyLoader(_LOADER):  # type: ignore[misc,valid-type]
    """The safe loader, refusing a mapping with a duplicate key (PyYAML keeps the last one silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, yaml.Node] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # `<<: *base`: merged keys may be overridden
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.setdefault(key, key_node)
            except TypeError:  # an unhashable key: the constructor below refuses it
                continue
            if first is not key_node:
                raise DuplicateKeyError(key, key_node, first)
        return super().construct_mapping(node, deep)


def read_mapping(path: str | Path, argument: str, what: str) -> dict[Any, Any]:
    """The mapping the YAML file ``path`` holds; what is wrong with it is a ParameterError naming ``argument`` and the
    file. ``what`` says what the mapping maps, for the error."""
    try:
        data = load_yaml(Path(path).read_text())
    except OSError as error:
        raise ParameterError(argument, f"cannot read {path}: {error.strerror}") from error
    except UnicodeDecodeError as error:
        raise ParameterError(argument, f"{path} is not UTF-8 text (byte {error.start}): a YAML file is expected") from error
    except DuplicateKeyError as error:
        raise ParameterError(argument, f"{path}: {error}") from error
    except yaml.YAMLError as error:
        raise ParameterError(argument, f"{path} is not valid YAML: {error}") from error
    if not isinstance(data, Mapping):
        raise ParameterError(argument, f"{path} must hold a mapping of {what}")
    return dict(data)


def load_yaml(text: str) -> Any:
    """The data of YAML text (safe types only), a duplicate key refused (DuplicateKeyError, a YAMLError): the
    one loader of every YAML file the tools read (metadata.yaml, params files, QoS override files)."""
    return yaml.load(text, Loader=_UniqueKeyLoader)


class _PlainDumper(_DUMPER):  # type: ignore[misc,valid-type]
    """The safe dumper, writing a value referenced twice twice (no anchor and alias)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def dump_yaml(data: Any) -> str:
    """YAML text of ``data`` (block style, keys in the given order, no anchors), as a bag's YAML is written."""
    return yaml.dump(data, Dumper=_PlainDumper, sort_keys=False)
