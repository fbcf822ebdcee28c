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


def test_running_items_give_the_rate_before_any_finishes_and_a_resumed_ones_earlier_steps_do_not(clock):
    bar = Progress("sweep (default)", 4, 4_000_000, live=False, enabled=False)
    clock["t"] += 100
    bar.running(done=600_000, moved=500_000)  # two runs in flight; one had done 100k before this sweep
    assert bar.left_s() == pytest.approx((4_000_000 - 600_000) / 5_000)
    clock["t"] += 100
    bar.advance(1, 1_000_000, earlier=100_000)  # the resumed one finishes
    bar.running(done=400_000, moved=400_000)
    assert bar.left_s() == pytest.approx((4_000_000 - 1_400_000) / ((900_000 + 400_000) / 200))


def test_a_sweep_counts_how_far_its_running_runs_have_come(tmp_path, monkeypatch):
    """A run's progress comes from the last whole row of its metrics.csv, read while it runs; the steps it had done
    before the sweep (a resumed run) are no part of the rate."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    from xdimlib.core.storage import last_step
    from xdimlib.pipeline import sweeps

    metrics = tmp_path / "metrics.csv"
    assert last_step(metrics) == 0.0  # no file yet
    metrics.write_text("step,loss\n")
    assert last_step(metrics) == 0.0  # the header alone
    metrics.write_text("step,loss\n100,0.5\n")  # an interrupted run's first row
    seen, moved, release = [], threading.Event(), threading.Event()
    monkeypatch.setattr(sweeps, "LIVE_REFRESH_S", 0.01)
    monkeypatch.setattr(Progress, "running", lambda self, done, flight: seen.append((done, flight)))
    advanced = []
    real_advance = Progress.advance
    monkeypatch.setattr(Progress, "advance", lambda self, items, steps, note="", earlier=0.0: (
        advanced.append((steps, earlier)), real_advance(self, items, steps, note, earlier)))

    def run() -> None:
        with open(metrics, "a") as f:
            f.write("300,0.4\n400,0.")  # a whole row and a partial one, mid-write
        moved.set()
        release.wait(10)

    def watch() -> None:
        moved.wait(10)
        for _ in range(1000):  # until the sweep has seen the row (10 s at most)
            if (600.0, 400.0) in seen:
                break
            release.wait(0.01)
        release.set()

    watcher = threading.Thread(target=watch)
    watcher.start()
    with ThreadPoolExecutor(1) as pool:
        sweeps.execute([[sweeps.Task(run, (), 1000, tmp_path, 500)]], 1, pool, "sweep (test)")
    watcher.join()
    assert (600.0, 400.0) in seen  # step 300 of 500 = 600 of 1000 env steps, 400 of them in this sweep
    assert advanced == [(1000, 200.0)]


def test_the_prior_rate_is_the_sweeps_own_familys(monkeypatch):
    """A swimmer step costs several reacher steps: a sweep's prior comes from the finished runs of its own family."""
    from xdimlib.pipeline import sweeps

    records = [(None, 10_000, {"wall_time_s": 1.0}), (None, 12_000, {"wall_time_s": 1.0}),
               (None, 2_000, {"wall_time_s": 1.0, "family": "swimmer"}), (None, 500, {"wall_time_s": 0.0})]
    monkeypatch.setattr(sweeps, "finished_records", lambda results: iter(records))
    assert sweeps.cached_rate("r") == 11_000 and sweeps.cached_rate("r", "swimmer") == 2_000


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
