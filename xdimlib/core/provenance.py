"""What a result records of where it came from: the package's version and the machine it was trained on."""

from __future__ import annotations

import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import torch

try:
    __version__ = version("xdimlib")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+local"


def machine() -> dict[str, str]:
    """The machine a run is trained on, which config.json records beside the versions: seeded runs are bit-identical
    on one machine, not across CPUs, because torch picks its kernels by the CPU's instruction set."""
    cpu = platform.processor() or platform.machine()
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
        cpu = next(line.split(":", 1)[1].strip() for line in lines if line.startswith("model name"))
    except (OSError, StopIteration):
        pass  # not Linux, or no model name: the architecture stands in
    return {"cpu": cpu, "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "platform": platform.platform()}


def commit() -> str:
    """The git commit of the checkout the package runs from ('<sha>', '<sha>-dirty' with uncommitted changes), or
    'not a git checkout' (an installed copy)."""
    checkout = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(["git", "-C", str(checkout), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(checkout), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "not a git checkout"
    return f"{sha}-dirty" if dirty else sha
