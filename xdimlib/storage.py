"""Safe files: JSON metadata, torch checkpoints and ``.npz`` arrays that never execute code on load.

Every loader names the file in its error. Writes are atomic (a temporary file, then a rename),
so an interrupted run never leaves a half-written checkpoint behind.
"""

from __future__ import annotations

import csv
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch


class CorruptFileError(ValueError):
    """A file exists but cannot be read as what it claims to be."""


def _atomic(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def write_json(path: str | Path, data: Any) -> None:
    _atomic(Path(path), lambda p: p.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n"))


def read_json(path: str | Path) -> Any:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"missing file: {path}")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CorruptFileError(f"corrupted JSON file {path}: {err}") from None


def save_checkpoint(path: str | Path, state: dict) -> None:
    _atomic(Path(path), lambda p: torch.save(state, p))


def load_checkpoint(path: str | Path) -> dict:
    """``torch.load(weights_only=True)``: tensors and plain containers only, never pickled code."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"missing checkpoint: {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for truncated, foreign or pickle-bearing files
        raise CorruptFileError(f"corrupted or unsafe checkpoint {path}: {type(err).__name__}: "
                               f"{str(err).splitlines()[0] if str(err) else ''}") from None


def save_npz(path: str | Path, **arrays: np.ndarray) -> None:
    def write(p: Path) -> None:
        with open(p, "wb") as f:
            np.savez_compressed(f, **arrays)
    _atomic(Path(path), write)


def load_npz(path: str | Path) -> dict[str, np.ndarray]:
    """``np.load(allow_pickle=False)``: a file holding object arrays is refused."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"missing file: {path}")
    try:
        with np.load(path, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as err:
        raise CorruptFileError(f"corrupted or unsafe array file {path}: {err}") from None


class MetricsCSV:
    """Appends one row per logging step; on resume, rows past the checkpoint's step are dropped."""

    def __init__(self, path: str | Path, resume_step: int | None = None):
        self.path = Path(path)
        self._fields: list[str] | None = None
        if resume_step is not None and self.path.exists():
            with open(self.path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if float(r["step"]) <= resume_step]
            if rows:
                self._fields = list(rows[0])
            with open(self.path, "w", newline="") as f:
                if rows:
                    w = csv.DictWriter(f, self._fields)
                    w.writeheader()
                    w.writerows(rows)
        elif self.path.exists():
            self.path.unlink()

    def append(self, row: dict[str, float]) -> None:
        new = self._fields is None
        if new:
            self._fields = list(row)
        with open(self.path, "a", newline="") as f:
            w = csv.DictWriter(f, self._fields)
            if new:
                w.writeheader()
            w.writerow(row)


def read_metrics(path: str | Path) -> list[dict[str, float]]:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"missing metrics file: {path}")
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
