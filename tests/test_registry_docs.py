"""The README's lists of algorithm and trigger names are the registries' (in order).

A new algorithm or rule fails this test until the README names it; a removed
one fails it until the README drops it.
"""

import re
from pathlib import Path

from tlqr_drake.core.algorithms import ALGORITHMS, Replan
from tlqr_drake.core.triggers import TRIGGERS

ROOT = Path(__file__).resolve().parents[1]


def _names_after(text: str, lead: str, stop: str) -> list[str]:
    """The backticked names between ``lead`` and the first ``stop`` after it."""
    start = text.index(lead) + len(lead)
    return re.findall(r"`([^`]+)`", text[start:text.index(stop, start)])


def test_readme_lists_every_algorithm_and_trigger_of_the_registries():
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert _names_after(readme, "Algorithms (registry `tlqr_drake/core/algorithms.py`):",
                        "; on a team") == list(ALGORITHMS)
    assert _names_after(readme, "Triggers (registry `tlqr_drake/core/triggers.py`):",
                        ", each with") == list(TRIGGERS)


def test_architecture_names_each_replan_setting_as_the_registry_spells_it():
    page = " ".join((ROOT / "docs" / "architecture.md").read_text().split())
    assert _names_after(page, "`replan` (", ":") == [str(r) for r in Replan]


def test_no_module_compares_an_algorithm_s_replan_setting_with_a_string():
    sources = [*(ROOT / "tlqr_drake").rglob("*.py"), *(ROOT / "tests").glob("*.py")]
    spelled = re.compile(r"\.replan\s*[!=]=\s*[\"']")
    offenders = [str(p.relative_to(ROOT)) for p in sources if spelled.search(p.read_text())]
    assert offenders == []


def test_the_trigger_page_lists_the_registry_s_rules_in_its_yaml_and_its_table():
    page = (ROOT / "docs" / "triggers.md").read_text()
    comment = re.search(r"^\s*rule: \S+\s+# (.+)$", page, re.MULTILINE).group(1)
    assert [name.strip() for name in comment.split("|")] == list(TRIGGERS)
    table = page[page.index("| rule | fires when | threshold |"):]
    rows = re.findall(r"^\| `([^`]+)` \|", table.split("\n\n")[0], re.MULTILINE)
    assert rows == list(TRIGGERS)
