# leakbench: the root config. Every number a user may change lives under conf/; the code holds
# no second copy of a default. Groups (one per axis of variation) are listed in `defaults`.
defaults:
  - plant: paper_stable
  - scenario: paper
  - fault: none
  - signal: sine
  - noise: default
  - variability: paper
  - method: ekf
  - decision: ma
  - metrics: default
  - task: evaluate
  - _self_
  - sweep: null   # after _self_: a named sweep (conf/sweep/) overrides the root values

seed: 0                 # base of every trial seed: SeedSequence([seed, role, index])
trials: 10              # evaluate: N faulty and N healthy trials; export: exactly N trials
calibration_trials: 500 # healthy trials the thresholds are calibrated on (about 3.5 h)
out: null               # export: the output file (.parquet or .csv)
cache_dir: null         # null: $LEAKBENCH_CACHE or ~/.cache/leakbench
progress: true          # progress lines on stderr during long work

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${hydra.job.override_dirname}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  callbacks:
    leaderboard:  # on_multirun_end: leaderboard.csv/.md in the sweep dir (benchmark/leaderboard.py)
      _target_: benchmark.callbacks.LeaderboardCallback
