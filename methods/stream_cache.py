"""numba's on-disk cache for the stream modules, invalidated by every module they compile in.

numba re-validates a cached function only against ITS OWN source file, but the stream's step
(`methods.streaming._step`) compiles in the per-sample functions of the generators and rules
(`methods.stream_generators`, `methods.stream_rules`) and of the batch modules they share
(`ekf_kernel`, `ekf_aug_kernel`, `linear_kf`, `observer`, `arx`, `decision`): after an edit of, say,
`ekf_kernel.ekf_sample` the cached step would still run the old filter. Importing this module
registers a cache locator, for functions defined in the three stream modules only, whose
source stamp covers all of these files, so an edit of any of them recompiles the stream. If
numba's (internal) locator API is missing, numba's default caching applies.
"""
from __future__ import annotations

import os
from pathlib import Path

_HERE = Path(__file__).resolve().parent
STREAM_FILES = ("streaming.py", "stream_rules.py", "stream_generators.py")
DEPENDENCIES = STREAM_FILES + ("stream_cache.py", "ekf_kernel.py", "ekf_aug_kernel.py",
                               "linear_kf.py", "observer.py", "arx.py") + tuple(
    f"decision/{p.name}" for p in sorted((_HERE / "decision").glob("*.py")))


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
