"""``xdim plan``: what the notebook pipeline costs at a budget on this machine, from its measured throughput;
and, after a pipeline, how much of the machine it used (``run_all.sh`` prints it).

The runs are the notebooks' own grids at their default parameters (deduplicated, as the cache shares them);
the throughput is measured here and now: a short imitation run (SA + TA + discriminator), a short expert
training and one Gromov-Wasserstein coupling of two episodes (GWIL couples each of TA's episodes with an expert's),
each on one core, of the pipeline's task family. Training only: a swimmer run's evaluations (100 held-out 1000-step
episodes of TA and of SA, and twenty 5-episode curve points) step 300k more, against its 1M to 2M of training,
without updates.

Pipeline efficiency = env steps moved / wall time / (cores × one core's raw ``mj_step`` rate), the raw rate
measured as the pipeline starts: ``python -m xdimlib.plan --raw-rate`` before, ``--efficiency`` after.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from .core.budgets import get_budget, seeds_for
from .core.progress import amount, duration
from .imitation.ail import AILConfig, AILTrainer, run_couplings, run_env_steps
from .pipeline import grids
from .sim.families import get_family

EXPERT_JOINTS = (2, 3, 4, 5, 6)
"""The bodies notebook 00 trains experts for."""


PIPELINES = ("tables", "confirm", "swimmer")
"""``tables``: notebooks 00–06 (``./run_all.sh --quick|--default|--paper``); ``confirm``: notebooks/confirm, the
confirmatory protocol and the paper's headline rows at its budget (``./run_all.sh --confirm``); ``swimmer``:
notebooks/swimmer, imitation between swimmers (``./run_all.sh --swimmer``)."""


def pipeline_configs(budget: str, pipeline: str = "tables") -> list[AILConfig]:
    """Every imitation run of the pipeline's notebooks at their default parameters, each once."""
    if pipeline == "confirm":
        return grids.confirm_configs(budget) + grids.control_configs(budget) + grids.paper_budget_configs(budget)
    if pipeline == "swimmer":
        return grids.swimmer_configs(budget, seeds_for(budget, None, beyond=True))
    seeds, beyond = seeds_for(budget, None), seeds_for(budget, None, beyond=True)
    configs = (grids.table1_configs(budget, seeds) + grids.table2_configs(budget, seeds)
               + grids.table3_configs(budget, seeds) + grids.table4_configs(budget, seeds)
               + grids.table4_configs(budget, seeds, 1.0, "gail+common") + grids.attention_configs(budget, seeds)
               + grids.table5_configs(budget, beyond))
    return list(dict.fromkeys(configs))


def measure_rates(steps: int = 12_800, family: str = "reacher") -> dict[str, float]:
    """One core's rates for ``family`` (the reacher's 3 → 2 and 3-joint expert, the swimmer's 4 → 3 and 3-link
    expert): env steps per second of an imitation run (both agents' steps) and of an expert's PPO, and the seconds
    of one coupling (``coupling_s``)."""
    import torch

    from .bench import synthetic_sources
    from .learn.experts import FAMILY_EXPERTS
    from .learn.ppo import PPO

    torch.set_num_threads(1)
    config = (AILConfig(method="gail+shaping", steps=steps) if family == "reacher" else
              grids.swimmer_config("default", "gail+shaping", 0, *grids.SWIMMER_JOINTS[0], steps=steps))
    coupling = coupling_seconds(family, config.expert_joints, config.agent_joints)
    trainer = AILTrainer(config, synthetic_sources(config.source_joints, family=family))
    start = time.perf_counter()
    while trainer.steps < steps:
        trainer.iterate()
    imitation = trainer.env_steps / (time.perf_counter() - start)
    expert = FAMILY_EXPERTS[family]["ppo"]
    ppo = PPO(get_family(family).make_batched(expert.num_envs, 3), expert, 0, steps)
    start = time.perf_counter()
    while ppo.steps < steps:
        rollout = ppo.collect()
        ppo.update(rollout, rollout.env_rewards)
    return {"imitation": imitation, "expert": ppo.steps / (time.perf_counter() - start), "coupling_s": coupling}


def coupling_seconds(family: str, source: int, target: int) -> float:
    """Seconds of one GWIL reward computation (``gwil.gw_rewards``) between an episode of the ``target`` body and one
    of the ``source`` body, each a random policy's, standardised. The solver's iterations depend on the episodes: the
    quick swimmers' GWIL runs coupled TA's episodes with the expert's in 1.4–1.8 times the time measured here."""
    import ot  # noqa: F401  (gw_rewards imports POT on its first call: loaded here, before the clock starts)

    from .imitation.gwil import gw_rewards
    from .learn.evaluate import random_policy, run_episodes

    task, episodes = get_family(family), []
    for size in (target, source):
        envs, actions = task.make_batched(1, size), task.make_layout(size).num_joints
        states = run_episodes(random_policy(actions), envs, task.episode_steps, 0, ()).states[:, 0]
        episodes.append((states - states.mean(0)) / (states.std(0) + 1e-8))
    start = time.perf_counter()
    gw_rewards(*episodes)
    return time.perf_counter() - start


@dataclasses.dataclass(frozen=True)
class Plan:
    budget: str
    pipeline: str
    runs: int
    env_steps: int
    expert_env_steps: int
    couplings: int
    """GWIL's Gromov-Wasserstein couplings (``ail.run_couplings``)."""
    coupling_hours: float
    """Their core-hours, part of ``core_hours``."""
    core_hours: float

    def wall_hours(self, cores: int) -> float:
        """With ``cores`` single-threaded runs at once (the experts first: at most one per body in parallel)."""
        return self.core_hours / cores


def plan(budget: str, rates: dict[str, float], pipeline: str = "tables") -> Plan:
    """The pipeline's cost at ``rates``: its imitation runs, and one expert of every body (the protocol's are a draw of
    their own, none of them cached by the tables' pipeline)."""
    configs = pipeline_configs(budget, pipeline)
    env_steps = sum(run_env_steps(c) for c in configs)
    family = "swimmer" if pipeline == "swimmer" else "reacher"
    bodies = get_family(family).sizes if family == "swimmer" else EXPERT_JOINTS
    expert_steps = sum(get_budget(budget).expert_steps_for(family, j) for j in bodies)
    couplings = sum(run_couplings(c) for c in configs)
    coupling_s = couplings * rates["coupling_s"]
    seconds = env_steps / rates["imitation"] + expert_steps / rates["expert"] + coupling_s
    return Plan(budget, pipeline, len(configs), env_steps, expert_steps, couplings, coupling_s / 3600, seconds / 3600)


def print_plans(budgets: tuple[str, ...], cores: tuple[int, ...], rates: dict[str, float],
                pipeline: str = "tables") -> None:
    print(f"measured on one core here: imitation {rates['imitation']:,.0f} env-steps/s (SA + TA + discriminator), "
          f"expert PPO {rates['expert']:,.0f} env-steps/s, one GWIL coupling {rates['coupling_s']:.3g} s")
    for name in budgets:
        p = plan(name, rates, pipeline)
        walls = ", ".join(f"{n} cores {p.wall_hours(n):,.1f} h" for n in cores)
        what = {"tables": "", "confirm": "the confirmatory protocol, ", "swimmer": "the swimmers, "}[pipeline]
        print(f"{what}budget {name!r}: {p.runs} imitation runs, {p.env_steps:,} env steps (+ {p.expert_env_steps:,} for the "
              f"experts) and {p.couplings:,} GWIL couplings ({p.coupling_hours:,.1f} core-hours), {p.core_hours:,.1f} "
              f"core-hours in all; wall time {walls}")


def raw_rate(steps: int = 20_000, repeats: int = 3) -> float:
    """One core's raw ``mj_step`` rate on the 2-joint body (env-steps/s; median of ``repeats``), the bound of
    the pipeline efficiency."""
    from .bench import median_rates, raw_mujoco_rate

    return median_rates({"raw": raw_mujoco_rate(2, steps)}, repeats)["raw"]


def moved_env_steps(results: str | Path | None, since: float) -> tuple[int, int]:
    """(env steps, runs) of the expert and imitation runs whose final.json was written at or after ``since``
    (a Unix time): what a pipeline started then trained. A run resumed from an earlier checkpoint counts whole, and
    so does one another process finished in the same store meanwhile."""
    from .pipeline.runs import finished_records

    moved = [steps for path, steps, _ in finished_records(results) if path.stat().st_mtime >= since]
    return sum(moved), len(moved)


def efficiency(env_steps: int, wall_s: float, cores: int, raw: float) -> float:
    """Env steps moved per second over what ``cores`` cores of raw ``mj_step`` would move."""
    return env_steps / wall_s / (cores * raw)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m xdimlib.plan", description="run_all.sh's pipeline efficiency")
    p.add_argument("--raw-rate", action="store_true", help="print one core's raw mj_step rate (env-steps/s)")
    p.add_argument("--efficiency", action="store_true", help="print the pipeline efficiency since --since")
    p.add_argument("--since", type=float, help="Unix time the pipeline started")
    p.add_argument("--wall", type=float, help="the pipeline's wall time (s)")
    p.add_argument("--cores", type=int, help="runs at once (--jobs)")
    p.add_argument("--raw", type=float, help="the raw rate measured at the start")
    p.add_argument("--results", help="results folder (default: $XDIM_RESULTS or results/)")
    p.add_argument("--summary", metavar="NAME", help="print NAME's line: the runs it trained since --since, their "
                   "env steps and --wall")
    args = p.parse_args(argv)
    if args.summary:
        if args.since is None or args.wall is None:
            p.error("--summary needs --since and --wall")
        steps, runs = moved_env_steps(args.results, args.since)
        trained = f"{runs} run{'' if runs == 1 else 's'} trained, {amount(steps)} env steps" if runs else \
            "every run from the cache"
        print(f"{args.summary}: {trained}, {duration(args.wall)}")
    if args.raw_rate:
        print(f"{raw_rate():.0f}")
    if args.efficiency:
        missing = [f"--{k}" for k in ("since", "wall", "cores", "raw") if getattr(args, k) is None]
        if missing:
            p.error(f"--efficiency needs {', '.join(missing)}")
        steps, runs = moved_env_steps(args.results, args.since)
        if steps == 0:
            print("pipeline efficiency: every run came from the cache (no env steps moved)")
            return
        wall = max(args.wall, 1.0)  # run_all.sh counts whole seconds
        rate = steps / wall
        runs_word = "run" if runs == 1 else "runs"
        print(f"pipeline efficiency: {steps:,} env steps moved by {runs} {runs_word} in {wall:,.0f} s = {rate:,.0f} "
              f"env-steps/s, over {args.cores} cores × raw mj_step {args.raw:,.0f} env-steps/s (measured at the "
              f"start): {efficiency(steps, wall, args.cores, args.raw):.2f} (target ≥ 0.5 at the default budget)")


if __name__ == "__main__":
    main()
