"""Every number in the reproduction reports' text comes from their results JSON (issue 23).

Each report renders its Markdown from its JSON as written; these tests check, on the committed
files and without re-running any detector (well under a second each):

* the committed Markdown is what the generator renders from the committed JSON (so the text
  holds nothing the JSON does not determine, up to the generator's code);
* no number of the text survives a perturbation of every number of the JSON
  (:func:`baselines.common.provenance.unsourced_numbers`): a number typed into a template
  would, and is reported with its line;
* the check does catch a hand-typed number.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from baselines.common.provenance import PROSE_NUMBER, perturbed, prose, unsourced_numbers
from baselines.common.reporting import mask_wall_time
from baselines.dynamic_nn import report as dynamic_nn_report
from baselines.nnarx import report as nnarx_report
from baselines.report import RESULTS_DIR

#: report prefix -> (Markdown renderer of the parsed JSON, the report's whitelist).
REPORTS: dict[str, tuple[Callable[[dict[str, Any]], str], tuple[str, ...]]] = {
    "nnarx": (lambda result: nnarx_report.markdown(result, 0.0), nnarx_report.PROVENANCE_WHITELIST),
    "dynamic_nn": (
        lambda result: dynamic_nn_report.markdown(result, 0.0),
        dynamic_nn_report.PROVENANCE_WHITELIST,
    ),
}


def committed(report: str) -> dict[str, Any]:
    return json.loads((RESULTS_DIR / f"{report}.json").read_text())


@pytest.mark.parametrize("report", REPORTS)
def test_the_committed_markdown_is_rendered_from_the_committed_json(report):
    render, _ = REPORTS[report]
    text = (RESULTS_DIR / f"{report}.md").read_text()
    assert mask_wall_time(render(committed(report))) == mask_wall_time(text)


@pytest.mark.parametrize("report", REPORTS)
def test_every_number_of_the_text_comes_from_the_json(report):
    render, whitelist = REPORTS[report]
    assert unsourced_numbers(render, committed(report), whitelist) == []


@pytest.mark.parametrize("report", REPORTS)
def test_a_hand_typed_number_is_caught(report):
    """The review's example ("converged to 4 digits"), a hand-typed copy of a measured value
    (what the old dynamic_nn text did with r_fd), and a number typed into a table cell."""
    render, whitelist = REPORTS[report]
    result = committed(report)
    first_table_row = render(result).split("\n|---")[1].split("\n")[1]

    def with_typed(r: dict[str, Any]) -> str:
        text = render(r)
        text = text.replace("## ", "The training converged to 4 digits; r_fd = 0.0394.\n\n## ", 1)
        row = text.split("\n|---")[1].split("\n")[1]
        return text.replace(row, row.replace("|", "| 137 |", 1), 1)

    found = unsourced_numbers(with_typed, result, whitelist)
    assert [f.split(" in ")[0].split(": ")[1] for f in found] == ["4", "0.0394", "137"], found
    assert first_table_row  # the row the test types into exists


def test_perturbation_changes_every_number_and_nothing_else():
    obj = {
        "a": [0.0, -0.0297, 1e-12, 2.5, -2.081],
        "b": 3,
        "c": True,
        "d": None,
        "e": "x 1",
        "fault_class": 4,
    }
    p = perturbed(obj)
    assert all(x != y for x, y in zip(obj["a"], p["a"], strict=True))
    # No fixed point (x -> 1.37 x + 0.77 alone has one at -2.08), and every value moves by
    # at least 0.77, so that even a value printed as an integer changes.
    assert all(abs(x - y) >= 0.77 for x, y in zip(obj["a"], p["a"], strict=True))
    assert not math.isclose(perturbed(-2.081), -2.081, abs_tol=0.5)
    assert (p["b"], p["c"], p["d"], p["e"], p["fault_class"]) == (4, True, None, "x 1", 4)


def test_prose_skips_code_identifiers_and_references():
    text = (
        "See `weights/paper/x_2.json` and\n```\nx = 3\n```\nTable 2, eq. (27), Figs. 1-2 a/b, "
        "§IV.C.1: NN1 and f11 at k-1, w (1/V), m^2 but 5 here.\n"
        "Regeneration wall time: 12 s."
    )
    assert [m.group() for m in PROSE_NUMBER.finditer(prose(text))] == ["5"]


def test_the_readme_summary_is_the_committed_results() -> None:
    """The README's reports block is what ``python -m baselines.report --readme`` writes from
    the committed results JSON (no hand-typed count)."""
    from baselines.report import SUMMARY_BEGIN, SUMMARY_END, replace_summary, summary_markdown

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    assert SUMMARY_BEGIN in readme and SUMMARY_END in readme
    assert replace_summary(readme, summary_markdown()) == readme
