"""The README's results table is what ``figures/table5.csv`` renders, and a Table V short of a row is named."""

from pathlib import Path

import pytest

from xdimlib.reports import readme
from xdimlib.reports.tables import read_table_csv

ROOT = Path(__file__).resolve().parent.parent


def test_the_readmes_results_table_is_rendered_from_the_committed_table_v():
    text = (ROOT / "README.md").read_text()
    assert readme.rendered(text, read_table_csv(ROOT / "figures" / "table5.csv")) == text, \
        "run python -m xdimlib.reports.readme"


def test_the_table_names_a_missing_row_and_a_readme_without_markers():
    table5 = read_table_csv(ROOT / "figures" / "table5.csv")
    short = table5[~((table5["method"] == "gail+gate") & (table5["expert_joints"] == 5) & (table5["agent_joints"] == 4))]
    with pytest.raises(ValueError, match="Table V has 0 rows of gail\\+gate \\(sa\\+ta\\) on 5 → 4, expected one"):
        readme.results_table(short)
    with pytest.raises(ValueError, match="must hold the markers"):
        readme.rendered("no markers here", table5)
