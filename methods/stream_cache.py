"""numba's on-disk cache for the stream modules, invalidated by every module they compile in.

numba re-validates a cached function only against ITS OWN source file, but the stream's step
(`methods.streaming._step`) compiles in the per-sample functions of the generators (each
method's `stream.py`) and rules (`methods.stream_rules`) and of the batch modules they share
(each method's kernel, `decision`): after an edit of, say, `methods.ekf.kernel.ekf_sample` the
cached step would still run the old filter. Importing this module registers a cache locator,
for functions defined in the stream modules only, whose source stamp covers every module under
`methods/`, so an edit of any of them recompiles the stream. If numba's (internal) locator API
is missing, numba's default caching applies.
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["STREAM_FILES", "DEPENDENCIES"]

_HERE = Path(__file__).resolve().parent
STREAM_FILES = tuple(["streaming.py", "stream_rules.py", "stream_common.py"]
                     + sorted(str(f.relative_to(_HERE)) for f in _HERE.glob("*/stream.py")))
DEPENDENCIES = tuple(sorted(str(f.relative_to(_HERE)) for f in _HERE.rglob("*.py")))


def _install() -> None:
    try:
        from numba.core import caching
        base = caching.InTreeCacheLocator
        impl = caching.CacheImpl
        stamp_of = caching._hash_source_file
    except (ImportError, AttributeError):
        return
    if any(getattr(k, "_leakbench_stream", False) for k in impl._locator_classes):
        return
    stream = {str(_HERE / f) for f in STREAM_FILES}

    class StreamLocator(base):
        _leakbench_stream = True

        @classmethod
        def from_function(cls, py_func, py_file):
            if str(Path(py_file).resolve()) not in stream:
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            out = []
            for name in DEPENDENCIES:
                p = str(_HERE / name)
                st = os.stat(p)
                out.append(stamp_of(p, st.st_mtime, st.st_size))
            return tuple(out)

    impl._locator_classes.insert(0, StreamLocator)


_install()
