"""How `python -m benchmark` leaves (benchmark/shutdown.py): the exit handlers run, buffered
output is written, the status is kept, and with another thread alive Python's own exit is
taken (the thread finishes)."""
from __future__ import annotations

import subprocess
import sys
import textwrap


def _run(body: str, tmp_path):
    code = textwrap.dedent(f"""
        import atexit, sys, threading, time
        from benchmark.shutdown import leave
        atexit.register(lambda: open({str(tmp_path / "handler")!r}, "w").write("ran"))
        sys.stdout.write("buffered, no newline")
    """) + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def test_leave_runs_the_exit_handlers_flushes_and_keeps_the_status(tmp_path):
    r = _run("leave(3)\nprint('never printed')\n", tmp_path)
    assert r.returncode == 3 and r.stdout == "buffered, no newline"
    assert (tmp_path / "handler").read_text() == "ran"


def test_a_message_is_printed_with_status_1(tmp_path):
    r = _run("leave('error: why')\n", tmp_path)
    assert r.returncode == 1 and r.stderr.strip() == "error: why"


def test_with_another_thread_alive_python_exits_as_usual_and_the_thread_finishes(tmp_path):
    r = _run(f"""
        def late():
            time.sleep(0.3)
            open({str(tmp_path / "thread")!r}, "w").write("done")
        threading.Thread(target=late).start()
        leave(0)
    """, tmp_path)
    assert r.returncode == 0 and (tmp_path / "thread").read_text() == "done"
    assert (tmp_path / "handler").read_text() == "ran"


def test_the_command_line_keeps_its_exit_status_for_a_bad_value():
    r = subprocess.run([sys.executable, "-m", "benchmark", "fault=nope"], capture_output=True,
                       text=True)
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1].startswith("error: fault=nope")
