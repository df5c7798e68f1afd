# @package _global_
# The detection curve: probability of detection within metrics.mdl_within_s, median delay and
# isolation accuracy against leak size, at one calibrated false-alarm rate.
# `python -m benchmark sweep=curve` runs it as a Hydra multirun (multirun/curve/);
# `python -m benchmark.reports.curve` runs the same jobs (it reads this file) and writes
# results/detection_curve.{md,csv} and the PNGs; `python -m benchmark.reports.curve --table-only
# --sweep-dir multirun/curve` writes them from this sweep's trials.
#
# Grid: for each kind, nine coefficients on one log grid whose nominal mean flows span
# 0.01-3.8 L/min for an external leak and 0.005-2 L/min for an internal one (eight of each in
# 0.01-2 L/min; the x-axis is each trial's measured `mean_leak_lpm`), crossed with a zipped
# list of cases. The cases come from the registry (benchmark/registry.py, `leakbench.cases`):
# every registered method with each of the chosen rules it can use (chi2 needs the filter's own
# innovation covariance, context `nis`; a method that decides on its own score, kind scorer,
# runs once, with the default decision group that its calibration reads), under
# variability=paper and variability=rig; then each method that estimates the leak itself (tag
# estimates_leak) also with an orifice-law leak and with a 10 s ramp. The zipped list is the
# innermost axis and a method's rules are adjacent in it, so the rules of one residual method
# run one after another on the same trials and share one residual run.
# `include_plugins=true` adds the methods installed packages register.
defaults:
  - override /fault: external_1  # a leak in the base config; the grid picks each
  - override /hydra/sweeper: list

hydra:
  mode: MULTIRUN
  callbacks:
    tables:  # after the leaderboard: this sweep's own tables in its directory
      _target_: benchmark.callbacks.SweepTablesCallback
      writer: benchmark.reports.curve.write_sweep_tables
  sweep:
    dir: multirun/curve
    subdir: ${leakbench.dirname:${hydra.job.override_dirname}}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, include_plugins]
  sweeper:
    grid_params:
      fault: external_1,external_2,internal
      fault.coefficient: 2.66e-14,5.6e-14,1.18e-13,2.48e-13,5.21e-13,1.1e-12,2.3e-12,4.85e-12,1.02e-11
    # each block: `rules` (default: the default rule) and `methods` (required tags) choose the
    # (method, rule) pairs; the other keys are set in each of its jobs
    list_params: >-
      ${leakbench.cases:${include_plugins},
      {rules: [ma, cusum, glr, chi2], variability: paper, fault.law: laminar, fault.profile: step},
      {rules: [ma, cusum, glr, chi2], variability: rig, fault.law: laminar, fault.profile: step},
      {methods: {estimates_leak: true}, variability: paper, fault.law: orifice, fault.profile: step},
      {methods: {estimates_leak: true}, variability: paper, fault.law: laminar, fault.profile: ramp}}
trials: 10
progress: false
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
fault:
  # each trial draws its onset uniformly from this range, from its own seed stream: a fixed 18 s
  # sits on one of the 0.5 Hz sine's zero crossings (docs/protocol.md#onsets); only sweep=paper
  # (the Table 2 reproduction) keeps 18 s. A non-leak fault draws its onset from the same range.
  onset_s: [14.3, 21.7]
