# @package _global_
# Leak size: every registered method x every leak kind x 11 coefficients (m^3/(s Pa)), 1-2-3-5 series from
# 1e-13 to 3e-11, one grid applied to every kind (there is no per-kind scale key). Table 2's low
# levels are 1.589e-12 (external_1), 1.676e-12 (external_2) and 8.854e-12 (internal); within
# 0.1x-3x of them the grid has 6, 7 and 6 levels. 20 faulty trials per level, matched by seed
# across levels and kinds. Feeds the leaderboard's level monotonicity (Spearman rho of
# coefficient vs fault_size_indicator, >= 4 levels) and minimum detectable leak.
defaults:
  - override /fault: external_1  # a leak in the base config, so fault.* overrides apply; the grid picks each

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/levels
    subdir: ${leakbench.dirname:${hydra.job.override_dirname}}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, include_plugins]
  sweeper:
    params:
      method: ${leakbench.methods:${include_plugins}}  # every registered method (benchmark/registry.py)
      fault: external_1,external_2,internal
      fault.coefficient: 1e-13,2e-13,3e-13,5e-13,1e-12,2e-12,3e-12,5e-12,1e-11,2e-11,3e-11
trials: 20
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
fault:
  # each trial draws its onset uniformly from this range, from its own seed stream: a fixed 18 s
  # sits on one of the 0.5 Hz sine's zero crossings (docs/protocol.md#onsets); only sweep=paper
  # (the Table 2 reproduction) keeps 18 s. A non-leak fault draws its onset from the same range.
  onset_s: [14.3, 21.7]
