# @package _global_
# Robustness (issue 10): every method x every leak at Table 2's low level, 20 faulty + 20 healthy
# trials per case, under ONE operating condition per run: the condition (load=..., control=...,
# drift=...) and the confounder runs (fault=none confounder=sensor_bias,supply_drop) are given
# on the command line, which replaces this grid's axis of the same name. A grid cannot say "one
# axis at a time" nor "a confounder only with fault=none", so `python -m benchmark.robustness`
# runs this sweep once per condition (default, load=spring|mass|force, control=position,
# drift=thermal), each with its leak grid and its confounder grid, into multirun/robustness/,
# and writes results/ROBUSTNESS.md/.csv. Detectors are calibrated on healthy trials of the same
# condition; their models never know the load, the loop or the drift.
defaults:
  - override /fault: external_1  # a leak in the base config; the grid picks each

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/robustness
    subdir: ${hydra.job.override_dirname}  # includes the condition: one directory per job
  job:
    config:
      override_dirname:
        exclude_keys: [sweep]
  sweeper:
    params:
      method: arx,ekf,ekf_aug,ekf_paper,linear_kf,mlp,observer
      fault: external_1,external_2,internal   # at each fault YAML's default level (low)
trials: 20
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
