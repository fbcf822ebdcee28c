import dataclasses
import json
import subprocess
import sys

import pytest
from conftest import TINY_BUDGET

from xdimlib.cli import build_parser, main
from xdimlib.pipeline import runs
from xdimlib.pipeline.cache import run_lock
from xdimlib.pipeline.grids import imitation_config


@pytest.mark.slow
def test_python_dash_m_lists_subcommands_and_methods():
    out = subprocess.run([sys.executable, "-m", "xdimlib", "imitate", "--help"], capture_output=True, text=True,
                         check=True)
    assert "airl+shaping+dann" in out.stdout and "gail+common" in out.stdout and "--no-wait" in out.stdout


def test_bench_envs_parses():
    args = build_parser().parse_args(["bench", "envs", "--num-envs", "8"])
    assert args.num_envs == 8 and args.func.__name__ == "_bench_envs"


def test_an_unknown_method_is_one_line_naming_the_known_ones(capsys):
    assert main(["imitate", "--method", "gail+magic"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("xdim imitate: error: --method: unknown method 'gail+magic'; a method is head+extractor"
                          "[+aligner] with heads gail, airl, gwil; extractors shaping, cca, ae, common, gate,")
    assert err.count("\n") == 1


def test_imitate_runs_reuses_and_refuses_to_wait(tiny_copy, capsys):
    argv = ["imitate", "--method", "gail+common", "--budget", TINY_BUDGET, "--steps", "3200", "--out", str(tiny_copy)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    directory = runs.imitation_dir(imitation_config(TINY_BUDGET, "gail+common", steps=3200), TINY_BUDGET, tiny_copy)
    assert f"run: {directory}" in out and "imitation ratio" in out and (directory / "final.json").exists()
    assert "budget 'tiny'" in out and "--steps 3,200" not in out  # 3200 steps are whole rollouts
    assert main(argv) == 0
    again = capsys.readouterr().out  # reused from the cache, and said so: no training, the same scores
    assert again.startswith(f"run: {directory} (reused from the cache)\n")
    assert again.splitlines()[-1] == out.splitlines()[-1] and "steps, " not in again
    other = argv[:-4] + ["--steps", "6400", "--out", str(tiny_copy), "--no-wait"]
    held = runs.imitation_dir(imitation_config(TINY_BUDGET, "gail+common", steps=6400), TINY_BUDGET, tiny_copy)
    with run_lock(held):
        assert main(other) == 2
    assert "is being trained by another process" in capsys.readouterr().err


def test_train_expert_with_the_imitation_learner_is_its_own_run_scored_against_the_budget_expert(tiny_copy, capsys):
    """``--learner imitation`` trains the imitation runs' PPO settings on the true reward under its own key (the
    budget's expert untouched) and scores it as an imitation run is, against the budget's expert of the body."""
    from xdimlib.core.storage import read_json
    from xdimlib.learn.experts import LEARNERS
    assert main(["train-expert", "--joints", "2", "--budget", TINY_BUDGET, "--steps", "3200", "--learner",
                 "imitation", "--results", str(tiny_copy)]) == 0
    out = capsys.readouterr().out
    expert = runs.expert_config(2, 0, TINY_BUDGET)
    config = dataclasses.replace(expert, total_steps=3200, ppo=LEARNERS["imitation"])
    directory = runs.expert_dir(config, tiny_copy)
    assert f"expert: {directory}\n" in out and directory != runs.expert_dir(expert, tiny_copy)
    assert read_json(directory / "config.json")["expert"]["ppo"]["hidden"] == 64
    final, refs = read_json(directory / "final.json"), runs.reference_scores(2, TINY_BUDGET, tiny_copy)
    ratio = runs.safe_ratio(final["eval_ret"], refs["expert"], refs["zero"])
    assert f"against budget 'tiny''s expert ({refs['expert']:.2f})" in out and f"{ratio:.1%} (zero-action" in out


def test_runs_lists_the_cache_and_evaluate_rescores_a_run(tiny_copy, capsys):
    argv = ["imitate", "--method", "gail+common", "--budget", TINY_BUDGET, "--steps", "3200", "--out", str(tiny_copy)]
    assert main(argv) == 0
    directory = runs.imitation_dir(imitation_config(TINY_BUDGET, "gail+common", steps=3200), TINY_BUDGET, tiny_copy)
    final = json.loads((directory / "final.json").read_text())
    capsys.readouterr()
    assert main(["evaluate", str(directory)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"ta, 2 joints, 100 held-out episodes: return {final['ta_ret']:.2f}, final distance "
                          f"{final['ta_final_distance']:.3f}") and f"{final['ratio_zero']:.1%} (zero-action" in out
    assert main(["evaluate", str(directory), "--views"]) == 0
    views = capsys.readouterr().out.splitlines()[-1]
    assert views.startswith("what TA imitates (200 held-out episodes") and "fingertip and target 0." in views
    expert = runs.expert_dir(runs.expert_config(3, 0, TINY_BUDGET), tiny_copy)
    assert main(["evaluate", str(expert), "--views"]) == 2
    assert capsys.readouterr().err == f"xdim: error: --views needs an imitation run's folder; {expert} holds an expert\n"
    (directory.parent / "partial-run").mkdir()
    assert main(["runs", "--results", str(tiny_copy)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert len([line for line in table if "PPO (true reward)" in line and "finished" in line]) == 2
    assert any("gail+common" in line and "3 → 2" in line and "3200" in line and "finished" in line for line in table)
    assert any("partial (no metrics)" in line for line in table)
    (directory / "final.pt").write_bytes(b"damaged")
    assert main(["runs", "--results", str(tiny_copy)]) == 0
    assert "damaged:" in capsys.readouterr().out


def test_tensorboard_logs_every_metrics_row_when_asked(tiny_copy, tmp_path, monkeypatch):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from xdimlib.core.storage import read_metrics
    monkeypatch.setenv("XDIM_TENSORBOARD", str(tmp_path / "tb"))
    argv = ["imitate", "--method", "gail+common", "--budget", TINY_BUDGET, "--steps", "9600", "--out", str(tiny_copy)]
    assert main(argv) == 0
    directory = runs.imitation_dir(imitation_config(TINY_BUDGET, "gail+common", steps=9600), TINY_BUDGET, tiny_copy)
    events = EventAccumulator(str(tmp_path / "tb" / "imitation" / directory.name))
    events.Reload()
    rows = read_metrics(directory / "metrics.csv")
    logged = events.Scalars("ta_return")
    assert [e.step for e in logged] == [int(r["step"]) for r in rows]
    assert [e.value for e in logged] == pytest.approx([r["ta_return"] for r in rows], rel=1e-6)
    assert "ta_eval_return" in events.Tags()["scalars"]


def test_version_names_the_version_the_commit_and_the_code_paths(capsys):
    from xdimlib.core import numerics
    from xdimlib.core.provenance import __version__, commit
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"xdim {__version__} (commit {commit()}, numerics {numerics.label()})"
    assert commit()


def test_help_prints_plain_text_not_rest_literals(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "``" not in out and "The xdim command line (also python -m xdimlib)." in out


@pytest.mark.parametrize("value, words", [("", "$XDIM_RESULTS is set but empty"),
                                          ("{file}", "$XDIM_RESULTS: {file} is a file, not a folder")])
def test_the_results_variable_is_checked_as_its_flag_is(tmp_path, monkeypatch, capsys, value, words):
    file = tmp_path / "a-file"
    file.write_text("")
    monkeypatch.setenv("XDIM_RESULTS", value.format(file=file))
    assert main(["runs"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words.format(file=file) in err


def test_runs_names_a_missing_folder_and_shows_what_tells_two_runs_apart(tiny_copy, tmp_path, capsys):
    assert main(["runs", "--results", str(tmp_path / "nowhere")]) == 0
    assert f"no cached runs in {tmp_path / 'nowhere'} (the folder does not exist)" in capsys.readouterr().out
    for prior in ("0", "1"):
        assert main(["imitate", "--method", "gail+common", "--budget", TINY_BUDGET, "--steps", "800",
                     "--action-prior", prior, "--out", str(tiny_copy)]) == 0
    capsys.readouterr()
    assert main(["runs", "--results", str(tiny_copy)]) == 0
    lines = [line.split() for line in capsys.readouterr().out.splitlines() if "gail+common" in line]
    assert len(lines) == 2 and lines[0] != lines[1]  # the same method and bodies, told apart by the prior


def test_a_run_that_needs_untrained_experts_says_so_before_training(tmp_path, capsys, monkeypatch):
    """Told to imitate where the cache holds no expert, the command says which it will train and for how many env
    steps before it starts (here it is stopped right there)."""
    from xdimlib.core.budgets import get_budget
    from xdimlib.pipeline import runs as pipeline_runs
    monkeypatch.setattr(pipeline_runs, "imitation_inputs", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    assert main(["imitate", "--method", "gail+common", "--out", str(tmp_path)]) == 130
    steps = sum(get_budget("default").expert_steps[j] for j in (2, 3))
    assert (f"xdim: no default-budget 2-joint, 3-joint experts yet: training them first ({steps:,} env steps, time "
            "not known: no finished runs yet); add --budget quick to use the quick ones") in capsys.readouterr().out


def test_fewer_steps_than_one_rollout_are_the_one_rollout_run_and_said_so(tiny_copy, capsys):
    base = ["imitate", "--method", "gail+common", "--budget", TINY_BUDGET, "--out", str(tiny_copy)]
    assert main([*base, "--steps", "5"]) == 0
    out = capsys.readouterr().out
    assert "xdim: --steps 5 is less than one rollout: trains one, 3,200 steps (the run of --steps 3,200)" in out
    assert main([*base, "--steps", "3200"]) == 0
    assert "(reused from the cache)" in capsys.readouterr().out
    assert len([p for p in (tiny_copy / "imitation").iterdir() if p.is_dir()]) == 1


def test_the_commit_of_a_fresh_clone_is_known_at_once_whatever_its_notebook_filter_costs(tmp_path):
    """A fresh clone's first git status compares every notebook through its clean filter (nbstripout: a Python start
    each); commit() bypasses it, so a slow filter neither delays it nor makes it fail, and an edit is still seen."""
    import time
    from pathlib import Path

    from xdimlib.core.provenance import commit

    root = Path(__file__).resolve().parent.parent
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(root), str(clone)], check=True)
    subprocess.run(["git", "-C", str(clone), "config", "filter.nbstripout.clean", "sleep 30; cat"], check=True)
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()
    start = time.perf_counter()
    assert commit(clone) == head and time.perf_counter() - start < 20
    (clone / "xdimlib" / "plan.py").write_text("# edited\n")
    assert commit.__wrapped__(clone) == f"{head}-dirty"
    assert commit(tmp_path) == "not a git checkout"
