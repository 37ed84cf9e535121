"""The one YAML loader of every file the tools read (metadata.yaml, params files, QoS override files), and the
one writer of the YAML a bag holds.

Safe types only, and a mapping that gives a key twice is refused (PyYAML keeps the last value silently, so a
params file saying ``hp`` twice would run with whichever came last). What is read is bounded in time and memory:
text beyond :data:`MAX_YAML_BYTES` is refused unread, and so is text whose aliases stand for more than
:data:`MAX_YAML_NODES` nodes once expanded (412 bytes of nested aliases stand for 10^10, and PyYAML would build
them all), counted on the parser's events before anything is built. What is written has no anchors and aliases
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


#: The largest YAML text a tool reads [bytes]: the metadata.yaml of a bag of the longest run (10 000 vehicles,
#: 20 005 topics) is about 14 MB (144 kB at N = 100).
MAX_YAML_BYTES = 32 * 1024 * 1024
#: The largest file of input a user gives (params, topology, QoS overrides) [bytes]: the params of 10 000 vehicles,
#: four lists of them, take under 1 MB.
MAX_INPUT_BYTES = 4 * 1024 * 1024
#: The most nodes a YAML text may stand for with its aliases expanded (its scalars, sequences and mappings).
MAX_YAML_NODES = 2_000_000


class YamlTooLargeError(yaml.YAMLError):
    """YAML text beyond what a tool reads: too many bytes, or aliases that stand for too many nodes."""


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


def read_yaml(path: str | Path, limit: int = MAX_INPUT_BYTES) -> Any:
    """The data of the YAML file ``path``, no more than ``limit`` bytes of it read (else a YamlTooLargeError)."""
    with open(path, "rb") as stream:
        text = stream.read(limit + 1)
    if len(text) > limit:
        raise YamlTooLargeError(f"is larger than {limit // (1024 * 1024)} MiB, the most a tool reads of such a file")
    return load_yaml(text.decode("utf-8"))


def read_mapping(path: str | Path, argument: str, what: str) -> dict[Any, Any]:
    """The mapping the YAML file ``path`` holds; what is wrong with it is a ParameterError naming ``argument`` and the
    file. ``what`` says what the mapping maps, for the error."""
    try:
        data = read_yaml(path)
    except YamlTooLargeError as error:
        raise ParameterError(argument, f"{path} {error}") from error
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
    one loader of every YAML file the tools read (metadata.yaml, params files, QoS override files). Text too long,
    or whose aliases stand for too many nodes, is a YamlTooLargeError (a YAMLError) before anything is built."""
    if len(text) > MAX_YAML_BYTES:
        raise YamlTooLargeError(f"is larger than {MAX_YAML_BYTES // (1024 * 1024)} MiB, the most a tool reads")
    if "*" in text:  # an alias may be there: count what it expands to
        _check_expansion(text)
    return yaml.load(text, Loader=_UniqueKeyLoader)


def _check_expansion(text: str) -> None:
    """Refuse text whose nodes, each alias counted as the whole node it names, exceed :data:`MAX_YAML_NODES`."""
    sizes: dict[str, int] = {}  # each anchor's expanded size
    open_nodes: list[list[Any]] = [[0, None]]  # [size so far, anchor] of each collection being read
    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, yaml.AliasEvent):
            open_nodes[-1][0] += sizes.get(event.anchor or "", 1)
        elif isinstance(event, yaml.ScalarEvent):
            open_nodes[-1][0] += 1
            if event.anchor:
                sizes[event.anchor] = 1
        elif isinstance(event, yaml.CollectionStartEvent):
            open_nodes.append([1, event.anchor])
        elif isinstance(event, yaml.CollectionEndEvent):
            size, anchor = open_nodes.pop()
            if anchor:
                sizes[anchor] = size
            open_nodes[-1][0] += size
        if open_nodes[-1][0] > MAX_YAML_NODES or sum(node[0] for node in open_nodes) > MAX_YAML_NODES:
            raise YamlTooLargeError(f"stands for more than {MAX_YAML_NODES} values once its aliases are expanded (an alias bomb?)")


class _PlainDumper(_DUMPER):  # type: ignore[misc,valid-type]
    """The safe dumper, writing a value referenced twice twice (no anchor and alias)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def dump_yaml(data: Any) -> str:
    """YAML text of ``data`` (block style, keys in the given order, no anchors), as a bag's YAML is written."""
    return yaml.dump(data, Dumper=_PlainDumper, sort_keys=False)
