"""Budget presets, and where results and figures go.

The one place budgets are defined for every entry point (notebooks, ``xdim``, ``run_all.sh``).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from . import options

EVAL_EPISODES = 100
"""Held-out evaluation episodes of a score (``learn.evaluate``; the paper averages 20: 20-episode means of one reacher
policy differ from 100-episode ones by up to 4.5)."""


@dataclasses.dataclass(frozen=True)
class Budget:
    """Env steps per run at one budget preset."""

    name: str
    expert_steps: dict[int, int]
    """PPO expert steps by number of joints."""
    gail_steps: int
    """Imitation env steps per agent for GAIL methods."""
    airl_steps: int
    """Imitation env steps per agent for AIRL methods."""
    seeds: int
    """Seeds per row of the paper's tables."""
    seeds_beyond: int
    """Seeds per row of Table V (beyond the paper; its targets are judged over ≥ 5 seeds)."""
    swimmer_expert_steps: dict[int, int] = dataclasses.field(default_factory=dict)
    """PPO expert steps of the swimmers, by number of links."""
    swimmer_steps: int = 0
    """Imitation env steps per agent between swimmers (every method)."""
    swimmer_eval_episodes: int = EVAL_EPISODES
    """Held-out evaluation episodes of a swimmer policy (1000 steps each; fewer in the quick smoke test, where they
    would cost most of its time)."""

    def eval_episodes_for(self, family: str) -> int:
        """Held-out evaluation episodes of a policy of task family ``family`` (the reachers': ``EVAL_EPISODES``)."""
        return self.swimmer_eval_episodes if family == "swimmer" else EVAL_EPISODES

    def expert_steps_for(self, family: str, size: int) -> int:
        """PPO expert steps of the body of ``size`` in task family ``family`` ('reacher', 'swimmer')."""
        steps = self.expert_steps if family == "reacher" else self.swimmer_expert_steps
        if size not in steps:
            raise ValueError(f"budget {self.name!r} gives no expert steps for a {family} of size {size}")
        return steps[size]


BUDGETS = {
    "quick": Budget("quick", {n: 300_000 for n in range(2, 7)}, 19_200, 19_200, 1, 1,
                    {n: 32_768 for n in range(3, 7)}, 4_000, swimmer_eval_episodes=10),
    "default": Budget("default", {2: 1_500_000, 3: 1_500_000, 4: 3_000_000, 5: 3_000_000, 6: 3_000_000},
                      1_000_000, 1_000_000, 3, 5, {n: 1_000_000 for n in range(3, 7)}, 1_000_000),
    "paper": Budget("paper", {2: 1_500_000, 3: 1_500_000, 4: 3_000_000, 5: 3_000_000, 6: 3_000_000},
                    70_000_000, 120_000_000, 3, 3, {n: 1_000_000 for n in range(3, 7)}, 1_000_000),
}
"""quick: a smoke test of the whole pipeline; default: where the learning curves have flattened on a
2-core machine; paper: the paper's 7e7 (GAIL) and 1.2e8 (AIRL) env steps. The swimmers' experts train for
1M steps at default (Stable-Baselines3's tuned budget on Swimmer-v5), and so do their imitators (TA's steps); the quick
budget scores swimmers on 10 held-out episodes, not 100."""


def budget(value: object, name: str = "budget") -> str:
    """The option rule of a budget's name."""
    if value not in BUDGETS:
        raise options.OptionError(f"{name} must be one of {', '.join(BUDGETS)}, got {value!r}")
    return value  # type: ignore[return-value]


def get_budget(budget: str | Budget) -> Budget:
    """A preset by name, or a resolved ``Budget`` as it is (what a sweep hands its jobs: a worker elsewhere needs
    no registry of budgets, nor one registered at run time)."""
    if isinstance(budget, Budget):
        return budget
    if budget not in BUDGETS:
        raise ValueError(f"budget must be one of {sorted(BUDGETS)}, got {budget!r}")
    return BUDGETS[budget]


def seeds_for(budget: str, seeds: int | None, beyond: bool = False) -> int:
    """The notebook's seed count, or the budget's default (for Table V's rows with ``beyond``)."""
    b = get_budget(budget)
    n = (b.seeds_beyond if beyond else b.seeds) if seeds is None else seeds
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"seeds must be a positive integer, got {seeds!r}")
    return n


def project_root() -> Path:
    """The source checkout holding the package (notebooks, figures, results beside it); the current folder
    when the package is installed elsewhere (e.g. into site-packages)."""
    checkout = Path(__file__).resolve().parents[2]  # xdimlib/core/budgets.py → the checkout
    return checkout if (checkout / "pyproject.toml").exists() else Path.cwd()


def default_results_dir() -> Path:
    """``$XDIM_RESULTS`` or ``results/`` in the project root (beside the notebooks)."""
    value = os.environ.get("XDIM_RESULTS")
    if value is None:
        return project_root() / "results"
    if not value.strip():
        raise options.OptionError("$XDIM_RESULTS is set but empty: unset it (results/ in the project) or name a folder")
    return options.writable_folder(value, "$XDIM_RESULTS")  # type: ignore[return-value]


def results_dir(results: str | Path | None = None) -> Path:
    """``results``, or the default results folder when None."""
    return default_results_dir() if results is None else Path(results)


def figures_dir(budget: str) -> Path:
    """``figures/quick`` for the smoke budget (ignored by git), ``figures/`` for default and paper."""
    get_budget(budget)
    return project_root() / "figures" / ("quick" if budget == "quick" else "")
