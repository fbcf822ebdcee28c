"""The benchmarks run and report every rate they promise, and print the ratios of the rates they measured (their
timings are not asserted)."""

import re

import pytest

from xdimlib.bench import bench_ail, bench_envs, bench_ppo, print_ail, print_envs, print_ppo


def printed(out: str, label: str) -> float:
    """The number a benchmark printed after ``label``."""
    return float(re.search(re.escape(label) + r":\s+([0-9.]+)", out).group(1))


def test_bench_envs_prints_the_ratios_of_the_rates_it_measured(capsys):
    rates = bench_envs(num_envs=4, num_joints=2, steps=50, repeats=1)
    assert set(rates) == {"raw mj_step (1 core)", "gymnasium Reacher-v5", "xdimlib Reacher-v0",
                          "gymnasium Reacher-v5 SyncVectorEnv(4)", "xdimlib BatchedReacherEnv(4)",
                          "xdimlib BatchedReacherEnv(4, 2 threads)", "gymnasium Swimmer-v5", "xdimlib Swimmer-v0",
                          "gymnasium Swimmer-v5 SyncVectorEnv(4)", "xdimlib BatchedSwimmerEnv(4)"}
    print_envs(rates, 4)
    out, ours = capsys.readouterr().out, rates["xdimlib BatchedReacherEnv(4)"]
    assert printed(out, "ratio batched / raw mj_step (reacher)") == round(ours / rates["raw mj_step (1 core)"], 2)
    for family, batched in (("Reacher", "BatchedReacherEnv"), ("Swimmer", "BatchedSwimmerEnv")):
        assert printed(out, f"ratio batched / gymnasium {family}-v5 SyncVectorEnv") == round(
            rates[f"xdimlib {batched}(4)"] / rates[f"gymnasium {family}-v5 SyncVectorEnv(4)"], 2)
        assert printed(out, f"ratio single / gymnasium {family}-v5") == round(
            rates[f"xdimlib {family}-v0"] / rates[f"gymnasium {family}-v5"], 2)


@pytest.mark.slow
def test_bench_ppo_and_ail_report_ratios(capsys):
    ppo = bench_ppo(num_joints=2, steps=3200, repeats=1, vs_sb3=True)
    assert ppo["PPO training, imitation settings"] > 0 and ppo["PPO training, expert settings"] > 0
    assert 0 < ppo["share collect, imitation"] < 1 and 0 < ppo["share collect, expert"] < 1
    print_ppo(ppo)
    ail = bench_ail("gail+shaping", steps=3200, repeats=1)
    print_ail(ail, "gail+shaping")
    out = capsys.readouterr().out
    assert "expert settings:" in out and "ratio to raw mj_step" in out and "per env step, imitation / PPO" in out
    assert ail["agents"] == 2 and "per agent:" in out and "to Stable-Baselines3's PPO" in out
    for name in ("imitation", "expert"):  # the update's matrix rate as a share of one core's sgemm, this run's
        found = re.search(rf"{name} update: [\d.]+ GFLOP/s of matrix work = ([\d.]+) of sgemm \(its matrix and "
                          rf"sigmoid passes alone: ([\d.]+) of sgemm\)", out)
        sgemm = ppo["sgemm 1024² (1 core), FLOP/s"]
        assert found.groups() == (f"{ppo[f'update, {name}, FLOP/s'] / sgemm:.2f}",
                                  f"{ppo[f'passes alone, {name}, FLOP/s'] / sgemm:.2f}")
    assert ppo["Stable-Baselines3 PPO (8 envs)"] > 0


@pytest.mark.slow
def test_bench_cluster_times_one_and_two_workers(capsys):
    from xdimlib.bench import bench_cluster, print_cluster

    rates = bench_cluster(tasks=2, steps=3200, repeats=1)
    assert set(rates) == {1, 2}
    print_cluster(rates)
    out = capsys.readouterr().out
    assert "LocalCluster, 2 workers" in out
    assert printed(out, "ratio 2 workers / 1 worker") == round(rates[2] / rates[1], 2)


@pytest.mark.slow
def test_bench_expert_scores_both_learners_on_the_same_episodes(capsys, monkeypatch, tmp_path):
    """Both learners train for the steps asked and are scored by ``evaluate`` on the held-out episodes (monkeypatched
    to 2 of them here); the median line names both; Stable-Baselines3 leaves no log folder behind."""
    import tempfile

    from xdimlib import bench
    from xdimlib.learn import evaluate

    scored = []
    real = evaluate.evaluate

    def two_episodes(policy, size, episodes=100, seed=evaluate.EVAL_SEED, family="reacher"):
        scored.append((size, seed, family))
        return real(policy, size, 2, seed, family)

    monkeypatch.setattr(evaluate, "evaluate", two_episodes)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    rows = bench.bench_expert_vs_sb3("swimmer", 3, steps=2048, seeds=(0,))
    assert not list(tmp_path.glob("SB3-*"))  # Stable-Baselines3's logger makes no folder of its own
    assert [r["learner"].split()[0] for r in rows] == ["xdimlib", "Stable-Baselines3"]
    assert rows[0]["steps"] == rows[1]["steps"] == 2048  # one whole rollout each (4 x 512 ours, 2048 SB3's one env)
    assert scored[-2:] == [(3, evaluate.EVAL_SEED, "swimmer")] * 2 and all(r["episodes"] == 2 for r in rows)
    bench.print_expert_vs_sb3(rows)
    out = capsys.readouterr().out
    assert f"median return: ours {rows[0]['ret']:.2f}, Stable-Baselines3 {rows[1]['ret']:.2f}" in out
