"""The suite's workers: with pytest-xdist installed (the test extra) `python -m pytest` runs the
tests on two worker processes, each test file on one worker (`--dist loadfile`, so a module's
fixtures are still built once), unless the command line chooses (`-n N`, `-n 0`,
`-p no:xdist`) or ``LEAKBENCH_TEST_WORKERS`` sets the number (0: all in this process).

Why: much of the suite is single-threaded (the command line's start-up and composition in its
subprocess tests, numba's compilation on a fresh checkout), so two workers on the two cores the
suite's budget is set for take about half its time; the numba kernels are parallel either way.
"""
from __future__ import annotations

import os

import pytest

WORKERS = 2


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    option = config.option
    if not hasattr(option, "numprocesses") or hasattr(config, "workerinput"):
        return  # xdist not installed, or a worker
    if option.numprocesses is not None or option.dist != "no" or config.getoption("usepdb", False):
        return  # the command line chose
    if config.getvalue("collectonly"):
        return
    n = int(os.environ.get("LEAKBENCH_TEST_WORKERS", WORKERS))
    if n > 0:
        option.numprocesses = n
        option.dist = "loadfile"
