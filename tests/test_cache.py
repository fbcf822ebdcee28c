"""The run cache: keys that cover every result-changing setting, verified reuse, locks, damaged files."""

import dataclasses
import json
import platform
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import filelock
import pytest
import torch
from conftest import TINY_BUDGET, kill_at_call

from xdimlib.core.storage import CorruptFileError, MetricsCSV, read_metrics
from xdimlib.imitation.ail import AILConfig, AILTrainer
from xdimlib.learn.experts import ExpertConfig
from xdimlib.learn.ppo import PPOConfig
from xdimlib.pipeline import cache, runs
from xdimlib.pipeline.cache import RunLockedError, run_lock

SMALL_PPO = PPOConfig(num_envs=8, minibatch_size=400, update_epochs=1)
CONFIG = AILConfig(method="gail+shaping", steps=800, ppo=SMALL_PPO, curve_episodes=4)
ALTERNATIVES = {"method": "gail+common", "negatives": "ta", "insert_value": "random", "other_demos": "own",
                "family": "swimmer"}


def variants(obj) -> dict[str, object]:
    """``obj`` with each leaf field (nested dataclasses included) changed to another value, by field path."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out |= {f"{f.name}.{k}": dataclasses.replace(obj, **{f.name: v}) for k, v in variants(value).items()}
            continue
        if isinstance(value, bool):
            new = not value
        elif isinstance(value, int):
            new = value + 1
        elif isinstance(value, float):
            new = value * 1.5 + 0.125
        else:
            new = ALTERNATIVES[f.name]
        out[f.name] = dataclasses.replace(obj, **{f.name: new})
    return out


def test_the_key_changes_with_every_setting_that_changes_a_result(monkeypatch):
    keyed = dataclasses.replace(CONFIG, expert_joints=4, agent_joints=3)  # bodies that both task families have
    base = runs.imitation_dir(keyed, "default", "r")
    changed = {name: runs.imitation_dir(c, "default", "r") for name, c in variants(keyed).items()}
    assert len(changed) > 30 and all(d != base for d in changed.values()), [n for n, d in changed.items() if d == base]
    assert len(set(changed.values())) == len(changed)
    # the experts behind the inputs, the evaluation and the results schema
    assert runs.imitation_dir(keyed, "quick", "r") != base
    expert = ExpertConfig(joints=3)
    expert_dirs = {runs.expert_dir(c, "r") for c in variants(expert).values()}
    assert len(expert_dirs) == len(variants(expert)) and runs.expert_dir(expert, "r") not in expert_dirs
    expert_base = runs.expert_dir(expert, "r")
    monkeypatch.setattr(runs, "EVAL_SEED", runs.EVAL_SEED + 1)  # other held-out episodes
    assert runs.imitation_dir(keyed, "default", "r") != base and runs.expert_dir(expert, "r") != expert_base
    monkeypatch.undo()
    monkeypatch.setattr(cache, "RESULTS_SCHEMA", cache.RESULTS_SCHEMA + 1)
    assert runs.imitation_dir(keyed, "default", "r") != base


def _finished(results: Path) -> Path:
    runs.run_imitation(CONFIG, runs.imitation_inputs(CONFIG, TINY_BUDGET, results, progress=False), results,
                       progress=False)
    return runs.imitation_dir(CONFIG, TINY_BUDGET, results)


def _edit_json(path: Path, edit) -> None:
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


DAMAGE = {
    "final.pt truncated": (lambda d: (d / "final.pt").write_bytes((d / "final.pt").read_bytes()[:100]),
                           "final.pt does not match the sha256 recorded in final.json"),
    "final.pt missing": (lambda d: (d / "final.pt").unlink(), "final.pt, which final.json vouches for, is missing"),
    "metrics.csv edited": (lambda d: (d / "metrics.csv").write_text((d / "metrics.csv").read_text().replace("4", "5")),
                           "metrics.csv does not match the sha256"),
    "final.json truncated": (lambda d: (d / "final.json").write_text((d / "final.json").read_text()[:50]),
                             "corrupted JSON file .*final.json"),
    "final.json without a field": (lambda d: _edit_json(d / "final.json", lambda f: f.pop("ta_ret")),
                                   "final.json lacks the field 'ta_ret'"),
    "final.json with a wrong type": (lambda d: _edit_json(d / "final.json", lambda f: f.update(ta_ret="high")),
                                     "field 'ta_ret' is 'high', not of type"),
    "final.json not an object": (lambda d: (d / "final.json").write_text("[1, 2]"), "final.json holds a list"),
}


def test_damage_to_each_artefact_is_named_and_the_run_moved_aside(tiny_copy, capsys):
    directory = _finished(tiny_copy)
    good = tiny_copy / "good"
    shutil.copytree(directory, good)
    for case, (damage, message) in DAMAGE.items():
        damage(directory)
        assert runs.finished_imitation(CONFIG, TINY_BUDGET, tiny_copy) is None, case
        err = capsys.readouterr().err
        assert re.search(message, err), (case, err)
        aside = sorted(directory.parent.glob(directory.name + ".corrupt-*"))
        assert aside and f"moved {directory} aside to {aside[-1]}" in err, case
        assert not directory.exists()
        shutil.copytree(good, directory)
        assert runs.finished_imitation(CONFIG, TINY_BUDGET, tiny_copy) is not None, case
    assert len(list(directory.parent.glob(directory.name + ".corrupt-*"))) == len(DAMAGE)  # nothing deleted


def test_a_run_records_the_machine_it_was_trained_on(tiny_copy):
    """Seeded runs are bit-identical on one machine, not across CPUs: config.json names the CPU and torch's kernels."""
    saved = json.loads((runs.expert_dir(runs.expert_config(2, 0, TINY_BUDGET), tiny_copy) / "config.json").read_text())
    assert saved["machine"]["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert saved["machine"]["cpu"] and saved["machine"]["platform"] == platform.platform()


@pytest.mark.slow
def test_a_damaged_run_is_redone_to_the_same_result(tiny_copy, capsys):
    directory = _finished(tiny_copy)
    first = json.loads((directory / "final.json").read_text())
    (directory / "final.pt").write_bytes(b"\x00")
    again = runs.run_imitation(CONFIG, runs.imitation_inputs(CONFIG, TINY_BUDGET, tiny_copy, progress=False),
                               tiny_copy, progress=False)
    assert "final.pt does not match" in capsys.readouterr().err
    timing = ("wall_time_s", "artefacts")  # metrics.csv holds the throughput column
    assert {k: v for k, v in again.items() if k not in timing} == {k: v for k, v in first.items() if k not in timing}
    assert again["artefacts"]["final.pt"] == first["artefacts"]["final.pt"]  # bit-identical training


def test_changed_demonstrations_invalidate_the_runs_trained_on_them(tiny_copy, capsys):
    _finished(tiny_copy)
    sidecar = runs.expert_dir(runs.expert_config(3, 0, TINY_BUDGET), tiny_copy) / "demos-100" / "demos.json"
    _edit_json(sidecar, lambda m: m.update(sha256="0" * 64))
    assert runs.finished_imitation(CONFIG, TINY_BUDGET, tiny_copy) is None
    assert "the demonstrations changed since this run was trained" in capsys.readouterr().err
    with pytest.raises(CorruptFileError, match="demos.npz does not hold the arrays whose sha256 demos.json records"):
        runs.load_demos(sidecar.parent)


def test_damaged_demonstrations_and_experts_are_moved_aside_and_remade(tiny_copy, capsys):
    config = runs.expert_config(3, 0, TINY_BUDGET)
    directory = runs.expert_dir(config, tiny_copy)
    before = runs.load_demos(directory / "demos-100")
    (directory / "demos-100" / "demos.npz").write_bytes(b"PK\x03\x04 truncated")
    runs.get_demos(config, tiny_copy, progress=False)
    assert "demos.npz" in capsys.readouterr().err and (directory / "demos-100.corrupt-1").exists()
    assert runs.load_demos(directory / "demos-100").meta["sha256"] == before.meta["sha256"]  # remade identically
    (directory / "best.pt").write_bytes(b"\x00")
    _, final = runs.get_expert(config, tiny_copy, progress=False)
    assert "best.pt does not match" in capsys.readouterr().err and final["steps"] == 6400


def _killed_after_its_first_checkpoints(results: Path, monkeypatch) -> tuple[AILConfig, runs.ImitationInputs]:
    """A 2000-step run killed in its fourth iteration (after the checkpoint at 1200 steps)."""
    config = dataclasses.replace(CONFIG, steps=2000)
    inputs = runs.imitation_inputs(config, TINY_BUDGET, results, progress=False)
    kill_at_call(monkeypatch, AILTrainer, "iterate", 4)
    with pytest.raises(KeyboardInterrupt):
        runs.run_imitation(config, inputs, results, progress=False)
    monkeypatch.undo()
    return config, inputs


@pytest.mark.slow
def test_resume_drops_a_partial_last_metrics_row_and_reports_it(tiny_copy, monkeypatch, capsys):
    config, inputs = _killed_after_its_first_checkpoints(tiny_copy, monkeypatch)
    metrics = runs.imitation_dir(config, TINY_BUDGET, tiny_copy) / "metrics.csv"
    with open(metrics, "a") as f:
        f.write("0.5,1.2")  # a crash mid-append
    final = runs.run_imitation(config, inputs, tiny_copy, progress=False)
    assert f"dropped a partial last row of {metrics}" in capsys.readouterr().err
    assert final["steps"] == 2000 and [r["step"] for r in read_metrics(metrics)] == [400, 800, 1200, 1600, 2000]


def test_metrics_files_are_validated(tmp_path, capsys):
    path = tmp_path / "metrics.csv"
    path.write_text("step,x\n400,1.0\n800,2.0\n12")
    m = MetricsCSV(path, resume_step=800)
    assert "dropped a partial last row" in capsys.readouterr().err
    m.append({"step": 1200, "x": 3.0})
    assert [r["step"] for r in read_metrics(path)] == [400, 800, 1200]
    path.write_text("step,x\n400,1.0\nstep,x\n400,1.0\n800,2.0\n")  # two writers interleaved
    with pytest.raises(CorruptFileError, match="line 3 is not a row of 2 numbers"):
        MetricsCSV(path, resume_step=800)
    path.write_text("step,x\n400,1.0\n")
    with pytest.raises(CorruptFileError, match="ends at step 400, but the checkpoint is at step 800"):
        MetricsCSV(path, resume_step=800)
    path.write_text("step,x\n400,1.0\n800,2")
    with pytest.raises(CorruptFileError, match="ends in a partial row"):
        read_metrics(path)


def test_a_held_lock_stops_a_run_told_not_to_wait(tiny_copy):
    inputs = runs.imitation_inputs(CONFIG, TINY_BUDGET, tiny_copy, progress=False)
    directory = runs.imitation_dir(CONFIG, TINY_BUDGET, tiny_copy)
    with run_lock(directory):
        with pytest.raises(RunLockedError, match=re.escape(f"run {directory} is being trained by another process")):
            runs.run_imitation(CONFIG, inputs, tiny_copy, progress=False, wait=False)
    assert not directory.exists()


def _held_for(directory: Path, seconds: float) -> threading.Thread:
    """A thread that holds ``directory``'s lock for ``seconds`` (another FileLock: another open file, as another
    process has)."""
    held = threading.Event()

    def hold() -> None:
        with filelock.FileLock(directory.with_name(directory.name + ".lock")):
            held.set()
            time.sleep(seconds)

    thread = threading.Thread(target=hold)
    thread.start()
    held.wait()
    return thread


@pytest.mark.parametrize("hold_s, quiet_s, said", [(0.3, 5.0, False), (0.3, 0.05, True)])
def test_a_wait_is_said_only_past_the_quiet_wait(tmp_path, monkeypatch, capsys, hold_s, quiet_s, said):
    monkeypatch.setattr(cache, "QUIET_WAIT_S", quiet_s)
    directory = tmp_path / "experts" / "expert-j2-s0-0123456789"
    thread = _held_for(directory, hold_s)
    with run_lock(directory):
        pass
    thread.join()
    assert ("xdimlib: waiting for" in capsys.readouterr().err) is said


WORKER = """
import json, sys
sys.path.insert(0, {tests!r})
from conftest import register_tiny_budget
register_tiny_budget()
from xdimlib.pipeline import cache, runs
from xdimlib.imitation.ail import AILConfig
cache.QUIET_WAIT_S = 0.0  # say every wait: the run below is shorter than the quiet wait
config = AILConfig.from_dict(json.loads({config!r}))
final = runs.run_imitation(config, runs.imitation_inputs(config, "tiny", {results!r}, progress=False), {results!r},
                           progress=False)
print(json.dumps(final))
"""


@pytest.mark.slow
def test_two_processes_on_one_config_train_it_once(tiny_copy):
    config = dataclasses.replace(CONFIG, steps=2400)
    code = WORKER.format(tests=str(Path(__file__).parent), config=json.dumps(config.to_dict()), results=str(tiny_copy))
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-500:] for o in outs]
    directory = runs.imitation_dir(config, TINY_BUDGET, tiny_copy)
    waited = [o[1] for o in outs if f"another process is training run {directory};" in o[1]]
    assert len(waited) == 1  # the second said it waits for the first
    first, second = (json.loads(o[0].strip().splitlines()[-1]) for o in outs)
    assert first == second  # the same wall time: one trained, the other reused its result
    # one header, every step once (two writers would interleave rows, which read_metrics refuses)
    assert [r["step"] for r in read_metrics(runs.imitation_dir(config, TINY_BUDGET, tiny_copy) / "metrics.csv")] == \
        [400 * i for i in range(1, 7)]


@pytest.mark.slow
def test_no_resume_moves_an_unfinished_run_aside(tiny_copy, monkeypatch, capsys):
    config, inputs = _killed_after_its_first_checkpoints(tiny_copy, monkeypatch)
    directory = runs.imitation_dir(config, TINY_BUDGET, tiny_copy)
    final = runs.run_imitation(config, inputs, tiny_copy, progress=False, resume=False)
    assert f"asked not to resume; moved {directory} aside to {directory}.restarted-1" in capsys.readouterr().err
    assert (directory.parent / f"{directory.name}.restarted-1" / "checkpoint.pt").exists() and final["steps"] == 2000
