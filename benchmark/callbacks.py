"""Hydra callbacks (registered in conf/config.yaml under `hydra.callbacks`).

`LeaderboardCallback`:
- `on_job_start` / `on_job_end` run in the job's own process (whatever the launcher). A job
  whose task function raised gets `job_error.txt` (the traceback) in its directory, and its
  `JobReturn` is marked completed so that Hydra's sweeper does not abort the sweep at the first
  failure and `on_multirun_end` still runs: the failure is reported there instead (the job shows
  `status=error` in the leaderboard and the process exits with status 1). A previous run's
  `job_error.txt` is removed when the job starts again.
- `on_multirun_start` counts the sweep's jobs; with a launcher that runs them in the launching
  process (Hydra's basic one), each job's start prints "sweep: job i/N" with the time left
  (`benchmark.progress.JobLines`; off with `progress=false`).
- `on_multirun_end` (the launching process) aggregates every job of the sweep into
  `leaderboard.csv`, `leaderboard_cases.csv`, `leaderboard_jobs.csv` and `leaderboard.md` in the
  sweep directory (`benchmark.leaderboard`), prints the Markdown on stdout, and exits with
  status 1 when any job errored or the leaderboard itself could not be built. Hydra turns an
  exception of a callback into a warning, so the failure is signalled with `sys.exit(1)`.

`SweepTablesCallback(writer)`: at the end of a multirun, `writer(sweep_dir)` (a dotted path)
writes a sweep's own tables into its directory, e.g. sweep=curve's detection curve and
sweep=robustness's table (registered in those sweeps' YAML, after the leaderboard).
"""
from __future__ import annotations

import sys
import traceback
from pathlib import Path
from typing import Any

from hydra.core.utils import JobReturn, JobStatus
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from hydra.utils import get_method
from omegaconf import DictConfig, OmegaConf

from benchmark.progress import JobLines
from benchmark.sweep_dir import JOB_ERROR_FILE

__all__ = ["LeaderboardCallback", "SweepTablesCallback"]


def _job_dir(config: DictConfig) -> Path | None:
    try:
        return Path(str(config.hydra.runtime.output_dir))
    except Exception:  # noqa: BLE001
        return None


class LeaderboardCallback(Callback):
    def __init__(self, fail_on_error: bool = True) -> None:
        self.fail_on_error = fail_on_error
        self.jobs = None  # JobLines, in the launching process of a multirun

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        from benchmark.sweep_grid import multirun_job_count

        self.jobs = JobLines(multirun_job_count(config),
                             enabled=bool(OmegaConf.select(config, "progress", default=True)))

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        d = _job_dir(config)
        if d is not None:
            (d / JOB_ERROR_FILE).unlink(missing_ok=True)
        if self.jobs is not None:
            self.jobs.started()

    def on_job_end(self, config: DictConfig, job_return: JobReturn, **kwargs: Any) -> None:
        if self.jobs is not None:
            self.jobs.finished()
        if job_return.status != JobStatus.FAILED:
            return
        # JobReturn.return_value re-raises a failed job's exception; read the stored one
        exc = job_return._return_value
        msg = str(exc).strip().splitlines()
        head = f"{type(exc).__name__}: {msg[0] if msg else ''}".strip()
        text = head + "\n\n" + ("".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
                                 if isinstance(exc, BaseException) else repr(exc))
        d = _job_dir(config)
        if d is not None:
            d.mkdir(parents=True, exist_ok=True)
            (d / JOB_ERROR_FILE).write_text(text)
        where = f" (traceback in {d / JOB_ERROR_FILE})" if d is not None else ""
        print(f"error: job {d} failed: {head}{where}", file=sys.stderr, flush=True)
        if OmegaConf.select(config, "hydra.mode") == RunMode.MULTIRUN:
            # keep the sweep going; on_multirun_end reports it (status=error, exit status 1)
            job_return.status = JobStatus.COMPLETED
            job_return.return_value = {"status": "error", "error": head}
        else:
            # one run: the line above says it all; Hydra would print the traceback again
            # (SystemExit passes its report, which catches Exception only)
            raise SystemExit(1)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            sweep_dir = Path(str(config.hydra.sweep.dir))
            from benchmark import leaderboard  # the launching process only, at the sweep's end

            board = leaderboard.build(sweep_dir, multirun_cfg=config)
            if board is None:  # not an evaluation sweep (e.g. task=export)
                return
            leaderboard.write(board, sweep_dir)
            print(leaderboard.to_markdown(board), flush=True)
            print(f"wrote {sweep_dir}/leaderboard.csv, leaderboard.md", file=sys.stderr)
        except Exception:  # noqa: BLE001 - a broken leaderboard must fail the run, not warn
            traceback.print_exc()
            print("error: the leaderboard could not be built", file=sys.stderr)
            sys.exit(1)
        bad = board.failed_jobs()
        if bad and self.fail_on_error:
            print(f"error: {len(bad)} of {len(board.jobs)} jobs failed: "
                  + ", ".join(f"{j} ({s})" for j, s in bad), file=sys.stderr)
            sys.exit(1)


class SweepTablesCallback(Callback):
    def __init__(self, writer: str) -> None:
        self.writer = writer

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(str(config.hydra.sweep.dir))
        try:
            get_method(self.writer)(sweep_dir)
        except Exception:  # noqa: BLE001 - as the leaderboard's: a broken table fails the run
            traceback.print_exc()
            print(f"error: {self.writer}({sweep_dir}) failed", file=sys.stderr)
            sys.exit(1)
        print(f"wrote the tables of {sweep_dir} ({self.writer})", file=sys.stderr)
