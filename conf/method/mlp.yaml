# A supervised sliding-window MLP (methods/mlp/). Not a residual method: it takes no
# `decision` rule, but its alarm follows the same calibration idea (smoothed P(not healthy) over
# a threshold set on the healthy calibration trials at decision.target_fa_per_h, alarms counted
# once they hold metrics.hold_s), and its relative features use the decision group's reference
# window. Features: means, stds and correlations of u, x, p1, p2 and their rates over each
# window, as changes from the trial's own reference window.
_target_: methods.mlp.MLPDetector
name: mlp
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: scorer  # decides on its own score
  channels: [p_healthy, p_external_1, p_external_2, p_internal]  # the channels of Detections.residual
  context: []  # context keys it provides to decision rules
  streams: false  # has stream_step / stream_state (methods.streaming.start)
  supervised: true  # trains on labelled trials
  estimates_leak: false  # reports estimated_leak_lpm
window_s: 2.0        # window length (s): one period of the default 0.5 Hz sine
hop_s: 0.1           # one window every hop_s (s)
block_s: 0.01        # signals are block-averaged over 10 ms before the window statistics
features: relative   # relative (window features minus the trial's reference level) | absolute | both
reference_s: ${decision.reference_s}  # each trial's own healthy level (the relative features)
hidden: [64, 64]     # hidden ReLU layers
epochs: 40           # at most
patience: 6          # early stopping on the validation loss (epochs without improvement)
lr: 1.0e-3           # Adam
weight_decay: 1.0e-5
batch_size: 256      # windows per minibatch
size_weight: 0.1     # weight of the log10(coefficient) regression loss (faulty windows)
seed: 0              # torch and minibatch seed (training is deterministic on the CPU)
n_threads: 1         # torch threads during training (a net this small is fastest on one)
smooth_s: 1.0        # moving average of the window outputs (s)
hold_s: ${metrics.hold_s}
warmup_s: ${decision.warmup_s}
target_fa_per_h: ${decision.target_fa_per_h}
tail: gumbel         # calibrate_threshold's extreme-value tail (gumbel | gev)
verbose: ${progress} # per-epoch progress lines on stderr
training:            # benchmark/training.py: the labelled training and validation trials
  trials: 120                   # ROLE 3 seeds; kinds cycle none, external_1, external_2, internal
  validation_trials: 40         # ROLE 4 seeds
  coefficient_range: [0.3, 3.0] # log-uniform factors of each kind's Table 2 low level
  onset_range_s: [12.0, 30.0]   # uniform onset (s), after the reference window
