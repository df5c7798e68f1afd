"""task=monitor: a fitted detector on a live stream.

    python -m benchmark task=monitor detector=outputs/.../detector.npz < samples.csv
    python -m benchmark task=monitor detector=.../detector.npz follow=rig.csv
    python -m benchmark task=monitor detector=latest < samples.csv

Input: CSV lines `t_s,u_v,x_m,p1_pa,p2_pa` (SI; a header line naming these columns, in any
order and possibly with more columns, is read as the header; without one the five columns are
taken in this order). Output: one JSON line per change of the alarm or of the isolated kind,
flushed as it happens:

    {"t_s": 12.079, "sample": 12079, "alarm": true, "isolated_kind": "internal",
     "statistic": [46330.4, 44247.5]}

``statistic`` is the rule's statistic at that sample (`methods.streaming`): for decision=ma the
two chambers' moving averages of |e| (Pa); for cusum, glr and chi2 the four channel statistics
of [e1, e2, s1, s2] and then the combined alarm statistic (null where not yet defined).

Bad samples: a line with a value (or the time) that is not a finite number (``nan``, ``inf``,
an empty field) or is physically impossible for the detector's plant (a pressure outside
[-1e5 Pa, 1.5 ps], the position outside the stroke by more than 10 % of it, |u| above 11 V:
`datasets.sample_bounds`) is skipped and reported as the same JSON line with ``"event":
"bad_sample"`` and its ``"reason"``; the detector predicts through it and holds its decision
(`methods.bad_samples`), so alarm, isolated kind and statistic are the last good sample's, and
a line without a finite time is placed in the next slot of the sample grid. `task=evaluate
data=` on a recording of the same lines skips the same samples.

An added supply-pressure transducer: a header naming ``ps_pa`` (as `task=export` writes with
``sensors=supply_pressure``) has that column read on every line (a field that is not a number
is an error, an empty one NaN) and each JSON line then carries the sample's ``"ps_pa"`` (Pa),
so an operator sees the supply at every alarm change; no detector here reads it, and its
value never makes a sample bad.

Several trials: a header with a ``trial`` column (as `task=export` writes) is monitored trial
by trial, each with a fresh stream, and every JSON line then carries its ``"trial"``; the rows
of a trial must come together (a trial that resumes after another is refused, naming the
column).

The detector is rebuilt from `detector.npz` (its fitted state) and `detector.json` beside it
(method and decision config, written by task=evaluate); ``detector=latest`` takes the newest
`detector.npz` of the job directories under `outputs/` and `multirun/` (said on stderr). A
path may hold ``=`` and ``,`` (Hydra's run directories do): the command line quotes it. Every
method whose registry tags say it streams (`streams: true` in its YAML), with any rule it can
use, streams sample by sample with the same alarms and isolated kinds as its batch `run` on
the recorded trial (the leak-augmented EKF, ekf_aug, decides on its own: statistic z_el1,
z_el2, z_i, max). A method without a streaming form (mlp) is a config error (exit 2). Reading
stdin stops at its end; `follow=PATH` reads a growing file from its start and waits for more
lines until interrupted. An interrupt (SIGINT/SIGTERM) stops cleanly (exit 0); a summary goes
to stderr. A malformed line (a field that is not a number) or a sample off the sample grid
prints `error: ...` on stderr and exits with status 2, as does an input that ends before its
first sample (empty, or a header only).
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
from datasets.faults import ALL_KINDS

__all__ = ["COLUMNS", "JOB_ROOTS", "LATEST", "Monitor", "SUPPLY_COLUMN", "TRIAL_COLUMN", "latest_detector",
           "load_fitted", "resolve_detector", "run_monitor"]

COLUMNS = ("t_s", "u_v", "x_m", "p1_pa", "p2_pa")
SUPPLY_COLUMN = "ps_pa"  # the added supply-pressure transducer's column (optional)
TRIAL_COLUMN = "trial"
LATEST = "latest"
JOB_ROOTS = ("outputs", "multirun")  # where Hydra puts job directories (conf/config.yaml)


def latest_detector(root=".") -> Path:
    """The newest (by modification time) `detector.npz` with its `.json` beside it in the job
    directories under `root`/outputs and `root`/multirun; ConfigError if there is none."""
    found = [p for d in JOB_ROOTS for p in Path(root, d).glob("**/detector.npz")
             if p.with_suffix(".json").is_file()]
    if not found:
        raise ConfigError("detector", LATEST, f"no job directory under {Path(root).resolve()}/"
                          f"{{{','.join(JOB_ROOTS)}}} holds a detector.npz (task=evaluate writes one)")
    return max(found, key=lambda p: (p.stat().st_mtime_ns, str(p)))


def resolve_detector(value) -> Path:
    """The detector file a ``detector=`` value names: `latest_detector` for ``latest``."""
    if value is None:
        raise ConfigError("detector", value, "monitor needs detector=FITTED.npz (or latest)")
    return latest_detector() if str(value) == LATEST else Path(str(value))


def load_fitted(npz_path):
    """The fitted detector of `detector.npz` and the `detector.json` beside it, rebuilt as data
    from the registry's method and rule (`benchmark.detector_config.load_detector_file`);
    ``latest`` names the newest job directory's (`latest_detector`)."""
    npz = resolve_detector(npz_path)
    if not npz.is_file():
        raise ConfigError("detector", str(npz), "no such file")
    return load_detector_file(npz)


def _float(field: str) -> float:
    """A CSV field as a float: an empty field is NaN (as pandas reads it), text a ValueError."""
    return float(field) if field.strip() else math.nan


class Monitor:
    """Feeds CSV lines to a stream and writes a JSON line per alarm or isolation change and
    per bad sample; ``restart()`` gives the stream of the next trial of a file with a
    ``trial`` column (None: such a file is refused). ``key``: the config key the lines come
    from (``follow``, with `source` its path), None for stdin; errors name it (`error`)."""

    def __init__(self, stream, out=sys.stdout, source="stdin", restart=None, key=None):
        self.stream = stream
        self.out = out
        self.source = source
        self.key = key
        self.restart = restart
        self.order = None  # column positions, from the header or the default order
        self.trial_at = None  # position of the trial column, if the header has one
        self.ps_at = None  # position of the supply-pressure column, if the header has one
        self.ps = math.nan  # the current line's supply pressure (Pa)
        self.extra_columns = False  # whether the header names a trial or supply column
        self.trial = None  # the current trial's id
        self.done = []  # (trial id, stream) of the finished trials
        self.line_no = 0
        self.alarm = False
        self.iso = -1
        self.events = 0
        self.bad = 0

    def error(self, where: str, why: str) -> ConfigError:
        """The ConfigError of the input at `where` (``line 3``): ``follow=PATH: line 3: why``
        for a followed file, ``stdin=line 3: why`` for stdin."""
        if self.key is None:
            return ConfigError(self.source, where, why)
        return ConfigError(self.key, self.source, f"{where}: {why}")

    def _header(self, fields):
        names = [f.strip() for f in fields]
        missing = [c for c in COLUMNS if c not in names]
        if missing:
            raise self.error(f"line {self.line_no}", f"header lacks {', '.join(missing)}")
        self.order = [names.index(c) for c in COLUMNS]
        if TRIAL_COLUMN in names:
            self.trial_at = names.index(TRIAL_COLUMN)
        if SUPPLY_COLUMN in names:
            self.ps_at = names.index(SUPPLY_COLUMN)
        self.extra_columns = self.trial_at is not None or self.ps_at is not None

    @property
    def streams(self) -> list:
        """(trial id, stream) of every trial so far, the current one last."""
        return self.done + [(self.trial, self.stream)]

    def _next_trial(self, tid: str) -> None:
        if tid in {t for t, _ in self.done}:
            raise self.error(f"line {self.line_no}",
                             f"column {TRIAL_COLUMN}: trial {tid!r} resumes after another trial "
                             f"(monitor needs each trial's rows together)")
        if self.trial is not None:
            if self.restart is None:
                raise self.error(f"line {self.line_no}",
                                 f"column {TRIAL_COLUMN}: a second trial ({tid!r}); this monitor "
                                 "takes one trial")
            self.done.append((self.trial, self.stream))
            self.stream = self.restart()
            self.alarm, self.iso = False, -1
        self.trial = tid

    def feed(self, line: str) -> None:
        self.line_no += 1
        fields = line.split(",")  # float() ignores the surrounding whitespace and newline
        if self.order is None or len(fields) == 1:  # the first line (a header?) or a blank one
            if len(fields) == 1 and not line.strip():
                return
            if self.order is None:
                try:
                    float(fields[0])
                except ValueError:
                    if fields[0].strip():
                        self._header(fields)
                        return
                self.order = [0, 1, 2, 3, 4]
        try:
            try:
                o = self.order
                t, u, x, p1, p2 = (float(fields[o[0]]), float(fields[o[1]]), float(fields[o[2]]),
                                   float(fields[o[3]]), float(fields[o[4]]))
            except ValueError:  # an empty field is a missing (NaN) value
                t, u, x, p1, p2 = (_float(fields[i]) for i in self.order)
        except (ValueError, IndexError):
            raise self.error(f"line {self.line_no}",
                             f"not {len(COLUMNS)} numbers: {line.strip()[:80]!r}") from None
        if self.extra_columns:
            self._extra_fields(fields)
        stream = self.stream
        try:
            alarm, iso = stream.advance(t, u, x, p1, p2)  # the statistic only for an event
        except ValueError as e:
            raise self.error(f"line {self.line_no}", str(e)) from None
        if stream.last_bad:
            self.bad += 1
            j = stream.n_samples - 1
            self._write(t if math.isfinite(t) else stream.slot_time(j), alarm, iso,
                        stream.statistic, event="bad_sample", reason=stream.why_bad(t, u, x, p1, p2))
        elif alarm != self.alarm or iso != self.iso:
            self.alarm, self.iso = alarm, iso
            self.events += 1
            self._write(t, alarm, iso, stream.statistic)

    def _extra_fields(self, fields) -> None:
        """The supply pressure and the trial id of a line whose header names them."""
        if self.ps_at is not None:
            try:
                self.ps = _float(fields[self.ps_at]) if self.ps_at < len(fields) else math.nan
            except ValueError:
                raise self.error(f"line {self.line_no}", f"column {SUPPLY_COLUMN}: not a number: "
                                 f"{fields[self.ps_at].strip()[:40]!r}") from None
        if self.trial_at is not None:
            tid = fields[self.trial_at].strip() if self.trial_at < len(fields) else ""
            if tid != self.trial:
                self._next_trial(tid)

    def _write(self, t, alarm, iso, stat, **extra) -> None:
        rec = {"t_s": t, "sample": self.stream.n_samples - 1, "alarm": bool(alarm),
               "isolated_kind": ALL_KINDS[iso] if iso >= 0 else None,
               "statistic": [_number(v) for v in stat]}
        if self.trial_at is not None:
            rec["trial"] = self.trial
        if self.ps_at is not None:
            rec[SUPPLY_COLUMN] = _number(self.ps)
        rec.update(extra)
        self.out.write(json.dumps(rec) + "\n")
        self.out.flush()

    def summary(self) -> str:
        """One line: samples, events, bad samples and status (per trial when several)."""
        streams = self.streams
        n = sum(s.n_samples for _, s in streams)
        status = sorted({s.status for _, s in streams})
        head = f"{len(streams)} trials, " if len(streams) > 1 else ""
        return (f"{head}{n} samples, {self.events} events, {self.bad} bad samples skipped, "
                f"status {'/'.join(status)}")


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

    given = job.raw.get("detector")
    path = resolve_detector(given)
    if str(given) == LATEST:
        print(f"detector=latest: {path}", file=sys.stderr, flush=True)
    detector, meta = load_fitted(path)
    entry = registry.methods(include_plugins=True).get((meta.get("method") or {}).get("name"))
    if entry is not None and not entry.streams:
        raise ConfigError("detector", str(path),
                          f"method {entry.name} has no streaming form (tags.streams: false)")
    try:
        stream = start(detector)
    except NotImplementedError as e:
        raise ConfigError("detector", str(path), str(e)) from None
    follow = job.raw.get("follow")
    mon = Monitor(stream, sys.stdout, source=str(follow) if follow else "stdin",
                  restart=lambda: start(detector), key="follow" if follow else None)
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
    n = sum(s.n_samples for _, s in mon.streams)
    if n == 0 and stopping["why"] == "end of input":
        lines = f"{mon.line_no} line" + ("" if mon.line_no == 1 else "s")
        raise mon.error(lines, "no sample before the end of input (nothing to monitor)")
    print(f"monitor: {mon.summary()}, stopped at {stopping['why']} ({el:.2f} s)",
          file=sys.stderr, flush=True)
    return n
