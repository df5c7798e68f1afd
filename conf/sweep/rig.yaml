# @package _global_
# The paper's grid (conf/sweep/paper.yaml) under rig-to-rig variability (conf/variability/rig.yaml:
# wider spreads of start position, bulk modulus, friction and supply pressure). Calibration and
# evaluation trials are both drawn under it.
defaults:
  - override /fault: external_1  # a leak in the base config, so fault.* overrides apply; the grid picks each

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/rig
    subdir: ${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep]
  sweeper:
    params:
      method: arx,ekf,ekf_aug,ekf_paper,linear_kf,mlp,observer
      fault: external_1,external_2,internal
      fault.level: low,high
      variability: rig
trials: 20
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
