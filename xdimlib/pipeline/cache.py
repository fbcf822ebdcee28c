"""The run cache: one folder per run, keyed by everything that changes its result, locked and verified.

A run lives in ``results/<kind>/<name>-<key>/``, where the key hashes the run's spec (its full
config, the identities of its inputs, the evaluation settings) together with RESULTS_SCHEMA. A
finished run (``final.json`` present) is reused only after it is verified: final.json must hold
every expected field with the right type and the sha256 of every artefact it vouches for must
match the file. A run that fails verification, or whose checkpoint or metrics are damaged, is
moved aside to ``<folder>.corrupt-N`` (never deleted), the message says where, and it is redone.

A lock per run folder (``<folder>.lock``, a ``filelock.FileLock``: ``flock`` on one machine, and
on Linux NFS mounts, where ``flock`` is carried by NFS byte-range locks) makes a second process
with the same run wait for the first and reuse its result, or stop at once when told not to wait.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import filelock

from ..core import numerics
from ..core.provenance import machine, versions
from ..core.storage import CorruptFileError, file_sha256, read_json, write_json

RESULTS_SCHEMA = 4
"""Part of every run's key. Bump it in the same commit as any code change that changes the result of
a run with an unchanged config (a new random stream, a fixed loss, another evaluation, a new field in
final.json): every cached run of an older schema is then redone, never reused."""

Fields = dict[str, type | tuple[type, ...]]
"""Expected final.json fields and their JSON types."""
NUMBER = (int, float)


class RunLockedError(RuntimeError):
    """Another process holds the run's lock and the caller asked not to wait."""


def run_key(spec: dict, code_paths: str | None = None) -> str:
    """A short stable hash of a run's spec, RESULTS_SCHEMA and the numerical code paths it runs (``code_paths``,
    by default this process's ``numerics.label()``): a run on the machine's native paths never stands in for a
    portable one."""
    code_paths = numerics.label() if code_paths is None else code_paths
    text = json.dumps({"spec": spec, "schema": RESULTS_SCHEMA, "numerics": code_paths}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:10]


def run_dir(results: str | Path, kind: str, name: str, spec: dict) -> Path:
    """``results/<kind>/<name>-<key>``: deterministic, readable, resumable."""
    return Path(results) / kind / f"{name}-{run_key(spec)}"


QUIET_WAIT_S = 10.0
"""How long a held lock is waited for before saying so: a process that reuses a finished run (sweep workers reading
one expert's demonstrations at once) holds it for well under this; one that trains holds it for minutes."""


@contextmanager
def run_lock(directory: Path, wait: bool = True) -> Iterator[None]:
    """Hold the run folder's lock; without ``wait`` a held lock raises RunLockedError at once. A wait longer than
    ``QUIET_WAIT_S`` is said in one line."""
    directory.parent.mkdir(parents=True, exist_ok=True)
    lock = filelock.FileLock(directory.with_name(directory.name + ".lock"))
    try:
        try:
            lock.acquire(timeout=QUIET_WAIT_S if wait else 0)
        except filelock.Timeout:
            if not wait:
                raise
            print(f"xdimlib: waiting for {lock.lock_file}: another process is training run {directory}; its result "
                  "will be reused", file=sys.stderr, flush=True)
            lock.acquire()
    except filelock.Timeout:
        raise RunLockedError(f"run {directory} is being trained by another process (lock {lock.lock_file}); "
                             "wait for it, or run again without --no-wait") from None
    try:
        yield
    finally:
        lock.release()


def move_aside(directory: Path, why: str, label: str = "corrupt", then: str = "redoing the run") -> Path:
    """Rename a folder to ``<folder>.<label>-N`` (the first free N; damaged ones are 'corrupt') and say so."""
    n = 1
    while (aside := directory.with_name(f"{directory.name}.{label}-{n}")).exists():
        n += 1
    directory.rename(aside)
    print(f"xdimlib: {why}; moved {directory} aside to {aside}; {then}", file=sys.stderr)
    return aside


PROVENANCE = ("schema", "xdimlib", "commit", "torch", "mujoco", "machine")
"""The fields config.json records beside a run's spec: where it was made, not what it is."""


def check_config(directory: Path) -> dict:
    """config.json's content if its spec is the one the folder's key was made from (an edited config.json, or
    another run's, is not)."""
    path = directory / "config.json"
    if not path.exists():
        raise CorruptFileError(f"{path} is missing")
    config = read_json(path)
    if not isinstance(config, dict):
        raise CorruptFileError(f"{path} holds a {type(config).__name__}, not an object")
    paths = config.get("machine", {}).get("numerics") if isinstance(config.get("machine"), dict) else None
    key = run_key({k: v for k, v in config.items() if k not in PROVENANCE}, str(paths))
    if config.get("schema") != RESULTS_SCHEMA or not directory.name.endswith(f"-{key}"):
        raise CorruptFileError(f"{path} does not describe the run of this folder (its spec hashes to {key}): "
                               f"edited, or another run's")
    return config


def check_final(directory: Path, final: object, fields: Fields) -> dict:
    """final.json's content if it has every field of ``fields`` with its type, its artefacts match and config.json
    describes the run the folder's key names."""
    check_config(directory)
    path = directory / "final.json"
    if not isinstance(final, dict):
        raise CorruptFileError(f"{path} holds a {type(final).__name__}, not an object")
    for key, kind in {**fields, "artefacts": dict}.items():
        if key not in final:
            raise CorruptFileError(f"{path} lacks the field {key!r}")
        value, kinds = final[key], kind if isinstance(kind, tuple) else (kind,)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            raise CorruptFileError(f"{path}: field {key!r} is {value!r}, not of type {kind}")
    for name, digest in final["artefacts"].items():
        artefact = directory / name
        if not artefact.exists():
            raise CorruptFileError(f"{artefact}, which {path.name} vouches for, is missing")
        if file_sha256(artefact) != digest:
            raise CorruptFileError(f"{artefact} does not match the sha256 recorded in {path.name}")
    return final


def verified(directory: Path, fields: Fields, check: Callable[[dict], None] | None = None) -> dict | None:
    """The verified final.json of a finished run; None if it has not finished or was damaged (then moved aside).

    ``check`` raises CorruptFileError where a valid final.json no longer fits its inputs.
    """
    path = directory / "final.json"
    if not path.exists():
        return None
    try:
        final = check_final(directory, read_json(path), fields)
        if check is not None:
            check(final)
        return final
    except CorruptFileError as err:
        move_aside(directory, str(err))
        return None


def cached_run(directory: Path, spec: dict, train: Callable[[Path], dict], fields: Fields,
               check: Callable[[dict], None] | None = None, wait: bool = True, resume: bool = True) -> tuple[dict, bool]:
    """Reuse the run in ``directory`` or train it (under its lock): (final.json content, whether reused).

    ``train(directory)`` resumes from the folder's checkpoint if there is one; a damaged checkpoint
    or metrics file moves the folder aside and trains afresh. ``resume=False`` moves an unfinished
    folder aside before training.
    """
    with run_lock(directory, wait):
        final = verified(directory, fields, check)
        if final is not None:
            return final, True
        if not resume and directory.exists():
            move_aside(directory, "asked not to resume", "restarted")

        def start() -> Path:
            directory.mkdir(parents=True, exist_ok=True)
            write_json(directory / "config.json", {**spec, "schema": RESULTS_SCHEMA, **versions(),
                                                   "machine": machine()})
            return directory

        try:
            return train(start()), False
        except CorruptFileError as err:
            move_aside(directory, str(err))
        return train(start()), False
