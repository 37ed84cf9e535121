"""The validation table: every published result holds, and the README's table is what the code computes."""

from __future__ import annotations

import pytest

from platoon_core.study import validation
from tests.helpers import ROOT


@pytest.fixture(scope="module")
def table() -> list[validation.Row]:
    return validation.rows()


def test_every_published_result_holds(table: list[validation.Row]) -> None:
    assert [row.result for row in table if not row.holds] == []


def test_the_readme_s_table_is_the_one_computed(table: list[validation.Row]) -> None:
    readme = (ROOT / "README.md").read_text()
    assert validation.markdown(table) in readme, "regenerate it: python scripts/theory.py validation --write README.md"


def test_each_row_names_a_test_that_exists(table: list[validation.Row]) -> None:
    for row in table:
        path, _, name = row.test.partition("::")
        assert f"def {name}(" in (ROOT / path).read_text(), row.test


def test_the_section_is_replaced_between_its_markers_only() -> None:
    text = f"before\n{validation.BEGIN}\nold\n{validation.END}\nafter\n"
    assert validation.replace_section(text, "NEW") == "before\nNEW\nafter\n"
    with pytest.raises(ValueError, match="no generated validation section"):
        validation.replace_section("no markers", "NEW")
