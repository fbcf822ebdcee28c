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
import os
import shutil
import sys
from pathlib import Path

from .envs import check_num_joints
from .experts import ExpertConfig, load_demos, make_demos, train_expert
from .storage import CorruptFileError, read_json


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
    "quick": Budget("quick", {n: 100_000 for n in range(2, 7)}, 20_000, 20_000, 1),
    "default": Budget("default", {2: 1_500_000, 3: 1_500_000, 4: 3_000_000, 5: 3_000_000, 6: 3_000_000},
                      1_500_000, 1_500_000, 3),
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


def default_results_dir() -> Path:
    """``$XDIM_RESULTS`` or ``results/`` beside the notebooks (the repository root)."""
    return Path(os.environ.get("XDIM_RESULTS", Path(__file__).resolve().parent.parent / "results"))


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
    check_num_joints(joints, "joints")
    return ExpertConfig(joints=joints, seed=seed, total_steps=get_budget(budget).expert_steps[joints])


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
