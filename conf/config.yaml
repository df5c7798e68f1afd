# leakbench: the root config. Every number a user may change lives under conf/; the code holds
# no second copy of a default. Groups (one per axis of variation) are listed in `defaults`.
defaults:
  - plant: paper_stable
  - scenario: paper
  - fault: none
  - signal: sine
  - noise: default
  - sensors: three       # three: x, p1, p2 (the paper's); supply_pressure adds p_s
  - variability: paper
  - load: none          # operating conditions (datasets.conditions): none leaves trials as the paper's
  - control: open
  - drift: none
  - method: ekf
  - decision: ma
  - metrics: default
  - task: evaluate
  - _self_
  - sweep: null   # after _self_: a named sweep (conf/sweep/) overrides the root values

seed: 0                 # base of every trial seed: SeedSequence([seed, role, index]) (split dev)
split: test             # seed namespace: test (every committed table) | dev (tuning, exploration;
                        # the seeds of before splits existed); docs/protocol.md#splits
trials: 10              # evaluate: N faulty and N healthy trials; export: exactly N trials
calibration_trials: 500 # healthy trials the thresholds are calibrated on (about 3.5 h)
calibration_conditions: same  # same: calibrate (and train) under the job's load/control/drift;
                              # nominal: under the default conditions (sweep=robustness)
out: null               # export: the output file (.parquet or .csv); identify: the plant YAML
overwrite: false        # export: replace an existing out= file (and its PNG)
cache_dir: null         # null: $LEAKBENCH_CACHE or ~/.cache/leakbench
progress: true          # progress lines on stderr during long work
figures: true           # evaluate: paper-style PNGs in the job's figures/ (named sweeps turn them off)
include_plugins: false  # named sweeps: also the methods installed packages register (entry points
                        # `leakbench.methods`); read when a sweep expands, never by a job
# your own rig: recordings instead of simulated trials (datasets/recordings.py documents the format)
data: null              # evaluate/identify on these recordings (.csv/.parquet; a list [a.csv,b.csv] for several)
calibration_data: null  # healthy recordings to calibrate on (null: simulated healthy trials of the plant)
plant_file: null        # a plant YAML outside conf/plant (Hydra's plant= group takes names only)
detector: null          # monitor: the fitted detector (.npz written by task=evaluate)
follow: null            # monitor: follow this growing CSV file instead of reading stdin

hydra:
  job:
    chdir: false
    config:
      override_dirname:
        # paths would nest the run directory; the job's config records them
        exclude_keys: [data, calibration_data, plant_file, detector, follow, out, cache_dir, include_plugins]
  run:  # leakbench.dirname: a value's "/" cannot move the job out of outputs/ (benchmark/dirnames.py)
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${leakbench.dirname:${hydra.job.override_dirname}}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${leakbench.dirname:${hydra.job.override_dirname}}
  help:  # `python -m benchmark --help`: tasks, groups (Hydra reads them from conf/ and the
         # plugins' config directories), examples and where outputs go; `--cfg job` prints the config
    app_name: leakbench
    template: |-
      leakbench: a benchmark of leak detection and isolation for a servovalve-driven hydraulic
      actuator. Every run is `python -m benchmark [GROUP=OPTION] [KEY=VALUE] ... [-m]`.

      Tasks (task=NAME):
        evaluate   calibrate a method on healthy trials, run it on N faulty and N healthy
                   trials and score every trial (the default)
        export     write N simulated trials of a fault, one row per sample, to out=FILE.parquet
                   (or .csv; overwrite=true replaces an existing file)
        identify   fit a plant's uncertain parameters to a healthy recording:
                   data=REC.csv out=PLANT.yaml (then plant=PLANT.yaml)
        monitor    run a fitted detector (an evaluate job's detector.npz) on samples from
                   stdin or follow=GROWING.csv, one JSON line per alarm change
        structure  structural analysis of the model: which faults the sensors can isolate

      Config groups (GROUP=OPTION; each group's keys are GROUP.KEY=VALUE):
      $APP_CONFIG_GROUPS

      Top-level keys: seed, trials, calibration_trials, out, overwrite, cache_dir,
      progress, figures, data, calibration_data, plant=PATH.yaml, detector, follow.

      Examples:
        python -m benchmark fault=external_1
        python -m benchmark method=arx decision=cusum fault=internal fault.level=high trials=20
        python -m benchmark -m method=ekf,arx fault=external_1,internal fault.level=high
        python -m benchmark sweep=paper
        python -m benchmark task=export fault=internal trials=2 out=trials.parquet
        python -m benchmark task=monitor detector=outputs/DATE/TIME/detector.npz < samples.csv

      Outputs:
        a run       outputs/DATE/TIME_OVERRIDES/: trials.csv, summary.json, detector.npz, figures/
        a multirun  multirun/DATE/TIME/N_OVERRIDES/ (a named sweep: multirun/NAME/), with
                    leaderboard.csv and leaderboard.md in the sweep directory
        the cache   $$LEAKBENCH_CACHE (default ~/.cache/leakbench): python -m benchmark.cache info

      More: --cfg job prints the composed config, --hydra-help Hydra's own flags; README.md.
  callbacks:
    leaderboard:  # on_multirun_end: leaderboard.csv/.md in the sweep dir (benchmark/leaderboard.py)
      _target_: benchmark.callbacks.LeaderboardCallback
