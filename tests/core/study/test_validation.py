"""The validation table: every published result holds, and the documentation's table is what the code computes."""

from __future__ import annotations

import pytest

from platoon_core.study import validation
from tests.helpers import ROOT


@pytest.fixture(scope="module")
def table() -> list[validation.Row]:
    return validation.rows()


def test_every_published_result_holds(table: list[validation.Row]) -> None:
    assert [row.result for row in table if not row.holds] == []


def test_the_documentation_s_table_is_the_one_computed(table: list[validation.Row]) -> None:
    page = (ROOT / "docs" / "validation.md").read_text()
    assert validation.markdown(table) in page, "regenerate it: python scripts/theory.py validation --write docs/validation.md"


def test_each_row_names_a_test_that_exists(table: list[validation.Row]) -> None:
    for row in table:
        path, _, name = row.test.partition("::")
        assert f"def {name}(" in (ROOT / path).read_text(), row.test


def test_the_section_is_replaced_between_its_markers_only() -> None:
    text = f"before\n{validation.BEGIN}\nold\n{validation.END}\nafter\n"
    assert validation.replace_section(text, "NEW") == "before\nNEW\nafter\n"
    with pytest.raises(ValueError, match="no generated validation section"):
        validation.replace_section("no markers", "NEW")


def test_every_law_s_head_to_tail_ratio_is_within_the_theory_s_gain() -> None:
    """Each law of the catalogue, run at N = 20: the measured ratio never exceeds the theory's gain, and the link's
    delay (10 steps of 0.01 s on Ploeg's fed-forward input) raises both."""
    ratios = {label: (ratio, bound) for label, ratio, bound in validation.head_to_tail_ratios()}
    assert {label.split()[0] for label in ratios} == {"bidirectional", "acc", "linear", "path", "ploeg"}
    for label, (ratio, bound) in ratios.items():
        assert 0 <= ratio <= bound * 1.01, label
    (delayed,) = (label for label in ratios if "θ" in label)
    assert ratios[delayed][0] > 10 * ratios["ploeg pf"][0] and ratios[delayed][1] > ratios["ploeg pf"][1]
