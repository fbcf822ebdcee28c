"""The paper's experiment grids: the configs of Tables I–IV and Fig. 4 at a budget."""

from __future__ import annotations

from .ail import AILConfig
from .budgets import get_budget
from .methods import parse_method

TABLE1_METHODS = ("gail+cca", "airl+cca", "airl+ae", "gail+shaping", "airl+shaping", "gail+shaping+dann",
                  "gail+shaping+mmd", "airl+shaping+dann", "airl+shaping+mmd", "gail+common", "airl+common")
"""Table I's nine methods in the paper's order (the AE row uses AIRL), then the beyond-the-paper ``common`` rows."""
TABLE2_SLOTS = (1, 2, 3, "random")
TABLE3_VALUES = (0.0, "fixed-random", "random")
TABLE4_JOINTS = ((3, 2), (4, 2), (4, 3), (5, 2), (5, 4))


def imitation_config(budget: str, method: str = "airl+shaping", seed: int = 0, **fields) -> AILConfig:
    """An AILConfig with the budget's steps for its algorithm; ``fields`` override them and the rest."""
    b = get_budget(budget)
    steps = b.airl_steps if parse_method(method).head.name == "airl" else b.gail_steps
    return AILConfig(**{"method": method, "seed": seed, "steps": steps, **fields})


def table1_configs(budget: str, seeds: int, action_priors: tuple[float, ...] = (0.0, 1.0)) -> list[AILConfig]:
    return [imitation_config(budget, m, s, action_prior=c)
            for c in action_priors for m in TABLE1_METHODS for s in range(seeds)]


def table2_configs(budget: str, seeds: int, action_prior: float = 0.0) -> list[AILConfig]:
    return [imitation_config(budget, "airl+shaping", s, insert_slot=slot, action_prior=action_prior)
            for slot in TABLE2_SLOTS for s in range(seeds)]


def table3_configs(budget: str, seeds: int, action_prior: float = 0.0) -> list[AILConfig]:
    return [imitation_config(budget, "airl+shaping", s, insert_value=v, action_prior=action_prior)
            for v in TABLE3_VALUES for s in range(seeds)]


def table4_configs(budget: str, seeds: int, action_prior: float = 0.0, method: str = "airl+shaping") -> list[AILConfig]:
    """Table IV's joint pairs for ``method`` (the paper's is AIRL+StateShaping)."""
    return [imitation_config(budget, method, s, expert_joints=L, agent_joints=M, action_prior=action_prior)
            for L, M in TABLE4_JOINTS for s in range(seeds)]


def attention_configs(budget: str, seeds: int, action_prior: float = 0.0) -> list[AILConfig]:
    return [imitation_config(budget, "airl+shaping", s, attention=True, action_prior=action_prior)
            for s in range(seeds)]
