# The `random` reference baseline (methods/random_alarm/): alarm runs as a Poisson process at
# decision.target_fa_per_h over the monitored time, each isolating a leak kind at random, blind
# to the data. What a method must beat to have detected anything.
_target_: methods.random_alarm.RandomAlarmDetector
name: random
seed: 0  # seeds the draws together with each trial's own data (same trial, same alarms)
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: scorer  # decides on its own (at random)
  channels: [e1, e2]  # zeros, so every table column exists
  context: []
  streams: false
  supervised: false
  estimates_leak: false
