"""Safe files: JSON metadata, torch checkpoints and ``.npz`` arrays that never execute code on load.

Every loader names the file in its error. Writes are atomic (a temporary file, then a rename),
so an interrupted run never leaves a half-written checkpoint behind; only a metrics row is appended
in place, and a partial last row is dropped on resume (``MetricsCSV``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch


class CorruptFileError(ValueError):
    """A file exists but cannot be read as what it claims to be."""


def _atomic(path: Path, write) -> None:
    """``write(tmp)`` beside ``path``, then rename it over ``path``: a reader sees the old file or the new one. A write
    that fails (a full disk) removes its temp file and leaves ``path`` as it was; an OSError names ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        if isinstance(err, OSError) and err.filename in (None, str(tmp), tmp):
            raise OSError(err.errno, err.strerror, str(path)) from err
        raise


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
    """``torch.save`` into memory, then written as any file is: its bytes do not depend on the file's name, and a full
    disk is an OSError naming the file (torch's own writer raises a bare RuntimeError)."""
    buffer = io.BytesIO()
    torch.save(state, buffer)
    _atomic(Path(path), lambda p: p.write_bytes(buffer.getvalue()))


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


def file_sha256(path: str | Path) -> str:
    """sha256 of a file's bytes (what final.json records of each artefact it vouches for)."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def arrays_sha256(arrays: dict[str, np.ndarray]) -> str:
    """sha256 of named arrays' names, dtypes, shapes and contents (independent of how a file stores them)."""
    digest = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}:{a.dtype.str}:{a.shape};".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def _parse_metrics(path: Path) -> tuple[list[str], list[list[str]], bool]:
    """(header, rows, whether a partial last row was dropped). Any other damage raises CorruptFileError."""
    text = path.read_text()
    lines = list(csv.reader(io.StringIO(text)))
    if not lines:
        raise CorruptFileError(f"metrics file {path} is empty")
    header, rows = lines[0], lines[1:]

    def bad(row: list[str]) -> bool:
        if len(row) != len(header):
            return True
        try:
            [float(v) for v in row]
        except ValueError:
            return True
        return False

    partial = bool(rows) and (not text.endswith("\n") or bad(rows[-1]))
    if partial:
        rows = rows[:-1]
    for i, row in enumerate(rows):
        if bad(row):
            raise CorruptFileError(f"metrics file {path}: line {i + 2} is not a row of {len(header)} numbers "
                                   f"({','.join(row)[:60]!r})")
    return header, rows, partial


class MetricsCSV:
    """Appends one row per logging step.

    On resume (``resume_step``: the checkpoint's step) the rows up to that step are kept: a partial
    last row (what a crash mid-append leaves) is dropped and reported, rows past the checkpoint are
    dropped, and a file that does not reach the checkpoint or is damaged elsewhere raises
    CorruptFileError. The kept rows are rewritten atomically, so a crash during the rewrite leaves the
    file as it was. Without ``resume_step`` the file starts afresh.
    """

    def __init__(self, path: str | Path, resume_step: int | None = None):
        self.path = Path(path)
        self._fields: list[str] | None = None
        if resume_step is None:
            self.path.unlink(missing_ok=True)
            return
        if not self.path.exists():
            raise CorruptFileError(f"metrics file {self.path} is missing, but the checkpoint is at step {resume_step}")
        header, rows, partial = _parse_metrics(self.path)
        if partial:
            print(f"xdimlib: dropped a partial last row of {self.path} (an interrupted write)", file=sys.stderr)
        rows = [r for r in rows if float(r[header.index("step")]) <= resume_step]
        last = float(rows[-1][header.index("step")]) if rows else 0.0
        if last != resume_step:
            raise CorruptFileError(f"metrics file {self.path} ends at step {last:g}, but the checkpoint is at step "
                                   f"{resume_step}")
        self._fields = header

        def write(p: Path) -> None:
            with open(p, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(header)
                w.writerows(rows)
        _atomic(self.path, write)  # in place, a crash mid-rewrite would leave rows short of the checkpoint

    def append(self, row: dict[str, float]) -> None:
        new = self._fields is None
        if new:
            self._fields = list(row)
        with open(self.path, "a", newline="") as f:
            w = csv.DictWriter(f, self._fields)
            if new:
                w.writeheader()
            w.writerow(row)


def last_step(path: str | Path) -> float:
    """The ``step`` of a metrics file's last whole row, read from its tail (a running run's, cheaply and without a
    lock); 0 where there is no file or no whole row yet."""
    try:
        with open(path, "rb") as f:
            header = f.readline().decode().rstrip("\n").split(",")
            f.seek(max(f.seek(0, os.SEEK_END) - 4096, 0))
            tail = f.read().decode(errors="replace").split("\n")
    except OSError:
        return 0.0
    try:
        column = header.index("step")
        row = next(line.split(",") for line in reversed(tail[:-1]) if line.count(",") == len(header) - 1)
        return float(row[column])
    except (ValueError, StopIteration):  # no whole row yet (or only the header)
        return 0.0


def read_metrics(path: str | Path) -> list[dict[str, float]]:
    """The rows of a metrics file as floats; a damaged file (a partial row included) raises CorruptFileError."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"missing metrics file: {path}")
    header, rows, partial = _parse_metrics(path)
    if partial:
        raise CorruptFileError(f"metrics file {path} ends in a partial row")
    return [dict(zip(header, map(float, r))) for r in rows]
