"""`python -m benchmark --help`: the tasks, the config groups with their options (from conf/
and the registry), six examples and where outputs go, not a dump of the config."""
import re
import subprocess
import sys

import pytest

from benchmark import registry
from benchmark.cli import check_command_line
from benchmark.compose import CONF_DIR
from benchmark.config import TASKS


@pytest.fixture(scope="module")
def help_text(tmp_path_factory):
    r = subprocess.run([sys.executable, "-m", "benchmark", "--help"], capture_output=True,
                       text=True, timeout=120, cwd=tmp_path_factory.mktemp("help"))
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_help_lists_every_task(help_text):
    for task in TASKS:
        assert re.search(rf"^  {task} ", help_text, re.M), task


def test_help_lists_every_group_with_its_options(help_text):
    assert f"method: {', '.join(registry.methods())}" in help_text
    assert f"decision: {', '.join(registry.rules())}" in help_text
    for group in ("fault", "signal", "plant", "sweep", "variability"):
        options = ", ".join(sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml")))
        assert f"{group}: {options}" in help_text


def test_help_has_six_examples_that_validate(help_text):
    examples = re.findall(r"^  python -m benchmark (.*)$", help_text, re.M)
    assert len(examples) == 6
    for ex in examples:
        if "task=monitor" not in ex:  # monitor's needs a detector file
            check_command_line(ex.split())


def test_help_says_where_outputs_go_and_is_not_a_config_dump(help_text):
    assert "outputs/DATE/TIME_OVERRIDES/" in help_text and "multirun/" in help_text
    assert "$LEAKBENCH_CACHE" in help_text
    assert "calibration_trials: 500" not in help_text and len(help_text.splitlines()) < 70
