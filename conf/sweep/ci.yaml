# @package _global_
# The CI sweep: every registered method (the registry's list, benchmark/registry.py), two
# short trials per case, two fault cases, tiny calibration; `include_plugins=true` adds the
# methods installed packages register.
# `python -m benchmark sweep=ci` (no -m needed); the leaderboard is printed at the end and the
# process exits with status 1 if any job errored.
defaults:
  - override /fault: external_1  # a leak in the base config, so fault.* overrides apply; the grid picks each

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/ci
    subdir: ${leakbench.dirname:${hydra.job.override_dirname}}  # no job number: a job keeps its directory when the grid grows
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, include_plugins]
  sweeper:
    params:
      method: ${leakbench.methods:${include_plugins}}  # every registered method (benchmark/registry.py)
      fault: external_1,internal
      fault.level: low
trials: 2                # faulty and healthy trials per case
calibration_trials: 8    # thresholds extrapolated from 8 x 22 s of healthy operation: a smoke test, not a result
scenario:
  # 32 s, not shorter: the decision windows keep their defaults (reference 4-10 s), the latest
  # onset leaves its after-window (onset + 4 s to 32 s), and a supervised method's training
  # onsets (conf/method/mlp.yaml: training.onset_range_s [12, 30]) must fall inside the trial.
  duration_s: 32.0
fault:
  # the 40 s sweeps' range [14.3, 21.7] scaled by 32/40, drawn per trial from its own seed
  # stream: not locked to the input's zero crossings (docs/protocol.md#onsets)
  onset_s: [11.4, 17.4]
