"""task=monitor: a fitted detector on a live stream.

    python -m benchmark task=monitor detector=outputs/.../detector.npz < samples.csv
    python -m benchmark task=monitor detector=.../detector.npz follow=rig.csv

Input: CSV lines `t_s,u_v,x_m,p1_pa,p2_pa` (SI; a header line naming these columns, in any
order and possibly with more columns, is read as the header; without one the five columns are
taken in this order). Output: one JSON line per change of the alarm or of the isolated kind,
flushed as it happens:

    {"t_s": 12.079, "sample": 12079, "alarm": true, "isolated_kind": "internal",
     "statistic": [46330.4, 44247.5]}

``statistic`` is the rule's statistic at that sample (`methods.streaming`): for decision=ma the
two chambers' moving averages of |e| (Pa); for cusum, glr and chi2 the four channel statistics
of [e1, e2, s1, s2] and then the combined alarm statistic (null where not yet defined).

The detector is rebuilt from `detector.npz` (its fitted state) and `detector.json` beside it
(method and decision config, written by task=evaluate); every method whose registry tags say
it streams (`streams: true` in its YAML), with any rule it can use, streams sample by sample
with the same alarms and isolated kinds as its batch `run` on the recorded trial (the
leak-augmented EKF, ekf_aug, decides on its own: statistic z_el1, z_el2, z_i, max). A method
without a streaming form (mlp) is a config error (exit 2). Reading stdin stops at its end;
`follow=PATH` reads a growing file from its start and waits for more lines until interrupted.
An interrupt (SIGINT/SIGTERM) stops cleanly (exit 0); a summary goes to stderr. A malformed
line or a sample off the sample grid prints `error: ...` on stderr and exits with status 2.
"""
from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path

from benchmark import registry
from benchmark.detector_config import load_detector_file
from datasets.errors import ConfigError
from datasets.faults import KINDS

__all__ = ["COLUMNS", "Monitor", "load_fitted", "run_monitor"]

COLUMNS = ("t_s", "u_v", "x_m", "p1_pa", "p2_pa")


def load_fitted(npz_path):
    """The fitted detector of `detector.npz` and the `detector.json` beside it, rebuilt as data
    from the registry's method and rule (`benchmark.detector_config.load_detector_file`)."""
    npz = Path(npz_path)
    if not npz.is_file():
        raise ConfigError("detector", str(npz), "no such file")
    return load_detector_file(npz)


class Monitor:
    """Feeds CSV lines to a stream and writes a JSON line per alarm or isolation change."""

    def __init__(self, stream, out=sys.stdout, source="stdin"):
        self.stream = stream
        self.out = out
        self.source = source
        self.order = None  # column positions, from the header or the default order
        self.line_no = 0
        self.alarm = False
        self.iso = -1
        self.events = 0

    def _header(self, fields):
        names = [f.strip() for f in fields]
        missing = [c for c in COLUMNS if c not in names]
        if missing:
            raise ConfigError(self.source, f"line {self.line_no}", f"header lacks {', '.join(missing)}")
        self.order = [names.index(c) for c in COLUMNS]

    def feed(self, line: str) -> None:
        self.line_no += 1
        fields = line.split(",")  # float() ignores the surrounding whitespace and newline
        if len(fields) == 1 and not line.strip():
            return
        if self.order is None:
            try:
                float(fields[0])
            except ValueError:
                self._header(fields)
                return
            self.order = [0, 1, 2, 3, 4]
        o = self.order
        try:
            t = float(fields[o[0]])
            u = float(fields[o[1]])
            x = float(fields[o[2]])
            p1 = float(fields[o[3]])
            p2 = float(fields[o[4]])
        except (ValueError, IndexError):
            raise ConfigError(self.source, f"line {self.line_no}", f"not {len(COLUMNS)} numbers: {line.strip()[:80]!r}") from None
        try:
            alarm, iso, stat = self.stream.step(t, u, x, p1, p2)
        except ValueError as e:
            raise ConfigError(self.source, f"line {self.line_no}", str(e)) from None
        if alarm != self.alarm or iso != self.iso:
            self.alarm, self.iso = alarm, iso
            self.events += 1
            self.out.write(json.dumps({"t_s": t, "sample": self.stream.n_samples - 1, "alarm": bool(alarm),
                                       "isolated_kind": KINDS[iso] if iso >= 0 else None,
                                       "statistic": [_number(v) for v in stat]}) + "\n")
            self.out.flush()


def _number(v):
    """A float for JSON; None for NaN or infinity (not JSON numbers)."""
    v = float(v)
    return v if math.isfinite(v) else None


def _follow(path: Path, stop):
    with open(path) as fh:
        buf = ""
        while not stop():
            chunk = fh.readline()
            if not chunk:
                time.sleep(0.02)
                continue
            buf += chunk
            if buf.endswith("\n"):
                yield buf
                buf = ""


def run_monitor(job):
    # here, not at the top: the numba steps of every stream, which only this task needs
    from methods.streaming import start

    detector, meta = load_fitted(job.raw.get("detector"))
    entry = registry.methods(include_plugins=True).get((meta.get("method") or {}).get("name"))
    if entry is not None and not entry.streams:
        raise ConfigError("detector", str(job.raw.get("detector")),
                          f"method {entry.name} has no streaming form (tags.streams: false)")
    try:
        stream = start(detector)
    except NotImplementedError as e:
        raise ConfigError("detector", str(job.raw.get("detector")), str(e)) from None
    follow = job.raw.get("follow")
    mon = Monitor(stream, sys.stdout, source=str(follow) if follow else "stdin")
    stopping = {"now": False, "why": "end of input"}

    def on_signal(signum, frame):  # noqa: ARG001
        stopping["now"] = True
        stopping["why"] = "interrupt"
        if not follow:  # a blocking read of stdin: leave it by an exception
            raise KeyboardInterrupt

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    t0 = time.perf_counter()
    try:
        lines = _follow(Path(follow), lambda: stopping["now"]) if follow else sys.stdin
        for line in lines:
            mon.feed(line)
            if stopping["now"]:
                break
    except KeyboardInterrupt:
        stopping["why"] = "interrupt"
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    el = time.perf_counter() - t0
    print(f"monitor: {stream.n_samples} samples, {mon.events} events, status {stream.status}, "
          f"stopped at {stopping['why']} ({el:.2f} s)", file=sys.stderr, flush=True)
    return stream.n_samples
