import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
VENV_BIN = Path(sys.executable).parent


def test_the_seven_notebooks_exist_in_order():
    assert [p.stem.split("_")[0] for p in NOTEBOOKS] == ["00", "01", "02", "03", "04", "05", "06"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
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


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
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
