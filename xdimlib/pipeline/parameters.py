"""The notebooks' parameters and ``run_all.sh``'s pipeline flags, checked by the rules of ``core.options`` before any
work: ``python -m xdimlib.pipeline.parameters --jobs 4 --budget quick`` checks ``run_all.sh``'s flags."""

from __future__ import annotations

import argparse
import sys

from ..core import budgets, options
from ..core.options import OptionError
from ..imitation.methods import parse_method


def method(value: object, name: str = "method") -> str:
    """A method string the registry knows, e.g. 'gail+common'."""
    try:
        return parse_method(value).name  # type: ignore[arg-type]
    except ValueError as err:
        raise OptionError(f"{name}: {err}") from None


NOTEBOOK_RULES = {"budget": budgets.budget, "seeds": options.seeds, "jobs": options.jobs,
                  "results_dir": options.writable_folder, "figures_dir": options.writable_folder,
                  "action_priors": options.action_priors, "action_prior": options.action_prior,
                  "best_action_prior": options.action_prior, "best_method": method, "joints": options.joints_list,
                  "scheduler": options.scheduler}
"""The rule of every notebook parameter (papermill's ``-p NAME VALUE``)."""


def notebook_parameters(**values: object) -> dict[str, object]:
    """Check a notebook's parameters by ``NOTEBOOK_RULES`` (unknown names are refused); the checked values."""
    unknown = sorted(set(values) - set(NOTEBOOK_RULES))
    if unknown:
        raise OptionError(f"unknown notebook parameter(s) {', '.join(unknown)}; known: {', '.join(NOTEBOOK_RULES)}")
    return {k: NOTEBOOK_RULES[k](v, k) for k, v in values.items()}  # type: ignore[operator]


def main(argv: list[str] | None = None) -> int:
    """Check ``run_all.sh``'s pipeline flags: ``--budget``, ``--jobs``, ``--seeds``, ``--scheduler``."""
    parser = argparse.ArgumentParser(prog="run_all.sh", add_help=False)
    parser.add_argument("--budget", type=str)
    parser.add_argument("--jobs", type=str)
    parser.add_argument("--seeds", type=str)
    parser.add_argument("--scheduler", type=str)
    args = parser.parse_args(argv)
    try:
        if args.budget is not None:
            budgets.budget(args.budget, "--budget")
        if args.jobs is not None:
            options.jobs(args.jobs, "--jobs")
        if args.seeds is not None:
            options.seeds(args.seeds, "--seeds")
        if args.scheduler is not None:
            options.scheduler(args.scheduler, "--scheduler")
    except OptionError as err:
        print(f"run_all.sh: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
