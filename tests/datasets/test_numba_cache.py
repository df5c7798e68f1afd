"""The compiled-kernel cache is keyed on the kernels' sources (datasets.numba_cache)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

from datasets import numba_cache

ROOT = numba_cache.ROOT


def _cache_dir(env):
    r = subprocess.run([sys.executable, "-c", "import benchmark, os; print(os.environ['NUMBA_CACHE_DIR'])"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_a_process_caches_kernels_under_the_digest_of_the_kernel_sources(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", numba_cache._OURS)}
    env["LEAKBENCH_NUMBA_CACHE"] = str(tmp_path)
    assert _cache_dir(env) == str(tmp_path / numba_cache.kernel_digest())


def test_a_cache_directory_the_user_set_is_kept(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != numba_cache._OURS}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    assert _cache_dir(env) == str(tmp_path / "mine")


def test_editing_any_kernel_module_changes_the_digest(tmp_path, monkeypatch):
    for pkg in ("datasets", "methods"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(numba_cache, "ROOT", tmp_path)
    before = numba_cache.kernel_digest()
    assert before == numba_cache.kernel_digest()
    step = tmp_path / "methods" / "ekf" / "kernel.py"
    step.write_text(step.read_text() + "\n# an edit of a callee only\n")
    assert numba_cache.kernel_digest() != before
