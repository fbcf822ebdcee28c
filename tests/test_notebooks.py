import ast
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
"""The tables' pipeline (./run_all.sh --quick|--default|--paper)."""
CONFIRM = sorted((ROOT / "notebooks" / "confirm").glob("[0-9][0-9]_*.ipynb"))
"""The confirmatory protocol's (./run_all.sh --confirm)."""
SWIMMER = sorted((ROOT / "notebooks" / "swimmer").glob("[0-9][0-9]_*.ipynb"))
"""The second task family's (./run_all.sh --swimmer)."""
EVERY = NOTEBOOKS + CONFIRM + SWIMMER
VENV_BIN = Path(sys.executable).parent
EXECUTED = ROOT / "figures" / "quick" / "notebooks"  # where ./run_all.sh --quick saves the executed notebooks
WARNING = re.compile(r"\b\w*Warning\b:")  # how Python's warnings print: "<file>:<line>: UserWarning: <text>"


def missing(reason: str) -> None:
    """A pipeline output that is not there: a failure in CI (which runs the quick pipeline first), a skip elsewhere,
    its reason in the summary line."""
    (pytest.fail if os.environ.get("CI") else pytest.skip)(reason)


def test_the_notebooks_are_numbered_from_00_and_each_checked_table_is_written_by_one():
    from xdimlib.reports.check import EXPECTED_ROWS, IMITATED
    assert [p.stem.split("_")[0] for p in NOTEBOOKS] == [f"{i:02d}" for i in range(len(NOTEBOOKS))]
    sources = {p.stem: p.read_text() for p in NOTEBOOKS}
    for table in [*EXPECTED_ROWS, *IMITATED]:
        writers = [n for n, s in sources.items() if f'\\"{table}\\"' in s]
        assert len(writers) == 1, f"{table} is written by {writers or 'no notebook'}"


@pytest.mark.parametrize("path", EVERY, ids=lambda p: p.stem)
def test_committed_without_outputs_with_parameters_and_project_kernel(path):
    nb = json.loads(path.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in code), "outputs committed"
    tagged = [c for c in code if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(tagged) == 1
    params = "".join(tagged[0]["source"])
    assert 'budget = "quick"' in params and "seeds" in params and "jobs" in params
    assert "results_dir" in params and "figures_dir" in params
    assert nb["metadata"]["kernelspec"]["name"] == "xdimlib"


@pytest.mark.parametrize("path", EVERY, ids=lambda p: p.stem)
def test_notebooks_hold_no_training_logic(path):
    source = "\n".join("".join(c["source"]) for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code")
    tree = ast.parse(source)
    banned = (ast.For, ast.While, ast.FunctionDef, ast.ClassDef, ast.Lambda)
    found = [type(n).__name__ for n in ast.walk(tree) if isinstance(n, banned)]
    assert not found, f"{path.name} has {found}: logic belongs in xdimlib"
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert imported <= {"xdimlib", "IPython"}, f"{path.name} imports {imported}"


@pytest.mark.slow
def test_jupyter_lab_and_the_kernel_spec_work_from_the_venv():
    jupyter = VENV_BIN / "jupyter"
    if not jupyter.exists():
        pytest.skip(f"no jupyter beside {sys.executable}")
    out = subprocess.run([str(jupyter), "lab", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip()[0].isdigit()
    specs = json.loads(subprocess.run([str(jupyter), "kernelspec", "list", "--json"], capture_output=True,
                                      text=True, check=True).stdout)["kernelspecs"]
    if "xdimlib" not in specs:
        pytest.skip("the project kernel is registered by ./run_all.sh (not by a bare pip install)")
    argv = json.loads((Path(specs["xdimlib"]["resource_dir"]) / "kernel.json").read_text())["argv"]
    assert Path(argv[0]).parent == VENV_BIN  # the kernel runs the venv's python (symlinks not resolved)


def _code(nb: dict) -> list[str]:
    """A notebook's code cells as source text, without the cell papermill injects for the parameters."""
    return ["".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code"
            and "injected-parameters" not in c.get("metadata", {}).get("tags", [])]


@pytest.mark.slow
@pytest.mark.pipeline
@pytest.mark.parametrize("path", EVERY, ids=lambda p: p.stem)
def test_executed_quick_notebooks_have_no_errors_stderr_or_warnings(path):
    command = "--confirm --quick" if path in CONFIRM else "--swimmer --quick" if path in SWIMMER else "--quick"
    executed = EXECUTED / path.relative_to(ROOT / "notebooks")
    if not executed.exists():
        missing(f"{executed.relative_to(ROOT)} does not exist: the quick pipeline has not run it "
                f"(./run_all.sh {command}; CI runs it before this test)")
    nb = json.loads(executed.read_text())
    if _code(nb) != _code(json.loads(path.read_text())):
        missing(f"{executed.relative_to(ROOT)} was executed before {path.name} last changed: rerun "
                f"./run_all.sh {command} --only {path.stem}")
    problems = []
    for i, cell in enumerate(nb["cells"]):
        for out in cell.get("outputs", []):
            text = "".join(out.get("text", "")) + "".join(out.get("data", {}).get("text/plain", ""))
            if out["output_type"] == "error":
                problems.append(f"cell {i}: {out['ename']}: {out['evalue']}")
            elif out.get("name") == "stderr":
                problems.append(f"cell {i}: stderr: {text.strip()[:300]}")
            elif WARNING.search(text):
                problems.append(f"cell {i}: a warning in its output: {text.strip()[:300]}")
    assert not problems, f"{executed.relative_to(ROOT)}:\n" + "\n".join(problems)


@pytest.mark.slow
def test_committed_notebooks_are_what_the_nbstripout_filter_makes_of_them():
    """Staging a notebook through the filter changes nothing: no outputs, and no spurious diff once installed."""
    pytest.importorskip("nbstripout", reason="nbstripout is installed by ./run_all.sh (requirements.lock)")
    stripped = subprocess.run([sys.executable, "-m", "nbstripout", "-t", *map(str, EVERY)], capture_output=True,
                              text=True, check=True).stdout  # -t: each notebook stripped to stdout, in order
    assert stripped == "".join(p.read_text() for p in EVERY), \
        f"a notebook differs from its stripped form: run {VENV_BIN}/nbstripout notebooks/*.ipynb"


@pytest.mark.slow
def test_the_nbstripout_filter_strips_notebooks_but_not_the_executed_ones_in_figures(tmp_path):
    git = shutil.which("git")
    if git is None or subprocess.run([git, "-C", str(ROOT), "rev-parse"], capture_output=True).returncode != 0:
        pytest.skip("not a git checkout")

    def attr(name: str, path: str) -> str:
        out = subprocess.run([git, "-C", str(ROOT), "check-attr", name, "--", path], capture_output=True, text=True,
                             check=True).stdout
        return out.strip().rsplit(": ", 1)[-1]

    assert attr("filter", "notebooks/01_table1_methods.ipynb") == "nbstripout"
    assert attr("filter", "figures/notebooks/01_table1_methods.ipynb") == "unspecified"  # results keep outputs
    clean = subprocess.run([git, "-C", str(ROOT), "config", "--local", "filter.nbstripout.clean"],
                           capture_output=True, text=True).stdout.strip()
    if not clean:
        pytest.skip("the nbstripout git filter is installed by ./run_all.sh's setup (not by a bare pip install)")
    nb = json.loads(NOTEBOOKS[1].read_text())
    code = next(c for c in nb["cells"] if c["cell_type"] == "code")
    code["outputs"] = [{"output_type": "stream", "name": "stdout", "text": ["hello\n"]}]
    code["execution_count"] = 1
    staged = subprocess.run(clean, shell=True, input=json.dumps(nb, indent=1), capture_output=True, text=True,
                            check=True, cwd=ROOT).stdout
    assert staged == NOTEBOOKS[1].read_text()  # what git stores: the committed notebook, outputs gone


# (run_all.sh --lab arguments, words); each exits with status 2 before anything starts
LAB_CASES = [
    ("--lab --port 0", ["--port must be a whole number from 1 to 65,535", "'0'"]),
    ("--lab --port 65536", ["--port must be", "'65536'"]),
    ("--lab --port x", ["--port must be", "'x'"]),
    ("--lab --port -1", ["--port must be", "'-1'"]),
    ("--lab --port", ["--port needs a number"]),
    ("--lab --ip", ["--ip needs an address"]),
    ("--lab --notebook-dir /nonexistent", ["--notebook-dir must be an existing folder", "/nonexistent"]),
    ("--lab --browser", ["unknown option for --lab", "--browser"]),
]


@pytest.mark.parametrize("args, words", LAB_CASES, ids=[a for a, _ in LAB_CASES])
def test_run_all_lab_checks_its_options_before_starting(args, words):
    done = subprocess.run(["bash", str(ROOT / "run_all.sh"), *args.split(" ")], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("run_all.sh:") and not done.stdout, done.stderr
    for word in words:
        assert word in lines[0], f"{word!r} not in {lines[0]!r}"
