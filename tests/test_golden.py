"""The kept methods' run keys and a two-iteration trace of each, against the values recorded in
``tests/golden/methods.json``: a refactor that changes a run's identity or a single bit of its training fails here,
naming the run. On the portable code paths (``core.numerics``) the traces hold on any x86-64 CPU with AVX2.

``python tests/test_golden.py --record`` records them anew, with a change that changes results and bumps
``RESULTS_SCHEMA``.
"""

import xdimlib  # noqa: F401,I001  (first, also when run as a script: the portable code paths)

import hashlib
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from xdimlib.core import numerics
from xdimlib.core.provenance import machine
from xdimlib.imitation.ail import AILConfig, AILTrainer
from xdimlib.imitation.methods import method_names
from xdimlib.learn.ppo import PPOConfig
from xdimlib.pipeline import grids
from xdimlib.pipeline.runs import expert_config, expert_dir, imitation_dir
from xdimlib.sim.envs import StateLayout

GOLDEN = json.loads((Path(__file__).parent / "golden" / "methods.json").read_text())
PPO = PPOConfig(num_envs=4, num_steps=50, minibatch_size=100, update_epochs=1)
STEPWISE = "gail+experts-stepwise-gate"


def describe(budget: str, c: dict) -> str:
    return (f"{budget}:{c['method']}:{c['expert_joints']}to{c['agent_joints']}:c{c['action_prior']}:{c['negatives']}:"
            f"slot{c['insert_slot']}:v{c['insert_value']}:att{int(c['attention'])}:{c['steps']}:s{c['seed']}")


def grid_configs(budget: str) -> list[AILConfig]:
    """Every table's configs (five seeds) and the stepwise gate's runs at 3M steps (seeds 0–4 and 15–19)."""
    configs = (grids.table1_configs(budget, 5) + grids.table2_configs(budget, 5) + grids.table3_configs(budget, 5)
               + grids.table4_configs(budget, 5) + grids.table4_configs(budget, 5, 1.0, "gail+common")
               + grids.attention_configs(budget, 5) + grids.table5_configs(budget, 5))
    configs += [grids.imitation_config(budget, STEPWISE, s, expert_joints=L, agent_joints=M, negatives="sa+ta",
                                       insert_value="on-manifold", action_prior=1.0, steps=3_000_000)
                for L, M in grids.TABLE4_JOINTS for s in [*range(5), *range(15, 20)]]
    return configs


@pytest.mark.parametrize("budget", ["quick", "default"])
def test_every_kept_runs_folder_name_and_key_are_as_recorded(budget):
    recorded = {k: v for k, v in GOLDEN["run_dirs"].items() if k.startswith(f"{budget}:")}
    found = {describe(budget, c.to_dict()): imitation_dir(c, budget, "/R").name for c in grid_configs(budget)}
    found.update({f"{budget}:expert{j}": expert_dir(expert_config(j, 0, budget), "/R").name for j in range(2, 7)})
    assert set(recorded) <= set(found), f"runs no grid makes any more: {sorted(set(recorded) - set(found))[:5]}"
    changed = {k: (recorded[k], found[k]) for k in recorded if found[k] != recorded[k]}
    assert not changed, f"{len(changed)} run keys changed, e.g. {next(iter(changed.items()))}"


def _demos(joints: int, seed: int) -> SimpleNamespace:
    g = np.random.default_rng(seed)
    d = StateLayout(joints).dim
    return SimpleNamespace(obs=g.normal(size=(6, 50, d)).astype(np.float32),
                           next_obs=g.normal(size=(6, 50, d)).astype(np.float32),
                           actions=g.uniform(-1, 1, size=(6, 50, joints)).astype(np.float32))


def trace_configs() -> list[AILConfig]:
    """Every method the registry lists and accepts, on small runs; then three other settings."""
    configs = []
    for method in method_names():
        gate = "gate" in method.split("+")[1]
        config = AILConfig(method=method, steps=400, seed=3, action_prior=0.5, ppo=PPO,
                           **({"negatives": "sa+ta", "insert_value": "on-manifold"} if gate else {}))
        try:
            config.validate()
        except ValueError:
            continue
        configs.append(config)
    return configs + [
        AILConfig(method="gail+common", negatives="ta", steps=400, seed=4, ppo=PPO, action_prior=1.0),
        AILConfig(method="airl+shaping", insert_slot=2, insert_value="random", attention=True, steps=400, seed=5,
                  ppo=PPO),
        AILConfig(method=STEPWISE, expert_joints=4, agent_joints=3, negatives="sa+ta", insert_value="on-manifold",
                  steps=400, seed=6, ppo=PPO, action_prior=1.0)]


def trace(config: AILConfig) -> dict[str, str]:
    """Two iterations on synthetic demonstrations: the sha256 of their metrics rows and of the trainer's tensors."""
    L, *second_and_others = config.source_joints  # as recorded: SE's seed 0, the second expert's 1, the others' 10 + j
    extractor = config.components.extractor
    seeds = {extractor.second_joints(L): 1, **{j: 10 + j for j in extractor.other_joints(L, config.agent_joints)}}
    trainer = AILTrainer(config, {L: _demos(L, 0), **{j: _demos(j, seeds[j]) for j in second_and_others}})
    rows = [{k: repr(v) for k, v in trainer.iterate().items()} for _ in range(2)]
    tensors = []

    def walk(x):
        if isinstance(x, torch.Tensor):
            tensors.append(hashlib.sha256(x.detach().contiguous().numpy().tobytes()).hexdigest()[:16])
        elif isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, (list, tuple)):
            for v in x:
                walk(v)

    walk(trainer.state_dict())
    return {"rows_sha256": hashlib.sha256(json.dumps(rows, sort_keys=True).encode()).hexdigest(),
            "tensors_sha256": hashlib.sha256(json.dumps(sorted(tensors)).encode()).hexdigest(),
            "ta_learned_reward": rows[-1]["ta_learned_reward"]}


def test_the_traces_cover_every_method_the_registry_accepts():
    assert {describe("trace", c.to_dict()) for c in trace_configs()} == set(GOLDEN["traces"])


@pytest.mark.parametrize("config", trace_configs(), ids=lambda c: describe("trace", c.to_dict()))
def test_two_iterations_of_every_kept_method_are_bit_identical_to_the_recorded_ones(config):
    if numerics.label() != numerics.PORTABLE_LABEL:
        pytest.skip(f"this process runs native code paths ({machine()}): the traces hold on the portable ones")
    name = describe("trace", config.to_dict())
    assert trace(config) == GOLDEN["traces"][name], f"{name} on {machine()}; recorded on {GOLDEN['machine']}"


def record() -> dict:
    """The golden values as this code makes them."""
    run_dirs = {}
    for budget in ("quick", "default"):
        run_dirs.update({describe(budget, c.to_dict()): imitation_dir(c, budget, "/R").name
                         for c in grid_configs(budget)})
        run_dirs.update({f"{budget}:expert{j}": expert_dir(expert_config(j, 0, budget), "/R").name
                         for j in range(2, 7)})
    here = {k: v for k, v in machine().items() if k != "platform"}
    return {"machine": here, "run_dirs": run_dirs,
            "traces": {describe("trace", c.to_dict()): trace(c) for c in trace_configs()}}


if __name__ == "__main__":
    import sys
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_golden.py --record")
    torch.set_num_threads(1)
    (Path(__file__).parent / "golden" / "methods.json").write_text(json.dumps(record(), indent=0, sort_keys=True)
                                                                     + "\n")
