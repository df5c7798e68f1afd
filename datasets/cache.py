"""On-disk cache of simulated trial chunks.

One `.npz` per chunk under `$LEAKBENCH_CACHE` (default `~/.cache/leakbench`), named by the
sha256 of the scenario's canonical JSON, the simulator version, the seed, the role, the trial
indices and the split (but for `dev`). It holds the measured signals (float32), the labels (int8) and the per-trial table; a
checksum over those bytes is stored beside them. Files are written to a temporary name and
renamed, so a crash leaves no partial file; a file that fails to load or whose checksum does not
match is deleted and regenerated, never used.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from .batch import OPTIONAL_MEASURED, TrialBatch

ARRAYS = ("t_s", "u_v", "x_m", "p1_pa", "p2_pa", "label")


def default_dir() -> Path:
    return Path(os.environ.get("LEAKBENCH_CACHE", Path.home() / ".cache" / "leakbench"))


def _digest(arrays: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


COL = "col__"  # per-trial table columns are stored as arrays, exactly (no text round trip)


class TrialCache:
    """A directory of cached trial chunks; `hits` and `misses` count what happened."""

    def __init__(self, root=None):
        self.root = Path(root) if root is not None else default_dir()
        self.hits = 0
        self.misses = 0

    def path(self, scenario, seed, role, indices, split: str = "dev") -> Path:
        """The chunk's file; the split keys it too, except `dev`, whose trials (and keys) are
        those of before splits existed, so its cached chunks stay valid."""
        extra = (int(seed), int(role), list(indices)) + (() if split == "dev" else (str(split),))
        return self.root / "trials" / f"{scenario.key(*extra)}.npz"

    def load(self, scenario, seed, role, indices, split: str = "dev") -> TrialBatch | None:
        path = self.path(scenario, seed, role, indices, split)
        if not path.exists():
            self.misses += 1
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {name: z[name] for name in z.files if name != "checksum"}
                checksum = str(z["checksum"])
            if _digest(arrays) != checksum:
                raise ValueError("checksum mismatch")
            order = [str(c) for c in arrays.pop("columns")]
            trials = pd.DataFrame({c: arrays[COL + c] for c in order})
            for c in order:
                if trials[c].dtype.kind == "U":
                    trials[c] = trials[c].astype(object)
        except Exception:  # noqa: BLE001 - any unreadable file is regenerated
            path.unlink(missing_ok=True)
            self.misses += 1
            return None
        self.hits += 1
        return TrialBatch(arrays["t_s"], arrays["u_v"], arrays["x_m"], arrays["p1_pa"],
                          arrays["p2_pa"], arrays["label"], trials, ps_pa=arrays.get("ps_pa"))

    def save(self, scenario, seed, role, indices, batch: TrialBatch, split: str = "dev") -> None:
        """Store `batch`; on a read-only cache (a warm one used as it is) nothing is stored."""
        path = self.path(scenario, seed, role, indices, split)
        arrays = {name: getattr(batch, name) for name in ARRAYS}
        for name in OPTIONAL_MEASURED:  # an added sensor's channel, only where it was measured
            if getattr(batch, name) is not None:
                arrays[name] = getattr(batch, name)
        arrays["columns"] = np.array(list(batch.trials.columns), dtype=str)
        for c in batch.trials.columns:
            col = batch.trials[c].to_numpy()
            arrays[COL + c] = col.astype(str) if col.dtype == object else col
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        except OSError:  # not writable (permissions, a read-only file system)
            return
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **arrays, checksum=np.array(_digest(arrays)))
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
