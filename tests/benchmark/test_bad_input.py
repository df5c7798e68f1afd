"""Bad input: one line naming the key and value, exit status 2, and no file left behind."""
import subprocess
import sys

import pytest

CASES = [
    (["fault=external_1", "fault.coefficent=1e-12"], "fault.coefficent"),
    (["fault=external_3"], "external_3"),
    (["fault=external_1", "fault.coefficient=-1e-12"], "fault.coefficient=-1e-12"),
    (["fault=external_1", "fault.onset_s=50"], "fault.onset_s=50"),
    (["fault=external_1", "fault.onset_s=[20,12]"], "fault.onset_s=[20"),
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


@pytest.mark.parametrize("out,why", [("/etc/hostname/x.parquet", "is not a directory"),
                                     ("/proc/x.parquet", "not writable"),
                                     ("x.txt", "must end in")])
def test_bad_out_is_one_line_exit_2(tmp_path, out, why):
    r = run(["task=export", "fault=external_1", "trials=1", f"out={out}"], tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "out=" in lines[0] and why in lines[0], r.stderr
    assert list(tmp_path.iterdir()) == []


# A method's or a rule's own parameter, named by the group the user set: the method's
# (method.KEY), the rule's (decision.KEY), or the group a method's YAML takes the value from
# (ekf_aug's reference_s is ${decision.reference_s}); a rule a method cannot feed names the
# decision group.
PARAMETER_CASES = [
    (["method=ekf_aug", "method.leak_q=[1,1]"], "error: method.leak_q=[1, 1]: "),
    (["method=ekf_aug", "decision.tail=foo"], "error: decision.tail=foo: must be one of"),
    (["method=ekf_aug", "decision.reference_s=[4,10,3]"], "error: decision.reference_s=[4, 10, 3]: must be a pair"),
    (["method=ekf", "decision.tail=foo"], "error: decision.tail=foo: must be one of"),
    (["method=ekf", "method.colour=red"], "error: method.colour=red: unknown key"),
    (["method=arx", "decision=chi2"], "error: decision=chi2: needs nis, which method=arx does not provide"),
    (["method=mlp", "method.training.trials=2"], "error: method.training.trials=2: must be an integer >= 4"),
]


@pytest.mark.parametrize("args,line", PARAMETER_CASES)
def test_a_method_or_rule_parameter_names_the_group_the_user_set(tmp_path, args, line):
    r = run(args, tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(line), r.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_methods_value_error_becomes_its_key_and_the_users_value():
    from benchmark.detector_config import param_error
    from datasets.errors import ConfigError

    params = {"q_diag": [1, 2], "warmup_s": 4.0}
    e = param_error(ValueError("q_diag: must have 6 entries"), "method", "ekf_paper", params)
    assert str(e) == "method.q_diag=[1, 2]: must have 6 entries"
    # a key named after another method's prefix (ekf.q_diag raised for ekf_paper) is the parameter
    e = param_error(ConfigError("ekf.q_diag", [1, 2], "must have 6 entries"), "method", "ekf_paper", params)
    assert str(e) == "method.q_diag=[1, 2]: must have 6 entries"
    # a message that names no parameter keeps the group and the method
    e = param_error(ValueError("the filter diverged"), "method", "ekf_paper", params)
    assert str(e) == "method=ekf_paper: the filter diverged"


@pytest.mark.parametrize("onset,why", [
    ("[20,12]", "lo <= hi"),                       # reversed
    ("[5,20]", "reference_s"),                     # starts inside the reference window
    ("[14,39]", "after-window"),                   # its latest draw leaves no after-window
    ("[14,40]", "scenario.duration_s=40"),         # reaches the end of the trial
    ("[14]", "range [lo, hi]"),                     # not a pair
])
def test_a_bad_onset_range_is_refused_naming_the_key(onset, why):
    from benchmark.compose import compose_job
    from datasets.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        compose_job(["fault=internal", f"fault.onset_s={onset}"])
    assert e.value.key == "fault.onset_s" and why in str(e.value) and "\n" not in str(e.value)


def test_split_must_be_dev_or_test():
    from benchmark.compose import compose_job
    from datasets.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        compose_job(["split=train"])
    assert e.value.key == "split"
