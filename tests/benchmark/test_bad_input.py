"""Bad input: one line naming the key and value, exit status 2, and no file left behind."""
import subprocess
import sys

import pytest

CASES = [
    (["fault=external_1", "fault.coefficent=1e-12"], "fault.coefficent"),
    (["fault=external_3"], "external_3"),
    (["fault=external_1", "fault.coefficient=-1e-12"], "fault.coefficient=-1e-12"),
    (["fault=external_1", "fault.onset_s=50"], "fault.onset_s=50"),
    (["fault=external_1", "fault.coefficient=nan"], "fault.coefficient=nan"),
    (["fault=external_1", "scenario.duration_s=inf"], "scenario.duration_s=inf"),
    (["fault=internal", "fault.law=turbulent"], "fault.law=turbulent"),
    (["trials=0"], "trials=0"),
    (["plant.beta_pa=-5"], "plant.beta_pa=-5"),
]


def run(args, cwd):
    return subprocess.run([sys.executable, "-m", "benchmark", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args,named", CASES)
@pytest.mark.parametrize("task", ["export", "evaluate"])
def test_bad_value_is_one_line_exit_2_no_file(tmp_path, args, named, task):
    out = tmp_path / "x.parquet"
    extra = [f"out={out}"] if task == "export" else []
    r = run([f"task={task}", *args, *extra, "trials=1"] if "trials=0" not in args
            else [f"task={task}", *args, *extra], tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0], r.stderr
    assert list(tmp_path.iterdir()) == []  # no output file, no Hydra job directory


@pytest.mark.parametrize("out,why", [("/nonexistent-dir/x.parquet", "does not exist"),
                                     ("/proc/x.parquet", "not writable"),
                                     ("x.txt", "must end in")])
def test_bad_out_is_one_line_exit_2(tmp_path, out, why):
    r = run(["task=export", "fault=external_1", "trials=1", f"out={out}"], tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "out=" in lines[0] and why in lines[0], r.stderr
    assert list(tmp_path.iterdir()) == []
