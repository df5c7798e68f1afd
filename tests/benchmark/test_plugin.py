"""A method from outside the repository: examples/leakbench-plugin-example, installed into a
temporary directory (never into the running environment), is registered through its entry
point without being imported, composes as `method=example_plugin`, passes the contract checks
its tags enrol it in, runs as a job, and joins the named sweeps with include_plugins=true."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "leakbench-plugin-example"


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    """The environment of a process that sees the example installed (PYTHONPATH: the
    temporary target, then this checkout)."""
    base = tmp_path_factory.mktemp("plugin")
    target = base / "site"
    source = base / "src"  # a copy: building leaves build/ and *.egg-info beside the sources
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                        "--no-build-isolation", "--no-index", "--target", str(target), str(source)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(target), str(ROOT)]),
               LEAKBENCH_CACHE=str(base / "cache"), MPLBACKEND="Agg")
    return env, base


def py(code, env, cwd=ROOT):
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


def test_the_entry_point_registers_the_method_without_importing_it(plugin_env):
    env, _ = plugin_env
    r = py("import json, sys\n"
           "from benchmark import registry\n"
           "m = registry.methods(include_plugins=True)['example_plugin']\n"
           "print(json.dumps({'repo': sorted(registry.methods()), 'kind': m.kind, 'streams': m.streams,"
           " 'plugin': m.plugin, 'pairs': [r for n, r in registry.valid_pairs(include_plugins=True)"
           " if n == 'example_plugin'], 'imported': sorted(k for k in sys.modules"
           " if k.startswith(('leakbench_plugin_example', 'methods', 'torch')))}))", env)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout)
    assert "example_plugin" not in got["repo"]  # the repository's own list is unchanged
    assert got["kind"] == "residual" and got["streams"] and got["plugin"] == "leakbench-plugin-example"
    assert got["pairs"] == ["ma", "cusum", "glr"]  # chi2 needs nis, which it does not provide
    assert got["imported"] == []


def test_the_contract_checks_pass_on_the_plugin(plugin_env):
    env, base = plugin_env
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-o", "addopts=", "-p", "no:cacheprovider",
                        str(ROOT / "tests" / "methods" / "test_contract.py"), "-k", "example_plugin",
                        "--basetemp", str(base / "pytest")],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout[-4000:]
    summary = r.stdout.strip().splitlines()[-1]
    assert " passed" in summary and "failed" not in summary and "error" not in summary, r.stdout[-2000:]
    assert int(summary.split(" passed")[0].split()[-1]) >= 12  # every method's checks, and the residual ones


def test_a_job_runs_the_plugin_and_a_bad_parameter_names_its_key(plugin_env, tmp_path):
    env, _ = plugin_env
    run = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "benchmark", "method=example_plugin", "fault=internal",
                        "fault.level=high", "trials=1", "calibration_trials=4",
                        "scenario.duration_s=20", "fault.onset_s=12", "figures=false",
                        f"hydra.run.dir={run}"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = pd.read_csv(run / "trials.csv")
    assert set(rows["method"]) == {"example_plugin"} and len(rows) == 2
    bad = subprocess.run([sys.executable, "-m", "benchmark", "method=example_plugin",
                          "method.window_s=-1"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=600)
    assert bad.returncode == 2 and bad.stderr.strip() == "error: method.window_s=-1: must be a number > 0"


def test_named_sweeps_take_the_plugin_only_on_request(plugin_env):
    env, _ = plugin_env
    r = py("import json\n"
           "from benchmark.sweep_grid import sweep_jobs\n"
           "out = {}\n"
           "for name in ('ci', 'rules', 'curve'):\n"
           "    for extra in ([], ['include_plugins=true']):\n"
           "        jobs = sweep_jobs(name, extra)\n"
           "        out[name + str(bool(extra))] = sorted({o for j in jobs for o in j\n"
           "            if o.startswith('method=example_plugin') or o.startswith('decision=')\n"
           "            and any(x == 'method=example_plugin' for x in j)})\n"
           "print(json.dumps(out))", env)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout)
    for name in ("ci", "rules", "curve"):
        assert got[name + "False"] == []
    assert got["ciTrue"] == ["method=example_plugin"]
    assert got["rulesTrue"] == ["decision=cusum", "decision=glr", "method=example_plugin"]
    assert got["curveTrue"] == ["decision=cusum", "decision=glr", "decision=ma", "method=example_plugin"]
