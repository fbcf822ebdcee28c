"""Progress a person can trust: what is done of how much, the time taken and the time left, in one place.

On a terminal a long step is one live tqdm line, redrawn at least every ``LIVE_REFRESH_S``. Anywhere else (a log
file, ``tee``, CI, a notebook's saved output) it is a plain line at least every tenth of the work or every
``$XDIM_PROGRESS_INTERVAL`` seconds (60 unless set), whichever comes first, and a closing line with the totals, so
what a reader sees afterwards is the finished state. The time left is the work left (env steps, the cost model of
``xdim plan``) over the rate: the one measured so far (the finished items' env steps and how far the running ones
have come, :meth:`Progress.running`), or before anything has moved the ``prior`` rate (env steps per second) the
caller measured on earlier runs.
"""

from __future__ import annotations

import os
import sys
import time

from tqdm import tqdm

from . import options

LIVE_REFRESH_S = 10.0
"""The live line is redrawn at least this often, moving or not."""
INTERVAL_VARIABLE = "XDIM_PROGRESS_INTERVAL"
"""Seconds between plain progress lines at most (default 60); ``run_all.sh`` sets it for its notebooks."""


def duration(seconds: float) -> str:
    """'42 s', '3 min 05 s', '2 h 07 min'."""
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def amount(steps: float) -> str:
    """Env steps as '850k', '7.0M'."""
    return f"{steps / 1e6:.1f}M" if steps >= 1e6 else f"{steps / 1e3:.0f}k" if steps >= 1e3 else f"{steps:.0f}"


def line_interval() -> float:
    """``$XDIM_PROGRESS_INTERVAL`` (checked as its flag would be), or 60 s."""
    value = os.environ.get(INTERVAL_VARIABLE)
    return 60.0 if value is None else float(options.positive_int(value, f"${INTERVAL_VARIABLE}", 86_400))


class Progress:
    """One long step: ``total`` items (runs, or a run's steps when ``unit`` is 'step') worth ``total_steps`` env
    steps in all.

    :meth:`advance` counts finished items and their env steps; :meth:`tick` may be called any time (a waiting loop)
    so that the live line and the plain lines keep coming while nothing finishes; :meth:`close` prints the totals.
    """

    def __init__(self, desc: str, total: int, total_steps: float, unit: str = "run", prior: float | None = None,
                 enabled: bool = True, live: bool | None = None, done: int = 0, steps: float = 0.0):
        self.desc, self.total, self.total_steps, self.unit, self.prior = desc, total, total_steps, unit, prior
        self.done, self.steps, self.first_steps = done, steps, steps
        self.flight_done = self.flight_moved = 0.0  # the running items' env steps: all done, and done since the start
        self.enabled, self.note, self.printed = enabled, "", False
        self.live = sys.stderr.isatty() if live is None else live
        self.start = self.last_line = time.monotonic()
        self.last_tenth = self.tenth()
        self.interval = line_interval()
        self.bar = (tqdm(total=total, initial=done, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                         unit_scale=unit == "step", bar_format="{desc}: {n_fmt}/{total_fmt} {unit}s |{bar}| "
                         "{elapsed} {postfix}") if enabled and self.live else None)
        self.tick()

    def tenth(self) -> int:
        """How many tenths of the work are done (by env steps, or by items where there are none)."""
        fraction = self.steps / self.total_steps if self.total_steps else self.done / max(self.total, 1)
        return int(fraction * 10 + 1e-9)

    def left_s(self) -> float | None:
        """Seconds left by the rate measured here (finished and running items); before anything has moved, what the
        prior rate gives the whole work less the time gone by. None while neither is known, or once the prior's
        estimate has run out."""
        elapsed = time.monotonic() - self.start
        moved = self.steps - self.first_steps + self.flight_moved
        work = max(self.total_steps - self.steps - self.flight_done, 0.0)
        if moved and elapsed > 0:
            return work / (moved / elapsed)
        if not self.prior:
            return None
        left = work / self.prior - elapsed
        return left if left > 0 else None

    def counts(self) -> str:
        if self.unit == "step":  # a run's clock: its steps are the work
            return f"{amount(self.steps)}/{amount(self.total_steps)} steps"
        return f"{self.done}/{self.total} {self.unit}s, {amount(self.steps)}/{amount(self.total_steps)} env steps"

    def status(self) -> str:
        """'5/22 runs, 1.2M/7.0M env steps, 1 min 02 s, about 4 min 10 s left'."""
        left = self.left_s()
        eta = "time left not known yet" if left is None else f"about {duration(left)} left"
        note = f" ({self.note})" if self.note else ""
        return f"{self.counts()}, {duration(time.monotonic() - self.start)}, {eta}{note}"

    def running(self, done: float, moved: float) -> None:
        """How far the items still running have come, in env steps: ``done`` in all, ``moved`` of them since this
        began (a resumed item's earlier steps are no part of the rate)."""
        self.flight_done, self.flight_moved = done, moved

    def advance(self, items: int = 1, steps: float = 0.0, note: str = "", earlier: float = 0.0) -> None:
        """``items`` finished, worth ``steps`` env steps, ``earlier`` of which were done before this began."""
        self.done, self.steps, self.note = self.done + items, self.steps + steps, note or self.note
        self.first_steps += earlier
        if self.bar is not None:
            self.bar.update(items)
        self.tick()

    def tick(self) -> None:
        """Redraw the live line, or print a plain line at the start, after each tenth of the work and at least every
        interval."""
        if not self.enabled:
            return
        if self.bar is not None:
            left = self.left_s()
            self.bar.set_postfix_str(("" if self.unit == "step" else f"{amount(self.steps)}/{amount(self.total_steps)}"
                                      " env steps, ") + (f"~{duration(left)} left" if left is not None
                                                         else "time left: measuring")
                                     + (f", {self.note}" if self.note else ""))
            return
        now, tenth = time.monotonic(), self.tenth()
        if self.done < self.total and (not self.printed or tenth > self.last_tenth
                                       or now - self.last_line >= self.interval):
            print(f"{self.desc}: {self.status()}", flush=True)
            self.last_line, self.last_tenth, self.printed = now, tenth, True

    def close(self, summary: bool = True) -> None:
        """The closing line: what was done and how long it took (without ``summary``, as when interrupted, the live
        line just ends)."""
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.close()
        if summary:
            print(f"{self.desc}: {self.counts()}, {duration(time.monotonic() - self.start)}",
                  file=sys.stderr if self.live else sys.stdout, flush=True)
