"""Imitation runs through the cache: every method end to end, a registered toy method, resume, sweeps."""

import dataclasses
import json
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import torch
from conftest import TINY_BUDGET, kill_at_call

from xdimlib.core.storage import load_checkpoint, read_json, read_metrics
from xdimlib.imitation import methods
from xdimlib.imitation.ail import AILConfig, AILTrainer
from xdimlib.learn.ppo import PPOConfig
from xdimlib.pipeline import runs, sweeps
from xdimlib.pipeline.grids import TABLE1_METHODS
from xdimlib.reports import tables

SMALL_PPO = PPOConfig(num_envs=8, minibatch_size=400, update_epochs=1)


def small(method: str = "gail+shaping", **fields) -> AILConfig:
    return AILConfig(method=method, **{"steps": 1600, "ppo": SMALL_PPO, "curve_episodes": 4, **fields})


def imitate(config: AILConfig, results, **kw) -> dict:
    return runs.run_imitation(config, runs.imitation_inputs(config, TINY_BUDGET, results, progress=False), results,
                              progress=False, **kw)


@pytest.mark.slow
@pytest.mark.parametrize("method", TABLE1_METHODS)
def test_every_method_runs_end_to_end(tiny_copy, method):
    config = small(method, action_prior=1.0 if "gail" in method else 0.0)
    final = imitate(config, tiny_copy)
    directory = runs.imitation_dir(config, TINY_BUDGET, tiny_copy)
    saved = read_json(directory / "config.json")
    assert saved["ail"] == config.to_dict() and saved["kind"] == "imitation"
    assert {"xdimlib", "torch", "schema", "demos", "reference", "evaluation"} <= set(saved)
    rows = read_metrics(directory / "metrics.csv")
    assert [r["step"] for r in rows] == [400, 800, 1200, 1600]
    assert {"sa_return", "ta_return", "disc_loss", "acc_expert", "acc_agent", "domain_loss", "steps_per_s"} <= set(rows[0])
    assert np.isfinite(rows[-1]["domain_loss"]) == method.endswith("+dann")
    assert np.isfinite(rows[-1]["mmd"]) == method.endswith("+mmd")
    assert final["steps"] == 1600 and final["env_steps"] == 3200 and final["action_prior"] == config.action_prior
    for key in ("ta_ret", "ratio_random", "ratio_zero", "ta_final_distance", "ta_success_rate", "sa_ret"):
        assert np.isfinite(final[key])
    assert final["ratio_random"] == pytest.approx(
        (final["ta_ret"] - final["ref_random"]) / (final["ref_expert"] - final["ref_random"]))
    assert set(final["artefacts"]) == {"final.pt", "metrics.csv", "config.json"}
    assert not (directory / "checkpoint.pt").exists()


@pytest.fixture
def toy_method(monkeypatch):
    """The registry as a process started with ``XDIM_METHODS=toy_method`` sees it; undone afterwards."""
    monkeypatch.setenv(methods.PLUGINS_VARIABLE, "toy_method")
    monkeypatch.delitem(sys.modules, "toy_method", raising=False)
    monkeypatch.setattr(methods, "EXTRACTORS", dict(methods.EXTRACTORS))
    for cached in (methods._load_plugins, methods._names, methods._parse):
        cached.cache_clear()
    yield
    monkeypatch.undo()
    for cached in (methods._load_plugins, methods._names, methods._parse):
        cached.cache_clear()


def test_the_toy_method_runs_end_to_end_in_spawned_workers_and_is_tabulated(toy_method, tiny_copy):
    """docs/adding-a-method.md's toy, registered by naming its module in XDIM_METHODS: a two-process sweep (spawned
    workers, which import it themselves) trains it, and its runs are tabulated under its label."""
    assert "gail+fingertip+dann" in methods.method_names()
    configs = [small("gail+fingertip", attention=True, steps=800, seed=s) for s in (0, 1)]
    finals = sweeps.run_sweep(configs, TINY_BUDGET, tiny_copy, jobs=2)
    assert [f["method"] for f in finals] == ["gail+fingertip"] * 2 and all(np.isfinite(f["ta_ret"]) for f in finals)
    rows = read_metrics(runs.imitation_dir(configs[0], TINY_BUDGET, tiny_copy) / "metrics.csv")
    assert [k for k in rows[0] if k.startswith("att[")] == ["att[x_f]", "att[y_f]"]
    df = runs.load_results(configs, TINY_BUDGET, tiny_copy)
    refs = runs.reference_scores(2, TINY_BUDGET, tiny_copy)
    assert tables.table1_rows(df, refs)[-1]["label"] == "GAIL+fingertip (beyond paper; told)"


def test_a_method_module_that_cannot_be_imported_is_named(monkeypatch):
    monkeypatch.setenv(methods.PLUGINS_VARIABLE, "no_such_module")
    methods._load_plugins.cache_clear()
    try:
        with pytest.raises(ImportError, match="XDIM_METHODS names 'no_such_module', which cannot be imported"):
            methods.method_names()
    finally:
        monkeypatch.undo()
        methods._load_plugins.cache_clear()


def test_attention_is_logged_and_results_load(tiny_copy):
    configs = [small("airl+shaping", attention=True, steps=800, seed=s) for s in (0, 1)]
    sweeps.run_sweep(configs, TINY_BUDGET, tiny_copy, executor=ThreadPoolExecutor(2))
    rows = read_metrics(runs.imitation_dir(configs[0], TINY_BUDGET, tiny_copy) / "metrics.csv")
    att = [k for k in rows[0] if k.startswith("att[")]
    assert att[0] == "att[cos θ1]" and att[-1] == "att[z_t]" and len(att) == 15
    assert sum(rows[-1][k] for k in att) == pytest.approx(1.0, abs=1e-5)
    df = runs.load_results(configs, TINY_BUDGET, tiny_copy)
    assert list(df["seed"]) == [0, 1] and {"method", "ta_ret", "ratio_zero", "wall_time_s"} <= set(df.columns)
    expert = read_json(runs.expert_dir(runs.expert_config(3, 0, TINY_BUDGET), tiny_copy) / "final.json")
    own = [read_json(runs.imitation_dir(c, TINY_BUDGET, tiny_copy) / "final.json")["env_steps"] for c in configs]
    assert list(df["cost_env_steps"]) == [e + expert["env_steps"] + 100 * 50 for e in own]  # SE's expert and demos
    curves = runs.load_curves(configs, TINY_BUDGET, tiny_copy)
    assert len(curves) == 4 and "ref_expert" in curves


def _state_tensors(state: dict) -> dict[str, torch.Tensor]:
    """Every tensor of a nested state dict, by path."""
    out = {}

    def walk(prefix: str, value) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}/{k}", v)
        elif isinstance(value, torch.Tensor):
            out[prefix] = value
    walk("", state)
    return out


def _without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "steps_per_s"} for r in rows]


@pytest.mark.slow
def test_interrupted_imitation_resumes_bit_identical(tiny_copy, monkeypatch):
    config = small("airl+shaping+dann", steps=2000, insert_value="random")
    imitate(config, tiny_copy)
    d = runs.imitation_dir(config, TINY_BUDGET, tiny_copy)
    reference_rows = read_metrics(d / "metrics.csv")
    reference_state = _state_tensors(load_checkpoint(d / "final.pt"))
    # the same training under another key, killed after its checkpoint at 1200 steps, then resumed
    killed = dataclasses.replace(config, curve_points=10)  # another key, the same training
    kill_at_call(monkeypatch, AILTrainer, "iterate", 4)
    with pytest.raises(KeyboardInterrupt):
        imitate(killed, tiny_copy)
    monkeypatch.undo()
    dk = runs.imitation_dir(killed, TINY_BUDGET, tiny_copy)
    assert (dk / "checkpoint.pt").exists() and not (dk / "final.json").exists()
    final = imitate(killed, tiny_copy)
    assert final["steps"] == 2000
    rows = read_metrics(dk / "metrics.csv")
    assert [r["step"] for r in rows] == [400, 800, 1200, 1600, 2000]
    drop = ("ta_eval_return", "ta_eval_final_distance")  # evaluated on another schedule
    np.testing.assert_equal([{k: v for k, v in r.items() if k not in drop} for r in _without_timing(rows)],
                            [{k: v for k, v in r.items() if k not in drop} for r in _without_timing(reference_rows)])
    state = _state_tensors(load_checkpoint(dk / "final.pt"))
    assert state.keys() == reference_state.keys()
    for key in state:
        torch.testing.assert_close(state[key], reference_state[key], rtol=0, atol=0, msg=key)
    # a finished run is reused, not retrained
    monkeypatch.setattr(AILTrainer, "iterate", lambda self: pytest.fail("retrained a finished run"))
    assert imitate(killed, tiny_copy) == final


def test_sweep_runs_on_any_executor_and_skips_finished_runs(tiny_copy, monkeypatch):
    configs = [small(m, steps=800) for m in ("gail+shaping", "airl+cca")]
    with ThreadPoolExecutor(2) as pool:
        out = sweeps.run_sweep(configs, TINY_BUDGET, tiny_copy, executor=pool)
    assert [o["method"] for o in out] == ["gail+shaping", "airl+cca"]
    monkeypatch.setattr(sweeps, "execute", lambda phases, *a: pytest.fail("started work") if any(phases) else None)
    assert sweeps.run_sweep(configs, TINY_BUDGET, tiny_copy) == out
    with pytest.raises(ValueError, match="unknown method"):
        sweeps.run_sweep([AILConfig(method="nope")], TINY_BUDGET, tiny_copy)
    with pytest.raises(ValueError, match="jobs must be a whole number from 1 to 1024, got 0"):
        sweeps.run_sweep(configs, TINY_BUDGET, tiny_copy, jobs=0)


def test_ta_negatives_train_no_source_agent(tiny_copy):
    final = imitate(small("gail+common", negatives="ta", steps=800, action_prior=1.0), tiny_copy)
    assert final["negatives"] == "ta" and final["steps"] == final["env_steps"] == 800
    assert np.isnan(final["sa_ret"]) and np.isfinite(final["ta_ret"]) and np.isfinite(final["ratio_zero"])


def test_gwil_runs_end_to_end(tiny_copy):
    final = imitate(small("gwil+raw", steps=800, action_prior=1.0), tiny_copy)
    assert final["method"] == "gwil+raw" and final["env_steps"] == 800 and np.isfinite(final["ta_ret"])


def test_the_stepwise_gate_trains_its_other_experts_and_is_checked_against_their_demos(tiny_copy, capsys):
    """A sweep of the stepwise gate on 3 → 2 trains the 6-, 4- and 5-joint experts first; the run's identity and
    final.json name each one's demonstrations, and changed ones invalidate the run as the source expert's do."""
    config = small("gail+experts-stepwise-gate", negatives="sa+ta", insert_value="on-manifold", steps=800)
    assert config.source_joints == (3, 6, 4, 5)
    [final] = sweeps.run_sweep([config], TINY_BUDGET, tiny_copy, jobs=1)
    demos = {j: runs.expert_dir(runs.expert_config(j, 0, TINY_BUDGET), tiny_copy) / "demos-100" / "demos.json"
             for j in (3, 4, 5, 6)}
    assert final["second_demos_sha256"] == read_json(demos[6])["sha256"] != final["demos_sha256"]
    assert [final[f"other_demos_sha256_j{j}"] for j in (4, 5)] == [read_json(demos[j])["sha256"] for j in (4, 5)]
    saved = read_json(runs.imitation_dir(config, TINY_BUDGET, tiny_copy) / "config.json")
    assert saved["second_demos"]["expert"]["expert"]["joints"] == 6 and sorted(saved["other_demos"]) == ["4", "5"]
    assert "second_demos" not in runs.imitation_spec(small(), TINY_BUDGET)  # other runs keep their identity
    assert runs.finished_imitation(config, TINY_BUDGET, tiny_copy) == final
    meta = read_json(demos[5])
    demos[5].write_text(json.dumps({**meta, "sha256": "0" * 64}))
    assert runs.finished_imitation(config, TINY_BUDGET, tiny_copy) is None
    assert "the demonstrations changed since this run was trained" in capsys.readouterr().err


@pytest.mark.slow
def test_a_new_expert_draw_and_own_demonstrations_are_what_the_run_reads(tiny_copy):
    """``expert_seed`` trains and reads other experts (TA's reference too); ``other_demos='own'`` demonstrates the
    other bodies on targets of their own (paired: the same target at every step of an episode as SE's)."""
    paired = small("gail+experts-stepwise-gate", negatives="sa+ta", insert_value="on-manifold", steps=800,
                   expert_seed=7)
    own = dataclasses.replace(paired, other_demos="own")
    assert runs.imitation_dir(paired, TINY_BUDGET, tiny_copy) != runs.imitation_dir(own, TINY_BUDGET, tiny_copy)
    finals = sweeps.run_sweep([paired, own], TINY_BUDGET, tiny_copy, jobs=2)
    experts = {j: runs.expert_config(j, 7, TINY_BUDGET) for j in (2, 3, 4, 5, 6)}
    assert all((runs.expert_dir(e, tiny_copy) / "final.json").exists() for e in experts.values())
    assert finals[0]["ref_expert"] == runs.reference_scores(2, TINY_BUDGET, tiny_copy, expert_seed=7)["expert"]
    se = runs.load_demos(runs.demos_dir(experts[3], tiny_copy))
    for j in (4, 5, 6):
        seed = runs.DEMO_SEED + j * runs.OWN_DEMOS_STRIDE
        on_se, on_own = (runs.load_demos(runs.demos_dir(experts[j], tiny_copy, seed=s)) for s in (runs.DEMO_SEED, seed))
        target = lambda d: d.obs[:, 0, d.layout.target]  # noqa: E731
        assert np.array_equal(target(on_se), target(se)) and not np.isclose(target(on_own), target(se)).all()
        key = "second_demos_sha256" if j == 6 else f"other_demos_sha256_j{j}"
        assert finals[0][key] == on_se.meta["sha256"] and finals[1][key] == on_own.meta["sha256"]
    assert finals[0]["demos_sha256"] == finals[1]["demos_sha256"] == se.meta["sha256"]  # SE's stay on SE's targets
    table = runs.load_results([paired, own], TINY_BUDGET, tiny_copy)
    assert table["other_demos"].tolist() == ["paired", "own"] and table["expert_seed"].tolist() == [7, 7]
    cost = sum(runs.expert_env_steps(experts[j], tiny_copy) for j in (3, 6, 4, 5))
    assert table["cost_env_steps"].tolist() == [f["env_steps"] + cost for f in finals]
    listed = runs.catalogue(tiny_copy).set_index("folder")["experts"]
    assert [listed[runs.imitation_dir(c, TINY_BUDGET, tiny_copy).name] for c in (paired, own)] == [
        "draw 7", "draw 7, others on their own targets"]
    with pytest.raises(ValueError, match="other_demos='own' means nothing for gail\\+shaping"):
        small("gail+shaping", other_demos="own").validate()


def test_an_undefined_ratio_is_nan_with_a_line_on_stderr_unless_a_sweep_asks_not(capsys):
    assert runs.safe_ratio(-10.0, -4.0, -44.0) == pytest.approx(34 / 40) and capsys.readouterr().err == ""
    assert np.isnan(runs.safe_ratio(-10.0, -13.0, -12.0))  # the expert does not beat the zero-action policy
    assert "ratio undefined (NaN)" in capsys.readouterr().err
    assert np.isnan(runs.safe_ratio(-10.0, -13.0, -12.0, warn=False)) and capsys.readouterr().err == ""
