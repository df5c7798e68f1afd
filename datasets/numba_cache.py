"""Where numba keeps the project's compiled kernels: one directory per version of their sources.

numba's own cache checks only the source file of the function it compiled. Here a kernel in one
file calls functions of another (a method's batch kernel calls its per-sample step, a filter the
plant model in `datasets/`), so after an edit of that other file numba would load stale machine
code without a word. `configure` points ``NUMBA_CACHE_DIR`` at
``~/.cache/leakbench/numba/<digest>`` (``$LEAKBENCH_NUMBA_CACHE/<digest>`` if set), the digest
taken over every module of `datasets/` and `methods/`: any edit there compiles afresh, and an
unchanged tree loads what it compiled before, whichever trial cache (``$LEAKBENCH_CACHE``) a
process uses. It runs when `datasets`, `methods` or `benchmark` is first imported, before numba
is; a ``NUMBA_CACHE_DIR`` the user set is left alone.
"""
from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__all__ = ["composed_dir", "configure", "kernel_digest", "sources_digest"]

ROOT = Path(__file__).resolve().parent.parent
_OURS = "LEAKBENCH_NUMBA_CACHE_DIR"  # the directory configure chose (so a child recomputes it)


def sources_digest(root: Path, files) -> str:
    """sha256 (hex) over ``files``: each one's path relative to ``root``, then its bytes."""
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def kernel_digest() -> str:
    """The first 16 hex digits of `sources_digest` over every module of datasets/ and
    methods/."""
    return sources_digest(ROOT, [f for pkg in ("datasets", "methods")
                                 for f in sorted((ROOT / pkg).rglob("*.py"))])[:16]


def _default_base() -> Path:
    return Path(os.environ.get("LEAKBENCH_NUMBA_CACHE") or Path.home() / ".cache" / "leakbench" / "numba")


def composed_dir() -> Path:
    """Where generated kernel modules go (`methods.streaming.composed_step`): beside numba's
    cache of this version of the sources, ``<NUMBA_CACHE_DIR>/composed``."""
    return Path(os.environ.get("NUMBA_CACHE_DIR") or _default_base() / kernel_digest()) / "composed"


def configure() -> None:
    """Set ``NUMBA_CACHE_DIR`` for this process (module doc); a no-op once numba is imported
    or when the user set the variable."""
    if "numba" in sys.modules:
        return
    current = os.environ.get("NUMBA_CACHE_DIR")
    if current is not None and current != os.environ.get(_OURS):
        return  # the user's choice
    path = str(_default_base() / kernel_digest())
    os.environ["NUMBA_CACHE_DIR"] = path
    os.environ[_OURS] = path
