# ARX models of p1 and p2 (methods/arx/): own-pressure lags 1..na, input lags 1..nb, position
# lags 0..nb (velocity proxies) and a constant, in MPa, V and mm, identified by least squares
# (blocked QR) on healthy calibration trials. Residual: one-step prediction error (Pa).
_target_: methods.arx.ARXDetector
name: arx
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: residual  # residual generator fed to a rule of the `decision` group
  channels: [e1, e2]  # the channels of Detections.residual
  context: [dp_sign]  # context keys it provides to decision rules
  streams: true  # has stream_step / stream_state (methods.streaming.start)
  supervised: false  # trains on labelled trials
  estimates_leak: false  # reports estimated_leak_lpm
# na_grid, nb_grid: the candidate orders (the brief's small grid). On the default scenario the
# largest (4, 4) wins for both chambers: validation RMSE 2.85e4 / 2.80e4 Pa (p1 / p2) against
# 2.86e4-3.31e4 for the smaller models (calibration_trials=100), i.e. most of the one-step
# error is the 2e4 Pa sensor noise. Larger orders were not tried (the brief's grid).
na_grid: [1, 2, 4]
nb_grid: [1, 2, 4]
# validation_fraction: the last 30% of the identification trials choose the orders, the first
# 70% fit; the chosen model is then refitted on all of them.
validation_fraction: 0.3
# max_fit_trials: at most 64 calibration trials (evenly spaced over the calibration set)
# identify the models: 64 x 40000 rows are plenty for 15 coefficients and keep the fit at about
# 10 s; every calibration trial still calibrates the decision rule.
max_fit_trials: 64
# rmse_tolerance: a model with fewer lags wins when its validation RMSE is within 0.1% of the
# best (on synthetic data of known order the larger models win by chance by ~0.002%; on the
# benchmark's data the orders differ by >= 0.5%, so it changes nothing there).
rmse_tolerance: 0.001
