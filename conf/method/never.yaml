# The `never` reference baseline (methods/never/): it never alarms. Its detection rate and false
# alarms per hour are both 0; a table's floor. Named `never`, not `null`, because Hydra reads
# `null` as no value.
_target_: methods.never.NeverDetector
name: never
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: scorer  # decides on its own (it never alarms)
  channels: [e1, e2]  # zeros, so every table column exists
  context: []
  streams: false
  supervised: false
  estimates_leak: false
