# @package _global_
# The sequential decision rules on the paper's grid: every residual method with each of the
# chosen rules it can use (cusum, glr; chi2 needs the filter's own innovation covariance,
# context `nis`: the Kalman filters) x the three leaks x Table 2's two levels, 20 + 20 trials per
# case, thresholds at the same calibrated false-alarm rate as decision=ma in sweep=paper.
# `python -m benchmark sweep=rules`. The (method, rule) pairs come from the registry
# (benchmark/registry.py, `leakbench.cases`); they are not a product, so they are a zipped list
# (hydra-list-sweeper), the innermost axis: one method's rules share one residual run. A method
# that decides on its own score (kind scorer) takes none of these rules and is not in this
# sweep. `include_plugins=true` adds the methods installed packages register.
defaults:
  - override /fault: external_1  # a leak in the base config, so fault.* overrides apply
  - override /hydra/sweeper: list

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/rules
    subdir: ${leakbench.dirname:${hydra.job.override_dirname}}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, include_plugins]
  sweeper:
    grid_params:
      fault: external_1,external_2,internal
      fault.level: low,high
    list_params: '${leakbench.cases:${include_plugins},{rules: [cusum, glr, chi2]}}'
trials: 20
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
fault:
  # each trial draws its onset uniformly from this range, from its own seed stream: a fixed 18 s
  # sits on one of the 0.5 Hz sine's zero crossings (docs/protocol.md#onsets); only sweep=paper
  # (the Table 2 reproduction) keeps 18 s. A non-leak fault draws its onset from the same range.
  onset_s: [14.3, 21.7]
