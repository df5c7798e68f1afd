# @package _global_
# The paper's grid: every registered method (the registry's list, benchmark/registry.py;
# `include_plugins=true` adds the methods installed packages register) x the three leaks x
# Table 2's two levels, 20 faulty + 20 healthy trials per case (the healthy trials are the same in every case, shared by seed). One job per
# (method, fault, level); `python -m benchmark sweep=paper` (no -m needed) writes
# multirun/paper/<overrides>/ and multirun/paper/leaderboard.{csv,md}.
defaults:
  - override /fault: external_1  # a leak in the base config, so fault.* overrides apply; the grid picks each

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/paper
    subdir: ${leakbench.dirname:${hydra.job.override_dirname}}  # no job number: a job keeps its directory when the grid grows
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, include_plugins]
  sweeper:
    params:
      method: ${leakbench.methods:${include_plugins}}  # every registered method (benchmark/registry.py)
      fault: external_1,external_2,internal
      fault.level: low,high
trials: 20
# fault.onset_s stays the fault YAMLs' 18 s, the paper's: this is the Table 2 reproduction (the
# other sweeps draw onsets from [14.3, 21.7] s)
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
