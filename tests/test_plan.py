"""xdim plan: the pipeline's runs and env steps at a budget, and their cost at a measured rate."""

import pytest

from xdimlib import grids
from xdimlib.ail import trains_source_agent
from xdimlib.plan import pipeline_configs, plan


def test_the_plan_counts_every_run_of_the_notebooks_once():
    configs = pipeline_configs("default")
    assert len(configs) == len(set(configs))
    assert set(grids.table5_configs("default", 5)) <= set(configs) and set(grids.table1_configs("default", 3)) <= set(configs)
    p = plan("default", {"imitation": 10_000.0, "expert": 5_000.0})
    assert p.runs == len(configs)
    assert p.env_steps == sum(c.steps * (2 if trains_source_agent(c) else 1) for c in configs)
    assert p.expert_env_steps == 1_500_000 * 2 + 3_000_000 * 3
    assert p.core_hours == pytest.approx((p.env_steps / 10_000 + p.expert_env_steps / 5_000) / 3600)
    assert p.wall_hours(4) == pytest.approx(p.core_hours / 4)
    assert not trains_source_agent(grids.imitation_config("default", "gail+common", negatives="ta"))
    assert trains_source_agent(grids.imitation_config("default", "gail+gate", negatives="ta"))
