"""The tools' one YAML loader: safe types only, a key given twice in a mapping refused with its lines, and what
would exhaust the machine (an alias bomb, a file too large) refused before it is built."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.bag.file import BagError, read_metadata
from platoon_core.bag.writer import dump_yaml
from platoon_core.common import yamltext
from platoon_core.common.errors import ParameterError
from platoon_core.common.yamltext import DuplicateKeyError, load_yaml
from platoon_core.model.params import PlatoonParams, read_params_file
from platoon_core.model.topologies import parse_topology
from tests.fuzzing import budget

KEYS = ["N", "hp", "hd", "r", "a", "m", "spacing"]


@budget(200)
@given(keys=st.lists(st.sampled_from(KEYS), min_size=1, max_size=10), nested=st.booleans())
def test_a_mapping_that_gives_a_key_twice_is_refused_naming_the_key_and_both_lines(keys: list[str], nested: bool) -> None:
    lines = [f"  {key}: {n}" if nested else f"{key}: {n}" for n, key in enumerate(keys)]
    text = "\n".join(["outer:", *lines] if nested else lines) + "\n"
    first: dict[str, int] = {}
    repeated = None
    for line, key in enumerate(keys, start=2 if nested else 1):
        if key in first:
            repeated = (key, first[key], line)
            break
        first[key] = line
    if repeated is None:
        data = load_yaml(text)
        assert (data["outer"] if nested else data) == {key: n for n, key in enumerate(keys)}
        return
    with pytest.raises(DuplicateKeyError) as refused:
        load_yaml(text)
    key, first_line, line = repeated
    assert (refused.value.key, refused.value.first_line, refused.value.line) == repeated
    assert str(refused.value) == f"the key {key!r} is given twice, at line {first_line} and at line {line}"
    assert isinstance(refused.value, yaml.YAMLError), "every reader's YAML error handling catches it"


def test_keys_equal_as_values_are_one_key_and_merged_keys_may_be_overridden() -> None:
    with pytest.raises(DuplicateKeyError, match="given twice, at line 1 and at line 2"):
        load_yaml("hp: 1\n'hp': 2\n")
    with pytest.raises(DuplicateKeyError):
        load_yaml("1: a\n1.0: b\n")
    assert load_yaml("base: &b {hp: 1, hd: 0}\nrun:\n  <<: *b\n  hp: 2\n")["run"] == {"hp": 2, "hd": 0}
    with pytest.raises(yaml.YAMLError, match="unhashable"):
        load_yaml("? [1]\n: 2\n")
    with pytest.raises(yaml.YAMLError):
        load_yaml("!!python/object:os.system {}\n")


def test_a_params_file_that_gives_a_key_twice_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text("N: 3\nhp: 0.5\nhd: 0.1\nhp: 0.2\n")
    with pytest.raises(ParameterError) as refused:
        PlatoonParams.from_yaml(path)
    assert refused.value.name == "params"
    assert refused.value.reason == f"{path}: the key 'hp' is given twice, at line 2 and at line 4"


def test_a_metadata_yaml_that_gives_a_key_twice_is_no_readable_metadata(tmp_path: Path) -> None:
    info = {"version": 9, "storage_identifier": "mcap", "message_count": 3}
    text = dump_yaml({"rosbag2_bagfile_information": info}) + "  message_count: 4\n"
    (tmp_path / "metadata.yaml").write_text(text)
    with pytest.raises(BagError, match=r"metadata\.yaml .*the key 'message_count' is given twice, at line 4 and at line 5"):
        read_metadata(tmp_path)


def alias_bomb(levels: int, width: int = 10) -> str:
    """Each level a list of ``width`` aliases of the one before: ``width ** levels`` scalars in a few hundred bytes."""
    names = [f"l{k}" for k in range(levels + 1)]
    lines = [f"{names[0]}: &{names[0]} [{', '.join(['x'] * width)}]"]
    lines += [f"{names[k]}: &{names[k]} [{', '.join([f'*{names[k - 1]}'] * width)}]" for k in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


def test_an_alias_bomb_is_refused_before_anything_is_built(tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb(9))
    assert len(path.read_bytes()) < 600  # for 10^10 scalars
    with pytest.raises(ParameterError) as refused:
        read_params_file(path)
    assert refused.value.name == "params" and "once its aliases are expanded" in refused.value.reason and str(path) in refused.value.reason


@budget(40)
@given(st.integers(1, 4), st.integers(1, 6))
def test_aliases_within_the_bound_load_as_pyyaml_loads_them(levels: int, width: int) -> None:
    text = alias_bomb(levels, width)
    assert load_yaml(text) == yaml.safe_load(text)


def test_the_expansion_counts_every_value_an_alias_stands_for(monkeypatch: pytest.MonkeyPatch) -> None:
    text = alias_bomb(3, 10)  # 10 + 100 + 1000 + 10000 scalars, and the lists holding them
    monkeypatch.setattr(yamltext, "MAX_YAML_NODES", 11_000)
    with pytest.raises(yamltext.YamlTooLargeError):
        load_yaml(text)
    monkeypatch.setattr(yamltext, "MAX_YAML_NODES", 13_000)
    assert len(load_yaml(text)["l3"]) == 10


@pytest.mark.parametrize("reader", ["params", "topology"])
def test_an_input_file_beyond_the_size_limit_is_refused_unread(tmp_path: Path, reader: str) -> None:
    path = tmp_path / "large.yaml"
    path.write_text("spacing: [" + ",".join(["1.0"] * (yamltext.MAX_INPUT_BYTES // 4 + 1)) + "]\n")
    with pytest.raises(ParameterError) as refused:
        read_params_file(path) if reader == "params" else parse_topology(str(path))
    assert refused.value.name == reader and "larger than 4 MiB" in refused.value.reason
