"""Every bad input gets one line naming the culprit, before any work or write (table-driven); a run stopped by
Ctrl-C or a failed write says how to resume, and resumes to the uninterrupted result."""

import errno
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import TINY_BUDGET, kill_at_call

from xdimlib import cli
from xdimlib.core import options, storage
from xdimlib.imitation.ail import AILConfig, AILTrainer
from xdimlib.learn.experts import ExpertConfig
from xdimlib.pipeline import parameters

ROOT = Path(__file__).resolve().parent.parent
FILE = "{file}"  # a plain file (the tests put one in place of this marker)

# (arguments of xdim, words the one-line message must hold); every case exits with status 2
CLI_CASES = [
    ("imitate --seed -1", ["--seed", "-1", "0 to 4,294,967,295"]),
    ("imitate --seed 4294967296", ["--seed", "4294967296"]),
    ("imitate --seed x", ["--seed", "'x'"]),
    ("imitate --steps 0", ["--steps", "got 0"]),
    ("imitate --steps 1e12", ["--steps", "1e12"]),
    ("imitate --steps 100000000000", ["--steps", "10,000,000,000"]),
    ("imitate --method gail+magic", ["--method", "gail+magic", "extractors shaping, cca"]),
    ("imitate --method airl+cca+dann", ["--method", "airl+cca+dann"]),
    ("imitate --expert-joints 7", ["--expert-joints", "7", "2..6"]),
    ("imitate --agent-joints 1", ["--agent-joints", "1"]),
    ("imitate --agent-joints 4", ["--agent-joints=4", "--expert-joints=3"]),
    ("imitate --insert-slot 0", ["--insert-slot", "1..3", "0"]),
    ("imitate --insert-slot 1,2", ["--insert-slot", "1 slots"]),
    ("imitate --insert-slot x", ["--insert-slot", "'x'"]),
    ("imitate --insert-value abc", ["--insert-value", "'abc'", "on-manifold"]),
    ("imitate --method gail+common --insert-slot 2", ["--insert-slot", "means nothing", "gail+common"]),
    ("imitate --expert-joints 3 --agent-joints 3 --insert-value 0.5", ["--insert-value", "means nothing", "(3)"]),
    ("imitate --method gwil+raw --negatives ta", ["--negatives", "means nothing", "no discriminator"]),
    ("imitate --negatives se", ["--negatives", "'se'"]),
    ("imitate --action-prior -1", ["--action-prior", "-1"]),
    ("imitate --action-prior nan", ["--action-prior", "nan"]),
    ("imitate --action-prior inf", ["--action-prior", "inf"]),
    ("imitate --budget huge", ["--budget", "huge", "quick, default, paper"]),
    ("imitate --method airl+cca --attention", ["--attention", "shared extractor"]),
    ("imitate --out", ["--out", "expected one argument"]),
    ("imitate --out ''", ["--out", "folder path"]),
    (f"imitate --out {FILE}", ["--out", "is a file"]),
    (f"imitate --out {FILE}/sub", ["--out", "lies under", "which is a file"]),
    ("imitate --bogus 1", ["unrecognized arguments", "--bogus"]),
    ("train-expert", ["--joints", "required"]),
    ("train-expert --joints 1", ["--joints", "2..6", "1"]),
    ("train-expert --joints 3 --seed -3", ["--seed", "-3"]),
    ("train-expert --joints 3 --steps 0", ["--steps", "got 0"]),
    (f"train-expert --joints 3 --results {FILE}", ["--results", "is a file"]),
    ("train-expert --joints 3 --budget none", ["--budget", "'none'"]),
    ("train-expert --joints 3 --learner bogus", ["--learner", "bogus"]),
    ("demos --joints 3 --episodes 0", ["--episodes", "got 0"]),
    ("demos --joints 3 --episodes -5", ["--episodes", "-5"]),
    ("bench envs --num-envs 0", ["--num-envs", "got 0"]),
    ("bench envs --joints 9", ["--joints", "9"]),
    ("bench envs --repeats 0", ["--repeats", "got 0"]),
    ("bench ppo --steps -5", ["--steps", "-5"]),
    ("bench ppo --repeats x", ["--repeats", "'x'"]),
    ("bench ail --method nope", ["--method", "'nope'"]),
    ("bench ail --steps 0", ["--steps", "got 0"]),
    ("bench cluster --tasks 0", ["--tasks", "got 0"]),
    ("bench", ["required", "bench"]),
    ("check-figures --dir /nonexistent/figures", ["--dir", "does not exist"]),
    ("plan --cores 0", ["--cores", "got 0"]),
    ("plan --budget huge", ["--budget", "'huge'"]),
    (f"check-figures --dir {FILE}", ["--dir", "is not a folder"]),
    ("nonsense", ["invalid choice", "nonsense"]),
]


@pytest.mark.parametrize("args, words", CLI_CASES, ids=[a for a, _ in CLI_CASES])
def test_a_bad_flag_is_named_in_one_line_and_nothing_is_written(args, words, tmp_path, monkeypatch, capsys):
    (tmp_path / "file").write_text("not a folder")
    results = tmp_path / "results"
    monkeypatch.setenv("XDIM_RESULTS", str(results))
    argv = [a.replace(FILE, str(tmp_path / "file")) for a in args.split(" ")]
    argv = ["" if a == "''" else a for a in argv]
    status = cli.main(argv)
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"
    assert not results.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["file"]


# (run_all.sh arguments, words); each exits with status 2 before any notebook runs
RUN_ALL_CASES = [
    ("--quick --jobs 0", ["--jobs", "got 0"]),
    ("--quick --jobs x", ["--jobs", "'x'"]),
    ("--default --jobs -1", ["--jobs", "-1"]),
    ("--quick --jobs", ["--jobs needs a number"]),
    ("--quick --only nope", ["--only", "nope"]),
    ("--quick --only", ["--only needs a notebook name"]),
    ("--quick --seeds 0", ["--seeds", "got 0"]),
    ("--quick --seeds", ["--seeds needs a number"]),
    ("--quick --bogus 3", ["unknown option", "--bogus"]),
    ("--default --scheduler http://host", ["--scheduler", "'http://host'", "tcp://HOST:8786"]),
    ("--confirm --paper", ["unknown option for --confirm", "--paper"]),
    ("--confirm --quick --only 01_table1_methods", ["--only", "01_table1_methods", "notebooks/confirm/"]),
    ("--bogus", ["usage"]),
]


@pytest.mark.parametrize("args, words", RUN_ALL_CASES, ids=[a for a, _ in RUN_ALL_CASES])
def test_run_all_checks_its_flags_before_any_notebook(args, words):
    before = sorted((ROOT / "figures").rglob("*.log"))
    done = subprocess.run(["bash", str(ROOT / "run_all.sh"), *args.split(" ")], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 2, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert "Traceback" not in done.stderr and last.startswith("run_all.sh:"), done.stderr
    for word in words:
        assert word in last, f"{word!r} not in {last!r}"
    assert sorted((ROOT / "figures").rglob("*.log")) == before  # no notebook started


# (notebook parameters, words of the OptionError)
NOTEBOOK_CASES = [
    ({"budget": "huge"}, ["budget", "'huge'"]),
    ({"seeds": 0}, ["seeds", "got 0"]),
    ({"seeds": 2.5}, ["seeds", "2.5"]),
    ({"jobs": "two"}, ["jobs", "'two'"]),
    ({"jobs": 0}, ["jobs", "got 0"]),
    ({"results_dir": FILE}, ["results_dir", "is a file"]),
    ({"figures_dir": ""}, ["figures_dir", "folder path"]),
    ({"action_priors": 0.5}, ["action_priors", "list"]),
    ({"action_priors": [0.0, -1.0]}, ["action_priors[1]", "-1.0"]),
    ({"action_prior": "x"}, ["action_prior", "'x'"]),
    ({"best_method": "gail+magic"}, ["best_method", "gail+magic"]),
    ({"joints": [2, 7]}, ["joints[1]", "7"]),
    ({"joints": 3}, ["joints", "list"]),
    ({"seed": 1}, ["unknown notebook parameter", "seed", "seeds"]),
    ({"scheduler": "dask"}, ["scheduler", "'dask'"]),
]


@pytest.mark.parametrize("params, words", NOTEBOOK_CASES, ids=[str(p) for p, _ in NOTEBOOK_CASES])
def test_notebook_parameters_are_checked_by_the_same_rules(params, words, tmp_path):
    (tmp_path / "file").write_text("")
    params = {k: str(tmp_path / "file") if v == FILE else v for k, v in params.items()}
    with pytest.raises(options.OptionError) as err:
        parameters.notebook_parameters(**params)
    for word in words:
        assert word in str(err.value)


def test_the_python_api_applies_the_same_rules():
    with pytest.raises(options.OptionError, match="seed must be a whole number from 0 to 4,294,967,295, got -1"):
        AILConfig(seed=-1).validate()
    with pytest.raises(options.OptionError, match="steps must be a whole number of env steps"):
        AILConfig(steps=10**11).validate()
    with pytest.raises(options.OptionError, match="seed must be"):
        ExpertConfig(joints=3, seed=2**40).validate()
    assert parameters.notebook_parameters(budget="quick", seeds=None, jobs="2", action_priors=[0, 1]) == {
        "budget": "quick", "seeds": None, "jobs": 2, "action_priors": (0.0, 1.0)}


def _imitate(results: Path) -> list[str]:
    """A five-iteration run with four checkpoints."""
    return ["imitate", "--budget", TINY_BUDGET, "--method", "gail+common", "--steps", "16000", "--out", str(results)]


def _run_files(results: Path) -> tuple[dict, str]:
    """final.json without what timing changes (the wall time, the metrics file's hash), and metrics.csv."""
    run = next(p for p in (results / "imitation").iterdir() if p.is_dir())
    final = json.loads((run / "final.json").read_text())
    final["artefacts"].pop("metrics.csv")
    return {k: v for k, v in final.items() if k != "wall_time_s"}, (run / "metrics.csv").read_text()


def _strip_throughput(metrics: str) -> list[list[str]]:
    rows = [line.split(",") for line in metrics.splitlines()]
    keep = [i for i, name in enumerate(rows[0]) if name != "steps_per_s"]
    return [[row[i] for i in keep] for row in rows]


@pytest.fixture(scope="module")
def reference(tiny_results, tmp_path_factory):
    """The uninterrupted tiny gail+common run (its final.json and metrics, read only), trained once for the module."""
    import shutil
    results = Path(shutil.copytree(tiny_results, tmp_path_factory.mktemp("ref") / "results"))
    assert cli.main(_imitate(results)) == 0
    return _run_files(results)


def test_ctrl_c_says_where_to_resume_and_the_rerun_ends_as_if_uninterrupted(tiny_copy, reference, monkeypatch,
                                                                            capsys):
    kill_at_call(monkeypatch, AILTrainer, "iterate", 2)
    assert cli.main(_imitate(tiny_copy)) == 130
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("xdim: interrupted at step") and "rerun the same command to resume from step" in err
    monkeypatch.undo()
    assert cli.main(_imitate(tiny_copy)) == 0
    final, metrics = _run_files(tiny_copy)
    assert final == reference[0]
    assert _strip_throughput(metrics) == _strip_throughput(reference[1])


@pytest.mark.parametrize("target, name, what", [
    (storage.MetricsCSV, "append", "metrics row"), (storage, "save_checkpoint", "checkpoint")])
def test_a_full_disk_is_named_and_the_run_resumes_to_the_same_result(tiny_copy, reference, monkeypatch, capsys,
                                                                      target, name, what):
    """ENOSPC on the 2nd write of a metrics row or a checkpoint (a write wrapper): one line naming the file
    and the cause, status 1, and a rerun that ends where an uninterrupted run does."""
    import xdimlib.learn.runloop as runloop
    real, calls = getattr(target, name), {"n": 0}

    def full(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(tiny_copy / "imitation" / name))
        return real(*args, **kwargs)

    monkeypatch.setattr(target, name, full)
    if target is storage:
        monkeypatch.setattr(runloop, name, full)
    assert cli.main(_imitate(tiny_copy)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len([line for line in err if line.startswith("xdim:")]) == 1
    assert f"could not write the {what} of run" in err[-1] and "No space left on device" in err[-1]
    assert "rerun the same command to resume from step" in err[-1]
    monkeypatch.undo()
    assert cli.main(_imitate(tiny_copy)) == 0
    final, metrics = _run_files(tiny_copy)
    assert final == reference[0]
    assert _strip_throughput(metrics) == _strip_throughput(reference[1])


def _disk_usage(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


@pytest.mark.slow
def test_a_really_full_disk_is_named_removes_its_temp_file_and_the_rerun_resumes(tiny_results, reference, tmp_path,
                                                                                  capsys):
    """The results folder on a tmpfs with room for the experts, the run's config and metrics but not its first
    checkpoint: one line naming the file and the run's folder, status 1, no temp file left, the experts untouched;
    given room, the same command ends where an uninterrupted run does."""
    import shutil
    mount = tmp_path / "small"
    mount.mkdir()
    need = _disk_usage(tiny_results) + 64 * 1024  # the experts, config.json and a few metrics rows; no checkpoint
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={need}", "tmpfs", str(mount)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root); the injected ENOSPC tests cover the same paths")
    try:
        results = Path(shutil.copytree(tiny_results, mount / "results"))
        experts = {p: p.read_bytes() for p in (results / "experts").rglob("*") if p.is_file()}
        assert cli.main(_imitate(results)) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len([line for line in err if line.startswith("xdim:")]) == 1, err
        assert "No space left on device" in err[-1] and str(results / "imitation") in err[-1], err[-1]
        assert not list(results.rglob("*.tmp")), "a temp file was left on the full disk"
        assert {p: p.read_bytes() for p in (results / "experts").rglob("*") if p.is_file()} == experts
        subprocess.run(["mount", "-o", "remount,size=64m", str(mount)], check=True)
        assert cli.main(_imitate(results)) == 0
        final, metrics = _run_files(results)
        assert final == reference[0]
        assert _strip_throughput(metrics) == _strip_throughput(reference[1])
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


@pytest.mark.parametrize("written", [".checkpoint.pt.tmp", ".final.json.tmp", ".config.json.tmp"])
def test_enospc_at_the_writer_names_the_file_and_leaves_no_temp_file(tiny_copy, reference, monkeypatch, capsys,
                                                                     written):
    """ENOSPC where the bytes of a checkpoint, final.json or a new run's config.json reach the disk: one line naming
    the file (in the run's folder), status 1, no temp file; the rerun ends where an uninterrupted run does."""
    real_bytes, real_text = Path.write_bytes, Path.write_text

    def full(real):
        def write(self, data, *args, **kwargs):
            if self.name == written:
                real(self, data[: len(data) // 2], *args, **kwargs)  # part of it lands, then the disk is full
                raise OSError(errno.ENOSPC, "No space left on device")
            return real(self, data, *args, **kwargs)
        return write

    monkeypatch.setattr(Path, "write_bytes", full(real_bytes))
    monkeypatch.setattr(Path, "write_text", full(real_text))
    assert cli.main(_imitate(tiny_copy)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len([line for line in err if line.startswith("xdim:")]) == 1, err
    assert "No space left on device" in err[-1] and written.strip(".").removesuffix(".tmp") in err[-1], err[-1]
    assert str(tiny_copy / "imitation") in err[-1]
    assert not list(tiny_copy.rglob("*.tmp"))
    monkeypatch.undo()
    assert cli.main(_imitate(tiny_copy)) == 0
    final, metrics = _run_files(tiny_copy)
    assert final == reference[0]
    assert _strip_throughput(metrics) == _strip_throughput(reference[1])


def test_an_edited_config_json_is_named_and_the_run_redone(tiny_copy, reference, capsys):
    """A finished run whose config.json says another method or body is not reused, listed, or scored: every reader
    names the file, the cache moves the folder aside and trains the run again."""
    assert cli.main(_imitate(tiny_copy)) == 0
    run = next(p for p in (tiny_copy / "imitation").iterdir() if p.is_dir())
    config = json.loads((run / "config.json").read_text())
    config["ail"]["agent_joints"] = 4
    (run / "config.json").write_text(json.dumps(config))
    capsys.readouterr()
    assert cli.main(["runs", "--results", str(tiny_copy)]) == 0
    assert "damaged" in capsys.readouterr().out
    assert cli.main(["evaluate", str(run)]) == 2
    assert f"{run / 'config.json'} does not describe the run of this folder" in capsys.readouterr().err
    assert cli.main(_imitate(tiny_copy)) == 0
    err = capsys.readouterr().err
    assert f"{run / 'config.json'} does not describe the run of this folder" in err and "moved" in err
    assert run.with_name(run.name + ".corrupt-1").exists()
    assert _run_files(tiny_copy)[0] == reference[0]


def test_another_runs_final_pt_is_refused_by_evaluate_and_render(tiny_copy, capsys):
    """With a valid final.pt of another run copied into a finished run's folder, evaluate and render name the file
    and score nothing."""
    folders = []
    for seed in ("0", "1"):
        assert cli.main([*_imitate(tiny_copy), "--seed", seed, "--steps", "3200"]) == 0
    folders = sorted(p for p in (tiny_copy / "imitation").iterdir() if p.is_dir())
    (folders[0] / "final.pt").write_bytes((folders[1] / "final.pt").read_bytes())
    capsys.readouterr()
    for command in (["evaluate", str(folders[0])], ["render", str(folders[0]), "--out", str(tiny_copy / "v.gif")]):
        assert cli.main(command) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"{folders[0] / 'final.pt'} does not match the sha256" in err, err
    assert not (tiny_copy / "v.gif").exists()


@pytest.mark.slow
@pytest.mark.parametrize("after_s", [0.5, 3.0])
def test_ctrl_c_while_the_command_starts_is_one_line_and_status_130(tmp_path, after_s):
    """SIGINT 0.5 s and 3 s after `xdim` starts (while torch and mujoco load, or before any run trains)."""
    proc = subprocess.Popen([str(Path(sys.executable).with_name("xdim")), "imitate", "--budget", "quick", "--out",
                             str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("xdim: interrupted"), err
