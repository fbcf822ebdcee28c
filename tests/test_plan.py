"""xdim plan: the pipeline's runs and env steps at a budget, and their cost at a measured rate."""

import pytest

from xdimlib.core.budgets import get_budget
from xdimlib.imitation.ail import run_couplings, run_env_steps, source_agent_share, trains_source_agent
from xdimlib.pipeline import grids
from xdimlib.plan import EXPERT_JOINTS, pipeline_configs, plan
from xdimlib.sim.families import get_family


def test_the_plan_counts_every_run_of_the_notebooks_once():
    configs = pipeline_configs("default")
    assert len(configs) == len(set(configs))
    assert set(grids.table5_configs("default", 5)) <= set(configs) and set(grids.table1_configs("default", 3)) <= set(configs)
    p = plan("default", {"imitation": 10_000.0, "expert": 5_000.0, "coupling_s": 0.01})
    assert p.runs == len(configs)
    assert p.env_steps == sum(round(c.steps * (1 + source_agent_share(c))) for c in configs)
    settled = grids.imitation_config("default", "gail+experts-stepwise-gate", expert_joints=4, agent_joints=3,
                                     negatives="sa+ta", insert_value="on-manifold")
    assert source_agent_share(settled) == 0.5  # SA stops half-way
    assert source_agent_share(grids.imitation_config("default", "gail+gate", negatives="sa+ta")) == 1.0
    assert source_agent_share(grids.imitation_config("default", "gail+common", negatives="ta")) == 0.0
    assert p.expert_env_steps == sum(get_budget("default").expert_steps[j] for j in EXPERT_JOINTS)
    gwil = [c for c in configs if c.method == "gwil+raw"]
    assert gwil and p.couplings == sum(-(-c.steps // 3200) * 64 for c in gwil)  # a TA episode's each, whole rollouts
    assert p.coupling_hours == pytest.approx(p.couplings * 0.01 / 3600)
    assert p.core_hours == pytest.approx((p.env_steps / 10_000 + p.expert_env_steps / 5_000) / 3600 + p.coupling_hours)
    assert p.wall_hours(4) == pytest.approx(p.core_hours / 4)
    assert not trains_source_agent(grids.imitation_config("default", "gail+common", negatives="ta"))
    assert trains_source_agent(grids.imitation_config("default", "gail+gate", negatives="ta"))


def test_the_protocol_is_its_own_pipeline_on_seeds_and_experts_no_table_uses():
    """docs/protocol.md's grid: four methods × five pairs × ten fresh seeds at 3M TA steps on the expert draw 100,
    then the control's ten runs; no run of the tables' pipeline shares a seed or an expert draw with it."""
    confirm, control = grids.confirm_configs("default"), grids.control_configs("default")
    assert len(confirm) == len(set(confirm)) == 200 and len(control) == 10
    assert {c.seed for c in confirm} == set(range(100, 110)) and {c.seed for c in control} == set(range(100, 105))
    assert {(c.steps, c.expert_seed, c.action_prior) for c in confirm + control} == {(3_000_000, 100, 1.0)}
    assert {c.other_demos for c in control} == {"own"} and {c.method for c in control} == {"gail+experts-stepwise-gate"}
    assert set(grids.control_paired("default")) <= set(confirm)
    tables = pipeline_configs("default")
    assert not {c.seed for c in tables} & {c.seed for c in confirm} and {c.expert_seed for c in tables} == {0}
    paper = grids.paper_budget_configs("default")
    assert sorted((c.method, c.steps, c.seed) for c in paper) == [
        ("airl+shaping", 120_000_000, s) for s in range(3)] + [("gail+shaping+mmd", 70_000_000, s) for s in range(3)]
    assert {(c.action_prior, c.negatives, c.expert_joints, c.agent_joints) for c in paper} == {(0.0, "sa", 3, 2)}
    p = plan("default", {"imitation": 10_000.0, "expert": 5_000.0, "coupling_s": 0.01}, "confirm")
    assert p.runs == 216 and p.env_steps == sum(run_env_steps(c) for c in confirm + control + paper)
    assert set(grids.paper_budget_configs("quick")) <= set(pipeline_configs("quick"))  # its smoke test: Table I's runs
    smoke = grids.confirm_configs("quick")
    assert len(smoke) == 20 and {c.seed for c in smoke} == {100} and len(grids.control_configs("quick")) == 2
    with pytest.raises(ValueError, match="seeds must be from 1 to 10"):
        grids.confirm_seeds("default", 11)


def test_the_pipeline_efficiency_counts_the_runs_trained_since_it_started(tiny_copy, capsys):
    """run_all.sh's closing line: env steps of the runs whose final.json was written during the pipeline, over
    cores × the raw rate; runs finished before it, and runs set aside, count nothing."""
    import os
    import time

    from xdimlib.core.storage import read_json
    from xdimlib.plan import efficiency, main, moved_env_steps

    finals = sorted(tiny_copy.glob("experts/*/final.json"))
    assert len(finals) == 2
    old = time.time() - 3600
    for f in finals:
        os.utime(f, (old, old))
    since = time.time() - 60
    assert moved_env_steps(tiny_copy, since) == (0, 0)
    os.utime(finals[0])  # as if trained during the pipeline
    steps = read_json(finals[0])["steps"]
    assert moved_env_steps(tiny_copy, since) == (steps, 1)
    aside = finals[1].parent.with_name(finals[1].parent.name + ".corrupt-1")
    finals[1].parent.rename(aside)
    os.utime(aside / "final.json")
    assert moved_env_steps(tiny_copy, since) == (steps, 1)
    assert efficiency(50_000, 10.0, 2, 5_000.0) == 0.5
    main(["--efficiency", "--since", str(since), "--wall", "2", "--cores", "2", "--raw", "1000",
          "--results", str(tiny_copy)])
    assert f"{steps:,} env steps moved by 1 run in 2 s" in capsys.readouterr().out
    main(["--efficiency", "--since", str(time.time() + 60), "--wall", "2", "--cores", "2", "--raw", "1000",
          "--results", str(tiny_copy)])
    assert "every run came from the cache" in capsys.readouterr().out
    main(["--raw-rate"])
    assert float(capsys.readouterr().out) > 0


def test_the_swimmers_pipeline_counts_its_runs_and_its_experts():
    configs = pipeline_configs("default", "swimmer")
    assert configs == grids.swimmer_configs("default", 5) and len(configs) == len(set(configs)) == 80
    p = plan("default", {"imitation": 3_000.0, "expert": 2_500.0, "coupling_s": 8.0}, "swimmer")
    assert p.runs == 80 and p.env_steps == sum(run_env_steps(c) for c in configs)
    assert p.expert_env_steps == 4 * 1_000_000  # one expert of every swimmer, 3 to 6 links
    assert p.couplings == 2 * 5 * 1_000  # GWIL on two pairs, five seeds, a coupling per 1000-step TA episode
    quick = grids.swimmer_config("quick", "gwil+raw", 0, 4, 3)
    assert run_couplings(quick) == 4  # 4,000 steps: one rollout of four 1000-step episodes
    assert p.core_hours == pytest.approx((p.env_steps / 3_000 + p.expert_env_steps / 2_500 + p.couplings * 8) / 3600)


def test_a_coupling_is_timed_on_episodes_of_the_familys_length(monkeypatch):
    from xdimlib.imitation import gwil
    from xdimlib.plan import coupling_seconds

    shapes = []
    real = gwil.gw_rewards
    monkeypatch.setattr(gwil, "gw_rewards", lambda a, b: (shapes.append((a.shape, b.shape)), real(a, b))[1])
    assert coupling_seconds("reacher", 3, 2) > 0
    dim = get_family("reacher").make_layout
    assert shapes == [((50, dim(2).dim), (50, dim(3).dim))]  # TA's 2-joint states against SE's 3-joint ones
