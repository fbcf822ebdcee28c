"""Sweeps: many cached runs over any ``concurrent.futures.Executor``, experts first, one progress line.

Runs are pure functions of their config that write only their own (locked) folder, so a sweep can
hand them to a local process pool (the default), a thread pool, or a Dask cluster. Each job is
self-contained: it carries its config, the resolved ``Budget`` (not a preset's name) and the results
path, and sets up its own torch threads, so a worker on another machine needs only the package.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import statistics
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path

import pandas as pd
import torch

from ..core import options
from ..core.budgets import Budget, get_budget, results_dir
from ..core.progress import LIVE_REFRESH_S, Progress
from ..core.storage import last_step, read_json
from ..imitation.ail import OUTCOMES, AILConfig, run_env_steps
from ..learn.evaluate import baselines
from ..learn.experts import DEMO_SEED, ExpertConfig
from ..sim.families import get_family
from .runs import (
    demos_dir,
    expert_config,
    expert_dir,
    finished_imitation,
    finished_records,
    get_demos,
    get_expert,
    imitation_dir,
    imitation_inputs,
    reference_expert,
    run_imitation,
    sources,
)


def default_jobs() -> int:
    return os.cpu_count() or 1


def _init_worker() -> None:
    torch.set_num_threads(1)


def _expert_job(config: ExpertConfig, results: str, demo_seeds: tuple[int, ...] = (DEMO_SEED,)) -> None:
    _init_worker()  # every job sets up what it needs: a cluster's workers run no initialiser
    for seed in demo_seeds:
        get_demos(config, results, progress=False, seed=seed)


def _imitation_job(config: AILConfig, budget: Budget, results: str) -> dict:
    _init_worker()
    # no stderr line for an undefined ratio (a weak quick-budget expert): the sweep's tables mark it and say why
    return run_imitation(config, imitation_inputs(config, budget, results, progress=False), results, progress=False,
                         warn_undefined_ratio=False)


@contextmanager
def scheduler_executor(scheduler: str | None, jobs: int) -> Iterator[Executor | None]:
    """The executor a sweep's ``scheduler`` names: None (the default process pool), 'local' (a Dask
    ``LocalCluster`` of ``jobs`` single-threaded worker processes) or a running Dask scheduler's address
    (``tcp://HOST:8786``; its workers must share the results folder). A run whose worker dies is
    resubmitted by Dask and resumes from its checkpoint; the run folder's lock keeps two workers off one run."""
    scheduler = options.scheduler(scheduler)
    if scheduler is None:
        yield None
        return
    from distributed import Client, LocalCluster

    if scheduler == "local":
        with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            yield client.get_executor(pure=False)
    else:
        with Client(scheduler) as client:
            yield client.get_executor(pure=False)


def demos_ready(config: ExpertConfig, results: str | Path | None, demo_seeds: tuple[int, ...] = (DEMO_SEED,)) -> bool:
    """Whether the cache holds the expert of ``config`` and its demonstrations on each of ``demo_seeds``."""
    return (expert_dir(config, results) / "final.json").exists() and all(
        (demos_dir(config, results, seed=seed) / "demos.json").exists() for seed in demo_seeds)


def experts_needed(configs: list[AILConfig], budget: Budget) -> dict[ExpertConfig, tuple[int, ...]]:
    """Every expert the runs of ``configs`` read (their sources and TA's reference), each with the demonstration
    seeds they read it on (every expert is demonstrated on the common seed)."""
    needed: dict[ExpertConfig, set[int]] = {}
    for c in configs:
        for expert, seed in sources(c, budget).values():
            needed.setdefault(expert, {DEMO_SEED}).add(seed)
        needed.setdefault(reference_expert(c, budget), {DEMO_SEED})
    return {e: tuple(sorted(seeds)) for e, seeds in sorted(needed.items(), key=lambda kv: (kv[0].seed, kv[0].joints))}


@dataclasses.dataclass(frozen=True)
class Task:
    """A job of a sweep: ``fn(*args)``, worth ``env_steps``; ``folder`` is the run folder whose metrics.csv says how
    far it has come, in steps of its schedule's ``clock`` (of ``clock`` in all)."""

    fn: Callable
    args: tuple
    env_steps: int
    folder: Path | None = None
    clock: int = 0

    def done_steps(self) -> float:
        """The env steps this task has done so far, by its metrics.csv's last row (0 before its first)."""
        if self.folder is None or not self.clock:
            return 0.0
        return min(last_step(self.folder / "metrics.csv") / self.clock, 1.0) * self.env_steps


def expert_task(config: ExpertConfig, results: str, demo_seeds: tuple[int, ...] = (DEMO_SEED,)) -> Task:
    """The task that trains an expert (unless the cache holds it) and demonstrates it on each of ``demo_seeds``."""
    folder = expert_dir(config, results)
    return Task(_expert_job, (config, results, demo_seeds),
                0 if (folder / "final.json").exists() else config.total_steps, folder, config.total_steps)


def cached_rate(results: str | Path | None, family: str = "reacher") -> float | None:
    """Env steps per second of one worker on this machine: the median over the finished runs of ``family`` in a
    results folder (their final.json's env steps over wall time); None where there are none."""
    rates = [steps / record["wall_time_s"] for _, steps, record in finished_records(results)
             if record.get("family", "reacher") == family
             and isinstance(record.get("wall_time_s"), (int, float)) and record["wall_time_s"] > 0]
    return statistics.median(rates) if rates else None


def execute(phases: list[list[Task]], jobs: int, executor: Executor | None, desc: str,
            prior: float | None = None) -> None:
    """Run tasks phase by phase on ``executor`` (default: a spawn process pool), with one progress line: runs and
    env steps done, time taken and left, by the finished runs and how far the running ones have come (``prior``:
    the env steps per second of the whole pool before any run has moved). Nothing starts when there is nothing to
    do, so a finished sweep costs no worker start-up."""
    total = sum(map(len, phases))
    if total == 0:
        return
    pool = executor or ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn"), initializer=_init_worker)
    progress = Progress(desc, total, sum(task.env_steps for phase in phases for task in phase), prior=prior)
    finished = False
    try:
        for phase in phases:
            earlier = [task.done_steps() for task in phase]  # a resumed run's steps before this sweep, read first
            pending: dict[Future, tuple[Task, float]] = {pool.submit(task.fn, *task.args): (task, before)
                                                         for task, before in zip(phase, earlier)}
            while pending:
                done, _ = wait(pending, timeout=LIVE_REFRESH_S, return_when=FIRST_COMPLETED)
                for f in done:
                    f.result()
                    task, earlier = pending.pop(f)
                    progress.advance(1, task.env_steps, earlier=earlier)
                running = [(task.done_steps(), earlier) for task, earlier in pending.values()]
                progress.running(sum(steps for steps, _ in running),
                                 sum(max(steps - earlier, 0.0) for steps, earlier in running))
                progress.tick()
        finished = True
    finally:
        progress.close(summary=finished)
        if executor is None:
            pool.shutdown(cancel_futures=True)


def _prior(results: str | Path, jobs: int, family: str) -> float | None:
    """The pool's env steps per second by the cached runs of ``family``: one worker's rate times the workers."""
    rate = cached_rate(results, family)
    return None if rate is None else rate * jobs


def _jobs(jobs: int | None) -> int:
    return default_jobs() if jobs is None else options.jobs(jobs)


def run_sweep(configs: list[AILConfig], budget: str | Budget, results: str | Path | None = None, jobs: int | None = None,
              executor: Executor | None = None, scheduler: str | None = None) -> list[dict]:
    """Run imitation configs (cached) over an Executor, experts first; one progress line for the sweep.

    ``executor``: any ``concurrent.futures.Executor``; else the one ``scheduler`` names
    (``scheduler_executor``); by default a local process pool of ``jobs`` workers (default: the
    machine's cores), one torch thread each.
    """
    for c in configs:
        c.validate()  # every config is checked before anything trains
    results, jobs, budget = str(results_dir(results)), _jobs(jobs), get_budget(budget)  # jobs carry the budget itself
    experts = {e: seeds for e, seeds in experts_needed(configs, budget).items() if not demos_ready(e, results, seeds)}
    todo = [c for c in configs if finished_imitation(c, budget, results) is None]
    phases = [[expert_task(e, results, seeds) for e, seeds in experts.items()],
              [Task(_imitation_job, (c, budget, results), run_env_steps(c), imitation_dir(c, budget, results), c.steps)
               for c in todo]]
    with scheduler_executor(scheduler if executor is None and any(phases) else None, jobs) as cluster:
        families = {c.family for c in configs}
        prior = _prior(results, jobs, families.pop()) if len(families) == 1 else None
        execute(phases, jobs, executor or cluster, f"sweep ({budget.name})", prior)
    return [finished_imitation(c, budget, results) for c in configs]  # type: ignore[misc]


def experts_table(budget: str | Budget, joints: tuple[int, ...] = (2, 3, 4, 5, 6), results: str | Path | None = None,
                  jobs: int | None = None, executor: Executor | None = None, scheduler: str | None = None,
                  seed: int = 0, family: str = "reacher") -> pd.DataFrame:
    """Train (cached) the experts (draw ``seed``) and demos of every body of ``family`` (``joints``: their sizes), then
    tabulate them beside the random and zero-action baselines, with the family's outcome (``ail.OUTCOMES``)."""
    results, jobs, budget = str(results_dir(results)), _jobs(jobs), get_budget(budget)
    experts = [expert_config(j, seed, budget, family) for j in joints]
    outcome, unit = OUTCOMES[family], get_family(family).unit
    phase = [expert_task(e, results) for e in experts if not demos_ready(e, results)]
    with scheduler_executor(scheduler if executor is None and phase else None, jobs) as cluster:
        execute([phase], jobs, executor or cluster, f"experts ({budget.name})", _prior(results, jobs, family))
    rows = []
    for j, expert in zip(joints, experts):
        _, final = get_expert(expert, results, progress=False)
        demos = read_json(demos_dir(expert, results) / "demos.json")
        base = baselines(j, budget.eval_episodes_for(family), family=family)
        rows.append({unit: j, "expert_return": final["eval_ret"], f"expert_{outcome}": final[f"eval_{outcome}"],
                     **({"expert_success": final["eval_success_rate"]} if "eval_success_rate" in final else {}),
                     "expert_ctrl": final["eval_ret_ctrl"],
                     "train_steps": final["steps"], "best_step": final["best_step"], "wall_time_s": final["wall_time_s"],
                     "demo_return": demos["mean_return"], "random_return": base["random"].ret,
                     "zero_return": base["zero"].ret, f"zero_{outcome}": getattr(base["zero"], outcome)})
    return pd.DataFrame(rows)
