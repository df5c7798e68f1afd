# @package _global_
# The decision rules of issue 9 on the paper's grid: every residual method with each sequential
# rule it can use (cusum, glr; chi2 needs the filter's own innovation covariance: the Kalman
# filters) x the three leaks x Table 2's two levels, 20 + 20 trials per case, thresholds at the
# same calibrated false-alarm rate as decision=ma in sweep=paper. `python -m benchmark
# sweep=rules`. The method/rule pairs are not a product, so they are a zipped list
# (hydra-list-sweeper), the innermost axis: one method's rules share one residual run.
defaults:
  - override /fault: external_1  # a leak in the base config, so fault.* overrides apply
  - override /hydra/sweeper: list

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
    grid_params:
      fault: external_1,external_2,internal
      fault.level: low,high
    list_params:
      method: arx,arx,ekf,ekf,ekf,ekf_paper,ekf_paper,ekf_paper,linear_kf,linear_kf,linear_kf,observer,observer
      decision: cusum,glr,cusum,glr,chi2,cusum,glr,chi2,cusum,glr,chi2,cusum,glr
trials: 20
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
