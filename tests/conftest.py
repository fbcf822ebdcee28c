import xdimlib  # noqa: F401,I001  (first: it chooses the numerical code paths and MUJOCO_GL before numpy loads)

from pathlib import Path

import numpy as np
import pytest
import torch


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(autouse=True)
def single_thread_torch():
    torch.set_num_threads(1)
    torch.manual_seed(0)


TINY_BUDGET = "tiny"


def register_tiny_budget() -> None:
    """A budget of 6400-step experts and 800-step imitation runs (also called in test subprocesses)."""
    from xdimlib.core import budgets
    budgets.BUDGETS[TINY_BUDGET] = budgets.Budget(TINY_BUDGET, {n: 6400 for n in range(2, 7)}, 800, 800, 1, 1)


@pytest.fixture(scope="session")
def tiny_results(tmp_path_factory):
    """A results folder holding the tiny budget's 2- and 3-joint experts and demos, trained once per test session.

    Tests that change what is in it work on a copy (``tiny_copy``)."""
    from xdimlib.core import budgets
    from xdimlib.pipeline import runs
    register_tiny_budget()
    results = tmp_path_factory.mktemp("results")
    for joints in (2, 3):
        runs.get_demos(runs.expert_config(joints, 0, TINY_BUDGET), results, progress=False)
    yield results
    budgets.BUDGETS.pop(TINY_BUDGET, None)


@pytest.fixture
def tiny_copy(tiny_results, tmp_path):
    """A private copy of the test session's tiny results folder."""
    import shutil
    return Path(shutil.copytree(tiny_results, tmp_path / "results"))


def kill_at_call(monkeypatch, cls: type, name: str, n: int) -> None:
    """Make ``cls.name`` raise KeyboardInterrupt at its n-th call (a run killed there); undo with monkeypatch.undo()."""
    real, calls = getattr(cls, name), {"n": 0}

    def dying(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n:
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    monkeypatch.setattr(cls, name, dying)


def pytest_terminal_summary(terminalreporter) -> None:
    """The last line of every test run names the machine and the code paths the golden bits were checked on."""
    from xdimlib.core.provenance import machine
    m = machine()
    terminalreporter.write_line(
        f"xdimlib: tested on {m['cpu']}, numerics {m['numerics']} (MKL branch {m['mkl_branch']}, torch "
        f"{m['torch_cpu_capability']}, numpy {m['numpy_features']})" + (f": {m['why']}" if "why" in m else ""))
