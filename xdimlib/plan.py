"""``xdim plan``: what the notebook pipeline costs at a budget on this machine, from its measured throughput.

The runs are the notebooks' own grids at their default parameters (deduplicated, as the cache shares them);
the throughput is measured here and now: a short imitation run (SA + TA + discriminator) and a short expert
training, each on one core.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from . import grids
from .ail import AILConfig, AILTrainer, trains_source_agent
from .budgets import get_budget, seeds_for
from .envs import EPISODE_STEPS, BatchedReacherEnv, StateLayout

EXPERT_JOINTS = (2, 3, 4, 5, 6)
"""The bodies notebook 00 trains experts for."""


def pipeline_configs(budget: str) -> list[AILConfig]:
    """Every imitation run of notebooks 01–06 at their default parameters, each once."""
    seeds, beyond = seeds_for(budget, None), seeds_for(budget, None, beyond=True)
    configs = (grids.table1_configs(budget, seeds) + grids.table2_configs(budget, seeds)
               + grids.table3_configs(budget, seeds) + grids.table4_configs(budget, seeds)
               + grids.table4_configs(budget, seeds, 1.0, "gail+common") + grids.attention_configs(budget, seeds)
               + grids.table5_configs(budget, beyond))
    return list(dict.fromkeys(configs))


def measure_rates(steps: int = 12_800) -> dict[str, float]:
    """Env steps per second of one core: an imitation run (both agents' steps) and an expert's PPO."""
    import torch

    from .experts import EXPERT_PPO
    from .ppo import PPO

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(100, EPISODE_STEPS, StateLayout(3).dim)).astype(np.float32)
    actions = rng.uniform(-1, 1, size=(100, EPISODE_STEPS, 3)).astype(np.float32)
    trainer = AILTrainer(AILConfig(method="gail+shaping", steps=steps), obs, obs, actions)
    start = time.perf_counter()
    while trainer.steps < steps:
        trainer.iterate()
    imitation = trainer.env_steps / (time.perf_counter() - start)
    ppo = PPO(BatchedReacherEnv(EXPERT_PPO.num_envs, 3), EXPERT_PPO, 0, steps)
    start = time.perf_counter()
    while ppo.steps < steps:
        rollout = ppo.collect()
        ppo.update(rollout, rollout.env_rewards)
    return {"imitation": imitation, "expert": ppo.steps / (time.perf_counter() - start)}


@dataclasses.dataclass(frozen=True)
class Plan:
    budget: str
    runs: int
    env_steps: int
    expert_env_steps: int
    core_hours: float

    def wall_hours(self, cores: int) -> float:
        """With ``cores`` single-threaded runs at once (the experts first: at most one per body in parallel)."""
        return self.core_hours / cores


def plan(budget: str, rates: dict[str, float]) -> Plan:
    configs = pipeline_configs(budget)
    env_steps = sum(c.steps * (2 if trains_source_agent(c) else 1) for c in configs)
    expert_steps = sum(get_budget(budget).expert_steps[j] for j in EXPERT_JOINTS)
    seconds = env_steps / rates["imitation"] + expert_steps / rates["expert"]
    return Plan(budget, len(configs), env_steps, expert_steps, seconds / 3600)


def print_plans(budgets: tuple[str, ...], cores: tuple[int, ...], rates: dict[str, float]) -> None:
    print(f"measured on one core here: imitation {rates['imitation']:,.0f} env-steps/s (SA + TA + discriminator), "
          f"expert PPO {rates['expert']:,.0f} env-steps/s")
    for name in budgets:
        p = plan(name, rates)
        walls = ", ".join(f"{n} cores {p.wall_hours(n):,.1f} h" for n in cores)
        print(f"budget {name!r}: {p.runs} imitation runs, {p.env_steps:,} env steps (+ {p.expert_env_steps:,} for the "
              f"experts), {p.core_hours:,.1f} core-hours; wall time {walls}")
