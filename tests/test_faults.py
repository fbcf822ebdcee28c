"""Fault injection: an imitation run SIGKILLed anywhere resumes to the uninterrupted result, bit for bit.

Each case runs ``xdim imitate`` at the tests' tiny budget into a fresh results folder (holding a copy of the
test session's tiny experts, so that only the imitation run is trained), kills it, checks what the kill left (the last
checkpoint before it, the complete metrics rows, nothing moved aside), reruns the same command and compares
the result with the uninterrupted run's. Kills inside a write come from a wrapper (``DIE_IN_WRITE``) that
lets the k-th write of one file land in part and then SIGKILLs its own process; the library knows nothing
of it. The kill points are drawn with ``np.random.default_rng(0)``.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY_BUDGET

from xdimlib.core.storage import load_checkpoint, read_json

pytestmark = pytest.mark.slow

ITERATION = 3_200
"""TA's env steps per iteration (PPO's 64 envs × 50 steps); SA takes as many."""
ITERATIONS = 4
CHECKPOINTED = 3
"""checkpoint.pt is saved after each of the first three iterations (every 12 800 // 5 steps), not after the last."""
COMMAND = ["imitate", "--budget", TINY_BUDGET, "--method", "gail+common", "--steps", str(ITERATIONS * ITERATION)]
TESTS = Path(__file__).parent
TIMING = "steps_per_s"
"""The one metrics column that depends on the machine's speed."""

XDIM = '''
"""python -m xdimlib ARGS, with the tests' tiny budget known (tests/ is on PYTHONPATH). Usage: xdim.py ARGS..."""
import sys

from conftest import register_tiny_budget
from xdimlib.cli import main

register_tiny_budget()
sys.exit(main(sys.argv[1:]))
'''

DIE_IN_WRITE = '''
"""xdim.py ARGS, but the CALL-th write of the run file NAME lands only in part (FRACTION of the bytes
it adds) and the process then SIGKILLs itself, as a crash in the middle of that write would leave it.
Usage: die_in_write.py NAME CALL FRACTION ARGS..."""
import os
import signal
import sys
from pathlib import Path

from conftest import register_tiny_budget
from xdimlib.core import storage
from xdimlib.cli import main

register_tiny_budget()

name, call, fraction, argv = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4:]
calls = {"n": 0}


def dies(path: Path) -> bool:
    if path.name != name:
        return False
    calls["n"] += 1
    return calls["n"] == call


def cut_and_die(path: Path, size_before: int) -> None:
    os.truncate(path, size_before + int(fraction * (path.stat().st_size - size_before)))
    os.kill(os.getpid(), signal.SIGKILL)


real_atomic, real_append = storage._atomic, storage.MetricsCSV.append


def atomic(path, write):  # every atomic write: checkpoints, final.pt, final.json, a resumed metrics.csv
    if not dies(path):
        return real_atomic(path, write)
    real_atomic(path, lambda tmp: (write(tmp), cut_and_die(tmp, 0)))


def append(self, row):  # a metrics row
    if not dies(self.path):
        return real_append(self, row)
    size = self.path.stat().st_size if self.path.exists() else 0
    real_append(self, row)
    cut_and_die(self.path, size)


storage._atomic, storage.MetricsCSV.append = atomic, append
sys.exit(main(argv))
'''


@dataclasses.dataclass(frozen=True)
class Kill:
    """One SIGKILL: inside the ``call``-th write of ``file`` (``fraction`` of it written), or, without a file,
    from outside ``fraction`` of an iteration after the run has written ``call`` metrics rows (mid-step)."""

    file: str | None
    call: int
    fraction: float

    def __str__(self) -> str:
        where = f"in write {self.call} of {self.file}" if self.file else f"after row {self.call}"
        return f"{where} at {self.fraction:.2f}"


def kill_plan(rng: np.random.Generator) -> dict[str, list[Kill]]:
    """Cases (named) of the kills a run suffers, in order, before the rerun that finishes it."""
    return {
        "mid-step-a": [Kill(None, int(rng.integers(1, ITERATIONS)), float(rng.uniform(0.1, 0.6)))],
        "mid-step-b": [Kill(None, int(rng.integers(1, ITERATIONS)), float(rng.uniform(0.1, 0.6)))],
        # a later checkpoint's write, so that the one before it must survive
        "mid-checkpoint": [Kill("checkpoint.pt", int(rng.integers(2, CHECKPOINTED + 1)),
                                float(rng.uniform(0.05, 0.95)))],
        # a later row (≤ 0.8 of it: a cut after the row's "\r" would leave it whole)
        "mid-metrics-append": [Kill("metrics.csv", int(rng.integers(2, ITERATIONS + 1)),
                                    float(rng.uniform(0.05, 0.8)))],
        "mid-final.pt": [Kill("final.pt", 1, float(rng.uniform(0.05, 0.95)))],
        # killed again while its resume rewrites metrics.csv (the first write of it there)
        "mid-append-then-mid-resume": [Kill("metrics.csv", int(rng.integers(2, ITERATIONS + 1)),
                                            float(rng.uniform(0.05, 0.8))),
                                       Kill("metrics.csv", 1, float(rng.uniform(0.05, 0.95)))],
    }


PLAN = kill_plan(np.random.default_rng(0))


def _script(out: Path, name: str, text: str) -> str:
    """A wrapper script written beside the results folder OUT; its path."""
    path = out.parent / name
    path.write_text(text)
    return str(path)


def _start(args: list[str], out: Path, log: str) -> subprocess.Popen:
    """``python ARGS imitate ... --out OUT`` started with tests/ on PYTHONPATH, its output in ``<log>.out`` and
    ``<log>.err`` beside OUT."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")]))}
    with open(out.parent / f"{log}.out", "w") as stdout, open(out.parent / f"{log}.err", "w") as stderr:
        return subprocess.Popen([sys.executable, *args, *COMMAND, "--out", str(out)], stdout=stdout, stderr=stderr,
                                cwd=out.parent, env=env)


def _finish(proc: subprocess.Popen, out: Path, log: str) -> str:
    """Wait for a run that must succeed; its stderr."""
    proc.wait(timeout=900)
    err = (out.parent / f"{log}.err").read_text()
    assert proc.returncode == 0, err[-2000:]
    return err


def _run_dir(out: Path) -> Path:
    """The one imitation run folder of a results folder (a path that does not exist yet before it starts)."""
    found = [p for p in (out / "imitation").glob("gail+common-*") if p.is_dir()] if (out / "imitation").exists() else []
    assert len(found) <= 1, found
    return found[0] if found else out / "imitation" / "not-yet"


def _complete_rows(directory: Path) -> list[str]:
    """metrics.csv's complete data lines (a partial last one left out), as written."""
    path = directory / "metrics.csv"
    text = path.read_text() if path.exists() else ""
    return text[:text.rfind("\n") + 1].splitlines()[1:]


def _checkpoint_step(directory: Path) -> int:
    path = directory / "checkpoint.pt"
    return int(load_checkpoint(path)["trainer"]["ta"]["steps"]) if path.exists() else 0


def _untimed(lines: list[str], header: list[str]) -> list[list[str]]:
    """Metrics lines as their fields, the timing column dropped: the exact text of every other value."""
    keep = [i for i, name in enumerate(header) if name != TIMING]
    return [[fields[i] for i in keep] for fields in (line.split(",") for line in lines)]


def _assert_same_tensors(a: object, b: object, where: str = "final.pt") -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            _assert_same_tensors(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same_tensors(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b), where
    else:
        assert a == b, where


@dataclasses.dataclass(frozen=True)
class Reference:
    """The uninterrupted run: its results folder, run folder, metrics lines and the seconds of one iteration."""

    out: Path
    directory: Path
    header: list[str]
    rows: list[str]
    iteration_s: float


@pytest.fixture(scope="module")
def reference(tiny_results, tmp_path_factory) -> Reference:
    """The uninterrupted run, trained once for every case, on the test session's tiny experts."""
    out = Path(shutil.copytree(tiny_results, tmp_path_factory.mktemp("reference") / "results"))
    _finish(_start([_script(out, "xdim.py", XDIM)], out, "reference"), out, "reference")
    directory = _run_dir(out)
    header, *rows = (directory / "metrics.csv").read_text().splitlines()
    assert len(rows) == ITERATIONS
    rate = float(rows[0].split(",")[header.split(",").index(TIMING)])  # both agents' env steps per second
    return Reference(out, directory, header.split(","), rows, 2 * ITERATION / rate)


def _kill(kill: Kill, out: Path, log: str, iteration_s: float) -> subprocess.Popen:
    """Start the run and SIGKILL it as ``kill`` says; returns the dead process."""
    if kill.file is not None:
        wrapper = _script(out, "die_in_write.py", DIE_IN_WRITE)
        proc = _start([wrapper, kill.file, str(kill.call), str(kill.fraction)], out, log)
        proc.wait(timeout=900)
        return proc
    proc = _start([_script(out, "xdim.py", XDIM)], out, log)
    while len(_complete_rows(_run_dir(out))) < kill.call:
        assert proc.poll() is None, f"the run ended before row {kill.call}: {(out.parent / f'{log}.err').read_text()}"
        time.sleep(0.005)
    time.sleep(kill.fraction * iteration_s)
    assert proc.poll() is None, f"the run finished before the kill {kill}"
    proc.kill()
    proc.wait()
    return proc


def _expected_checkpoint(kill: Kill, rows: int, before: int) -> set[int]:
    """The steps the last checkpoint before ``kill`` may be at, given the complete metrics rows it left
    (``before``: the checkpoint before this run started)."""
    if kill.file == "checkpoint.pt":
        return {(kill.call - 1) * ITERATION}  # this write was the next one
    if kill.file == "metrics.csv" and kill.call == 1:
        return {before}  # killed rewriting metrics.csv on resume, before any training
    last = min(rows, CHECKPOINTED) * ITERATION
    if kill.file is None:  # from outside: possibly between a row and its checkpoint
        return {last, min(rows - 1, CHECKPOINTED) * ITERATION}
    return {last}


@pytest.mark.parametrize("case", PLAN)
def test_a_sigkilled_run_resumes_to_the_uninterrupted_result(reference, tmp_path, case):
    out = tmp_path / "results"
    shutil.copytree(reference.out / "experts", out / "experts")  # only the imitation run is trained again
    checkpoint, kept = 0, []
    for n, kill in enumerate(PLAN[case]):
        metrics = _run_dir(out) / "metrics.csv"
        before = metrics.read_bytes() if metrics.exists() else None
        proc = _kill(kill, out, f"killed-{n}", reference.iteration_s)
        assert proc.returncode == -9, (kill, (tmp_path / f"killed-{n}.err").read_text()[-2000:])
        directory = _run_dir(out)
        assert not (directory / "final.json").exists(), kill
        if kill.file == "metrics.csv" and kill.call == 1:  # a resume's rewrite of the file: all or nothing
            assert (directory / "metrics.csv").read_bytes() == before, "a resume killed rewriting metrics.csv changed it"
        rows = _complete_rows(directory)
        step = _checkpoint_step(directory)
        assert step in _expected_checkpoint(kill, len(rows), checkpoint), (kill, step, len(rows))
        assert len(rows) * ITERATION - step <= ITERATION, (kill, step, len(rows))  # only the interval in progress lost
        checkpoint, kept = step, rows[:step // ITERATION]
        assert _untimed(rows, reference.header) == _untimed(reference.rows[:len(rows)], reference.header), kill

    metrics = directory / "metrics.csv"
    partial = checkpoint > 0 and not metrics.read_text().endswith("\n")  # without a checkpoint it starts afresh
    err = _finish(_start([_script(out, "xdim.py", XDIM)], out, "resumed"), out, "resumed")
    assert ("dropped a partial last row" in err) == partial, err[-2000:]
    assert "moved" not in err, err[-2000:]  # nothing was damaged: no run folder moved aside
    resumed = _run_dir(out)
    for mine, theirs in ((resumed.parent, reference.directory.parent), (resumed, reference.directory)):
        assert sorted(p.name for p in mine.iterdir()) == sorted(p.name for p in theirs.iterdir())  # no leftovers

    header, *lines = (resumed / "metrics.csv").read_text().splitlines()
    assert header.split(",") == reference.header
    assert lines[:len(kept)] == kept  # resumed from the last checkpoint: its rows kept as the killed run wrote them
    assert _untimed(lines, reference.header) == _untimed(reference.rows, reference.header)
    final, expected = read_json(resumed / "final.json"), read_json(reference.directory / "final.json")
    for result in (final, expected):
        del result["wall_time_s"], result["artefacts"]["metrics.csv"]
    assert final == expected  # every score, the steps, and final.pt's sha256
    _assert_same_tensors(load_checkpoint(resumed / "final.pt"), load_checkpoint(reference.directory / "final.pt"))


def _expert_files(results: Path) -> dict[str, str]:
    """The sha256 of every checkpoint file of the one expert run in a results folder, by name."""
    import hashlib
    run = next(p for p in (results / "experts").iterdir() if p.is_dir())
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(run.glob("*.pt"))}


def test_ctrl_c_during_expert_training_loses_at_most_a_fifth_and_resumes_to_the_same_bytes(tmp_path):
    """A quick expert interrupted by SIGINT once it has trained past its first checkpoint: the step it stopped at
    less the step it resumes from is at most a fifth of the run, and the resumed run's checkpoint files are an
    uninterrupted run's, byte for byte."""
    import re
    import signal

    xdim = str(Path(sys.executable).with_name("xdim"))
    command = ["train-expert", "--joints", "2", "--budget", "quick", "--steps", "51200"]
    alone = tmp_path / "alone"
    subprocess.run([xdim, *command, "--results", str(alone)], check=True, capture_output=True, timeout=900)
    stopped = tmp_path / "stopped"
    proc = subprocess.Popen([xdim, *command, "--results", str(stopped)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    metrics = None
    while metrics is None or len(metrics.read_text().splitlines()) < 6:  # the header and five rows: 16,000 steps
        assert proc.poll() is None, proc.communicate()
        metrics = next(stopped.glob("experts/*/metrics.csv"), None)
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    said = re.search(r"interrupted at step ([\d,]+) of ([\d,]+) .*resume from step ([\d,]+)", err)
    assert said, err
    at, total, resume = (int(g.replace(",", "")) for g in said.groups())
    assert resume > 0 and at - resume <= total / 5, (at, resume, total)
    subprocess.run([xdim, *command, "--results", str(stopped)], check=True, capture_output=True, timeout=900)
    assert _expert_files(stopped) == _expert_files(alone)
