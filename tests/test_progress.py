"""Progress lines: what is done of how much, time taken and left; plain lines where there is no terminal."""

import pytest

from xdimlib.core import progress
from xdimlib.core.options import OptionError
from xdimlib.core.progress import Progress, amount, duration


@pytest.fixture
def clock(monkeypatch):
    """A clock the test moves by hand."""
    now = {"t": 1000.0}
    monkeypatch.setattr(progress.time, "monotonic", lambda: now["t"])
    return now


def test_plain_lines_come_at_the_start_each_tenth_and_each_interval_then_a_closing_line(clock, capsys, monkeypatch):
    monkeypatch.setenv(progress.INTERVAL_VARIABLE, "60")
    bar = Progress("sweep (quick)", 20, 2_000_000, live=False)
    for i in range(20):
        clock["t"] += 1
        bar.advance(1, 100_000)
        if i == 10:
            clock["t"] += 120  # nothing finishes for two minutes: a line anyway
            bar.tick()
    bar.close()
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "sweep (quick): 0/20 runs, 0/2.0M env steps, 0 s, time left not known yet"
    assert lines[1] == "sweep (quick): 2/20 runs, 200k/2.0M env steps, 2 s, about 18 s left"  # a tenth, at its rate
    assert len(lines) == 1 + 9 + 1 + 1  # the start, each tenth but the last, the quiet minutes, the close
    assert lines[6] == "sweep (quick): 11/20 runs, 1.1M/2.0M env steps, 2 min 11 s, about 1 min 47 s left"
    assert lines[-1] == "sweep (quick): 20/20 runs, 2.0M/2.0M env steps, 2 min 20 s"


def test_the_prior_rate_gives_the_time_left_until_a_run_finishes(clock, capsys):
    bar = Progress("experts (default)", 5, 12_000_000, prior=10_000.0, live=False)
    assert "about 20 min 00 s left" in capsys.readouterr().out
    clock["t"] += 60  # nothing finished yet: the prior's estimate less the time gone by
    assert bar.left_s() == pytest.approx(1200 - 60)
    clock["t"] += 40
    bar.advance(1, 3_000_000)  # measured: 30,000 env steps per second
    assert bar.left_s() == pytest.approx(9_000_000 / 30_000)
    late = Progress("experts (default)", 5, 12_000_000, prior=10_000.0, live=False)
    clock["t"] += 1300  # longer than the prior predicted, and still nothing finished
    assert late.left_s() is None and "time left not known yet" in late.status()


def test_the_interval_is_checked_as_its_flag_would_be(monkeypatch):
    monkeypatch.setenv(progress.INTERVAL_VARIABLE, "soon")
    with pytest.raises(OptionError, match="\\$XDIM_PROGRESS_INTERVAL must be a whole number"):
        Progress("x", 1, 1, live=False)


def test_a_live_line_on_a_terminal_and_nothing_when_disabled(capsys):
    bar = Progress("expert 2 joints seed 0", 1000, 1000, unit="step", live=True)
    bar.advance(500, 500, "ret -5.0")
    bar.close()
    err = capsys.readouterr().err
    assert "500/1.00k steps" in err and "ret -5.0" in err and err.rstrip().endswith("500/1k steps, 0 s")
    quiet = Progress("x", 3, 3, enabled=False, live=False)
    quiet.advance(3, 3)
    quiet.close()
    assert capsys.readouterr() == ("", "")


def test_durations_and_amounts_read_as_a_person_writes_them():
    assert [duration(s) for s in (42, 185, 7620)] == ["42 s", "3 min 05 s", "2 h 07 min"]
    assert [amount(n) for n in (850, 850_000, 7_000_000)] == ["850", "850k", "7.0M"]
