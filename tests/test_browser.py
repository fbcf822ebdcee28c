"""JupyterLab as a user opens it, in a real browser.

``./run_all.sh --lab`` starts JupyterLab (as root too) on a copy of notebooks/; Debian's chromium, driven by
Playwright, opens Table I's notebook, checks that its kernel is the project's ``xdimlib (.venv)``, runs
Run → Run All Cells and waits until the kernel is idle with no ``[*]`` prompt left; then a rendered table and an
image must be in the outputs and no cell may have error or stderr output. A screenshot goes to
figures/quick/browser_01_table1_methods.png.

The copy keeps JupyterLab's autosave and checkpoints out of the tracked notebooks (checked byte for byte: git's
nbstripout filter would hide outputs from ``git diff``); the notebook still finds the repository through the
installed package, so its runs come from results/ and its table and figure go to figures/quick/. CI runs this
after the quick pipeline, whose cached runs make it take about a minute; with an empty results/ the notebook
trains its quick runs first (minutes). No browser is downloaded: without chromium the test skips.
"""

import hashlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest

from xdimlib.reports.check import EXPECTED_ROWS

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = "01_table1_methods.ipynb"
SCREENSHOT = ROOT / "figures" / "quick" / "browser_01_table1_methods.png"
KERNEL_DISPLAY_NAME = "xdimlib (.venv)"
START_TIMEOUT_S = 180  # JupyterLab's start on a busy 2-core machine (and run_all.sh's setup check)
RUN_TIMEOUT_S = 1800  # Run All: about 15 s with the quick runs cached, minutes when it has to train them
STDERR = "application/vnd.jupyter.stderr"  # JupyterLab 4 renders stderr streams and errors (tracebacks) so
ERROR = "application/vnd.jupyter.error"  # not used in JupyterLab 4.6's DOM; checked in case a version does

pytestmark = [pytest.mark.slow, pytest.mark.pipeline]


def _chromium() -> str | None:
    found = shutil.which("chromium")
    if found:
        return found
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _get(url: str) -> int:
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.status


@pytest.fixture
def lab(tmp_path):
    """``./run_all.sh --lab`` on a free port, with a token, on a copy of notebooks/; yields (url, token, copy).

    Skips first where there is no browser to drive."""
    if _chromium() is None:
        pytest.skip("no chromium on this machine (Debian: apt-get install chromium; .ci/run installs it): "
                    "the browser test drives the system's chromium and downloads none")
    pytest.importorskip("playwright.sync_api", reason="playwright is not installed (it is in requirements.lock)")
    copy = Path(shutil.copytree(ROOT / "notebooks", tmp_path / "notebooks"))
    token = os.urandom(16).hex()
    port = _free_port()
    env = {**os.environ,
           # a fresh user: no restored tabs, settings, config or IPython startup files of whoever runs the test
           "JUPYTERLAB_WORKSPACES_DIR": str(tmp_path / "workspaces"),
           "JUPYTERLAB_SETTINGS_DIR": str(tmp_path / "settings"),
           "JUPYTER_CONFIG_DIR": str(tmp_path / "config"),
           "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime"),
           "IPYTHONDIR": str(tmp_path / "ipython")}
    log = open(tmp_path / "lab.log", "w")
    proc = subprocess.Popen(["bash", str(ROOT / "run_all.sh"), "--lab", "--port", str(port), "--notebook-dir",
                             str(copy), "--", f"--IdentityProvider.token={token}"],
                            stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    url = f"http://127.0.0.1:{port}"

    def log_tail() -> str:
        log.flush()
        return "\n".join((tmp_path / "lab.log").read_text().splitlines()[-30:])

    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if proc.poll() is not None:
                pytest.fail(f"./run_all.sh --lab exited with status {proc.returncode}:\n{log_tail()}")
            try:
                if _get(f"{url}/api/status?token={token}") == 200:
                    break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"JupyterLab did not answer on {url} within {START_TIMEOUT_S} s:\n{log_tail()}")
            time.sleep(1)
        said = [line for line in (tmp_path / "lab.log").read_text().splitlines() if line.startswith("run_all.sh:")]
        assert said and said[-1].startswith(f"run_all.sh: JupyterLab on {url}/lab"), said  # the URL to open
        yield url, token, copy
    finally:
        try:  # the server shuts its kernels down (they run in sessions of their own) and exits
            req = urllib.request.Request(f"{url}/api/shutdown?token={token}", method="POST")
            urllib.request.urlopen(req, timeout=10).close()
            proc.wait(timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            pass
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()


# true once Run All has finished: the kernel idle and every code cell numbered, or stopped at an error (the
# cells after it keep "[ ]"); never while a cell runs or waits ("[*]")
FINISHED_JS = """([stderr, error]) => {
  const panel = document.querySelector('.jp-NotebookPanel');
  if (!panel) return false;
  const status = panel.querySelector('.jp-Notebook-ExecutionIndicator')?.getAttribute('data-status');
  const prompts = [...panel.querySelectorAll('.jp-CodeCell .jp-InputPrompt')].map(e => e.textContent.trim());
  if (status !== 'idle' || prompts.length === 0 || prompts.some(t => t.includes('*'))) return false;
  const failed = panel.querySelector(`[data-mime-type="${stderr}"], [data-mime-type="${error}"]`) !== null;
  return failed || prompts.every(t => /^\\[\\d+\\]:$/.test(t));
}"""


def test_table1_runs_all_cells_in_jupyterlab_in_chromium(lab):
    from playwright import sync_api
    chromium = _chromium()
    url, token, copy = lab
    tracked = _digests(ROOT / "notebooks")
    started = time.time()
    SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)

    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 2400})
            page.set_default_timeout(START_TIMEOUT_S * 1000)
            page.goto(f"{url}/lab/tree/{NOTEBOOK}?token={token}")
            panel = page.locator(".jp-NotebookPanel")
            panel.locator(".jp-CodeCell").first.wait_for()
            assert panel.count() == 1
            # the notebook's kernel is the project's (a missing kernelspec opens a "Select Kernel" dialog instead)
            sync_api.expect(panel.locator(".jp-Toolbar-kernelName")).to_have_text(KERNEL_DISPLAY_NAME,
                                                                                  timeout=START_TIMEOUT_S * 1000)
            assert page.locator(".jp-Dialog").count() == 0, page.locator(".jp-Dialog").inner_text()
            panel.locator(".jp-Notebook-ExecutionIndicator[data-status='idle']").wait_for()

            page.locator(".lm-MenuBar-itemLabel", has_text=re.compile(r"^Run$")).click()
            page.locator(".lm-Menu-itemLabel", has_text=re.compile(r"^Run All Cells$")).click()
            page.wait_for_function(FINISHED_JS, arg=[STDERR, ERROR], timeout=RUN_TIMEOUT_S * 1000, polling=1000)
            page.screenshot(path=str(SCREENSHOT))

            failed = panel.locator(f'[data-mime-type="{STDERR}"], [data-mime-type="{ERROR}"]')
            assert failed.count() == 0, "error or stderr output:\n" + "\n---\n".join(failed.all_inner_texts())
            prompts = [t.strip() for t in panel.locator(".jp-CodeCell .jp-InputPrompt").all_inner_texts()]
            assert all(re.fullmatch(r"\[\d+\]:", t) for t in prompts), prompts
            outputs = panel.locator(".jp-OutputArea-output")
            table = outputs.locator("table")
            assert table.count() == 1 and "AIRL+StateShaping" in table.inner_text()  # Table I, rendered Markdown
            assert table.locator("tbody tr").count() == EXPECTED_ROWS["table1"]  # baselines, methods × priors
            image = outputs.locator("img")
            assert image.count() == 1
            assert image.evaluate("img => img.complete && img.naturalWidth") > 100  # the learning curves, decoded

            # JupyterLab asks nothing on its own: no question about Jupyter's news, the whole run long
            assert page.get_by_text(re.compile("Jupyter news")).count() == 0

            # the browser's notebook, saved into the copy: the outputs as the kernel sent them
            page.locator(".lm-MenuBar-itemLabel", has_text=re.compile(r"^File$")).click()
            page.locator(".lm-Menu-itemLabel", has_text=re.compile(r"^Save Notebook$")).click()
            page.wait_for_function("() => !document.querySelector('.lm-TabBar-tab.jp-mod-dirty')", timeout=60_000)
        finally:
            browser.close()

    saved = json.loads((copy / NOTEBOOK).read_text())
    outs = [o for c in saved["cells"] if c["cell_type"] == "code" for o in c["outputs"]]
    assert not [o for o in outs if o["output_type"] == "error" or o.get("name") == "stderr"]
    assert {"text/markdown", "image/png"} <= {k for o in outs for k in o.get("data", {})}
    # the notebook found the repository: its table went to figures/quick/, none to the copy
    assert (ROOT / "figures" / "quick" / "table1.md").stat().st_mtime >= started - 1
    assert not (copy / "figures").exists() and not (copy / "results").exists()
    assert _digests(ROOT / "notebooks") == tracked  # the tracked notebooks untouched (no outputs, no checkpoints)
    assert SCREENSHOT.stat().st_size > 10_000
