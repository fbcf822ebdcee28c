"""The one resumable training loop, shared by expert training and imitation.

A trainer (``experts.ExpertTrainer``, ``ail.AILTrainer``) knows how to do one iteration, one
scheduled evaluation and how to sum up; this loop owns everything around that: resuming from
``checkpoint.pt``, one ``metrics.csv`` row per iteration, the evaluation and checkpoint schedule,
the progress line (``core.progress``), and ``final.json`` with the sha256 of every artefact it vouches for.

A run folder holds ``metrics.csv``, ``checkpoint.pt`` while it runs, the trainer's artefacts and,
once finished, ``final.json`` (written last, atomically). Saving a checkpoint takes no random
draws, so a resumed run ends bit-identical to an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Protocol

from ..core.progress import Progress
from ..core.storage import CorruptFileError, MetricsCSV, file_sha256, load_checkpoint, save_checkpoint, write_json


class Trainer(Protocol):
    """What the loop needs of a trainer."""

    eval_columns: tuple[str, ...]
    """The metrics columns :meth:`evaluate` fills (NaN on rows without an evaluation)."""

    @property
    def steps(self) -> int:
        """The schedule's clock: env steps of the agent being trained (TA's, for imitation)."""

    @property
    def env_steps(self) -> int:
        """All env steps taken (both agents', for imitation): the throughput column counts these."""

    def iterate(self) -> dict[str, float]:
        """One round of training; returns its metrics row."""

    def evaluate(self) -> dict[str, float]:
        """A scheduled evaluation: the ``eval_columns`` of this row."""

    def progress(self, row: dict[str, float]) -> dict[str, str]:
        """The progress bar's postfix for a row."""

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


@dataclasses.dataclass(frozen=True)
class Schedule:
    """When a run stops, evaluates and saves a checkpoint (in steps of ``Trainer.steps``)."""

    total_steps: int
    eval_every: int
    checkpoint_every: int

    def next_after(self, step: int, every: int) -> int:
        return (step // every + 1) * every


def train(trainer: Trainer, directory: Path, schedule: Schedule, finish: Callable[[Path], tuple[dict, list[str]]],
          desc: str, progress: bool = True) -> dict:
    """Train (resuming from ``checkpoint.pt`` if there is one) to ``schedule.total_steps``; write ``final.json``.

    ``finish(directory)`` runs once training is done and returns the results and the names of the
    artefact files it vouches for; final.json holds them with ``steps``, ``env_steps``, ``wall_time_s`` and
    ``artefacts`` (name → sha256, metrics.csv and the cache's config.json included). A checkpoint that cannot be read, or a
    metrics file that does not match it, raises CorruptFileError naming the file. Ctrl-C raises
    RunInterrupted and a failed write RunWriteError, each saying where a rerun resumes.
    """
    ckpt, elapsed0 = directory / "checkpoint.pt", 0.0
    if ckpt.exists():
        state = load_checkpoint(ckpt)
        try:
            trainer.load_state_dict(state["trainer"])
            elapsed0 = float(state["elapsed"])
        except (KeyError, RuntimeError, TypeError, ValueError) as err:
            raise CorruptFileError(f"checkpoint {ckpt} does not fit this run: {type(err).__name__}: {err}") from None
    metrics = MetricsCSV(directory / "metrics.csv", resume_step=trainer.steps if trainer.steps else None)
    next_eval = schedule.next_after(trainer.steps, schedule.eval_every)
    next_ckpt = schedule.next_after(trainer.steps, schedule.checkpoint_every)
    saved = trainer.steps  # where a rerun resumes from
    bar = Progress(desc, schedule.total_steps, schedule.total_steps, unit="step", enabled=progress,
                   done=trainer.steps, steps=trainer.steps)
    board = tensorboard_writer(directory, trainer.steps)
    start, start_env_steps, finished = time.time(), trainer.env_steps, False
    try:
        while trainer.steps < schedule.total_steps:
            row = trainer.iterate()
            row["steps_per_s"] = (trainer.env_steps - start_env_steps) / (time.time() - start)
            if trainer.steps >= next_eval or trainer.steps >= schedule.total_steps:
                next_eval += schedule.eval_every
                row.update(trainer.evaluate())
            else:
                row.update(dict.fromkeys(trainer.eval_columns, float("nan")))
            with _writing("metrics row", directory, saved):
                metrics.append(row)
            if board is not None:
                for name, value in row.items():
                    if math.isfinite(value):
                        board.add_scalar(name, value, trainer.steps)
            moved = trainer.steps - bar.done
            bar.advance(moved, moved, ", ".join(f"{k} {v}" for k, v in trainer.progress(row).items()) if progress else "")
            if next_ckpt <= trainer.steps < schedule.total_steps:
                next_ckpt += schedule.checkpoint_every
                with _writing("checkpoint", directory, saved):
                    save_checkpoint(ckpt, {"trainer": trainer.state_dict(), "elapsed": elapsed0 + time.time() - start})
                saved = trainer.steps
        with _writing("results", directory, saved):
            results, artefacts = finish(directory)
            final = {**results, "steps": trainer.steps, "env_steps": trainer.env_steps,
                     "wall_time_s": elapsed0 + time.time() - start,
                     "artefacts": {name: file_sha256(directory / name) for name in [*artefacts, "metrics.csv", *(
                         ["config.json"] if (directory / "config.json").exists() else [])]}}
            write_json(directory / "final.json", final)
        finished = True
    except KeyboardInterrupt:
        raise RunInterrupted(f"interrupted at step {trainer.steps:,} of {schedule.total_steps:,} ({directory}); "
                             f"rerun the same command to resume from step {saved:,}") from None
    finally:
        bar.close(summary=finished)  # before any message: the live line ends
        if board is not None:
            board.close()
    ckpt.unlink(missing_ok=True)  # the artefacts hold the finished state
    return final


TENSORBOARD_ENV = "XDIM_TENSORBOARD"
"""Set to a folder to also log every metrics row to TensorBoard there (``tensorboard --logdir`` it); metrics.csv
stays the record every table and figure is made from."""


def tensorboard_writer(directory: Path, step: int):
    """A TensorBoard writer for a run folder under ``$XDIM_TENSORBOARD/<kind>/<run>``, or None when it is unset;
    a resumed run drops the events after its checkpoint (``purge_step``), as metrics.csv drops its rows."""
    root = os.environ.get(TENSORBOARD_ENV)
    if not root:
        return None
    from torch.utils.tensorboard import SummaryWriter  # needs the tensorboard package

    return SummaryWriter(log_dir=str(Path(root) / directory.parent.name / directory.name), purge_step=step or None)


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during training; the message says where the run stopped and how to resume."""


class RunWriteError(OSError):
    """A run's file could not be written (disk full, permission, read-only, not a folder); the run resumes."""


@contextmanager
def _writing(what: str, directory: Path, saved: int) -> Iterator[None]:
    """Name the run, the file and the cause of a failed write, and where a rerun resumes."""
    try:
        yield
    except OSError as err:
        if isinstance(err, RunWriteError):
            raise
        cause = err.strerror or type(err).__name__
        path = f" {err.filename}" if err.filename else ""
        raise RunWriteError(f"could not write the {what} of run {directory}:{path}: {cause}; nothing before it is "
                            f"lost: fix the cause and rerun the same command to resume from step {saved:,}") from err
