"""Budgets, the run cache and sweeps: how notebooks and the CLI get experts, demos and imitation runs.

Every run is keyed by a hash of its full config and lives in ``results/<kind>/<name>-<hash>/``:
a finished run (``final.json`` present) is reused, an interrupted one resumes from its
checkpoint, a corrupted one is reported by name and rerun. Runs are pure functions of their
config that write only their own folder, so a sweep can hand them to any
``concurrent.futures.Executor``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import multiprocessing as mp
import os
import shutil
import sys
import time
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from pathlib import Path

import pandas as pd
import torch
from tqdm.auto import tqdm

from . import __version__
from .ail import AILConfig, AILTrainer
from .envs import StateLayout, check_num_joints
from .evaluate import SELECT_SEED, baselines, evaluate, imitation_ratio
from .experts import ExpertConfig, load_demos, make_demos, policy_fn, train_expert
from .storage import (CorruptFileError, MetricsCSV, load_checkpoint, read_json, read_metrics, save_checkpoint,
                      write_json)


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
    """Seeds per table row."""


BUDGETS = {
    "quick": Budget("quick", {n: 300_000 for n in range(2, 7)}, 19_200, 19_200, 1),
    "default": Budget("default", {2: 1_500_000, 3: 1_500_000, 4: 3_000_000, 5: 3_000_000, 6: 3_000_000},
                      1_000_000, 1_000_000, 3),
    "paper": Budget("paper", {2: 1_500_000, 3: 1_500_000, 4: 3_000_000, 5: 3_000_000, 6: 3_000_000},
                    70_000_000, 120_000_000, 3),
}
"""The one place budgets are defined. quick: a smoke test of the whole pipeline; default: where
the learning curves have flattened on a 2-core machine; paper: the paper's 7e7 (GAIL) and
1.2e8 (AIRL) env steps."""


def get_budget(name: str) -> Budget:
    if name not in BUDGETS:
        raise ValueError(f"budget must be one of {sorted(BUDGETS)}, got {name!r}")
    return BUDGETS[name]


def project_root() -> Path:
    return Path(__file__).resolve().parent.parent


def default_results_dir() -> Path:
    """``$XDIM_RESULTS`` or ``results/`` beside the notebooks (the repository root)."""
    return Path(os.environ.get("XDIM_RESULTS", project_root() / "results"))


def config_hash(config: dict) -> str:
    """A short stable hash of a JSON-serialisable config."""
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:10]


def run_dir(results: str | Path, kind: str, name: str, config: dict) -> Path:
    """``results/<kind>/<name>-<hash of config>``: deterministic, readable, resumable."""
    return Path(results) / kind / f"{name}-{config_hash(config)}"


def finished(directory: Path) -> dict | None:
    """The run's ``final.json`` if it finished; None if not yet. A corrupted run is reported and cleared."""
    try:
        return read_json(directory / "final.json")
    except FileNotFoundError:
        return None
    except CorruptFileError as err:
        print(f"xdimlib: {err}; rerunning {directory}", file=sys.stderr)
        shutil.rmtree(directory)
        return None


def expert_config(joints: int, seed: int = 0, budget: str = "default") -> ExpertConfig:
    joints = check_num_joints(joints, "joints")  # also turns numpy integers into int
    return ExpertConfig(joints=joints, seed=int(seed), total_steps=get_budget(budget).expert_steps[joints])


def expert_dir(config: ExpertConfig, results: str | Path | None = None) -> Path:
    results = default_results_dir() if results is None else results
    return run_dir(results, "experts", f"expert-j{config.joints}-s{config.seed}", config.to_dict())


def get_expert(config: ExpertConfig, results: str | Path | None = None, progress: bool = True) -> tuple[Path, dict]:
    """The cached expert for ``config`` (trained, or resumed, if needed): its folder and final.json."""
    directory = expert_dir(config, results)
    final = finished(directory)
    if final is None:
        try:
            final = train_expert(config, directory, resume=True, progress=progress)
        except CorruptFileError as err:
            print(f"xdimlib: {err}; retraining {directory} from scratch", file=sys.stderr)
            shutil.rmtree(directory)
            final = train_expert(config, directory, resume=False, progress=progress)
    return directory, final


def get_demos(config: ExpertConfig, results: str | Path | None = None, episodes: int = 100,
              progress: bool = True) -> Path:
    """The cached demonstrations (D_SE) of the expert for ``config``; makes them if missing or corrupted."""
    directory, _ = get_expert(config, results, progress)
    demos = directory / f"demos-{episodes}"
    try:
        load_demos(demos)
    except (FileNotFoundError, CorruptFileError) as err:
        if demos.exists():
            print(f"xdimlib: {err}; regenerating {demos}", file=sys.stderr)
        make_demos(directory, demos, episodes)
    return demos


# --- imitation runs ----------------------------------------------------------------------------------

CURVE_POINTS = 20
"""Evaluations of the target agent over a run (the learning curves), each on CURVE_EPISODES episodes."""
CURVE_EPISODES = 20
CHECKPOINTS = 5
"""Resumable checkpoints over a run (a resumed run loses at most 1/CHECKPOINTS of it)."""


def imitation_spec(config: AILConfig, budget: str) -> dict:
    """The full identity of an imitation run: its config and those of the two experts it uses."""
    return {"ail": config.to_dict(), "source_expert": expert_config(config.expert_joints, 0, budget).to_dict(),
            "target_expert": expert_config(config.agent_joints, 0, budget).to_dict()}


def imitation_dir(config: AILConfig, budget: str, results: str | Path | None = None) -> Path:
    results = default_results_dir() if results is None else results
    name = f"{config.method}-j{config.expert_joints}to{config.agent_joints}-s{config.seed}"
    return run_dir(results, "imitation", name, imitation_spec(config, budget))


def reference_scores(joints: int, budget: str, results: str | Path | None = None) -> dict[str, float]:
    """Expert (trained on this body with the true reward), random and zero-action returns on the evaluation targets."""
    _, final = get_expert(expert_config(joints, 0, budget), results, progress=False)
    base = baselines(joints)
    return {"expert": final["eval_ret"], "random": base["random"].ret, "zero": base["zero"].ret,
            "expert_final_distance": final["eval_final_distance"], "random_final_distance": base["random"].final_distance,
            "zero_final_distance": base["zero"].final_distance}


def safe_ratio(r_method: float, r_expert: float, r_baseline: float) -> float:
    """Eq. (15), or NaN (with a warning) where the expert does not beat the baseline (e.g. quick-budget experts)."""
    try:
        return imitation_ratio(r_method, r_expert, r_baseline)
    except ValueError as err:
        print(f"xdimlib: {err}: ratio undefined (NaN)", file=sys.stderr)
        return float("nan")


def run_imitation(config: AILConfig, budget: str = "default", results: str | Path | None = None,
                  resume: bool = True, progress: bool = True) -> dict:
    """Train (or resume, or reuse) one imitation run; returns its final.json content."""
    config.validate()
    get_budget(budget)
    directory = imitation_dir(config, budget, results)
    done = finished(directory)
    if done is not None:
        return done
    demos = load_demos(get_demos(expert_config(config.expert_joints, 0, budget), results, progress=progress))
    refs = reference_scores(config.agent_joints, budget, results)
    directory.mkdir(parents=True, exist_ok=True)
    write_json(directory / "config.json", {"kind": "imitation", "budget": budget, **imitation_spec(config, budget),
                                           "xdimlib": __version__, "torch": torch.__version__})
    trainer = AILTrainer(config, demos.obs, demos.next_obs, demos.actions)
    ckpt, elapsed0 = directory / "checkpoint.pt", 0.0
    if resume and ckpt.exists():
        try:
            state = load_checkpoint(ckpt)
            trainer.load_state_dict(state["trainer"])
            elapsed0 = float(state["elapsed"])
        except (CorruptFileError, KeyError, RuntimeError) as err:
            print(f"xdimlib: {err}; restarting {directory}", file=sys.stderr)
            trainer = AILTrainer(config, demos.obs, demos.next_obs, demos.actions)
    metrics = MetricsCSV(directory / "metrics.csv", resume_step=trainer.steps if trainer.steps else None)
    eval_every = max(config.steps // CURVE_POINTS, 1)
    ckpt_every = max(config.steps // CHECKPOINTS, 1)
    next_eval = (trainer.steps // eval_every + 1) * eval_every
    next_ckpt = (trainer.steps // ckpt_every + 1) * ckpt_every
    names = StateLayout(config.expert_joints).names if config.extractor == "shaping" else StateLayout(
        config.expert_joints).names[-len(StateLayout.COMMON):]
    bar = tqdm(total=config.steps, initial=trainer.steps, unit="step", unit_scale=True, disable=not progress,
               desc=f"{config.method} {config.expert_joints}→{config.agent_joints} s{config.seed}", mininterval=2.0)
    start, start_steps = time.time(), trainer.steps
    while trainer.steps < config.steps:
        stats = trainer.iterate()
        stats["steps_per_s"] = 2 * (trainer.steps - start_steps) / (time.time() - start)  # SA + TA env steps
        stats["ta_eval_return"] = stats["ta_eval_final_distance"] = float("nan")
        if trainer.steps >= next_eval or trainer.steps >= config.steps:
            next_eval += eval_every
            score = evaluate(policy_fn(trainer.ta.agent), config.agent_joints, CURVE_EPISODES, SELECT_SEED)
            stats["ta_eval_return"], stats["ta_eval_final_distance"] = score.ret, score.final_distance
        att = trainer.disc.attention_weights()
        if att is not None:
            stats.update({f"att[{n}]": float(a) for n, a in zip(names, att)})
        metrics.append(stats)
        bar.update(trainer.steps - bar.n)
        bar.set_postfix(ta=f"{stats['ta_return']:.1f}", sa=f"{stats['sa_return']:.1f}",
                        acc=f"{stats['acc_expert']:.2f}/{stats['acc_agent']:.2f}", refresh=False)
        if trainer.steps >= next_ckpt and trainer.steps < config.steps:
            next_ckpt += ckpt_every
            save_checkpoint(ckpt, {"trainer": trainer.state_dict(), "elapsed": elapsed0 + time.time() - start})
    bar.close()
    ta = evaluate(policy_fn(trainer.ta.agent), config.agent_joints)
    sa = evaluate(policy_fn(trainer.sa.agent), config.expert_joints)
    save_checkpoint(directory / "final.pt", {"trainer": trainer.state_dict()})
    final = {"method": config.method, "expert_joints": config.expert_joints, "agent_joints": config.agent_joints,
             "insert_slot": config.to_dict()["insert_slot"], "insert_value": config.insert_value,
             "attention": config.attention, "action_prior": config.action_prior, "seed": config.seed,
             "budget": budget, "env_steps": trainer.steps, "wall_time_s": elapsed0 + time.time() - start,
             **{f"ta_{k}": v for k, v in ta.to_dict().items()}, **{f"sa_{k}": v for k, v in sa.to_dict().items()},
             "ratio_random": safe_ratio(ta.ret, refs["expert"], refs["random"]),
             "ratio_zero": safe_ratio(ta.ret, refs["expert"], refs["zero"]),
             **{f"ref_{k}": v for k, v in refs.items()}, "xdimlib": __version__}
    if ckpt.exists():
        ckpt.unlink()  # final.pt holds the finished state
    write_json(directory / "final.json", final)
    return final


# --- sweeps --------------------------------------------------------------------------------------------


def _demos_ready(config: ExpertConfig, results: str | Path) -> bool:
    directory = expert_dir(config, results)
    return finished(directory) is not None and (directory / "demos-100" / "demos.json").exists()


def _init_worker() -> None:
    torch.set_num_threads(1)


def _expert_job(config: ExpertConfig, results: str) -> None:
    get_demos(config, results, progress=False)


def _imitation_job(config: AILConfig, budget: str, results: str) -> dict:
    return run_imitation(config, budget, results, progress=False)


def _execute(phases: list[list[tuple]], jobs: int, executor: Executor | None, desc: str) -> None:
    """Run (function, args) tasks phase by phase on ``executor`` (default: a spawn process pool), one progress bar.

    Nothing starts when there is nothing to do, so a finished sweep costs no worker start-up.
    """
    total = sum(map(len, phases))
    if total == 0:
        return
    pool = executor or ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn"), initializer=_init_worker)
    try:
        with tqdm(total=total, desc=desc, unit="run") as bar:
            for phase in phases:
                for f in as_completed([pool.submit(fn, *args) for fn, args in phase]):
                    f.result()
                    bar.update()
    finally:
        if executor is None:
            pool.shutdown()


def default_jobs() -> int:
    return os.cpu_count() or 1


def run_sweep(configs: list[AILConfig], budget: str, results: str | Path | None = None, jobs: int | None = None,
              executor: Executor | None = None) -> list[dict]:
    """Run imitation configs (cached) over an Executor, experts first; one progress bar for the sweep.

    ``executor``: any ``concurrent.futures.Executor`` (Dask's or Ray's work too); by default a
    local process pool of ``jobs`` workers (default: the machine's cores), one torch thread each.
    """
    for c in configs:
        c.validate()  # every config is checked before anything trains
    results = str(default_results_dir() if results is None else results)
    jobs = default_jobs() if jobs is None else jobs
    if jobs < 1:
        raise ValueError(f"jobs must be ≥ 1, got {jobs!r}")
    experts = [j for j in sorted({j for c in configs for j in (c.expert_joints, c.agent_joints)})
               if not _demos_ready(expert_config(j, 0, budget), results)]
    todo = [c for c in configs if finished(imitation_dir(c, budget, results)) is None]
    _execute([[(_expert_job, (expert_config(j, 0, budget), results)) for j in experts],
              [(_imitation_job, (c, budget, results)) for c in todo]], jobs, executor, f"sweep ({budget})")
    return [finished(imitation_dir(c, budget, results)) for c in configs]  # type: ignore[misc]


def load_results(configs: list[AILConfig], budget: str, results: str | Path | None = None) -> pd.DataFrame:
    """One row per finished run of ``configs``: method, joints, slot, value, seed, returns, ratios, distance, …"""
    rows = []
    for c in configs:
        final = finished(imitation_dir(c, budget, results))
        if final is None:
            raise FileNotFoundError(f"run {imitation_dir(c, budget, results)} has not finished: run the sweep first")
        rows.append({**final, "insert_slot": str(final["insert_slot"]), "insert_value": str(final["insert_value"])})
    return pd.DataFrame(rows)


def load_curves(configs: list[AILConfig], budget: str, results: str | Path | None = None) -> pd.DataFrame:
    """The metrics CSVs of ``configs`` stacked, with method, seed and the run's reference returns."""
    frames = []
    for c in configs:
        directory = imitation_dir(c, budget, results)
        final = read_json(directory / "final.json")
        df = pd.DataFrame(read_metrics(directory / "metrics.csv"))
        df["method"], df["seed"], df["action_prior"] = c.method, c.seed, c.action_prior
        df["expert_joints"], df["agent_joints"] = c.expert_joints, c.agent_joints
        for k in ("ref_expert", "ref_random", "ref_zero"):
            df[k] = final[k]
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


# --- the paper's grids -----------------------------------------------------------------------------

TABLE1_METHODS = ("gail+cca", "airl+cca", "airl+ae", "gail+shaping", "airl+shaping", "gail+shaping+dann",
                  "gail+shaping+mmd", "airl+shaping+dann", "airl+shaping+mmd", "gail+common", "airl+common")
"""Table I's nine methods in the paper's order (the AE row uses AIRL), then the beyond-the-paper ``common`` rows."""
TABLE2_SLOTS = (1, 2, 3, "random")
TABLE3_VALUES = (0.0, "fixed-random", "random")
TABLE4_JOINTS = ((3, 2), (4, 2), (4, 3), (5, 2), (5, 4))


def imitation_config(budget: str, method: str = "airl+shaping", seed: int = 0, **fields) -> AILConfig:
    """An AILConfig with the budget's steps for its algorithm; ``fields`` override the rest."""
    b = get_budget(budget)
    steps = b.airl_steps if method.startswith("airl") else b.gail_steps
    return AILConfig(method=method, seed=seed, steps=steps, **fields)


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


def figures_dir(budget: str) -> Path:
    """``figures/quick`` for the smoke budget (ignored by git), ``figures/`` for default and paper."""
    get_budget(budget)
    return project_root() / "figures" / ("quick" if budget == "quick" else "")


def seeds_for(budget: str, seeds: int | None) -> int:
    """The notebook's seed count, or the budget's default."""
    n = get_budget(budget).seeds if seeds is None else seeds
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"seeds must be a positive integer, got {seeds!r}")
    return n


def experts_table(budget: str, joints: tuple[int, ...] = (2, 3, 4, 5, 6), results: str | Path | None = None,
                  jobs: int | None = None, executor: Executor | None = None) -> pd.DataFrame:
    """Train (cached) the experts and demos of every body, then tabulate them beside the random and zero-action baselines."""
    results = str(default_results_dir() if results is None else results)
    jobs = default_jobs() if jobs is None else jobs
    _execute([[(_expert_job, (expert_config(j, 0, budget), results)) for j in joints
               if not _demos_ready(expert_config(j, 0, budget), results)]], jobs, executor, f"experts ({budget})")
    rows = []
    for j in joints:
        config = expert_config(j, 0, budget)
        directory, final = get_expert(config, results, progress=False)
        demos = read_json(directory / "demos-100" / "demos.json")
        base = baselines(j)
        rows.append({"joints": j, "expert_return": final["eval_ret"], "expert_final_distance": final["eval_final_distance"],
                     "expert_success": final["eval_success_rate"], "expert_ctrl": final["eval_ret_ctrl"],
                     "train_steps": final["steps"], "best_step": final["best_step"], "wall_time_s": final["wall_time_s"],
                     "demo_return": demos["mean_return"], "random_return": base["random"].ret,
                     "zero_return": base["zero"].ret, "zero_final_distance": base["zero"].final_distance})
    return pd.DataFrame(rows)
