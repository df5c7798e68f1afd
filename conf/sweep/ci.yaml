# @package _global_
# The CI sweep: every method (tests/benchmark/test_sweeps.py checks the list against
# conf/method/), two short trials per case, two fault cases, tiny calibration.
# `python -m benchmark sweep=ci` (no -m needed); the leaderboard is printed at the end and the
# process exits with status 1 if any job errored.
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/ci
    subdir: ${hydra.job.override_dirname}  # no job number: a job keeps its directory when the grid grows
  job:
    config:
      override_dirname:
        exclude_keys: [sweep]
  sweeper:
    params:
      method: ekf,ekf_paper
      fault: external_1,internal
      fault.level: low
trials: 2
calibration_trials: 8
scenario:
  duration_s: 16.0
fault:
  onset_s: 8.0
decision:
  window_s: 2.0
  warmup_s: 2.0
  reference_s: [2.0, 6.0]
