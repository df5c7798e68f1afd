# The paper's rule: moving average of |e| per chamber pressure, as a change over each trial's
# own healthy level, thresholded at a false-alarm rate calibrated on healthy trials.
_target_: methods.decision.MovingAverage
window_s: 4.0            # n = 4000 samples at 1 kHz (the paper's)
warmup_s: 4.0            # no alarm before
reference_s: [4.0, 10.0] # each trial's own healthy level is its mean statistic here
target_fa_per_h: 1.0     # false alarms per hour of healthy operation
isolation: default       # default (ratio rule) | paper (as printed)
isolation_ratio: 3.0     # default rule: external i when chamber i's change > ratio x the other's
hold_s: ${metrics.hold_s}
two_sided: true
tail: gev               # the extreme-value law fitted where the target lies beyond the calibration sample: gev (its shape fitted, so a heavy tail is followed) | gumbel (shape 0: anti-conservative on heavy tails)
# what the rule needs from a method beyond its residuals (methods.decision.CONTEXT); the
# registry's method x rule pairs are the methods whose tags.context provides it
tags:
  needs: []
