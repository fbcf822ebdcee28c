"""Sweeps on a real Dask LocalCluster (2 worker processes, 1 thread each): the same results as in one process."""

import shutil
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from conftest import TINY_BUDGET
from test_runs import small

from xdimlib.core import budgets, options
from xdimlib.core.storage import read_metrics
from xdimlib.pipeline import runs, sweeps

pytestmark = pytest.mark.slow


def _untimed(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "steps_per_s"} for r in rows]


def test_a_sweep_on_a_local_cluster_equals_the_same_sweep_in_one_process(tiny_results, tmp_path):
    from distributed import Client, LocalCluster

    configs = [small("gail+common", seed=s) for s in range(3)] + [small("gail+shaping+dann")]
    alone, cluster_results = (shutil.copytree(tiny_results, tmp_path / name) for name in ("alone", "cluster"))
    with ThreadPoolExecutor(1) as pool:
        expected = sweeps.run_sweep(configs, TINY_BUDGET, alone, executor=pool)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        # the test's own budget is registered here only: the jobs carry it resolved, so the workers need nothing
        assert not any(client.run(lambda: TINY_BUDGET in budgets.BUDGETS).values())
        finals = sweeps.run_sweep(configs, TINY_BUDGET, cluster_results, executor=client.get_executor(pure=False))
        assert len(client.scheduler_info()["workers"]) == 2
    def untimed(final: dict) -> dict:  # the wall time and the metrics file's hash (its timing column) differ
        return {**{k: v for k, v in final.items() if k != "wall_time_s"},
                "artefacts": {k: v for k, v in final["artefacts"].items() if k != "metrics.csv"}}

    assert [untimed(f) for f in finals] == [untimed(f) for f in expected]  # final.pt's sha256 included
    for c in configs:  # every metrics value but the timing, bit for bit (NaN where a column does not apply)
        np.testing.assert_equal(_untimed(read_metrics(runs.imitation_dir(c, TINY_BUDGET, cluster_results) / "metrics.csv")),
                                _untimed(read_metrics(runs.imitation_dir(c, TINY_BUDGET, alone) / "metrics.csv")))


def test_the_scheduler_option_names_its_executor():
    with sweeps.scheduler_executor("local", 1) as executor:
        assert executor.submit(pow, 2, 5).result() == 32
    with sweeps.scheduler_executor(None, 1) as executor:
        assert executor is None
    with pytest.raises(options.OptionError, match="scheduler must be 'local' or a Dask scheduler address"):
        with sweeps.scheduler_executor("http://x", 1):
            pass


def test_a_worker_lost_mid_run_is_resubmitted_and_its_run_resumes(tiny_results, tmp_path):
    """The worker training a run is killed after the run's first checkpoint: Dask resubmits the run, which
    resumes from its checkpoint on the other worker and ends as if nothing happened; nothing trains twice
    past the checkpoint."""
    import os
    import signal
    import time

    from distributed import Client, LocalCluster

    config = small("gail+common", steps=4000, checkpoints=5)  # ten 400-step iterations, a checkpoint every two
    alone, cluster_results = (shutil.copytree(tiny_results, tmp_path / name) for name in ("alone", "cluster"))
    with ThreadPoolExecutor(1) as pool:
        expected = sweeps.run_sweep([config], TINY_BUDGET, alone, executor=pool)[0]
    directory = runs.imitation_dir(config, TINY_BUDGET, cluster_results)
    tiny = budgets.get_budget(TINY_BUDGET)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        pids = client.run(os.getpid)
        future = client.get_executor(pure=False).submit(sweeps._imitation_job, config, tiny, str(cluster_results))
        deadline = time.time() + 300
        while not (directory / "checkpoint.pt").exists():
            assert time.time() < deadline and not future.done(), "the run never reached its first checkpoint"
            time.sleep(0.02)
        running = [a for a, tasks in client.processing().items() if tasks]
        assert len(running) == 1
        os.kill(pids[running[0]], signal.SIGKILL)  # the worker dies mid-run, its run folder's lock with it
        final = future.result(timeout=600)
    rows = read_metrics(directory / "metrics.csv")
    assert [r["step"] for r in rows] == [400.0 * k for k in range(1, 11)]  # every interval once in the record
    np.testing.assert_equal(_untimed(rows), _untimed(read_metrics(runs.imitation_dir(config, TINY_BUDGET, alone)
                                                                  / "metrics.csv")))
    assert {k: v for k, v in final.items() if k not in ("wall_time_s", "artefacts")} == {
        k: v for k, v in expected.items() if k not in ("wall_time_s", "artefacts")}
