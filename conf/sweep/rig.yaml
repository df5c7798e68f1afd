# @package _global_
# The paper's grid (conf/sweep/paper.yaml: every registered method) under rig-to-rig variability (conf/variability/rig.yaml:
# wider spreads of start position, bulk modulus, friction and supply pressure). Calibration and
# evaluation trials are both drawn under it.
defaults:
  - override /fault: external_1  # a leak in the base config, so fault.* overrides apply; the grid picks each

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/rig
    subdir: ${leakbench.dirname:${hydra.job.override_dirname}}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, include_plugins]
  sweeper:
    params:
      method: ${leakbench.methods:${include_plugins}}  # every registered method (benchmark/registry.py)
      fault: external_1,external_2,internal
      fault.level: low,high
      variability: rig
trials: 20
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
fault:
  # each trial draws its onset uniformly from this range, from its own seed stream: a fixed 18 s
  # sits on one of the 0.5 Hz sine's zero crossings (docs/protocol.md#onsets); only sweep=paper
  # (the Table 2 reproduction) keeps 18 s. A non-leak fault draws its onset from the same range.
  onset_s: [14.3, 21.7]
