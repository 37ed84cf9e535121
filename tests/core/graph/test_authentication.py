"""The run key: a file only its owner reads, HMAC-SHA256 tags, and a clear refusal of any other file."""

from __future__ import annotations

import hashlib
import hmac
import os
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.graph.authentication import TAG_SIZE, RunKey, RunKeyError, new_key_command, read_key
from tests.fuzzing import budget


def test_a_written_key_is_read_back_and_tags_as_rfc_2104_says(tmp_path: Path) -> None:
    key = RunKey(bytes(range(32)))
    key.write(tmp_path / "run.key")
    assert (tmp_path / "run.key").stat().st_mode & 0o777 == 0o600
    again = read_key(tmp_path / "run.key")
    expected = hmac.new(bytes(range(32)), b"payload", hashlib.sha256).digest()[:TAG_SIZE]
    assert key.tag(b"payload") == again.tag(b"payload") == expected
    assert again.authentic(b"payload" + expected) and not again.authentic(b"payload" + bytes(TAG_SIZE))
    assert "secret" in repr(again) and bytes(range(32)).hex() not in repr(again)


def test_the_shell_command_the_messages_show_writes_a_key_the_tools_read(tmp_path: Path) -> None:
    target = tmp_path / "made.key"
    assert os.system(new_key_command(target)) == 0
    read_key(target)


@pytest.mark.parametrize(
    ("mode", "text", "says"),
    [
        (0o644, "ab" * 32, "mode 0644 lets others read it"),
        (0o640, "ab" * 32, "chmod 600"),
        (0o600, "ab" * 31, "not a run key (64 hexadecimal digits"),
        (0o600, "zz" * 32, "not a run key"),
        (0o600, "", "not a run key"),
    ],
)
def test_a_key_file_others_may_read_or_that_holds_no_key_is_refused(tmp_path: Path, mode: int, text: str, says: str) -> None:
    path = tmp_path / "run.key"
    path.write_text(text)
    path.chmod(mode)
    with pytest.raises(RunKeyError, match=says.replace("(", r"\(")):
        read_key(path)


def test_a_missing_file_and_a_directory_are_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(RunKeyError, match=r"missing\.key: no such file"):
        read_key(tmp_path / "missing.key")
    (tmp_path / "dir").mkdir(mode=0o700)
    with pytest.raises(RunKeyError, match="dir: not a file"):
        read_key(tmp_path / "dir")


@budget(100)
@given(content=st.binary(max_size=300))
def test_no_bytes_in_a_key_file_raise_anything_but_a_refusal_or_give_a_short_key(
    tmp_path_factory: pytest.TempPathFactory, content: bytes
) -> None:
    path = tmp_path_factory.mktemp("keys") / "run.key"
    path.write_bytes(content)
    path.chmod(0o600)
    try:
        key = read_key(path)
    except RunKeyError as error:
        assert str(path) in str(error)
    else:
        assert len(bytes.fromhex(content.decode().strip())) == 32 and key.tag(b"") != bytes(TAG_SIZE)
