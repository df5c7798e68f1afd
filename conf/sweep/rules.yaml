# @package _global_
# The decision rules of issue 9 on the paper's grid: every residual method x the sequential
# rules (cusum, glr; chi2 needs an innovation covariance, so it has its own lines) x the three
# leaks x Table 2's two levels, 20 + 20 trials per case, thresholds at the same calibrated
# false-alarm rate as decision=ma in sweep=paper. `python -m benchmark sweep=rules`.
defaults:
  - override /fault: external_1  # a leak in the base config, so fault.* overrides apply

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/rules
    subdir: ${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep]
  sweeper:
    params:
      method: arx,ekf,ekf_paper,linear_kf,observer
      decision: cusum,glr
      fault: external_1,external_2,internal
      fault.level: low,high
trials: 20
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
