# @package _global_
# Robustness: every registered method x every leak at Table 2's low level, each non-leak fault
# (bias_p1, bias_p2, bias_x, supply_drop at their YAML sizes) and one simultaneous case
# (external_1 with an internal leak, fault=external_1_internal), 20 faulty + 20 healthy trials
# per case, under the default scenario and
# under each operating condition in turn. `python -m benchmark sweep=robustness` runs it all
# (multirun/robustness/), `python -m benchmark.reports.robustness` runs it and writes
# results/ROBUSTNESS.md/.csv. The detectors are calibrated (and the MLP trained) under the
# default conditions (`calibration_conditions: nominal`): they are judged on a load, a loop and
# a drift they were neither tuned on nor modelled with, as a detector in the field is, and on
# an input signal none was tuned or trained on (the held-out condition: a chirp); their
# fits are the same as sweep=paper's.
#
# Hydra's basic sweeper can only cross axes, and this grid is not a product (one condition at a
# time), so it uses hydra-list-sweeper: `grid_params` are crossed, `list_params` are zipped (the
# cases), `ablative_params` repeat the whole grid with one change each (the conditions).
defaults:
  - override /fault: external_1  # a leak in the base config; the cases pick each
  - override /hydra/sweeper: list

calibration_conditions: nominal
hydra:
  mode: MULTIRUN
  callbacks:
    tables:  # after the leaderboard: this sweep's own tables in its directory
      _target_: benchmark.callbacks.SweepTablesCallback
      writer: benchmark.reports.robustness.write_sweep_tables
  sweep:
    dir: multirun/robustness
    subdir: ${leakbench.dirname:${hydra.job.override_dirname}}  # includes the condition: one directory per job
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, include_plugins]
  sweeper:
    grid_params:
      method: ${leakbench.methods:${include_plugins}}  # every registered method (benchmark/registry.py)
    list_params:  # the cases: the three leaks (each YAML's default level, low), the non-leak
                  # faults, then the simultaneous leaks
      fault: external_1,external_2,internal,bias_p1,bias_p2,bias_x,supply_drop,external_1_internal
    ablative_params:  # the default conditions, then the same grid once per condition
      - {load: spring}
      - {load: mass}
      - {load: force}
      - {control: position}
      - {drift: thermal}
      - {signal: chirp}  # held out: every method was tuned, calibrated and trained on the sine
trials: 20
figures: false  # PNGs per job cost a quarter of a sweep; run one job to look at them
fault:
  # each trial draws its onset uniformly from this range, from its own seed stream: a fixed 18 s
  # sits on one of the 0.5 Hz sine's zero crossings (docs/protocol.md#onsets); only sweep=paper
  # (the Table 2 reproduction) keeps 18 s. Non-leak faults draw theirs from the same range (on
  # trial i the same onset as a leak's), and the simultaneous leaks share one draw.
  onset_s: [14.3, 21.7]
