"""The rule of every option a user can set, in one place: ``xdim``'s flags, ``run_all.sh``'s flags, the
notebooks' parameters and the Python API check their values here, before any work or any write.

A rule takes the value and the name the user typed (``--seed`` on the command line, ``seed`` in a
notebook) and returns the value, or raises :class:`OptionError`: one line naming the option, the bad
value and what is allowed. The notebooks' parameters and ``run_all.sh``'s flags are checked by these rules in
``pipeline.parameters``, which adds the rule of a method string (the registry's).
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np

from ..sim.envs import check_num_joints
from ..sim.swimmer import check_num_links

MAX_SEED = 2**32 - 1
"""Seeds feed ``numpy.random.SeedSequence`` and torch: 0..2³² − 1."""
MAX_STEPS = 10**10
"""More env steps per run than this (about a century on one core) is a typo."""
MAX_JOBS = 1024


class OptionError(ValueError):
    """A bad option value; the message names the option."""


def _as_int(value: object) -> object:
    """A whole number typed as text or a numpy integer as an int; anything else unchanged."""
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, str):
        try:
            return int(value)
        except ValueError:
            pass
    return value


def _int(value: object, name: str, low: int, high: int, what: str) -> int:
    value = _as_int(value)
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise OptionError(f"{name} must be {what}, got {value!r}")
    return value


def positive_int(value: object, name: str, high: int = MAX_STEPS) -> int:
    return _int(value, name, 1, high, f"a whole number from 1 to {high:,}")


def seed(value: object, name: str = "seed") -> int:
    return _int(value, name, 0, MAX_SEED, f"a whole number from 0 to {MAX_SEED:,}")


def steps(value: object, name: str = "steps") -> int:
    return _int(value, name, 1, MAX_STEPS, f"a whole number of env steps from 1 to {MAX_STEPS:,}")


def joints(value: object, name: str = "joints") -> int:
    try:
        return check_num_joints(_as_int(value), name)  # type: ignore[arg-type]
    except ValueError as err:
        raise OptionError(str(err)) from None


def links(value: object, name: str = "links") -> int:
    """A swimmer's number of links (3..6)."""
    try:
        return check_num_links(_as_int(value), name)  # type: ignore[arg-type]
    except ValueError as err:
        raise OptionError(str(err)) from None


def jobs(value: object, name: str = "jobs") -> int | None:
    """Parallel runs; None means the machine's cores."""
    return None if value is None else _int(value, name, 1, MAX_JOBS, f"a whole number from 1 to {MAX_JOBS}")


def seeds(value: object, name: str = "seeds") -> int | None:
    """Seeds per table row; None means the budget's."""
    return None if value is None else positive_int(value, name, 1000)


def action_prior(value: object, name: str = "action_prior") -> float:
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise OptionError(f"{name} must be a finite number ≥ 0, got {value!r}")
    return float(value)


def action_priors(value: object, name: str = "action_priors") -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__") or not list(value):  # type: ignore[arg-type]
        raise OptionError(f"{name} must be a non-empty list of numbers ≥ 0, got {value!r}")
    return tuple(action_prior(v, f"{name}[{i}]") for i, v in enumerate(value))  # type: ignore[arg-type]


def writable_folder(value: object, name: str) -> Path | None:
    """A folder that exists and can be written to, or can be created; None means the default. Creates nothing."""
    if value is None:
        return None
    if not isinstance(value, (str, os.PathLike)) or not str(value).strip():
        raise OptionError(f"{name} must be a folder path, got {value!r}")
    path = Path(value).expanduser()
    probe = path
    while not probe.exists():
        if probe.is_symlink():
            raise OptionError(f"{name}: {probe} is a broken link")
        probe = probe.parent
    if not probe.is_dir():
        where = "is a file" if probe == path else f"lies under {probe}, which is a file"
        raise OptionError(f"{name}: {path} {where}, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OptionError(f"{name}: {probe} is not writable" + ("" if probe == path else f" (to create {path})"))
    return path


def scheduler(value: object, name: str = "scheduler") -> str | None:
    """Where a sweep's runs go: None (a local process pool), 'local' (a Dask LocalCluster) or a Dask scheduler's
    address, tcp://HOST:PORT."""
    if value is None or value == "local" or (isinstance(value, str) and re.fullmatch(r"(tcp|tls)://[^\s/:]+:\d{1,5}", value)):
        return value  # type: ignore[return-value]
    raise OptionError(f"{name} must be 'local' or a Dask scheduler address such as tcp://HOST:8786, got {value!r}")


def existing_folder(value: object, name: str) -> Path:
    """A folder that exists (to read from)."""
    if not isinstance(value, (str, os.PathLike)) or not str(value).strip():
        raise OptionError(f"{name} must be a folder path, got {value!r}")
    path = Path(value).expanduser()
    if not path.is_dir():
        raise OptionError(f"{name}: {path} " + ("is not a folder" if path.exists() else "does not exist"))
    return path


def joints_list(value: object, name: str = "joints") -> tuple[int, ...]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__") or not list(value):  # type: ignore[arg-type]
        raise OptionError(f"{name} must be a non-empty list of joint counts, got {value!r}")
    return tuple(joints(v, f"{name}[{i}]") for i, v in enumerate(value))  # type: ignore[arg-type]
