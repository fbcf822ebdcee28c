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
