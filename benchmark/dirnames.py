"""Safe job directory names: what a command-line value may put into a generated run directory.

Hydra names a job's directory after its overrides (`hydra.job.override_dirname`, e.g.
`fault=external_1,trials=2`). A value is the user's text, so `method.name=x/../../..` would
otherwise move the job directory out of `outputs/` or `multirun/`. `safe_dirname(text)` makes
it one path component: every `/`, `\\` and control character becomes `_` (so no `..`
component can form), and a name longer than `MAX_NAME` characters is cut and ended with a
hash of the whole (file systems refuse names over 255 bytes). The configs use it through the
OmegaConf resolver `${leakbench.dirname:...}` (`conf/config.yaml`); an explicit
`hydra.run.dir` or `hydra.sweep.dir` is the user's choice and is not changed.
"""
from __future__ import annotations

import hashlib
import re

from omegaconf import OmegaConf

__all__ = ["MAX_NAME", "register_dirname_resolver", "safe_dirname"]

MAX_NAME = 240  # a run directory adds its time, "HH-MM-SS_"; names stop at 255 bytes
_UNSAFE = re.compile(r"[/\\\x00-\x1f\x7f]")


def safe_dirname(text) -> str:
    """`text` as one safe path component (module doc)."""
    name = _UNSAFE.sub("_", "" if text is None else str(text))
    if len(name.encode()) > MAX_NAME:
        digest = hashlib.sha256(name.encode()).hexdigest()[:12]
        name = name.encode()[:MAX_NAME - 13].decode("utf-8", "ignore") + "_" + digest
    return name


def register_dirname_resolver() -> None:
    """Register `${leakbench.dirname:TEXT}` with OmegaConf (idempotent)."""
    if not OmegaConf.has_resolver("leakbench.dirname"):
        OmegaConf.register_new_resolver("leakbench.dirname", safe_dirname)
