"""Digests of the code and of a job's config: what decides whether earlier work can be reused.

`methods_digest()` keys the fit cache (`benchmark.fitted`): a change to any detector's code
refits it. `config_hash(raw)` is a job's identity (its resolved config and the code that runs
it): a finished job is skipped on a re-run only when neither changed. Each digest is read once
per process: the code a process runs is what it imported, whatever is edited later.
"""
from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path

from datasets.numba_cache import sources_digest

__all__ = ["ROOT", "code_digest", "config_hash", "methods_digest"]

ROOT = Path(__file__).resolve().parent.parent


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 of the project's Python sources (benchmark/, datasets/, methods/, every level)."""
    return sources_digest(ROOT, [f for pkg in ("benchmark", "datasets", "methods")
                                 for f in sorted((ROOT / pkg).rglob("*.py"))])


@functools.lru_cache(maxsize=1)
def methods_digest() -> str:
    """sha256 of every module under methods/ (every level: a method's own folder too)."""
    return sources_digest(ROOT / "methods", sorted((ROOT / "methods").rglob("*.py")))


def config_hash(raw: dict) -> str:
    """The first 16 hex digits of sha256(the job's resolved config, the project's code)."""
    h = hashlib.sha256(json.dumps(raw, sort_keys=True, default=repr).encode())
    h.update(code_digest().encode())
    return h.hexdigest()[:16]
