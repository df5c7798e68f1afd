# @package _global_
# The detection curve (issue 9): probability of detection within metrics.mdl_within_s, median
# delay and isolation accuracy against leak size, at one calibrated false-alarm rate.
# `python -m benchmark sweep=curve` runs it as a Hydra multirun (multirun/curve/);
# `python -m benchmark.curve` runs the same jobs (it reads this file) in-process and writes
# results/detection_curve.{md,csv} and the PNGs; `python -m benchmark.curve --sweep-dir
# multirun/curve` writes them from this sweep's trials.
#
# Grid: for each kind, nine coefficients on one log grid whose nominal mean flows span
# 0.01-3.8 L/min for an external leak and 0.005-2 L/min for an internal one (eight of each in
# 0.01-2 L/min; the x-axis is each trial's measured `mean_leak_lpm`), crossed with the zipped
# list of (method, rule, leak law, leak profile, variability): every method with every rule it
# can use (chi2 needs the filter's own innovation covariance: the Kalman filters), under
# variability=paper and variability=rig, and ekf_aug also with an orifice-law leak and a 10 s
# ramp. Methods that decide for themselves (ekf_aug, mlp) carry the default decision=ma, which
# they do not use. The zipped list is the innermost axis, so the rules of one residual method
# run one after another on the same trials and share one residual run (methods.base memo).
defaults:
  - override /fault: external_1  # a leak in the base config; the grid picks each
  - override /hydra/sweeper: list

hydra:
  mode: MULTIRUN
  callbacks:
    tables:  # after the leaderboard: this sweep's own tables in its directory
      _target_: benchmark.callbacks.SweepTablesCallback
      writer: benchmark.curve.write_sweep_tables
  sweep:
    dir: multirun/curve
    subdir: ${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep]
  sweeper:
    grid_params:
      fault: external_1,external_2,internal
      fault.coefficient: 2.66e-14,5.6e-14,1.18e-13,2.48e-13,5.21e-13,1.1e-12,2.3e-12,4.85e-12,1.02e-11
    list_params:
      method: ekf,ekf,ekf,ekf,ekf_paper,ekf_paper,ekf_paper,ekf_paper,linear_kf,linear_kf,linear_kf,linear_kf,observer,observer,observer,arx,arx,arx,ekf_aug,mlp,ekf,ekf,ekf,ekf,ekf_paper,ekf_paper,ekf_paper,ekf_paper,linear_kf,linear_kf,linear_kf,linear_kf,observer,observer,observer,arx,arx,arx,ekf_aug,mlp,ekf_aug,ekf_aug
      decision: ma,cusum,glr,chi2,ma,cusum,glr,chi2,ma,cusum,glr,chi2,ma,cusum,glr,ma,cusum,glr,ma,ma,ma,cusum,glr,chi2,ma,cusum,glr,chi2,ma,cusum,glr,chi2,ma,cusum,glr,ma,cusum,glr,ma,ma,ma,ma
      fault.law: laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,laminar,orifice,laminar
      fault.profile: step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,step,ramp
      variability: paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,paper,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,rig,paper,paper
trials: 10
progress: false
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
