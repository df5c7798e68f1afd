# @package _global_
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/ci
  sweeper:
    params:
      method: ekf,ekf_paper
      fault: external_1,internal
trials: 2
scenario:
  duration_s: 16.0
