"""What the README and docs/usage.md promise: the README's results table is what ``figures/table5.csv`` renders;
the library example of docs/usage.md runs as printed, and its install command resolves to the locked versions."""

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.specifiers import SpecifierSet
from packaging.version import Version

from xdimlib.reports import readme
from xdimlib.reports.tables import read_table_csv

ROOT = Path(__file__).resolve().parent.parent
PROJECT_VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_the_readmes_results_table_is_rendered_from_the_committed_table_v():
    text = (ROOT / "README.md").read_text()
    assert readme.rendered(text, read_table_csv(ROOT / "figures" / "table5.csv")) == text, \
        "run python -m xdimlib.reports.readme"


def test_the_table_names_a_missing_row_and_a_readme_without_markers():
    table5 = read_table_csv(ROOT / "figures" / "table5.csv")
    short = table5[~((table5["method"] == "gail+gate") & (table5["expert_joints"] == 5) & (table5["agent_joints"] == 4))]
    with pytest.raises(ValueError, match="Table V has 0 rows of gail\\+gate \\(sa\\+ta\\) on 5 → 4, expected one"):
        readme.results_table(short)
    with pytest.raises(ValueError, match="must hold the markers"):
        readme.rendered("no markers here", table5)


def canonical(name: str) -> str:
    """A distribution's name as PEP 503 compares them: ImageIO and imageio, typing_extensions and typing-extensions."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _block(after: str, language: str) -> str:
    """The first ``language`` code block of docs/usage.md after the heading ``after``."""
    text = (ROOT / "docs" / "usage.md").read_text()
    section = text[text.index(after):]
    start = section.index(f"```{language}\n") + len(f"```{language}\n")
    return section[start:section.index("```", start)]


def test_the_library_example_of_the_usage_guide_runs_as_printed(tmp_path):
    code = _block("### As a library", "python")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "(15,)"
    assert "xdimlib:" not in out.stderr  # imported first, so the portable code paths hold without a word


def test_a_wrong_keyword_to_the_env_names_the_ones_it_takes():
    import gymnasium as gym

    import xdimlib  # noqa: F401
    with pytest.raises(TypeError, match="takes no keyword 'joints'; its keywords are num_joints"):
        gym.make("xdimlib/Reacher-v0", joints=3)


@pytest.mark.slow
def test_the_usage_guides_install_command_resolves_to_the_locked_versions(tmp_path):
    """The install line of docs/usage.md, as pip would carry it out in a fresh environment (a dry run that ignores what is
    installed), installs every package at its locked version; it asks the package index, hence slow."""
    command = _block("### As a library", "bash").split("#")[0].split()
    assert command[:2] == ["pip", "install"], command
    report = tmp_path / "report.json"
    out = subprocess.run([sys.executable, "-m", *command, "--dry-run", "--ignore-installed", "--quiet", "--report",
                          str(report)], capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    chosen = {canonical(i["metadata"]["name"]): Version(i["metadata"]["version"])
              for i in json.loads(report.read_text())["install"]}
    locked = {canonical(name): version for name, version in (
        line.split("==") for line in (ROOT / "requirements.lock").read_text().split() if "==" in line)}
    off = {name: str(v) for name, v in chosen.items()
           if name != "xdimlib" and (name not in locked or v not in SpecifierSet(f"=={locked[name]}"))}
    assert not off, f"resolved off the lock: {off}"
    assert "torch" in chosen and chosen["xdimlib"] == Version(PROJECT_VERSION)
