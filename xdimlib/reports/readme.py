"""The README's results table, rendered from the committed Table V (``figures/table5.csv``) between two markers, so
that no number in it is typed: ``python -m xdimlib.reports.readme`` writes it, ``--check`` says whether it is current."""

from __future__ import annotations

import argparse
import sys

import pandas as pd

from ..core.budgets import project_root
from ..imitation.methods import method_setting
from ..pipeline.grids import TABLE4_JOINTS
from .tables import read_table_csv

BEGIN, END = "<!-- results-table:begin -->", "<!-- results-table:end -->"
ROWS = (("gail+shaping+mmd", "sa", "the paper's best in its Table I: GAIL+StateShaping+MMD"),
        ("gwil+raw", "—", "prior art: GWIL (Fickinger et al.)"),
        ("gail+gate", "sa+ta", "beyond the paper: the learned gate, TA among the negatives"),
        ("gail+common", "ta", "beyond the paper: GAIL on the common dims, TA as the negatives"))
"""The rows shown: (method, negatives, what it is), each with the action prior c = 1 on every pair the table holds;
the registry gives each its setting (``method_setting``)."""


def results_table(table5: pd.DataFrame) -> str:
    """Markdown: a row per method of ``ROWS``, a column per pair, each cell 'r_z ± 95 % interval (final distance)'."""
    held = set(zip(table5["expert_joints"], table5["agent_joints"]))
    joints = [(L, M) for L, M in TABLE4_JOINTS if (L, M) in held]  # the pairs the table holds, in Table IV's order
    pairs = [f"{L} → {M}" for L, M in joints]
    lines = ["| setting | method | " + " | ".join(pairs) + " |", "|---|---|" + "---|" * len(pairs)]
    for method, negatives, what in ROWS:
        cells = []
        for L, M in joints:
            row = table5[(table5["method"] == method) & (table5["negatives"] == negatives)
                         & (table5["expert_joints"] == L) & (table5["agent_joints"] == M)
                         & (table5["action_prior"].astype(str) == "1.0")]
            if len(row) != 1:
                raise ValueError(f"Table V has {len(row)} rows of {method} ({negatives}) on {L} → {M}, expected one")
            r = row.iloc[0]
            cells.append(f"{r['ratio_zero_mean']:.2f} ± {r['ratio_zero_ci95']:.2f} ({r['final_distance_mean']:.3f})")
        lines.append(f"| {method_setting(method)} | {what} | " + " | ".join(cells) + " |")
    seeds = sorted({int(s) for s in table5["seeds"][table5["method"].notna()]})
    return "\n".join(lines + ["", f"r_z ± 95 % interval over {', '.join(map(str, seeds))} seeds (final distance); "
                              f"the target is r_z ≥ 0.8 and distance ≤ 0.05."])


def rendered(readme: str, table5: pd.DataFrame) -> str:
    """The README's text with the results table between its markers rendered anew."""
    if readme.count(BEGIN) != 1 or readme.count(END) != 1 or readme.index(BEGIN) > readme.index(END):
        raise ValueError(f"the README must hold the markers {BEGIN} and {END} once each, in that order")
    head, rest = readme.split(BEGIN)
    return f"{head}{BEGIN}\n{results_table(table5)}\n{END}{rest.split(END, 1)[1]}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m xdimlib.reports.readme", description=__doc__)
    parser.add_argument("--check", action="store_true", help="exit 1 if the README's table is not the rendered one")
    args = parser.parse_args(argv)
    readme, table5 = project_root() / "README.md", project_root() / "figures" / "table5.csv"
    text = rendered(readme.read_text(), read_table_csv(table5))
    if args.check:
        current = text == readme.read_text()
        print(f"{readme}: the results table is {'current' if current else f'not what {table5} renders'}")
        return 0 if current else 1
    readme.write_text(text)
    print(f"{readme}: results table rendered from {table5}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
