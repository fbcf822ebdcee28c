"""The experiment grids: the configs of the paper's Tables I–IV and Fig. 4, of Table V (beyond the paper), of the
confirmatory protocol, and of the swimmers' table, at a budget."""

from __future__ import annotations

import dataclasses

from ..core.budgets import get_budget
from ..imitation.ail import AILConfig
from ..imitation.methods import parse_method
from ..learn.experts import SWIMMER_PPO
from ..sim.families import get_family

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


TABLE5_ROWS = (
    ("gail+shaping+mmd", {}),
    ("gail+common", {"negatives": "ta"}),
    ("gail+common", {"negatives": "sa+ta"}),
    ("gail+shaping", {"negatives": "ta", "insert_value": "on-manifold"}),
    ("gail+shaping+dann", {"negatives": "ta", "insert_value": "on-manifold"}),
    ("gail+gate", {"negatives": "sa+ta", "insert_value": "on-manifold"}),
    ("gwil+raw", {}),
)
"""Table V (beyond the paper) on 3 → 2, as (method, settings): the paper's best method by its own Table I
(GAIL+StateShaping+MMD, 89.1 %), then TA as the discriminator's negatives, told the common dims (``common``) or not
told the layout (on-manifold shaping, alone, with DANN between SA and TA, and with the learned gate, whose negatives
``sa+ta`` were chosen over ``ta`` on the selection targets of 3 → 2), and Gromov-Wasserstein imitation (GWIL), the
prior art that needs neither. The other pairs are the confirmatory protocol's (``confirm_configs``)."""
TABLE5_IMITATED = (("gail+shaping+mmd", "sa"), ("gail+common", "ta"), ("gail+gate", "sa+ta"))
"""The (method, negatives) of Table V whose 3 → 2 runs the table of what TA imitates reads: the paper's best, the best
told the common dims, and the learned gate."""


def table5_configs(budget: str, seeds: int, action_prior: float = 1.0) -> list[AILConfig]:
    """Table V's rows on 3 → 2 with the action prior ``action_prior`` (Table I's setting) and without it; the same
    hyperparameters (the defaults of every table) for every row."""
    return [imitation_config(budget, m, s, action_prior=c, **fields)
            for c in dict.fromkeys((action_prior, 0.0)) for m, fields in TABLE5_ROWS for s in range(seeds)]


# --- the confirmatory protocol (docs/protocol.md): frozen before its runs; a change here is a new protocol ---

CONFIRM_ROWS = (
    ("gail+gate", {"negatives": "sa+ta", "insert_value": "on-manifold"}),
    ("gail+common", {"negatives": "ta"}),
    ("gail+experts-stepwise-gate", {"negatives": "sa+ta", "insert_value": "on-manifold"}),
    ("gwil+raw", {}),
)
"""The protocol's methods, as (method, settings): the candidate of the paper setting (the learned gate), the told
reference (``common``, TA negatives), the candidate of the several-experts setting (the stepwise gate) and the
prior-art reference (GWIL). Every other setting is every table's default."""
CONFIRM_JOINTS = TABLE4_JOINTS
"""3 → 2, then the four other Table IV pairs."""
CONFIRM_SEEDS = tuple(range(100, 110))
"""Ten run seeds no run had used before the protocol (every earlier run used seeds 0–19)."""
CONFIRM_EXPERT_SEED = 100
"""The draw of every expert the protocol's runs read (SE's, the other bodies', TA's reference): every earlier run
read draw 0."""
CONFIRM_STEPS = 3_000_000
"""TA's env steps per run (SA's as the method takes them), for every method."""
CONFIRM_ACTION_PRIOR = 1.0
"""c of every row (Table I's and Table V's setting)."""
CONTROL_JOINTS = ((3, 2), (4, 2))
"""The pairs of the control for what the several-experts candidate assumes (its other experts demonstrated on
targets of their own)."""
CONTROL_SEEDS = CONFIRM_SEEDS[:5]


CONFIRM_BUDGET = "default"
"""The budget of the protocol's experts. At any other budget the grid runs with that budget's experts, steps and
one seed: a smoke test of the grid (the quick pipeline's), not a result."""


def _confirm_config(budget: str, method: str, fields: dict, seed: int, L: int, M: int, **more) -> AILConfig:
    """One protocol run (``CONFIRM_BUDGET``'s description)."""
    steps = {"steps": CONFIRM_STEPS} if budget == CONFIRM_BUDGET else {}
    return imitation_config(budget, method, seed, expert_joints=L, agent_joints=M, action_prior=CONFIRM_ACTION_PRIOR,
                            expert_seed=CONFIRM_EXPERT_SEED, **steps, **fields, **more)


def confirm_seeds(budget: str, seeds: int | None = None) -> tuple[int, ...]:
    """The protocol's seeds: all ten at ``CONFIRM_BUDGET``, the first at another, or the first ``seeds``."""
    n = seeds if seeds is not None else (len(CONFIRM_SEEDS) if budget == CONFIRM_BUDGET else 1)
    if not 1 <= n <= len(CONFIRM_SEEDS):
        raise ValueError(f"seeds must be from 1 to {len(CONFIRM_SEEDS)} (the protocol's seeds), got {seeds!r}")
    return CONFIRM_SEEDS[:n]


def confirm_configs(budget: str, seeds: int | None = None) -> list[AILConfig]:
    """The protocol's runs: every method of ``CONFIRM_ROWS`` on every pair and seed."""
    return [_confirm_config(budget, m, fields, s, L, M)
            for L, M in CONFIRM_JOINTS for m, fields in CONFIRM_ROWS for s in confirm_seeds(budget, seeds)]


def control_configs(budget: str, seeds: int | None = None) -> list[AILConfig]:
    """The control: the several-experts candidate with its other experts demonstrated on targets of their own, on
    ``CONTROL_JOINTS`` and the first five protocol seeds (compared with the same seeds' protocol runs)."""
    method, fields = CONFIRM_ROWS[2]
    return [_confirm_config(budget, method, fields, s, L, M, other_demos="own")
            for L, M in CONTROL_JOINTS for s in confirm_seeds(budget, seeds) if s in CONTROL_SEEDS]


def control_paired(budget: str, seeds: int | None = None) -> list[AILConfig]:
    """The protocol runs the control compares with: ``control_configs`` with the other experts paired."""
    return [dataclasses.replace(c, other_demos="paired") for c in control_configs(budget, seeds)]


PAPER_BUDGET_METHODS = ("airl+shaping", "gail+shaping+mmd")
"""The paper's headline rows (its Table I: AIRL+StateShaping 82.8 %, GAIL+StateShaping+MMD 89.1 %), run at its
budget in its setting (c = 0, SA negatives) on 3 → 2."""
PAPER_BUDGET_SEEDS = 3


def paper_budget_configs(budget: str, seeds: int | None = None) -> list[AILConfig]:
    """The headline rows at the paper's budget (``BUDGETS['paper']``'s steps) with ``budget``'s experts: three seeds
    at ``CONFIRM_BUDGET``; at another budget that budget's steps and one seed (a smoke test)."""
    n = seeds if seeds is not None else (PAPER_BUDGET_SEEDS if budget == CONFIRM_BUDGET else 1)
    steps = get_budget("paper") if budget == CONFIRM_BUDGET else get_budget(budget)
    return [imitation_config(budget, m, s, steps=steps.airl_steps if m.startswith("airl") else steps.gail_steps)
            for m in PAPER_BUDGET_METHODS for s in range(n)]


# --- a second task family: imitation between swimmers (no method redesigned) ----------------------------------

SWIMMER_LINKS = tuple(get_family("swimmer").sizes)
"""Every swimmer body, 3 to 6 links (the experts' table)."""
SWIMMER_JOINTS = ((4, 3), (5, 3))
"""The swimmers' pairs (links of SE → links of TA)."""
SWIMMER_PAPER_ROWS = (("airl+shaping", {}), ("gail+shaping", {}))
"""The paper's rows, with and without the action prior."""
SWIMMER_FILMSTRIP_TIMES = (0, 100, 250, 500, 1000)
"""The steps the swimmers' filmstrip shows (``video.fig1``)."""
SWIMMER_CURVE_EPISODES = 5
"""Episodes of each learning-curve point (1000 steps each; a swimmer's returns vary little between episodes)."""


def swimmer_config(budget: str, method: str, seed: int, L: int, M: int, **fields) -> AILConfig:
    """One run between swimmers: the budget's steps, the swimmers' learner (``experts.SWIMMER_PPO``, with whole
    1000-step episodes for a head that rewards episodes, GWIL) and the method's settings as the reachers have them."""
    ppo = SWIMMER_PPO if parse_method(method).head.adversarial else dataclasses.replace(SWIMMER_PPO, num_steps=1000)
    b = get_budget(budget)
    return AILConfig(**{"method": method, "seed": seed, "family": "swimmer", "expert_joints": L, "agent_joints": M,
                        "steps": b.swimmer_steps, "ppo": ppo, "curve_episodes": SWIMMER_CURVE_EPISODES,
                        "eval_episodes": b.eval_episodes_for("swimmer"), **fields})


def swimmer_configs(budget: str, seeds: int) -> list[AILConfig]:
    """The swimmers' table: the paper's rows (``SWIMMER_PAPER_ROWS``) with c = 0 and c = 1, then the protocol's
    methods frozen for the reachers (``CONFIRM_ROWS``: the candidates, ``common`` and GWIL) at the protocol's c, on
    ``SWIMMER_JOINTS``, seeds 0.."""
    paper = [swimmer_config(budget, m, s, L, M, action_prior=c, **f)
             for c in (0.0, CONFIRM_ACTION_PRIOR) for m, f in SWIMMER_PAPER_ROWS for L, M in SWIMMER_JOINTS
             for s in range(seeds)]
    frozen = [swimmer_config(budget, m, s, L, M, action_prior=CONFIRM_ACTION_PRIOR, **f)
              for m, f in CONFIRM_ROWS for L, M in SWIMMER_JOINTS for s in range(seeds)]
    return paper + frozen
