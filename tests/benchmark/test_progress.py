"""Progress output: the status line of `benchmark.startup`, the bars and job lines of
`benchmark.progress`, and the job count of a multirun (`benchmark.sweep_grid`)."""
from __future__ import annotations

import io
import sys

import pytest

from benchmark import progress, startup
from benchmark.compose import compose_config
from benchmark.sweep_grid import multirun_job_count, sweep_jobs


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def terminal(monkeypatch):
    """A function that puts two fake terminals in place of stderr and stdout (called in the
    test itself: pytest's capture replaces the streams after the fixtures ran)."""
    def swap():
        err, out = Terminal(), Terminal()
        monkeypatch.setattr(sys, "stderr", err)
        monkeypatch.setattr(sys, "stdout", out)
        return err, out
    return swap


def test_status_line_is_erased_by_the_first_output_so_an_error_stays_one_line(terminal):
    err, _ = terminal()
    assert startup.announce(["method=ekf"])
    assert err.getvalue().startswith("leakbench: starting method=ekf")
    assert "\n" not in err.getvalue()
    print("error: fault.coefficient=-1: must be >= 0", file=sys.stderr)
    text = err.getvalue()
    shown = text.rsplit(startup.CLEAR_LINE, 1)[1]  # what a terminal shows after the erase
    assert shown == "error: fault.coefficient=-1: must be >= 0\n"
    assert sys.stderr is err  # the original stream is back


def test_stdout_output_erases_the_status_line_too(terminal):
    err, out = terminal()
    startup.announce([])
    print("summary", file=sys.stdout)
    assert err.getvalue().endswith(startup.CLEAR_LINE) and out.getvalue() == "summary\n"


@pytest.mark.parametrize("argv", [["progress=false"], ["progress=False"], ["--cfg", "job"]])
def test_no_status_line_with_progress_off_or_an_information_flag(terminal, argv):
    err, _ = terminal()
    assert not startup.announce(argv) and err.getvalue() == ""


def test_no_status_line_when_stderr_is_not_a_terminal(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    assert not startup.announce(["method=ekf"]) and err.getvalue() == ""


def test_a_bar_with_progress_off_prints_nothing_and_still_counts(capsys):
    with progress.bar(10, "trials", enabled=False) as b:
        b.update(4)
    assert b.n == 4 and capsys.readouterr().err == ""


def test_a_bar_into_a_log_ends_with_its_total_and_rate(capsys):
    with progress.bar(3, "trials") as b:
        b.update(3)
    err = capsys.readouterr().err
    assert "trials: 100%" in err and "3/3" in err


def test_job_lines_count_the_jobs_done_and_the_total(capsys):
    jobs = progress.JobLines(3)
    for _ in range(2):
        jobs.started()
        jobs.finished()
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("sweep: job 1/3") and lines[1].startswith("sweep: job 2/3")
    assert "1/3" in lines[1].split(";", 1)[1]  # one job done by the second's start


@pytest.mark.parametrize("name", ["ci", "paper", "rules"])
def test_multirun_job_count_is_the_number_of_jobs_the_sweep_runs(name):
    assert multirun_job_count(compose_config([f"sweep={name}"])) == len(sweep_jobs(name))


def test_a_command_line_value_replaces_its_axis_in_the_job_count():
    cfg = compose_config(["sweep=paper", "fault=internal"])
    assert multirun_job_count(cfg) == len(sweep_jobs("paper")) // 3  # three leaks, one left
